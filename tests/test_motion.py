"""The moving arm (``motion=``): a still arm runs as before, motion repeats, the cloth
does not tunnel at the speed bound, both backends agree, and the env contracts hold."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from fcvp_rl.envs import DressingEnv, Episode
from fcvp_rl.envs.cloth import capsule_sdf
from fcvp_rl.envs.gym_env import GYM_ID
from fcvp_rl.envs.motion import MAX_JOINT_SPEED_DEG, MAX_TREMOR_HZ, MotionConfig

FAST = {"settle_steps": 3, "substeps": 10}
STILL_ROLLOUT = Path(__file__).with_name("data") / "still_arm_rollout.pt"
# the fastest tremor (every joint at the speed bound) and the substeps it needs
FASTEST_TREMOR = {
    "family": "tremor",
    "tremor_hz": MAX_TREMOR_HZ,
    "tremor_deg": MAX_JOINT_SPEED_DEG / (2 * math.pi * MAX_TREMOR_HZ),
}


def rollout(steps: int = 4, **options) -> TensorDict:
    """A fixed two-slot schedule (the partial arm view) under seeded random actions."""
    env = DressingEnv(num_envs=2, episodes=[(1, 0, "gown"), (0, 3, "cardigan_1")],
                      garments=("gown", "cardigan_1"), seed=0, arm_view="partial",
                      **{**FAST, **options})  # fmt: skip
    gen = torch.Generator().manual_seed(0)
    td = env.reset()
    out = []
    for _ in range(steps):
        td = env.step(td.set("action", 2 * torch.rand(2, 6, generator=gen) - 1))["next"]
        out.append(td.clone())
    return torch.stack(out, 1)


def assert_equal(a: TensorDict, b: TensorDict) -> None:
    for key in a.keys(True, True):
        assert torch.equal(a[key], b[key]), key


def capsule_depth(env: DressingEnv) -> torch.Tensor:
    """``(B,)`` the deepest any cloth particle lies inside an active capsule (<= 0: none)."""
    cols = env.world.colliders()
    a, b, r = cols.capsule_a.unsqueeze(1), cols.capsule_b.unsqueeze(1), cols.capsule_radius
    dist, _ = capsule_sdf(env.garment_state["pos"].unsqueeze(2), a, b, r.unsqueeze(1))
    dist = torch.where(cols.capsule_active.unsqueeze(1), dist, torch.inf)
    real = env.slots.tables["particle_mask"].unsqueeze(-1)
    return -torch.where(real, dist, torch.inf).amin((1, 2))


def test_a_still_arm_runs_bit_for_bit_as_before_motion_existed(cloth_jitter):
    # the observations of this rollout as the env gave them before arms could move
    # (commit 3ca22d5, C++ substeps on this project's x86-64 machine): motion="none",
    # the default, must not change a bit
    if cloth_jitter is not None:
        pytest.skip("--cloth-jitter changes every state on purpose")
    before = TensorDict(torch.load(STILL_ROLLOUT), batch_size=[2, 4])
    assert_equal(before, rollout(motion="none", cloth_backend="cpp"))


@pytest.mark.parametrize("family", ["drift", "lift", "tremor"])
def test_motion_repeats_bit_for_bit_and_moves_the_arm(family):
    motion = {"family": family, "lift_steps": (1, 1), "lift_deg": (20.0, 0.0, 10.0)}
    substeps = {"substeps": 13} if family == "tremor" else {}
    first, again = (rollout(motion=motion, **substeps) for _ in range(2))
    assert_equal(first, again)
    still = rollout()
    tip = first["arm_polyline"][:, -1, 0] - still["arm_polyline"][:, -1, 0]
    assert (tip.norm(dim=-1) > 1e-5).all(), tip  # every fingertip has moved (a drift slowly)
    assert torch.equal(first["arm_polyline"][:, :, -1], still["arm_polyline"][:, :, -1])
    # the arm cloud moves with the capsules: its points stay on their surfaces
    env = DressingEnv(num_envs=1, episodes=[(1, 0, "gown")], motion=motion, **{**FAST, **substeps})
    td = env.reset()
    for _ in range(4):
        td = env.step(td.set("action", torch.zeros(1, 6)))["next"]
    cols = env.world.colliders()
    arm = td["pointcloud"][:, env.sensor_config.garment_points : -1]
    a, b, r = cols.capsule_a.unsqueeze(1), cols.capsule_b.unsqueeze(1), cols.capsule_radius
    dist, _ = capsule_sdf(arm.unsqueeze(2), a, b, r.unsqueeze(1))
    on = dist.abs().amin(-1)[td["point_mask"][:, env.sensor_config.garment_points : -1]]
    assert on.amax() < 2e-3, on.amax()  # the sensor's noise aside


def test_episodes_draw_their_motion_from_the_slot_and_schedules_fix_it():
    env = DressingEnv(num_envs=2, garments=("gown",), regions=(1,), motion="drift", **FAST)
    env.reset()
    seeds = [e.motion_seed for e in env.episodes]
    assert seeds[0] != seeds[1] and min(seeds) > 0
    assert Episode.parse((1, 0, "gown", 1.0, 7)).motion_seed == 7
    still = DressingEnv(num_envs=2, garments=("gown",), regions=(1,), **FAST)
    still.reset()
    assert [e.motion_seed for e in still.episodes] == [0, 0]
    # a still arm's episodes are the episodes sampled before motion existed
    assert [(e.region, e.body) for e in still.episodes] == [
        (e.region, e.body) for e in env.episodes
    ]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_no_particle_ends_inside_a_capsule_at_the_speed_bound(seed):
    # the fastest motion the bound allows, with the fewest substeps it allows, random
    # actions, over a full episode (15 s of tremor)
    options = {"motion": FASTEST_TREMOR, "settle_steps": 3, "stop_at_limit": False}
    with pytest.raises(ValueError, match="substeps >= 21"):
        DressingEnv(num_envs=1, substeps=20, **options)
    env = DressingEnv(num_envs=2, garments=("gown", "cardigan_1"), regions=(1, 3), seed=seed,
                      substeps=21, **options)  # fmt: skip
    gen = torch.Generator().manual_seed(seed)
    td = env.reset()
    for _ in range(env.task_config.horizon):  # no safety stop: every step moves the cloth
        td = env.step(td.set("action", 2 * torch.rand(2, 6, generator=gen) - 1))["next"]
        assert (capsule_depth(env) <= 1e-3).all(), capsule_depth(env)
    assert not td["done"].any() or bool(td["truncated"].all())  # it ran to the horizon


def test_motion_beyond_the_speed_bound_is_refused():
    with pytest.raises(ValueError, match="deg/s; the bound is 60.0"):
        MotionConfig("lift", lift_deg=(40.0, 0.0, 0.0), lift_duration=0.5)
    with pytest.raises(ValueError, match="tremor_hz"):
        MotionConfig("tremor", tremor_hz=4.0, tremor_deg=0.5)
    with pytest.raises(ValueError, match="motion family"):
        DressingEnv(num_envs=1, motion="wave", **FAST)
    with pytest.raises(ValueError, match="substeps >= 13"):
        DressingEnv(num_envs=1, motion="tremor", **FAST)


@pytest.mark.parametrize("family", ["lift", "drift"])
def test_both_cloth_backends_agree_on_a_moving_arm(family):
    # as tests/test_cloth.py's test_cpp_backend_steps_like_torch: the same kinematics,
    # the cloth to float rounding (a few steps: the cloth is chaotic)
    motion = {"family": family, "lift_steps": (1, 1)}
    cpp, torch_ = (rollout(3, motion=motion, cloth_backend=b) for b in ("cpp", "torch"))
    assert torch.equal(cpp["arm_polyline"], torch_["arm_polyline"])
    torch.testing.assert_close(cpp["gripper_pos"], torch_["gripper_pos"], atol=2e-4, rtol=0)
    for key in ("armhole_center", "dressed_ratio"):  # the cloth, read off its particles
        torch.testing.assert_close(cpp[key], torch_[key], atol=2e-4, rtol=0)
    torch.testing.assert_close(cpp["arm_force"], torch_["arm_force"], atol=2e-2, rtol=1e-2)


def test_specs_state_and_gymnasium_checks_hold_with_motion():
    env = DressingEnv(num_envs=2, garments=("gown",), regions=(0, 1), motion="drift",
                      arm_view="partial", **FAST)  # fmt: skip
    check_env_specs(env)
    # a mid-episode state restored elsewhere goes on bit for bit, the arm's pose with it
    td = env.reset()
    for _ in range(3):
        td = env.step(td.set("action", torch.rand(2, 6) - 0.5))["next"]
    saved = env.get_state()
    assert saved["episode", "motion_seed"].tolist() == [e.motion_seed for e in env.episodes]
    other = DressingEnv(num_envs=2, garments=("gown",), regions=(0, 1), motion="drift",
                        arm_view="partial", seed=9, **FAST)  # fmt: skip
    other.reset()
    other.set_state(saved)
    env.set_state(saved)  # the noise stream too, as the other env now has it
    act = torch.rand(2, 6) - 0.5
    a = env.step(td.clone().set("action", act))["next"]
    b = other.step(td.clone().set("action", act))["next"]
    assert_equal(a, b)
    gym = gymnasium.make(GYM_ID, regions=(1,), motion="drift", **FAST)
    check_env(gym.unwrapped)
