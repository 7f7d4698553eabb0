# fcvp-rl render: simulate a cloth scene and write a GIF (3D view + force panel).
# For now the scene is the solver's reference sleeve on a bent arm; the dressing
# environment's episodes come with the env.
scene:
  bend_deg: -30.0        # upper-arm bend in the xz plane (negative: down, gripper outside)
  path: follow           # follow: along forearm then upper arm; straight: into the elbow
  speed: 0.02            # gripper target motion per step, metres
  steps: 25
  settle_steps: 5        # steps held still before the path starts
  n_around: 20
  n_along: 20
solver:
  substeps: 20
  iterations: 2
  compile: false
cloth: {}                # ClothParams overrides, e.g. cloth.stiffness_scale=0.5
threshold: 15.0          # N: the dashed line on the force panel
fps: 10
output: episode.gif
