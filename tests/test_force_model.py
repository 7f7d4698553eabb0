"""The force dynamics model, its data (``fcvp-rl collect``) and its training."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import MemoryMappedTensor, TensorDict
from torchrl.envs import TransformedEnv

from fcvp_rl.algos.force_regression import (
    ForceTrainConfig,
    lookahead_targets,
    train_force_model,
)
from fcvp_rl.core.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from fcvp_rl.data.dataset import (
    SCHEMA,
    DatasetError,
    example_transitions,
    load_dataset,
    row_history,
    write_dataset,
)
from fcvp_rl.engine import collect as collect_module
from fcvp_rl.engine.collect import collect, collect_schedule
from fcvp_rl.envs import METRIC_KEYS, POLICY_KEYS, PRIVILEGED_KEYS, DressingEnv
from fcvp_rl.models.force_model import ForceDynamicsModel, ForceModelConfig, load_force_model
from fcvp_rl.models.policies import (
    PolicyConfig,
    check_policy_inputs,
    make_actor,
    policy_config_dict,
)
from fcvp_rl.training.cards import force_model_card
from fcvp_rl.training.force_model import train_force_model_part
from fcvp_rl.transforms import FCVPTransform

SMALL = ForceModelConfig(latent=16, hidden=(32, 32))
FAST_ENV = {"substeps": 10, "settle_steps": 3, "horizon": 3}


pytestmark = pytest.mark.usefixtures("one_thread")


def _clouds(B: int, Np: int = 32, seed: int = 0) -> dict[str, torch.Tensor]:
    """Random clouds of garment and arm points with the gripper point last."""
    g = torch.Generator().manual_seed(seed)
    cls = torch.eye(3)[torch.randint(2, (B, Np), generator=g)]
    cls[:, -1] = torch.tensor([0.0, 0.0, 1.0])
    return {
        "pointcloud": torch.rand(B, Np, 3, generator=g) * 0.3,
        "point_class": cls,
        "point_mask": torch.ones(B, Np, dtype=torch.bool),
    }


def _obs(B: int, K: int | None = None, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed + 1)
    shape = (B, 6) if K is None else (B, K, 6)
    return TensorDict(
        {**_clouds(B, seed=seed), "force_history": torch.randn(B, 5, 3, generator=g),
         "action": torch.rand(*shape, generator=g) * 2 - 1},
        batch_size=[B],
    )  # fmt: skip


# ---------------------------------------------------------------------------- the model


def test_shapes_and_tensordict_forward():
    model = ForceDynamicsModel(SMALL)
    obs = _obs(3, K=7)
    latent = model.encode(obs["pointcloud"], obs["point_class"], obs["point_mask"])
    mean, std = model.predict(latent, obs["force_history"], obs["action"])
    assert latent.shape == (3, 16) and mean.shape == std.shape == (3, 7)
    assert model(obs.clone())["predicted_force"].shape == (3, 7)
    single = model(_obs(3))
    assert single["predicted_force"].shape == single["predicted_force_std"].shape == (3, 1)
    nested = _obs(4).reshape(2, 2)  # any batch shape
    assert model(nested)["predicted_force"].shape == (2, 2, 1)


@pytest.mark.parametrize("past_actions", [0, 5])
def test_the_model_reads_no_privileged_or_metric_key(past_actions):
    model = ForceDynamicsModel(ForceModelConfig(past_actions=past_actions))
    keys = set(model.in_keys)
    assert not keys & (set(PRIVILEGED_KEYS) | set(METRIC_KEYS))
    assert "force" not in keys and keys <= set(POLICY_KEYS)
    check_policy_inputs(model)


def test_candidates_share_one_encoding_and_predict_is_batched(monkeypatch):
    model = ForceDynamicsModel(SMALL)
    calls = []
    encoder_forward = model.encoder.forward
    monkeypatch.setattr(model.encoder, "forward", lambda *a, **k: calls.append(1)
                        or encoder_forward(*a, **k))  # fmt: skip
    obs = _obs(2, K=16)
    model(obs)
    assert len(calls) == 1
    latent = model.encode(obs["pointcloud"], obs["point_class"], obs["point_mask"])
    mean, _ = model.predict(latent, obs["force_history"], obs["action"])
    history, actions = obs["force_history"], obs["action"]
    one_by_one = torch.cat([model.predict(latent, history, actions[:, k : k + 1])[0]
                            for k in range(16)], 1)  # fmt: skip
    torch.testing.assert_close(mean, one_by_one, rtol=1e-5, atol=1e-6)


def test_geometry_gives_the_same_latent():
    model = ForceDynamicsModel(SMALL)
    c = _clouds(3)
    geometry = model.geometry(c["pointcloud"], c["point_class"], c["point_mask"])
    stored = geometry.apply(lambda x: x if x.dtype == torch.bool else x.to(torch.int16))
    torch.testing.assert_close(model.encode(**c, geometry=stored), model.encode(**c))


def test_ensemble_std_is_zero_for_one_head_and_positive_for_more():
    obs = _obs(2, K=5)
    assert torch.equal(ForceDynamicsModel(SMALL)(obs.clone())["predicted_force_std"],
                       torch.zeros(2, 5))  # fmt: skip
    config = ForceModelConfig(latent=16, hidden=(32,), ensemble=3)
    assert (ForceDynamicsModel(config)(obs)["predicted_force_std"] > 0).all()


def test_past_actions_are_read_newest_last():
    model = ForceDynamicsModel(ForceModelConfig(latent=16, hidden=(32,), past_actions=1))
    obs = _obs(2)
    assert model.past_actions_key == "past_actions" and len(model.in_keys) == 4
    past = torch.rand(2, 5, 6)
    latest = model(obs.clone().set("past_actions", past))["predicted_force"]
    only_last = model(obs.clone().set("past_actions", past[:, -1:]))["predicted_force"]
    torch.testing.assert_close(latest, only_last)


def test_bad_input_is_a_clear_error():
    model = ForceDynamicsModel(SMALL)
    obs = _obs(2)
    latent = model.encode(obs["pointcloud"], obs["point_class"], obs["point_mask"])
    with pytest.raises(ValueError, match="force_history must be"):
        model.predict(latent, torch.zeros(2, 3, 3), torch.zeros(2, 4, 6))  # N = 5 > 3 rows
    longer = model.predict(latent, torch.zeros(2, 7, 3), torch.zeros(2, 4, 6))  # last 5 read
    torch.testing.assert_close(longer, model.predict(latent, torch.zeros(2, 5, 3),
                                                     torch.zeros(2, 4, 6)))  # fmt: skip
    with pytest.raises(ValueError, match="actions must be"):
        model.predict(latent, obs["force_history"], torch.zeros(2, 6))
    with pytest.raises(ValueError, match="NaN"):
        model.predict(latent, obs["force_history"], torch.full((2, 1, 6), float("nan")))
    no_gripper = obs["point_class"].clone()
    no_gripper[1, -1] = torch.tensor([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"cloud\(s\) \[1\] have no gripper point"):
        model.encode(obs["pointcloud"], no_gripper, obs["point_mask"])
    with_past = ForceDynamicsModel(ForceModelConfig(latent=16, hidden=(8,), past_actions=3))
    with pytest.raises(ValueError, match="last 3 past actions"):
        with_past.predict(latent, obs["force_history"], torch.zeros(2, 1, 6))
    for bad in ({"past_actions": 2}, {"target": "delta"}, {"preset": "huge"}, {"hidden": []}):
        with pytest.raises(ValueError):
            ForceModelConfig(**bad)
    with pytest.raises(ValueError, match="unknown force model key"):
        ForceModelConfig.from_dict({"latnet": 3})


def test_delta_target_adds_the_wrist_force_back():
    config = ForceModelConfig(latent=16, hidden=(8,), target="delta", force_key="ee_force")
    model = ForceDynamicsModel(config)
    for p in model.head.parameters():  # a zero head: the model predicts f_{t+1} = f_t
        torch.nn.init.zeros_(p)
    obs = _obs(2, K=3)
    out = model(obs)["predicted_force"]
    torch.testing.assert_close(out, obs["force_history"][:, -1].norm(dim=-1, keepdim=True)
                               .expand(2, 3))  # fmt: skip


def test_the_constrained_input_is_read_added_back_and_declared_simulator_only():
    config = ForceModelConfig(latent=16, hidden=(8,), target="delta", constrained_input=True)
    model = ForceDynamicsModel(config)
    assert model.in_keys[4:] == ["force"] and model.simulator_only
    assert not ForceDynamicsModel(SMALL).simulator_only
    for p in model.head.parameters():  # a zero head: the model predicts f_{t+1} = f_t
        torch.nn.init.zeros_(p)
    obs = _obs(2, K=3)
    obs["force"] = torch.tensor([[2.0], [7.5]])
    torch.testing.assert_close(model(obs)["predicted_force"], obs["force"].expand(2, 3))
    latent = model.encode(obs["pointcloud"], obs["point_class"], obs["point_mask"])
    with pytest.raises(ValueError, match="constrained force now"):
        model.predict(latent, obs["force_history"], obs["action"])
    trained = ForceDynamicsModel(ForceModelConfig(latent=16, hidden=(8,), constrained_input=True))
    low = trained.predict(latent, obs["force_history"], obs["action"], force=obs["force"] * 0)
    high = trained.predict(latent, obs["force_history"], obs["action"], force=obs["force"])
    assert not torch.equal(low[0], high[0])  # the input reaches the prediction
    # FCVP on such a model is a privileged (sim-only) row of a figure
    from fcvp_rl.baselines import make_method

    for cfg, privileged in ((config, True), (SMALL, False)):

        def loader(path, device, cfg=cfg):
            return ForceDynamicsModel(cfg)

        fcvp = make_method({"name": "fcvp", "force_model_path": "m.pt"}, force_model_loader=loader)
        assert fcvp.is_privileged() is privileged


def test_fcvp_takes_the_envs_tau_only_for_the_force_the_env_constrains():
    """A model of the wrist force in an env that constrains the arm force has no threshold
    of its own there: FCVP refuses the env's tau and names the fix, and runs with its own."""
    from fcvp_rl.baselines import make_method

    def loader(path, device):
        return ForceDynamicsModel(ForceModelConfig(latent=16, hidden=(8,), force_key="ee_force"))

    env = DressingEnv(num_envs=1, garments=("gown",), regions=(0,), **FAST_ENV)
    fcvp = make_method({"name": "fcvp", "force_model_path": "m.pt"}, force_model_loader=loader)
    with pytest.raises(ValueError, match="predicts ee_force but the env constrains arm_force"):
        fcvp.wrap_env(env)
    own = make_method({"name": "fcvp", "force_model_path": "m.pt", "tau": 1.6},
                      force_model_loader=loader)  # fmt: skip
    assert own.wrap_env(env).transform.tau == 1.6


@pytest.mark.parametrize(("past_actions", "constrained"), [(0, False), (3, False), (0, True)])
def test_the_fcvp_action_filter_runs_on_the_model(past_actions, constrained):
    env = DressingEnv(num_envs=2, garments=("gown",), regions=(0,), **FAST_ENV)
    config = ForceModelConfig(latent=16, hidden=(16,), past_actions=past_actions,
                              constrained_input=constrained)  # fmt: skip
    env = TransformedEnv(env, FCVPTransform(ForceDynamicsModel(config), tau=1.0,
                                            num_candidates=8))  # fmt: skip
    actor = make_actor()
    with torch.no_grad():
        td = env.rollout(2, actor, break_when_any_done=False)
    assert td["next", "fcvp_action"].shape == (2, 2, 6)
    assert torch.isfinite(td["next", "fcvp_predicted_force"]).all()


# ---------------------------------------------------------------------------- datasets


def test_a_dataset_reloads_memory_mapped_and_is_never_overwritten(tmp_path):
    td = example_transitions(6)
    td["action"] = torch.rand(6, 6)
    path = write_dataset(tmp_path / "d", [td[:2], td[2:]], {"force_key": "arm_force"})
    data, meta = load_dataset(path)
    assert isinstance(data["action"], MemoryMappedTensor)
    assert meta["steps"] == 6 and meta["history"] == 5
    assert torch.equal(data["action"], td["action"])
    assert set(data.keys(include_nested=True, leaves_only=True)) >= set(SCHEMA)
    with pytest.raises(DatasetError, match="exists"):
        write_dataset(path, [td], {"force_key": "arm_force"})
    with pytest.raises(DatasetError, match="past_actions: missing"):
        write_dataset(tmp_path / "e", [td.exclude("past_actions")], {"force_key": "arm_force"})
    with pytest.raises(DatasetError, match="no dataset"):
        load_dataset(tmp_path / "nothing")


def _synthetic(path: Path, T: int, seed: int) -> Path:
    """Rows whose next force is a known function of the action alone (one scene)."""
    g = torch.Generator().manual_seed(seed)
    td = example_transitions(T, num_points=32)
    td.update({k: v.expand(T, *v.shape[1:]) for k, v in _clouds(1, seed=seed).items()})
    td["action"] = torch.rand(T, 6, generator=g) * 2 - 1
    td["force_history"] = torch.rand(T, 5, 3, generator=g)
    td["body"] = torch.where(torch.arange(T) % 4 == 0, 30, torch.arange(T) % 5).unsqueeze(-1)
    a = td["action"]
    td["next", "force"] = (2 + 0.8 * a[:, 0] - 0.5 * a[:, 1] + 0.5 * a[:, 2] ** 2).unsqueeze(-1)
    td["force"] = td["next", "force"] + torch.randn(T, 1, generator=g)  # no help
    return write_dataset(path, [td], {"force_key": "arm_force"})


def test_training_learns_a_known_force_and_the_model_reloads(tmp_path):
    data = _synthetic(tmp_path / "data", 256, seed=0)
    cfg = ForceTrainConfig(epochs=8, batch_size=16, lr=1e-2, patience=8, updates_per_epoch=6,
                           logger="")  # fmt: skip
    out = train_force_model(cfg, SMALL, data, tmp_path / "m", progress=False)
    meta = load_checkpoint(out["force_model"], "force_model")["meta"]
    first, val = meta["history"][0]["val_l1"], out["l1"]["val"]
    mean_l1 = out["reference_l1"]["val"]["train_mean"]
    assert val < 0.7 * first and val < 0.6 * mean_l1, (meta["history"], mean_l1)
    assert meta["l1"]["val"] == pytest.approx(val) and meta["rows"] == {"train": 192, "val": 64}
    assert out["updates"] == 8 * 6 and out["best_epoch"] == min(
        range(1, 9), key=lambda e: meta["history"][e - 1]["val_l1"]
    )
    model = load_force_model(out["force_model"])
    assert not model.training and model.config == SMALL
    rows, _ = load_dataset(data)
    with torch.no_grad():
        pred = model(rows[:64].select(*model.in_keys, "action").clone())["predicted_force"]
    assert float((pred - rows["next", "force"][:64]).abs().mean()) < 0.6 * mean_l1


def test_a_clipped_target_trains_and_scores_against_the_clip_and_so_does_persistence(tmp_path):
    """``target_clip``: snags of hundreds of newtons enter as the clip, for the model and
    for the persistence yardstick alike; the checkpoint keeps the clip."""
    from fcvp_rl.algos.force_regression import model_targets, persistence

    path = _synthetic(tmp_path / "data", 64, seed=0)
    data, _ = load_dataset(path)
    snag = torch.arange(64) % 8 == 3  # a few rows far past the safety limit
    table = data.to_tensordict()
    table["next", "force"][snag] = 500.0
    table["force"][snag] = 480.0
    path = write_dataset(tmp_path / "snagged", [table], {"force_key": "arm_force"})
    data, _ = load_dataset(path)
    clipped = dataclasses.replace(SMALL, target_clip=10.0)
    target = model_targets(data, clipped)
    assert target.max() == 10.0 and torch.equal(target[~snag], data["next", "force"][~snag, 0])
    rows = torch.arange(64)
    assert persistence(data, rows, 10.0).max() == 10.0
    cfg = ForceTrainConfig(epochs=2, batch_size=16, lr=1e-2, updates_per_epoch=2, logger="")
    out = train_force_model(cfg, clipped, path, tmp_path / "m", progress=False)
    assert load_force_model(out["force_model"]).config.target_clip == 10.0
    val = torch.nonzero(data["body"].reshape(-1) == 30).flatten()
    want = float((persistence(data, val, 10.0) - target[val]).abs().mean())
    assert out["reference_l1"]["val"]["persistence"] == pytest.approx(want)
    with pytest.raises(ValueError, match="target_clip must be > 0"):
        ForceModelConfig(target_clip=0.0)


def test_a_model_fine_tuned_from_another_starts_from_its_weights(tmp_path):
    """``init_from``: a new domain's few rows fine-tune a trained model instead of a fresh
    one; with no update it is the first model exactly, and the checkpoint names it."""
    data = _synthetic(tmp_path / "data", 64, seed=0)
    cfg = ForceTrainConfig(epochs=2, batch_size=16, lr=1e-2, updates_per_epoch=2, logger="")
    first = train_force_model(cfg, SMALL, data, tmp_path / "a", progress=False)["force_model"]
    frozen = ForceTrainConfig(epochs=1, batch_size=16, lr=0.0, updates_per_epoch=1, logger="")
    new = _synthetic(tmp_path / "new", 64, seed=1)
    tuned = train_force_model(frozen, SMALL, new, tmp_path / "b", init_from=first,
                              progress=False)["force_model"]  # fmt: skip
    fresh = train_force_model(frozen, SMALL, new, tmp_path / "c", progress=False)["force_model"]

    def same(x, y) -> bool:
        pairs = zip(load_force_model(x).state_dict().values(),
                    load_force_model(y).state_dict().values(), strict=True)  # fmt: skip
        return all(torch.equal(u, v) for u, v in pairs)

    assert same(first, tuned) and not same(first, fresh)
    assert load_checkpoint(tuned, "force_model")["config"]["init_from"] == str(first)


def _edited(path: Path, edit) -> Path:
    """A copy of the dataset at ``path`` with ``edit`` applied to its rows (a dataset is
    never edited in place: its checksums would refuse it)."""
    rows = load_dataset(path)[0].to_tensordict()
    edit(rows)
    return write_dataset(path.with_name(path.name + "_edited"), [rows], {"force_key": "arm_force"})


def test_a_constrained_input_model_learns_the_change_that_persistence_misses(tmp_path):
    def edit(rows):  # next = now + a function of the action: persistence is off by that
        rows["next", "force"] = rows["force"] + 0.8 * rows["action"][:, :1]

    data = _edited(_synthetic(tmp_path / "data", 256, seed=0), edit)
    cfg = ForceTrainConfig(epochs=8, batch_size=16, lr=1e-2, patience=8, updates_per_epoch=6,
                           logger="")  # fmt: skip
    config = ForceModelConfig(latent=16, hidden=(32, 32), target="delta", constrained_input=True)
    out = train_force_model(cfg, config, data, tmp_path / "m", progress=False)
    persistence = out["reference_l1"]["val"]["persistence"]
    assert out["l1"]["val"] < 0.5 * persistence, (out["l1"], persistence)


def test_a_learning_curve_trains_on_nested_subsets_of_trajectories(tmp_path):
    def edit(rows):
        rows["episode"] = (torch.arange(64) // 8).unsqueeze(-1)  # 8 trajectories of 8 rows
        rows["region"] = rows["episode"] % 2
        rows["body"] = torch.where(rows["episode"] >= 6, 30, 0)  # trajectories 6, 7 validate

    data = _edited(_synthetic(tmp_path / "data", 64, seed=0), edit)
    cfg = ForceTrainConfig(epochs=1, batch_size=8, logger="")  # an epoch: one pass
    seen = []
    for n in (1, 2, 4):  # 3 training trajectories per region: 4 takes them all
        out = train_force_model(cfg, SMALL, data, tmp_path / f"m{n}", progress=False,
                                trajectories_per_region=n)  # fmt: skip
        assert out["rows"] == {"train": 8 * 2 * min(n, 3), "val": 16}
        assert out["updates"] == 48 // 8  # a pass over all 48 training rows, whatever n
        saved = load_checkpoint(out["force_model"], "force_model")["config"]
        assert saved["trajectories_per_region"] == n
        seen.append(saved["data_meta"]["trajectories"])
    assert seen == [4, 6, 8]  # the sim-B trajectories each model saw, validation's included
    with pytest.raises(ValueError, match="trajectories_per_region"):
        train_force_model(cfg, SMALL, data, tmp_path / "m0", trajectories_per_region=0)


def test_interrupted_training_resumes_to_the_same_weights(tmp_path):
    data = _synthetic(tmp_path / "data", 32, seed=1)
    cfg = ForceTrainConfig(epochs=3, batch_size=8, updates_per_epoch=2, patience=3, logger="")
    straight = train_force_model(cfg, SMALL, data, tmp_path / "a", progress=False)
    short = ForceTrainConfig(**{**cfg.__dict__, "epochs": 2})
    train_force_model(short, SMALL, data, tmp_path / "b", progress=False)
    resumed = train_force_model(cfg, SMALL, data, tmp_path / "b", resume=True, progress=False)
    assert resumed["updates"] == straight["updates"] == 6 and resumed["epochs"] == 3
    a = load_force_model(straight["last"]).state_dict()
    b = load_force_model(resumed["last"]).state_dict()
    for key in a:
        torch.testing.assert_close(a[key], b[key], msg=key)
    assert resumed["l1"] == pytest.approx(straight["l1"])


def test_a_corrupt_or_foreign_checkpoint_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot read"):
        load_force_model(bad)
    other = save_checkpoint(tmp_path / "p.pt", "policy", {}, {})
    with pytest.raises(CheckpointError, match="'policy' checkpoint"):
        load_force_model(other)
    wrong = save_checkpoint(tmp_path / "w.pt", "force_model", {"model": SMALL.to_dict()},
                            {"model": {"encoder.head.weight": torch.zeros(2)}})  # fmt: skip
    with pytest.raises(CheckpointError, match="does not fit"):
        load_force_model(wrong)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        train_force_model(ForceTrainConfig(), SMALL, _synthetic(tmp_path / "d", 16, 0),
                          tmp_path / "none", resume=True, progress=False)  # fmt: skip


def test_the_data_must_fit_the_model(tmp_path):
    data = _synthetic(tmp_path / "d", 16, 0)
    with pytest.raises(DatasetError, match="force_key"):
        train_force_model(ForceTrainConfig(), ForceModelConfig(force_key="ee_force"), data,
                          tmp_path / "m")  # fmt: skip
    with pytest.raises(DatasetError, match="val_bodies"):
        train_force_model(ForceTrainConfig(), SMALL, data, tmp_path / "m", val_bodies=[35])


def _trajectories(forces: list[list[float]]) -> TensorDict:
    """Rows of consecutive trajectories whose next forces are ``forces`` (one list each)."""
    T = sum(map(len, forces))
    td = example_transitions(T, num_points=32)
    td.update({k: v.expand(T, *v.shape[1:]) for k, v in _clouds(1).items()})
    td["next", "force"] = torch.tensor([f for fs in forces for f in fs]).unsqueeze(-1)
    td["episode"] = torch.cat([torch.full((len(fs),), e) for e, fs in enumerate(forces)])[:, None]
    td["step"] = torch.cat([torch.arange(len(fs)) for fs in forces]).unsqueeze(-1)
    td["body"] = torch.cat([torch.full((len(fs),), 30 * (e % 2)) for e, fs in enumerate(forces)])[
        :, None
    ]
    return td


def test_lookahead_targets_are_the_max_over_the_next_steps_of_the_same_trajectory():
    td = _trajectories([[1.0, 4.0, 2.0, 0.5, 3.0], [7.0, 1.0], [2.0, 6.0, 1.0]])
    expected = {
        2: [4.0, 4.0, 2.0, 3.0, 3.0, 7.0, 1.0, 6.0, 6.0, 1.0],
        3: [4.0, 4.0, 3.0, 3.0, 3.0, 7.0, 1.0, 6.0, 6.0, 1.0],
        9: [4.0, 4.0, 3.0, 3.0, 3.0, 7.0, 1.0, 6.0, 6.0, 1.0],
    }
    for H, want in expected.items():
        assert lookahead_targets(td, H).tolist() == want, H
    # H = 1 is the paper's target, bit for bit, on real-valued forces too
    td["next", "force"] = torch.randn(10, 1, generator=torch.Generator().manual_seed(0))
    assert torch.equal(lookahead_targets(td, 1), td["next", "force"].reshape(-1))
    # a gap in the steps (a row left out) ends the look ahead as a new trajectory would
    gap = td[[0, 1, 3, 4]]
    assert lookahead_targets(gap, 2)[1] == gap["next", "force"][1, 0]
    with pytest.raises(ValueError, match="lookahead"):
        ForceModelConfig(lookahead=0)


def test_a_looking_ahead_model_trains_on_its_targets_and_keeps_its_horizon(tmp_path):
    forces = torch.rand(8, 6, generator=torch.Generator().manual_seed(2)) * 4
    path = write_dataset(tmp_path / "d", [_trajectories(forces.tolist())],
                         {"force_key": "arm_force"})  # fmt: skip
    config = ForceModelConfig(**{**SMALL.to_dict(), "lookahead": 3})
    cfg = ForceTrainConfig(epochs=1, batch_size=8, updates_per_epoch=1, patience=1, logger="")
    out = train_force_model(cfg, config, path, tmp_path / "m", progress=False)
    assert out["lookahead"] == 3 and load_force_model(out["force_model"]).config == config
    assert load_checkpoint(out["force_model"], "force_model")["config"]["model"]["lookahead"] == 3
    data, _ = load_dataset(path)
    target = lookahead_targets(data, 3)
    train = data["body"].reshape(-1) != 30
    mean = float(target[train].mean())
    assert out["reference_l1"]["val"]["train_mean"] == pytest.approx(
        float((target[~train] - mean).abs().mean())
    )
    assert (
        out["reference_l1"]["val"]
        != train_force_model(cfg, SMALL, path, tmp_path / "one", progress=False)["reference_l1"][
            "val"
        ]
    )


# ---------------------------------------------------------------------------- collection


EPISODES = [(0, 0, "gown"), (1, 30, "cardigan_1")]


def _collect(out: Path, policy: str = "random", **kw):
    kw = {"p": 0.1, "num_envs": 2, "env_options": FAST_ENV, "progress": False, **kw}
    return collect(out, policy, "sim_b", EPISODES, **kw)


def test_collect_writes_the_schema_and_meta(tmp_path):
    meta = _collect(tmp_path / "d", "scripted", info={"split": "train"})
    data, saved = load_dataset(tmp_path / "d")
    assert saved == meta and not (tmp_path / "d.partial").exists()
    assert meta["trajectories"] == 2 and meta["steps"] == data.batch_size[0] == 2 * 3
    assert meta["schedule"] == [[0, 0, "gown", 1.0], [1, 30, "cardigan_1", 1.0]]
    assert meta["physics"]["name"] == "sim_b" and meta["force_key"] == "arm_force"
    assert meta["p"] == 0.1 and meta["split"] == "train" and meta["commits"]
    assert data["step"].flatten().tolist() == [0, 1, 2, 0, 1, 2]
    assert data["body"].flatten().tolist() == [0, 0, 0, 30, 30, 30]
    # f_{t+1} of a step is f_t of the next one; past actions are the executed ones
    torch.testing.assert_close(data["next", "force"][:2], data["force"][1:3])
    torch.testing.assert_close(data["past_actions"][1:3, -1], data["action"][:2])
    assert not data["past_actions"][0].any()
    torch.testing.assert_close(data["force_history"][1, -1], data["ee_force"][1])
    # what the collection cost the person, from its steps' forces at the env's tau
    tau, force = meta["env_options"].get("tau", 1.0), data["next", "force"]
    cost = meta["training_cost"]
    assert cost["violation_sum"] == pytest.approx(float((force - tau).clamp(min=0).sum()))
    assert cost["peak_force"] == pytest.approx(float(force.max()))
    assert cost["limit_passes"] == int(data["next", "safety_stop"].sum())


def test_any_history_length_is_rebuilt_from_the_readings_as_the_env_keeps_it(tmp_path):
    long = {**FAST_ENV, "horizon": 9, "history": 7}
    _collect(tmp_path / "d", "random", env_options=long)
    data, meta = load_dataset(tmp_path / "d")
    assert meta["history"] == 7 and data.batch_size[0] == 18
    for n in (7, 5, 3, 1):  # what an env of history n would have shown at every row
        assert torch.equal(row_history(data, n), data["force_history"][:, -n:]), n
    # a longer history than the data's: the trainer rebuilds it and trains on it
    cfg = ForceTrainConfig(epochs=1, batch_size=4, updates_per_epoch=1, logger="")
    model = ForceModelConfig(latent=16, hidden=(8,), history=9)
    data_meta = train_force_model(cfg, model, tmp_path / "d", tmp_path / "m", progress=False,
                                  val_bodies=[30])  # fmt: skip
    assert load_force_model(data_meta["force_model"]).config.history == 9


def test_p_one_is_all_uniform_and_p_zero_the_policy_mode(tmp_path):
    uniform = _collect(tmp_path / "u", "scripted", p=1.0)
    assert uniform["uniform_steps"] == uniform["steps"]
    actor = make_actor()
    path = save_checkpoint(tmp_path / "actor.pt", "policy", {"policy": policy_config_dict(
        PolicyConfig())}, {"actor": actor.state_dict()})  # fmt: skip
    meta = _collect(tmp_path / "v", str(path), p=0.0, sample=False)
    data, _ = load_dataset(tmp_path / "v")
    assert meta["uniform_steps"] == 0 and meta["policy_sha256"]
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        mode = actor.eval()(data.select(*POLICY_KEYS).clone())["action"]
    torch.testing.assert_close(data["action"][:], mode, rtol=1e-5, atol=1e-5)


def test_an_interrupted_collection_resumes_to_the_same_data(tmp_path, monkeypatch):
    straight = _collect(tmp_path / "a", num_envs=1)
    run_round = collect_module._run_round
    calls = []

    def dies_in_round_two(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return run_round(*args, **kwargs)

    monkeypatch.setattr(collect_module, "_run_round", dies_in_round_two)
    with pytest.raises(KeyboardInterrupt):
        _collect(tmp_path / "b", num_envs=1)
    monkeypatch.setattr(collect_module, "_run_round", run_round)
    assert (tmp_path / "b.partial" / "chunks" / "00000" / "meta.json").is_file()
    with pytest.raises(FileExistsError, match="resume=true"):
        _collect(tmp_path / "b", num_envs=1)
    with pytest.raises(ValueError, match=r"\['p'\] differ"):
        _collect(tmp_path / "b", num_envs=1, p=0.5, resume=True)
    resumed = _collect(tmp_path / "b", num_envs=1, resume=True)
    assert resumed["steps"] == straight["steps"]
    a, b = load_dataset(tmp_path / "a")[0], load_dataset(tmp_path / "b")[0]
    for key in SCHEMA:
        assert torch.equal(a[key], b[key]), key
    with pytest.raises(FileExistsError):
        _collect(tmp_path / "b", num_envs=1)


def test_collect_schedules():
    assert len(collect_schedule("train", "cpu")) == 9 * 5 * 4
    bodies = {e.body for e in collect_schedule("train", "cpu")}
    assert bodies & set(range(30, 36)) and bodies <= set(range(36))
    assert {e.body for e in collect_schedule("heldout", "cpu")} == {36, 40, 44}
    assert len(collect_schedule("train", "paper")) == 900
    with pytest.raises(ValueError, match="unknown size"):
        collect_schedule("train", "huge")


# ---------------------------------------------------------------------------- the commands


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # as the one_thread fixture
    return subprocess.run([sys.executable, "-m", "fcvp_rl", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)  # fmt: skip


def test_collect_then_train_from_the_command_line(tmp_path):
    data = tmp_path / "data"
    done = _cli("collect", "size=smoke", "regions=[0]", "num_envs=2", "policy=random",
                "env.horizon=3", "+env.substeps=10", "+env.settle_steps=3",
                "progress=false", f"out={data}", f"hydra.run.dir={tmp_path / 'c'}",
                cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert "collected 2 trajectories, 6 steps" in done.stdout
    run = tmp_path / "run"
    # resume=true on a fresh run folder starts the run, as the heads' training does
    done = _cli("train-force-model", "scale=smoke", f"data={data}", "resume=true",
                f"heldout_data={data}", "progress=false", f"hydra.run.dir={run}", "threads=1",
                cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    model = load_force_model(run / "force_model.pt")
    assert model.config.history == 5
    card = json.loads((run / "train.json").read_text())
    assert set(card["result"]["l1"]) == {"train", "val", "heldout"}
    scores = card["result"]["scores"]  # the filter's view of the validation rows
    assert set(scores) == {"train", "val", "heldout"} and card["result"]["tau"] == 5.5
    assert set(scores["val"]) == {"model", "persistence"}
    assert scores["val"]["model"]["l1"] == pytest.approx(card["result"]["l1"]["val"])
    assert "| val | persistence |" in force_model_card(run)
    with pytest.raises(ValueError, match="needs data="):
        train_force_model_part(OmegaConf.create({"data": None}), tmp_path)
    with pytest.raises(ValueError, match="threads must be >= 1"):
        train_force_model_part(OmegaConf.create({"data": str(data), "threads": 0}), tmp_path)
