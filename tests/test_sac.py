"""SAC (``fcvp_rl.algos.sac``) on the real dressing env's policy view, with tiny modules.

The modules are stand-ins built here (the PointNet++ ones live elsewhere): an encoder
that mean-pools an MLP of each point and its class over ``point_mask`` and appends
``ee_force``; a ``TanhNormal`` actor head and a Q head over its ``features``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SoftUpdate

from fcvp_rl.algos.sac import (
    Convergence,
    SACConfig,
    SharedEncoderSACLoss,
    make_loss,
    make_optimizers,
    sac_update,
    train_sac,
    worker_share,
)
from fcvp_rl.algos.teacher import BC_LOSSES, TEACHER_KEY, TeacherLabel, teacher_mse
from fcvp_rl.core.checkpoint import CheckpointError, load_checkpoint
from fcvp_rl.envs import DressingEnv
from fcvp_rl.envs.keys import ACTION_DIM, METRIC_KEYS, POLICY_KEYS, PRIVILEGED_KEYS

TEACHER = torch.tensor([0.5, -0.4, 0.3, 0.0, 0.2, -0.6])
TINY = dict(total_frames=40, frames_per_batch=20, init_random_frames=20, updates_per_batch=4,
            batch_size=16, buffer_size=1000, eval_every=20, checkpoint_every=20,
            progress=False)  # fmt: skip


pytestmark = pytest.mark.usefixtures("one_thread")


def make_env() -> DressingEnv:
    env = DressingEnv(num_envs=2, garments=("gown",), settle_steps=3, substeps=10, horizon=10)
    return env.policy_view()


def constant_teacher(td: TensorDict) -> TensorDict:
    """A teacher stand-in: the same action everywhere."""
    return td.set("action", TEACHER.expand(*td.batch_size, ACTION_DIM).clone())


def make_teacher_env():
    env = make_env()
    env.append_transform(TeacherLabel(constant_teacher))
    return env


class PoolEncoder(nn.Module):
    """Mean of an MLP over the masked points (xyz and class), then ``ee_force``."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.point_mlp = MLP(in_features=6, out_features=width, num_cells=[width])

    def forward(self, cloud, point_class, mask, ee_force):
        h = self.point_mlp(torch.cat([cloud, point_class], -1))
        m = mask.unsqueeze(-1).float()
        return torch.cat([(h * m).sum(-2) / m.sum(-2).clamp_min(1.0), ee_force], -1)


class QHead(nn.Module):
    def __init__(self, features: int, width: int) -> None:
        super().__init__()
        self.mlp = MLP(in_features=features + ACTION_DIM, out_features=1, num_cells=[width])

    def forward(self, features, action):
        return self.mlp(torch.cat([features, action], -1))


def make_encoder(width: int = 8) -> TensorDictModule:
    keys = ["pointcloud", "point_class", "point_mask", "ee_force"]
    return TensorDictModule(PoolEncoder(width), in_keys=keys, out_keys=["features"])


def make_modules(width: int = 8, frozen: bool = False, shared: bool = False) -> dict:
    """Actor, critic and collect policy; ``frozen``: the heads read a separate encoder's
    ``features``; ``shared``: the same, the encoder trained in the loss (a shared
    encoder); else each of actor and critic holds its own encoder (raw observations)."""
    features = width + 3
    head = TensorDictModule(
        nn.Sequential(MLP(in_features=features, out_features=2 * ACTION_DIM, num_cells=[16]),
                      NormalParamExtractor()),
        in_keys=["features"], out_keys=["loc", "scale"],
    )  # fmt: skip
    q = ValueOperator(QHead(features, 16), in_keys=["features", "action"])
    encoder = make_encoder(width)
    if not (frozen or shared):
        head = TensorDictSequential(encoder, head)
        q = TensorDictSequential(make_encoder(width), q)
    spec = Bounded(-1.0, 1.0, shape=(ACTION_DIM,))
    actor = ProbabilisticActor(
        head, in_keys=["loc", "scale"], spec=spec, distribution_class=TanhNormal,
        return_log_prob=True,
    )  # fmt: skip
    modules = {"actor": actor, "qvalue": q}
    if frozen or shared:
        key = "encoder" if frozen else "shared_encoder"
        modules.update({key: encoder, "collect_policy": TensorDictSequential(encoder, actor)})
    return modules


@pytest.fixture(scope="module")
def transitions() -> TensorDict:
    """20 transitions of random actions in the policy view."""
    torch.manual_seed(0)
    return make_env().rollout(10).reshape(-1)


def encoded(data: TensorDict, encoder: TensorDictModule) -> TensorDict:
    """``data`` with the encoder's ``features`` now and next, as the buffer stores them."""
    data = data.clone()
    with torch.no_grad():
        encoder(data)
        encoder(data["next"])
    return data


def learner(cfg: SACConfig, modules: dict) -> tuple:
    """The loss, its optimisers and its target updater, as :func:`train_sac` builds them."""
    loss = make_loss(cfg, modules["actor"], modules["qvalue"])
    return loss, make_optimizers(cfg, loss), SoftUpdate(loss, tau=cfg.target_update)


def load_buffer(out_dir: Path) -> TensorDictReplayBuffer:
    """The replay buffer saved beside ``out_dir/last.pt``."""
    ckpt = load_checkpoint(out_dir / "last.pt", "sac")
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(TINY["buffer_size"]))
    buffer.loads(out_dir / ckpt["state"]["buffer"])
    return buffer


def run(out_dir: Path, modules: dict, evaluate=None, resume=False, **overrides) -> dict:
    options = {**TINY, **overrides}
    progress = options.pop("progress")
    make = options.pop("make_env", make_env)
    cfg = SACConfig(**options)
    return train_sac(cfg, make, modules["actor"], modules["qvalue"], out_dir,
                     policy_config={"width": 8}, collect_policy=modules.get("collect_policy"),
                     encoder=modules.get("encoder"), evaluate=evaluate, resume=resume,
                     shared_encoder=modules.get("shared_encoder"),
                     progress=progress)  # fmt: skip


@pytest.mark.parametrize("max_alpha", [None, 0.05])
def test_max_alpha_bounds_a_temperature_below_its_entropy_target(transitions, max_alpha) -> None:
    """An entropy target the actor never reaches (as with the BC anchor, whose likelihood
    pins the scale to its floor) grows the temperature without end; ``max_alpha`` caps it."""
    torch.manual_seed(0)
    modules = make_modules(frozen=True)
    batch = encoded(transitions, modules["encoder"])
    cfg = SACConfig(alpha_init=0.01, max_alpha=max_alpha, target_entropy=50.0, lr_alpha=0.5)
    loss, optimizers, updater = learner(cfg, modules)
    alphas = [sac_update(loss, optimizers, batch.clone(), updater, update=i)["alpha"]
              for i in range(20)]  # fmt: skip
    if max_alpha is None:
        assert alphas[-1] > 1.0, alphas
    else:
        assert max(alphas) <= max_alpha * (1 + 1e-5) and alphas[-1] > 0.9 * max_alpha, alphas


def test_max_alpha_below_alpha_init_is_refused() -> None:
    with pytest.raises(ValueError, match="max_alpha"):
        SACConfig(alpha_init=0.1, max_alpha=0.05)


def test_config_maps_from_a_yaml() -> None:
    omegaconf = pytest.importorskip("omegaconf")
    yaml = omegaconf.OmegaConf.create({"total_frames": 500, "target_entropy": -3.0})
    merged = omegaconf.OmegaConf.merge(omegaconf.OmegaConf.structured(SACConfig), yaml)
    cfg = SACConfig(**omegaconf.OmegaConf.to_container(merged))
    assert cfg.total_frames == 500 and cfg.target_entropy == -3.0 and cfg.storage == "memory"


def test_critic_loss_decreases_on_a_fixed_batch(transitions: TensorDict) -> None:
    torch.manual_seed(0)
    modules = make_modules(frozen=True)
    batch = encoded(transitions, modules["encoder"])
    cfg = SACConfig(lr_actor=1e-2, lr_critic=1e-2)
    loss, optimizers, updater = learner(cfg, modules)
    logs = [sac_update(loss, optimizers, batch.clone(), updater, update=i) for i in range(50)]
    assert set(logs[0]) == {"loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy"}
    first, last = logs[0]["loss_qvalue"], sum(x["loss_qvalue"] for x in logs[-5:]) / 5
    assert last < 0.2 * first, (first, last)
    assert logs[-1]["alpha"] < logs[0]["alpha"]  # the temperature is learned


def test_non_finite_loss_names_the_update(transitions: TensorDict) -> None:
    modules = make_modules()
    batch = transitions.clone()
    batch["next", "reward"][0] = float("nan")
    loss, optimizers, updater = learner(SACConfig(), modules)
    before = [p.clone() for p in loss.parameters()]
    with pytest.raises(FloatingPointError, match="SAC update 7: non-finite.*loss_qvalue"):
        sac_update(loss, optimizers, batch, updater, update=7)
    assert all(torch.equal(a, b) for a, b in zip(before, loss.parameters(), strict=True))


def test_train_writes_checkpoints_and_logs(tmp_path: Path) -> None:
    torch.manual_seed(0)
    modules = make_modules()
    scores = iter([0.5, 0.2])
    result = run(tmp_path, modules, evaluate=lambda policy: {"score": next(scores), "n": 2})
    assert result["frames"] == 40 and result["updates"] == 8
    assert result["best_score"] == 0.5
    assert result["paths"]["best"] == tmp_path / "best.pt"

    last = load_checkpoint(tmp_path / "last.pt", "sac")
    assert set(last["state"]) == {"actor", "qvalue", "loss", "optimizers", "rng", "buffer"}
    assert set(last["state"]["optimizers"]) == {"actor", "critic", "alpha"}
    assert last["config"]["policy"] == {"width": 8}
    assert last["config"]["sac"]["total_frames"] == 40
    assert {"frames": 40, "updates": 8, "best_score": 0.5}.items() <= last["meta"].items()
    assert {"commit", "wall_s"} <= last["meta"].keys()
    # the critics in the checkpoint are the two trained copies, stacked
    critic = next(iter(last["state"]["qvalue"].values()))
    assert critic.shape[0] == 2

    best = load_checkpoint(tmp_path / "best.pt", "sac")
    assert set(best["state"]) == {"actor"} and best["meta"]["frames"] == 20
    assert best["state"]["actor"].keys() == modules["actor"].state_dict().keys()

    rows = (tmp_path / "logs" / "scalars" / "eval" / "score.csv").read_text().split()
    assert rows == ["20,0.5", "40,0.2"]
    assert (tmp_path / "logs" / "scalars" / "train" / "loss_qvalue.csv").is_file()
    assert len(list(tmp_path.glob("buffer_*"))) == 1


def test_snapshots_at_episode_counts_for_learning_curves(tmp_path: Path) -> None:
    from fcvp_rl.training.schemas import structured

    torch.manual_seed(0)
    cfg = structured(SACConfig, {"snapshot_episodes": [2, 3, 6, 100], "snapshot_frames": [30]},
                     "sac")  # fmt: skip
    assert cfg.snapshot_episodes == (2, 3, 6, 100)  # a yaml list becomes the tuple
    modules = make_modules()
    start = {k: v.clone() for k, v in modules["actor"].state_dict().items()}
    # 2 envs of horizon 10, 20 frames a batch: 2 episodes begun, then 4, then 6
    result = run(tmp_path, modules, snapshot_episodes=cfg.snapshot_episodes,
                 snapshot_frames=cfg.snapshot_frames)  # fmt: skip
    assert result["episodes"] == 6
    shots = sorted(p.name for p in (tmp_path / "snapshots").iterdir())
    assert shots == ["episodes_2.pt", "episodes_3.pt", "episodes_6.pt", "frames_30.pt"]
    # episodes_2: the envs' first episodes, the starting policy; frames_30: the first
    # batch that reached 30 frames, the second (40); 100 never reached
    for name, frames in (("episodes_2.pt", 0), ("episodes_3.pt", 20), ("episodes_6.pt", 40),
                         ("frames_30.pt", 40)):  # fmt: skip
        shot = load_checkpoint(tmp_path / "snapshots" / name, "sac")
        assert shot["meta"]["frames"] == frames and set(shot["state"]) == {"actor"}
    first = load_checkpoint(tmp_path / "snapshots" / "episodes_2.pt", "sac")["state"]["actor"]
    assert all(torch.equal(v, start[k]) for k, v in first.items())
    last = load_checkpoint(tmp_path / "snapshots" / "episodes_6.pt", "sac")["state"]["actor"]
    assert all(torch.equal(v, modules["actor"].state_dict()[k]) for k, v in last.items())


def test_a_fresh_run_drops_the_log_rows_of_one_stopped_before_its_first_checkpoint(
    tmp_path: Path,
) -> None:
    stale = tmp_path / "logs" / "scalars" / "train" / "reward.csv"
    stale.parent.mkdir(parents=True)
    stale.write_text("20,9.9\n")  # a killed run's row: no last.pt to resume from
    torch.manual_seed(0)
    run(tmp_path, make_modules())
    rows = stale.read_text().split()
    assert "20,9.9" not in rows and [r.split(",")[0] for r in rows] == ["20", "40"]


def test_a_resumed_run_never_writes_a_snapshot_twice(tmp_path: Path) -> None:
    """A run stopped after a snapshot resumes from a checkpoint at least as late, so the
    snapshot stays the one the run's own history wrote."""
    torch.manual_seed(0)
    calls = []

    def dies_second(policy) -> dict:  # the run stops at 40 frames, after the snapshot at 20
        calls.append(policy)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return {"score": 1.0}

    def full_episodes() -> DressingEnv:  # episode counts that no cloth path can change
        env = DressingEnv(num_envs=2, garments=("gown",), settle_steps=3, substeps=10,
                          horizon=10, stop_at_limit=False)  # fmt: skip
        return env.policy_view()

    once = dict(make_env=full_episodes, checkpoint_every=0)
    with pytest.raises(KeyboardInterrupt):  # checkpoints only at the end, but for snapshots
        run(tmp_path, make_modules(), dies_second, snapshot_episodes=(3,), **once)
    shot = tmp_path / "snapshots" / "episodes_3.pt"
    written = shot.read_bytes()
    assert load_checkpoint(tmp_path / "last.pt", "sac")["meta"]["frames"] == 20
    result = run(tmp_path, make_modules(), resume=True, total_frames=60,
                 snapshot_episodes=(3, 8), **once)  # fmt: skip
    assert result["frames"] == 60 and shot.read_bytes() == written
    # resumed at 4 episodes begun, its envs begin 2 more: 6, then 8 at 40 frames
    assert load_checkpoint(tmp_path / "snapshots" / "episodes_8.pt", "sac")["meta"]["frames"] == 40


@pytest.mark.parametrize("storage", ["memory", "memmap"])
def test_resume_continues_from_the_saved_frame_count(tmp_path: Path, storage: str) -> None:
    torch.manual_seed(0)
    run(tmp_path, make_modules(frozen=True), storage=storage)
    assert len(load_buffer(tmp_path)) == 40

    seen = []

    def evaluate(policy) -> dict:
        seen.append(policy)
        return {"score": 1.0}

    modules = make_modules(frozen=True)
    result = run(tmp_path, modules, evaluate, resume=True, total_frames=80, storage=storage)
    assert result["frames"] == 80 and result["updates"] == 16
    assert len(seen) == 2  # at 60 and 80: nothing before 40 was collected again
    last = load_checkpoint(tmp_path / "last.pt", "sac")
    adam = last["state"]["optimizers"]["critic"]["state"][0]
    assert float(adam["step"]) == 16  # Adam's moments went on from the first run's 8 steps
    assert len(load_buffer(tmp_path)) == 80
    rows = (tmp_path / "logs" / "scalars" / "train" / "reward.csv").read_text().split()
    assert [int(r.split(",")[0]) for r in rows] == [20, 40, 60, 80]

    done = run(tmp_path, make_modules(frozen=True), resume=True, total_frames=80, storage=storage)
    assert done["frames"] == 80 and done["updates"] == 16  # nothing left to do


def test_a_run_resumed_from_an_older_checkpoint_logs_each_step_once(tmp_path: Path) -> None:
    """A run stopped between checkpoints has logged steps its checkpoint does not hold;
    resumed, it logs them again, and the CSV logs keep one row per step."""
    torch.manual_seed(0)
    run(tmp_path, make_modules(frozen=True), total_frames=20)
    kept = tmp_path.parent / "at_20"
    shutil.copytree(tmp_path, kept)
    run(tmp_path, make_modules(frozen=True), resume=True, total_frames=40)
    # stopped after logging 40, before its checkpoint there: the files of frame 20 back
    for old in tmp_path.glob("buffer_*"):
        shutil.rmtree(old)
    shutil.copy(kept / "last.pt", tmp_path / "last.pt")
    shutil.copytree(next(kept.glob("buffer_*")), tmp_path / next(kept.glob("buffer_*")).name)
    run(tmp_path, make_modules(frozen=True), resume=True, total_frames=60)
    for name in ("train/reward.csv", "train/loss_qvalue.csv"):
        rows = (tmp_path / "logs" / "scalars" / name).read_text().split()
        assert [int(r.split(",")[0]) for r in rows] == [20, 40, 60], name


def test_a_resumed_run_takes_its_temperature_bound_from_the_config(tmp_path: Path) -> None:
    """The bound is config: a run resumed with ``max_alpha`` (and one resumed without it)
    loads, and the checkpoint it writes holds the bound it ran with."""
    torch.manual_seed(0)
    run(tmp_path, make_modules(frozen=True), alpha_init=0.01, total_frames=20)
    run(tmp_path, make_modules(frozen=True), resume=True, alpha_init=0.01, max_alpha=0.02)
    loss = load_checkpoint(tmp_path / "last.pt", "sac")["state"]["loss"]
    assert float(loss["max_log_alpha"].exp()) == pytest.approx(0.02)
    run(tmp_path, make_modules(frozen=True), resume=True, alpha_init=0.01, total_frames=60)
    assert "max_log_alpha" not in load_checkpoint(tmp_path / "last.pt", "sac")["state"]["loss"]


def test_resume_needs_a_fitting_readable_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="no checkpoint at"):
        run(tmp_path, make_modules(frozen=True), resume=True)

    run(tmp_path, make_modules(frozen=True), total_frames=20)
    last = tmp_path / "last.pt"
    good = last.read_bytes()
    with pytest.raises(FileExistsError, match="resume=True"):
        run(tmp_path, make_modules(frozen=True))
    shape = (
        r"does not fit this policy .*point_mlp.0.weight: checkpoint \(8, 6\) vs module \(12, 6\)"
    )
    with pytest.raises(CheckpointError, match=shape):
        run(tmp_path, make_modules(width=12, frozen=True), resume=True)
    assert last.read_bytes() == good

    last.write_bytes(good[: len(good) // 2])
    with pytest.raises(CheckpointError, match="cannot read checkpoint"):
        run(tmp_path, make_modules(frozen=True), resume=True)


def test_a_crash_mid_dump_keeps_the_last_good_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run(tmp_path, make_modules(frozen=True), total_frames=20)
    good = (tmp_path / "last.pt").read_bytes()

    def crash(self, path):  # writes part of a dump, then the process "dies"
        Path(path).mkdir()
        (Path(path) / "storage").write_bytes(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(TensorDictReplayBuffer, "dumps", crash)
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, make_modules(frozen=True), resume=True)
    assert (tmp_path / "last.pt").read_bytes() == good
    assert len(load_buffer(tmp_path)) == 20

    monkeypatch.undo()
    assert run(tmp_path, make_modules(frozen=True), resume=True)["frames"] == 40
    assert sorted(p.name for p in tmp_path.glob("*buffer_*")) == ["buffer_0000000040"]


def test_frozen_encoder_fills_the_buffer_with_its_outputs(tmp_path: Path) -> None:
    torch.manual_seed(0)
    modules = make_modules(frozen=True)
    encoder_before = {k: v.clone() for k, v in modules["encoder"].state_dict().items()}
    actor_before = {k: v.clone() for k, v in modules["actor"].state_dict().items()}
    run(tmp_path, modules)

    for k, v in modules["encoder"].state_dict().items():
        assert torch.equal(v, encoder_before[k]), k
    assert any(
        not torch.equal(v, actor_before[k]) for k, v in modules["actor"].state_dict().items()
    )
    stored = set(load_buffer(tmp_path)[:].keys(True, True))
    assert {"features", ("next", "features"), "action", ("next", "reward")} <= stored
    assert "pointcloud" not in stored  # the heads read latents: no cloud is kept
    hidden = {*PRIVILEGED_KEYS, *METRIC_KEYS}
    assert not {k[-1] if isinstance(k, tuple) else k for k in stored} & hidden


def test_a_shared_encoder_learns_from_the_critics_not_the_actor(transitions) -> None:
    torch.manual_seed(0)
    modules = make_modules(shared=True)
    cfg = SACConfig()
    loss = make_loss(cfg, modules["actor"], modules["qvalue"],
                     shared_encoder=modules["shared_encoder"])  # fmt: skip
    assert isinstance(loss, SharedEncoderSACLoss)
    encoder = list(modules["shared_encoder"].parameters())

    def encoder_grads(name: str) -> list:
        loss.zero_grad(set_to_none=True)
        modules["shared_encoder"].zero_grad(set_to_none=True)
        loss(transitions.clone())[name].backward()
        return [p.grad for p in encoder]

    assert all(g is None or not g.any() for g in encoder_grads("loss_actor"))
    assert any(g is not None and g.abs().sum() > 0 for g in encoder_grads("loss_qvalue"))

    # the critics' optimiser steps the encoder, and its target copy follows at tau
    optimizers, updater = make_optimizers(cfg, loss), SoftUpdate(loss, tau=0.5)
    before = [p.detach().clone() for p in encoder]
    target = loss.target_encoder_network_params.clone()
    sac_update(loss, optimizers, transitions.clone(), updater)
    assert any(not torch.equal(a, b) for a, b in zip(before, encoder, strict=True))
    moved = loss.target_encoder_network_params
    assert set(modules["shared_encoder"].parameters()) == set(encoder)  # not swapped out
    for key, old in target.items(True, True):
        online = loss.encoder_network_params.get(key).detach()
        assert not moved.get(key).requires_grad  # a copy, not the online parameter
        torch.testing.assert_close(moved.get(key), 0.5 * old + 0.5 * online)
    with pytest.raises(ValueError, match="not supported"):
        make_loss(cfg, modules["actor"], modules["qvalue"], cost_critic=modules["qvalue"],
                  shared_encoder=modules["shared_encoder"])  # fmt: skip


def test_a_shared_encoder_run_stores_observations_and_resumes(tmp_path: Path) -> None:
    torch.manual_seed(0)
    modules = make_modules(shared=True)
    before = {k: v.clone() for k, v in modules["shared_encoder"].state_dict().items()}
    run(tmp_path, modules, total_frames=20)
    moved = modules["shared_encoder"].state_dict()
    assert any(not torch.equal(v, moved[k]) for k, v in before.items())
    stored = set(load_buffer(tmp_path)[:].keys(True, True))
    assert {"pointcloud", ("next", "ee_force"), "action"} <= stored
    assert "features" not in stored and ("next", "features") not in stored
    assert run(tmp_path, make_modules(shared=True), resume=True)["frames"] == 40


def make_worker_env(worker: int = 0, workers: int = 1) -> DressingEnv:
    """:func:`make_env`'s two slots, split over ``workers`` processes."""
    share = worker_share(2, seed=0, worker=worker, workers=workers)
    env = DressingEnv(garments=("gown",), settle_steps=3, substeps=10, horizon=10, **share)
    return env.policy_view()


@pytest.mark.parametrize("asynchronous", [False, True], ids=["sync", "async"])
def test_two_collector_workers_collect_the_budget(tmp_path: Path, asynchronous: bool) -> None:
    """``collector_workers=2``: two spawned processes of one slot each collect the frames
    between the updates (in step, or each batch one worker's), and a resumed run
    continues with them."""
    torch.manual_seed(0)
    workers = {"make_env": make_worker_env, "collector_workers": 2,
               "collector_async": asynchronous}  # fmt: skip
    out = run(tmp_path, make_modules(frozen=True), total_frames=20, **workers)
    assert out["frames"] == 20 and out["updates"] == 4 and out["episodes"] >= 2
    assert len(load_buffer(tmp_path)) == 20
    out = run(tmp_path, make_modules(frozen=True), resume=True, **workers)
    assert out["frames"] == 40 and out["updates"] == 8
    with pytest.raises(ValueError, match="do not split"):
        worker_share(3, seed=0, worker=0, workers=2)


def test_raw_observation_heads_read_only_policy_keys(tmp_path: Path) -> None:
    modules = make_modules()
    run(tmp_path, modules, total_frames=20)
    stored = load_buffer(tmp_path)[:].keys(True, True)
    names = {k[-1] if isinstance(k, tuple) else k for k in stored}
    assert names <= {*POLICY_KEYS, "action", "reward", "done", "terminated", "index"}

    # a head reading a privileged key fails at once with a clear message
    spy = make_modules()
    spy["qvalue"] = TensorDictSequential(
        TensorDictModule(lambda x: x.sum(-1, keepdim=True), ["arm_polyline"], ["leak"]),
        spy["qvalue"],
    )
    with pytest.raises(KeyError, match="arm_polyline"):
        run(tmp_path / "spy", spy)


def test_bc_term_moves_the_actor_mode_toward_the_teacher(
    transitions: TensorDict, tmp_path: Path
) -> None:
    for bc_loss in ("nll", "mse"):
        torch.manual_seed(0)
        modules = make_modules(frozen=True)
        batch = encoded(transitions, modules["encoder"])
        batch["teacher_action"] = TEACHER.expand(batch.shape[0], ACTION_DIM).clone()
        cfg = SACConfig(lr_actor=1e-2, bc_loss=bc_loss)
        loss, optimizers, updater = learner(cfg, modules)

        def gap(actor=modules["actor"], batch=batch) -> float:
            with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
                mode = actor(batch.clone())["action"]
            return float((mode - TEACHER).norm(dim=-1).mean())

        start = gap()
        for _ in range(30):
            logs = sac_update(loss, optimizers, batch.clone(), updater, bc_weight=10.0,
                              bc_loss=cfg.bc_loss)  # fmt: skip
        assert "loss_bc" in logs
        assert gap() < 0.5 * start, (bc_loss, start, gap())

    # through train_sac: the teacher's key reaches the buffer and its loss is logged
    run(tmp_path, make_modules(frozen=True), bc_weight=1.0, make_env=make_teacher_env)
    assert "teacher_action" in load_buffer(tmp_path)[:]
    assert (tmp_path / "logs" / "scalars" / "train" / "loss_bc.csv").is_file()


class ParamActorNet(nn.Module):
    """``loc`` and ``scale`` as free parameters, so each one's gradient is read directly."""

    def __init__(self) -> None:
        super().__init__()
        self.loc = nn.Parameter(torch.zeros(ACTION_DIM))
        self.log_scale = nn.Parameter(torch.full((ACTION_DIM,), -1.0))

    def forward(self, features):
        shape = (*features.shape[:-1], ACTION_DIM)
        return self.loc.expand(shape), self.log_scale.exp().expand(shape)


def test_the_mse_anchor_leaves_the_scale_to_the_temperature() -> None:
    net = ParamActorNet()
    actor = ProbabilisticActor(TensorDictModule(net, ["features"], ["loc", "scale"]),
                               in_keys=["loc", "scale"], distribution_class=TanhNormal)  # fmt: skip
    batch = TensorDict({"features": torch.zeros(4, 3),
                        TEACHER_KEY: TEACHER.expand(4, ACTION_DIM).clone()}, [4])  # fmt: skip

    def grads(bc) -> tuple[torch.Tensor, torch.Tensor]:
        net.zero_grad()
        bc(actor, batch).backward()
        scale_grad = net.log_scale.grad
        return net.loc.grad.clone(), torch.zeros(ACTION_DIM) if scale_grad is None else scale_grad

    # from a zero mean both pull the mean toward the teacher (descent moves loc its way)
    moving = TEACHER != 0
    for bc in BC_LOSSES.values():
        loc_grad, _ = grads(bc)
        assert torch.equal(torch.sign(-loc_grad[moving]), torch.sign(TEACHER[moving]))
    # with the mean at the teacher's action the likelihood still narrows the scale (toward
    # its floor); the squared error is zero and leaves the scale alone
    with torch.no_grad():
        net.loc.copy_(torch.atanh(TEACHER))
    assert (grads(BC_LOSSES["nll"])[1] > 0).all()
    assert torch.equal(grads(BC_LOSSES["mse"])[1], torch.zeros(ACTION_DIM))
    assert teacher_mse(actor, batch).item() == pytest.approx(0.0, abs=1e-10)


def test_bc_loss_is_checked() -> None:
    with pytest.raises(ValueError, match="bc_loss"):
        SACConfig(bc_loss="l1")


def test_the_convergence_rule_counts_only_improvements_beyond_the_interval() -> None:
    rule = Convergence(patience=3)
    # scores with their intervals' upper ends: a rise inside the interval is no improvement
    history = [(0.50, 0.60), (0.55, 0.65), (0.58, 0.68), (0.59, 0.69)]
    assert [rule.update(*h) for h in history] == [True, False, False, False]
    assert rule.converged and rule.reference == 0.50
    # the same scores without intervals: each rise improves, so it never converges
    plain = Convergence(patience=3)
    assert [plain.update(s) for s, _ in history] == [True] * 4 and not plain.converged
    assert not Convergence(patience=0).converged  # 0: to the frame cap


def test_the_paired_rule_sees_a_steady_gain_that_the_scores_intervals_hide() -> None:
    """Per-episode scores on the same episodes: a gain of 0.03 on every episode is an
    improvement paired, though each score's interval (episodes spread over 0.2-0.9) is
    far wider; noise around a plateau is none; a changed schedule falls back to the bar."""
    regions = [0, 1, 2, 3] * 4
    spread = [0.2, 0.9, 0.4, 0.7, 0.3, 0.8, 0.5, 0.6] * 2
    rng = np.random.default_rng(0)

    def validation(gain: float, noise: float = 0.0) -> tuple:
        episodes = [x + gain + noise * rng.standard_normal() for x in spread]
        mean = sum(episodes) / len(episodes)
        return mean, mean + 0.2, episodes, regions  # the score, its interval's upper end

    paired, unpaired = Convergence(patience=3), Convergence(patience=3)
    steady = [validation(0.03 * k) for k in range(4)]
    assert [paired.update(*v) for v in steady] == [True] * 4
    assert [unpaired.update(*v[:2]) for v in steady] == [True, False, False, False]
    assert unpaired.converged and not paired.converged
    plateau = [validation(0.09, noise=0.01) for _ in range(3)]
    assert [paired.update(*v) for v in plateau] == [False] * 3 and paired.converged
    other = Convergence(patience=3, reference=0.5, reference_high=0.7,
                        reference_episodes=[0.5] * 4, regions=[0, 1, 2, 3])  # fmt: skip
    assert not other.update(*validation(0.1))  # 16 episodes against 4: judged on the bar


def test_training_stops_when_converged_and_says_why(tmp_path: Path) -> None:
    torch.manual_seed(0)
    scores = iter([(0.5, 0.9), (0.6, 0.95), (0.7, 0.99), (2.0, 2.1), (3.0, 3.1)])

    def evaluate(policy):
        score, high = next(scores)
        return {"score": score, "score_high": high}

    # the best head is kept (0.7) although the rule saw no improvement past 0.9
    result = run(tmp_path / "a", make_modules(), evaluate=evaluate, total_frames=100,
                 eval_every=20, patience=2)  # fmt: skip
    assert result["stopped_early"] and result["stop_reason"] == "converged"
    assert result["frames"] == 60 and result["best_score"] == 0.7
    capped = run(tmp_path / "b", make_modules(), evaluate=lambda p: {"score": 0.1}, patience=0)
    assert capped["stop_reason"] == "frame cap" and not capped["stopped_early"]


def test_the_training_cost_in_the_env_is_summed_over_every_collected_step(tmp_path: Path) -> None:
    def make_metered_env() -> DressingEnv:
        env = DressingEnv(num_envs=2, garments=("gown",), settle_steps=3, substeps=10,
                          horizon=10, tau=0.0)  # fmt: skip
        return env.policy_view(keep=("force_violation", "safety_stop", "force"))

    torch.manual_seed(0)
    result = run(tmp_path, make_modules(), make_env=make_metered_env)
    cost = result["training_cost"]
    # at tau = 0 every step's violation is its force: some force, and the peak among it
    assert cost["violation_sum"] > 0 and 0 < cost["peak_force"] <= cost["violation_sum"]
    assert cost["limit_passes"] >= 0
    last = load_checkpoint(tmp_path / "last.pt", "sac")
    assert last["meta"]["training_cost"] == cost  # resumed, the sum goes on
    plain = run(tmp_path / "plain", make_modules())  # a view without the metrics: nothing
    assert plain["training_cost"] == {"violation_sum": 0.0, "limit_passes": 0, "peak_force": 0.0}
