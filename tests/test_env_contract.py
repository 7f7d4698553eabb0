"""What a learner relies on: the key groups and the policy view, force history, garment
schedules (any garment in any slot), the gymnasium contract, taring, settle_all and the
settled-cache fingerprint."""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from tensordict import TensorDict

from fcvp_rl.envs import (
    METRIC_KEYS,
    POLICY_KEYS,
    PRIVILEGED_KEYS,
    DressingEnv,
    Episode,
    ScenarioConfig,
)
from fcvp_rl.envs import garments as garments_module
from fcvp_rl.envs.gym_env import GYM_ID

FAST = {"settle_steps": 3, "substeps": 10}


def _step(env, action=None):
    action = torch.zeros(env.num_envs, 6) if action is None else action
    return env.step(TensorDict({"action": action}, batch_size=[env.num_envs]))["next"]


def test_the_three_groups_partition_the_observation():
    env = DressingEnv(num_envs=2, garments=("gown",), **FAST)
    groups = [set(env.policy_keys), set(env.privileged_keys), set(env.metric_keys)]
    assert sum(len(g) for g in groups) == len(set.union(*groups))  # disjoint
    assert set.union(*groups) == set(env.observation_spec.keys())
    design = {"pointcloud", "point_class", "point_mask", "ee_force", "force_history"}
    assert design <= groups[0]
    assert {"dressed_ratio", "arm_force", "force", "cost", "force_violation"} <= groups[2]


def test_the_policy_view_hides_privileged_and_metric_keys():
    env = DressingEnv(num_envs=2, garments=("gown",), **FAST)
    view = env.policy_view()
    td = view.rollout(2)
    hidden = set(PRIVILEGED_KEYS) | set(METRIC_KEYS)
    for keys in (td.keys(), td["next"].keys()):
        assert not hidden & set(keys), hidden & set(keys)
        assert set(POLICY_KEYS) <= set(keys)
    assert {"reward", "done"} <= set(td["next"].keys())
    assert not hidden & set(view.observation_spec.keys())
    kept = env.policy_view(keep=("cost",)).rollout(1)
    assert {"cost"} <= set(kept["next"].keys()) and "dressed_ratio" not in set(kept["next"].keys())


def test_force_history_holds_the_last_readings_newest_last_across_partial_resets():
    env = DressingEnv(num_envs=2, garments=("gown",), history=3, **FAST)
    td = env.reset()
    assert torch.equal(td["force_history"], torch.zeros(2, 3, 3))
    readings = []
    for k in range(4):
        out = _step(env, torch.full((2, 6), 0.3 * (-1) ** k))
        readings.append(out["ee_force"])
        expected = torch.stack(([torch.zeros(2, 3)] * 3 + readings)[-3:], 1)
        assert torch.equal(out["force_history"], expected)
    assert out["force_history"].abs().sum() > 0
    before = out["force_history"]
    after = env.reset(TensorDict({"_reset": torch.tensor([[True], [False]])}, batch_size=[2]))
    assert torch.equal(after["force_history"][0], torch.zeros(3, 3))
    out = _step(env)
    assert torch.equal(out["force_history"][0, :2], torch.zeros(2, 3))
    assert torch.equal(out["force_history"][0, 2], out["ee_force"][0])
    assert torch.equal(out["force_history"][1, :2], before[1, 1:])  # env 1 went on
    assert torch.equal(out["force_history"][1, 2], out["ee_force"][1])


def test_any_slot_holds_any_garment_and_sampling_is_seeded():
    def garments(seed):
        env = DressingEnv(num_envs=1, seed=seed, regions=(0,), body_indices=(0, 1), **FAST)
        seen = []
        for _ in range(6):
            td = env.reset()
            ep = env.episodes[0]
            seen.append(ep.garment)
            real = env.slots.garments[ep.garment].num_particles
            assert int(env.slots.tables["particle_mask"].sum()) == real
            assert td["garment"].item() == env.scenario.garments.index(ep.garment)
        return seen

    first = garments(0)
    assert len(set(first)) >= 3  # one slot, several garments
    assert garments(0) == first and garments(1) != first


def test_a_schedule_is_walked_in_order_slot_by_slot_and_steps_each_garment():
    schedule = [(0, 0, "gown"), (1, 2, "cardigan_2", 0.5), (2, 3, "cardigan_4"), (3, 4, "gown")]
    env = DressingEnv(num_envs=2, episodes=schedule, **FAST)
    td = env.rollout(2, break_when_any_done=False)
    assert env.episodes == [Episode.parse(e) for e in schedule[:2]]
    assert torch.isfinite(td["next", "pointcloud"]).all()
    assert td["elastic_scale"][:, 0, 0].tolist() == [1.0, 0.5]
    assert td["garment"][:, 0, 0].tolist() == [0, 2]  # indices in ALL_GARMENTS
    env.reset(TensorDict({"_reset": torch.tensor([[False], [True]])}, batch_size=[2]))
    assert env.episodes[1] == Episode.parse(schedule[2])
    env.reset()
    assert env.episodes == [Episode.parse(schedule[3]), Episode.parse(schedule[0])]
    with pytest.raises(ValueError, match="unknown garment"):
        ScenarioConfig(episodes=[(0, 0, "poncho")])
    with pytest.raises(ValueError, match="an episode is"):
        ScenarioConfig(episodes=[(0, 0)])


def test_the_gymnasium_env_passes_gymnasiums_own_checker():
    env = gymnasium.make(GYM_ID, regions=(1,), **FAST)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=123)
    assert set(obs) == set(POLICY_KEYS)
    assert set(METRIC_KEYS) | set(PRIVILEGED_KEYS) <= set(info)
    env.reset()
    again, info_again = env.reset(seed=123)
    for key in obs:
        np.testing.assert_array_equal(obs[key], again[key])
    for key in info:
        np.testing.assert_array_equal(info[key], info_again[key])
    garments = {env.reset()[1]["garment"].item() for _ in range(6)}
    assert len(garments) >= 2  # the gymnasium env samples garments too


def test_ee_force_is_tared_without_settling():
    env = DressingEnv(num_envs=1, episodes=[(0, 0, "cardigan_1")], settle_steps=0, substeps=10)
    td = env.reset()
    assert torch.equal(td["ee_force"], torch.zeros(1, 3))
    weight = env.solver.model.cloth_mass.item() * 9.81
    torch.testing.assert_close(env._tare[0], torch.tensor([0.0, 0.0, -weight]))
    for _ in range(10):  # the garment falls into its hanging shape: the reading stays small
        out = _step(env)
    assert out["ee_force"].norm() < 0.5 * weight


def test_settle_all_puts_the_live_episodes_back():
    kw = {
        "num_envs": 2,
        "garments": ("gown", "cardigan_1"),
        "regions": (0,),
        "body_indices": (0, 1),
    }
    env, twin = DressingEnv(seed=0, **kw, **FAST), DressingEnv(seed=0, **kw, **FAST)
    for e in (env, twin):
        e.reset()
        _step(e, torch.full((2, 6), 0.2))
    episodes, state = list(env.episodes), env.garment_state.clone()
    assert env.settle_all() == 4 - len({*episodes})
    assert env.episodes == episodes
    assert torch.equal(env.garment_state["pos"], state["pos"])
    a, b = _step(env, torch.full((2, 6), -0.2)), _step(twin, torch.full((2, 6), -0.2))
    for key in ("ee_force", "dressed_ratio", "pointcloud"):
        assert torch.equal(a[key], b[key]), key


def test_a_changed_garment_invalidates_the_settled_cache(tmp_path, monkeypatch):
    kw = {"num_envs": 1, "episodes": [(0, 0, "gown")], **FAST}
    env = DressingEnv(**kw)
    env.settle_all()
    env.save_settled(tmp_path / "settled.pt")
    heavier = dataclasses.replace(garments_module.GARMENTS["gown"], density=0.5)
    monkeypatch.setitem(garments_module.GARMENTS, "gown", heavier)
    changed = DressingEnv(**kw)
    with pytest.raises(ValueError, match="garment gown"):
        changed.load_settled(tmp_path / "settled.pt")
    assert len(changed.cache) == 0
    assert {"dt", "solver_version", "garments"} <= set(env.cache.fingerprint)


def test_an_unknown_option_is_a_clear_error():
    with pytest.raises(ValueError, match=r"unknown env option\(s\) \['gravity'\]"):
        DressingEnv(num_envs=1, gravity=-9.81)
    with pytest.raises(ValueError, match="force_key"):
        DressingEnv(num_envs=1, force_key="wrist")
