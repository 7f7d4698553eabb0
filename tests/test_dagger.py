"""DAgger: labels come from the teacher, the beta-mixture executes it, the student fits
it, runs resume."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType, set_exploration_type

from fcvp_rl.algos.dagger import DAggerConfig, collect, train_dagger
from fcvp_rl.algos.teacher import TEACHER_KEY, teacher_nll
from fcvp_rl.core.checkpoint import load_checkpoint
from fcvp_rl.envs import POLICY_KEYS, DressingEnv
from fcvp_rl.models.policies import PolicyConfig, make_actor, policy_config_dict

FAST = {"settle_steps": 3, "substeps": 10, "garments": ("gown",), "horizon": 8}


def teacher(td: TensorDictBase) -> TensorDictBase:
    """A privileged stand-in: steer the gripper toward the armhole centre's offset."""
    td["action"] = (td["armhole_center"] - td["gripper_pos"] + 0.3).clamp(-1, 1).repeat(1, 2)
    return td


def _keys(actor):
    return sorted({k for m in actor.module for k in m.in_keys} - {"loc", "scale"})


def test_labels_come_from_the_teacher_and_beta_one_executes_it():
    env = DressingEnv(num_envs=2, **FAST)
    actor = make_actor()
    keys = _keys(actor)
    assert set(keys) <= set(POLICY_KEYS)
    executed = []
    step = env.step

    def spy(td):
        executed.append(td["action"].clone())
        return step(td)

    env.step = spy
    rows, _, _ = collect(env, actor, teacher, 3, 1.0, torch.Generator().manual_seed(0), keys)
    assert rows.batch_size == (6,) and set(rows.keys()) == {*keys, TEACHER_KEY}
    assert torch.equal(torch.cat(executed), rows[TEACHER_KEY])
    env2 = DressingEnv(num_envs=2, **FAST)
    first = env2.reset()
    assert torch.equal(rows[TEACHER_KEY][:2], teacher(first.clone())["action"])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_student_fits_the_teacher(seed):
    torch.manual_seed(seed)
    env = DressingEnv(num_envs=2, **FAST)
    actor = make_actor()
    rows, _, _ = collect(env, actor, teacher, 4, 1.0, torch.Generator().manual_seed(0),
                         _keys(actor))  # fmt: skip
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=8)
    buffer.extend(rows)
    optim = torch.optim.Adam(actor.parameters(), lr=3e-4)
    torch.manual_seed(0)
    batch = buffer.sample()

    def mode_error() -> float:
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            mode = actor(batch.select(*_keys(actor)).clone())["action"]
        return float((mode - batch[TEACHER_KEY]).abs().mean())

    before, error = teacher_nll(actor, batch).item(), mode_error()
    for _ in range(60):
        loss = teacher_nll(actor, batch)
        optim.zero_grad()
        loss.backward()
        optim.step()
    assert teacher_nll(actor, batch).item() < before - 1.0
    assert mode_error() < 0.6 * error


def test_train_dagger_checkpoints_and_resumes(tmp_path):
    cfg = DAggerConfig(iterations=2, steps_per_iteration=2, updates_per_iteration=2,
                       batch_size=4, buffer_size=100, eval_every=1)  # fmt: skip
    config = policy_config_dict(PolicyConfig())
    scores = iter([0.2, 0.5, 0.4])

    def evaluate(actor):
        return {"score": next(scores)}

    def make_env():
        return DressingEnv(num_envs=2, **FAST)

    out = train_dagger(cfg, make_env, make_actor(), teacher, tmp_path, policy_config=config,
                       evaluate=evaluate, progress=False)  # fmt: skip
    assert out["transitions"] == 8 and out["best_score"] == 0.5
    assert load_checkpoint(tmp_path / "best.pt", "dagger")["meta"]["iteration"] == 2
    more = DAggerConfig(**{**cfg.__dict__, "iterations": 3})
    out = train_dagger(more, make_env, make_actor(), teacher, tmp_path, policy_config=config,
                       evaluate=evaluate, resume=True, progress=False)  # fmt: skip
    last = load_checkpoint(tmp_path / "last.pt", "dagger")["meta"]
    assert last["iteration"] == 3 and last["transitions"] == 12 and last["updates"] == 6
    assert out["best_score"] == 0.5  # kept across the resume
    assert list(tmp_path.glob("*.csv")) or list(tmp_path.rglob("*.csv"))
