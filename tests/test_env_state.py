"""DressingEnv.get_state / set_state: a saved slot goes on bit for bit, here or elsewhere."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from fcvp_rl.envs import DressingEnv

FAST = dict(settle_steps=3, substeps=10)
GARMENTS = ("gown", "cardigan_1")


def actions(steps: int, num_envs: int, seed: int) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return [2 * torch.rand(num_envs, 6, generator=g) - 1 for _ in range(steps)]


def run(env: DressingEnv, td: TensorDict, acts: list[torch.Tensor]) -> list[TensorDict]:
    out = []
    for a in acts:
        td = env.step(td.set("action", a))["next"]
        out.append(td.clone())
    return out


def assert_equal(a: TensorDict, b: TensorDict) -> None:
    for key in a.keys(True, True):
        assert torch.equal(a[key], b[key]), key


@pytest.fixture(scope="module")
def env() -> DressingEnv:
    """Slots of both garments on several bodies; the subsampled cloud draws from the
    batch's noise generator (more voxels than garment points)."""
    return DressingEnv(num_envs=4, garments=GARMENTS, regions=(0, 1), seed=3, **FAST)


def test_a_restored_env_replays_bit_for_bit(env):
    td = env.reset()
    td = run(env, td, actions(3, 4, seed=0))[-1]
    assert len({e.garment for e in env.episodes}) == 2
    state = env.get_state()
    acts = actions(10, 4, seed=1)
    first = run(env, td, acts)
    assert bool(first[-1]["point_mask"].all())  # the sensor subsampled: its RNG counts
    env.set_state(state)
    again = run(env, td, acts)
    for a, b in zip(first, again, strict=True):
        assert_equal(a, b)
    assert not torch.equal(first[0]["force_history"], td["force_history"])


def test_a_state_is_a_copy_and_round_trips(env):
    env.reset()
    state = env.get_state()
    assert state.batch_size == (4,)
    assert set(state.keys()) == {"cloth", "tare", "force_history", "arm_cloud", "task",
                                 "episode", "episode_rng", "noise_rng", "schedule"}  # fmt: skip
    assert state["episode", "elastic_scale"].dtype == torch.float64
    env.step(env.reset().set("action", torch.ones(4, 6)))
    assert not torch.equal(state["cloth", "pos"], env.get_state()["cloth", "pos"])
    env.set_state(state)
    assert_equal(state, env.get_state())


def test_slot_0_copied_into_the_others_steps_as_slot_0():
    # enough garment points that no slot's cloud is subsampled: the noise generator,
    # shared by the batch, is then never drawn from after the reset
    env = DressingEnv(num_envs=4, garments=GARMENTS, regions=(0, 1), seed=5,
                      garment_points=1024, **FAST)  # fmt: skip
    td = env.reset()
    td = run(env, td, actions(2, 4, seed=2))[-1]
    before = list(env.episodes)
    assert len(set(before)) > 1
    env.set_state(env.get_state()[[0, 0, 0]], envs=[1, 2, 3])
    assert env.episodes == [before[0]] * 4
    same = torch.zeros(4, 6).copy_(actions(1, 1, seed=4)[0])
    for out in run(env, td, [same] * 4):
        assert not bool(out["point_mask"][:, :1024].all(-1).any())
        for key in out.keys(True, True):
            assert all(torch.equal(out[key][i], out[key][0]) for i in (1, 2, 3)), key


def test_a_state_moves_into_an_env_of_another_size():
    one = DressingEnv(num_envs=2, garments=GARMENTS, regions=(0,), seed=7, **FAST)
    td = one.reset()
    td = run(one, td, actions(2, 2, seed=5))[-1]
    other = DressingEnv(num_envs=3, garments=GARMENTS, regions=(1,), seed=8, **FAST)
    other_td = other.reset()
    other.set_state(one.get_state()[[1]], envs=[2])
    assert other.episodes[2] == one.episodes[1]
    a = actions(3, 2, seed=6)
    mine = run(one, td, a)
    theirs = run(other, other_td, [torch.cat([torch.zeros(2, 6), x[1:]]) for x in a])
    for x, y in zip(mine, theirs, strict=True):
        for key in ("force", "ee_force", "arm_force", "force_history", "dressed_ratio"):
            assert torch.equal(x[key][1], y[key][2]), key


def test_set_state_checks_what_it_gets(env):
    env.reset()
    state = env.get_state()
    with pytest.raises(ValueError, match="batch"):
        env.set_state(state, envs=[0])
    with pytest.raises(ValueError, match="distinct"):
        env.set_state(state[:2], envs=[1, 1])
    small = DressingEnv(num_envs=1, garments=("gown",), history=3, **FAST)
    with pytest.raises(RuntimeError, match="reset the env first"):
        small.get_state()
    small.reset()
    gown = state[:1].clone()
    gown["episode", "garment"][:] = 0
    with pytest.raises(ValueError, match="another configuration"):
        small.set_state(gown)
    cardigan = state[:1].clone()
    cardigan["episode", "garment"][:] = 1
    with pytest.raises(ValueError, match="cardigan_1"):
        small.set_state(cardigan)
