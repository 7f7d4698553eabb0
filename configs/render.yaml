# fcvp-rl render: simulate an episode and write a GIF (3D view, the policy's
# point cloud, forces over time with the threshold lines), a PNG of the last
# frame and a per-step CSV.
# source=env: `env` is the DressingEnv (its physics set and options, as in every command:
# env.<key>=... for a key of the env yaml, +env.<key>=... for any other DressingEnv
# keyword, e.g. +env.substeps=10); `episode` is what runs in it.
defaults:
  - env: sim_a           # source=env: the physics set, configs/env/<name>.yaml (sim_a | sim_b)
  - _self_
source: env              # env: a DressingEnv episode; sleeve: the solver's reference scene
episode:                 # source=env
  garment: gown          # gown, cardigan_1 .. cardigan_4
  region: 1              # arm-pose region 0..3 (forward, bent, abducted, lowered)
  body: 0                # body shape 0..53 (36-44 held out)
  policy: scripted       # scripted (privileged controller) or random
  steps: 40              # at most; the env's episode rule (its safety stop) may end it sooner
  seed: 0                # the env's seed (point-cloud noise) and the random actions'
scene:                   # source=sleeve
  bend_deg: -30.0        # upper-arm bend in the xz plane (negative: down, gripper outside)
  path: follow           # follow: along forearm then upper arm; straight: into the elbow
  speed: 0.02            # gripper target motion per step, metres
  steps: 25
  settle_steps: 5        # steps held still before the path starts
  n_around: 20
  n_along: 20
solver:                  # substeps and iterations: source=sleeve; compile: both
  substeps: 20
  iterations: 2
  compile: false
cloth: {}                # source=sleeve: ClothParams overrides, e.g. cloth.stiffness_scale=0.5
threshold: 15.0          # source=sleeve: N, the dashed line (an env draws its tau and safety limit)
fps: 10
output: episode.gif
