# Force Only (the paper's Sec. V-A): FCVP's force dynamics model alone, no vision policy.
# Each step samples candidate actions inside a forward task-progression cone around the
# direction along the arm (toward the shoulder, near the gripper) read off the point cloud,
# after Erickson et al. 2018, and executes the one of lowest predicted force.
#   fcvp-rl eval method=force_only method.force_model_path=results/fcvp_cpu/force_model/force_model.pt
name: force_only
force_model_path: null    # the force dynamics model checkpoint (FCVP's; past_actions must be 0)
num_candidates: 64        # K: candidates per step
cone_angle_deg: 30.0      # half-angle of the cone around the arm direction, degrees (the paper gives none)
min_step: 1.0             # translation lengths uniform in [min_step, 1] x max_translation (1: always a full step)
rotation_scale: 0.0       # rotations uniform in [-rotation_scale, rotation_scale]^3 (0: the grasp's orientation kept)
include_axis: true        # candidate 0 is the cone axis itself (a full step, no rotation)
local_radius: 0.05        # m: width of the shell of arm points nearest the gripper: their principal axis is a first estimate
local_length: 0.15        # m: half-length of the piece of limb along that line the axis is then refined on
end_radius: 0.1           # m: radius over which the arm's thickness is measured at each end (thicker: the shoulder)
stop_short: 0.05          # m: the progression ends this far short of the arm's shoulder end (null: never; the gripper then drives into the torso)
seed: ${seed}             # seed of the candidates: the run's
