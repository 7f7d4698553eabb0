"""DAgger: distil a privileged teacher into the point-cloud student, by maximum likelihood.

The CPU route to a vision policy (the prior work distilled region teachers into one
student; here the teacher is the scripted controller, which reads the true arm
geometry). Each iteration:

1. roll the batched env for ``steps_per_iteration`` steps, executing the teacher's
   action with probability ``beta`` (per env and step; ``beta = beta0 * beta_decay^i``
   after ``i`` iterations) and the student's mode otherwise, so later iterations visit
   the states the student itself reaches;
2. label every visited state with the teacher's action and add it to the buffer (the
   student's inputs, its policy keys, and ``teacher_action``);
3. fit the actor: ``updates_per_iteration`` Adam steps on minibatches minimising
   ``-log pi(teacher_action | o)`` under the actor's ``TanhNormal``, so its scale
   learns how far the teacher's action lies from its mode (FCVP samples from it).

Checkpoints (``last.pt``, ``best.pt`` by the evaluation score) are atomic;
``resume=True`` continues from ``last.pt`` with its buffer.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor
from torchrl.record.loggers import get_logger
from tqdm import tqdm

from fcvp_rl.algos.optim import guarded_step
from fcvp_rl.algos.teacher import TEACHER_KEY, teacher_nll
from fcvp_rl.core.checkpoint import git_commit, load_checkpoint, load_state, save_checkpoint


@dataclass(frozen=True)
class DAggerConfig:
    """Budgets and rates of :func:`train_dagger`.

    Args:
        iterations: collect-and-fit rounds.
        steps_per_iteration: env steps per round (each of the env's ``B`` slots).
        beta0: probability of executing the teacher's action in the first round.
        beta_decay: factor on ``beta`` per round.
        updates_per_iteration: Adam steps per round.
        batch_size: minibatch size.
        lr: Adam learning rate.
        grad_clip: gradient norm clip.
        buffer_size: transitions kept (oldest dropped first).
        eval_every: evaluate every this many rounds (and after the last); 0: never.
        logger: TorchRL logger backend (``csv``, ``tensorboard``, ``wandb``).
        seed: seed of the mixing draws and minibatch sampling.
    """

    iterations: int = 20
    steps_per_iteration: int = 60
    beta0: float = 1.0
    beta_decay: float = 0.5
    updates_per_iteration: int = 300
    batch_size: int = 64
    lr: float = 3e-4
    grad_clip: float = 1.0
    buffer_size: int = 100_000
    eval_every: int = 5
    logger: str = "csv"
    seed: int = 0


def collect(
    env: EnvBase,
    actor: ProbabilisticActor,
    teacher: Callable[[TensorDictBase], TensorDictBase],
    steps: int,
    beta: float,
    generator: torch.Generator,
    keys: list[str],
    td: TensorDictBase | None = None,
) -> tuple[TensorDict, TensorDictBase, dict[str, float]]:
    """Rolls ``env`` for ``steps`` steps with the beta-mixture; returns the labelled
    transitions ``[B * steps]`` (``keys`` and ``teacher_action``), the next input and
    statistics of the episodes' metrics."""
    td = env.reset() if td is None else td
    rows, ratios = [], []
    for _ in range(steps):
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            student = actor(td.select(*keys).clone())["action"]
        label = teacher(td.clone())["action"]
        use_teacher = torch.rand(label.shape[:-1], generator=generator) < beta
        td["action"] = torch.where(use_teacher.unsqueeze(-1), label, student)
        rows.append(td.select(*keys).set(TEACHER_KEY, label).clone())
        out, td = env.step_and_maybe_reset(td)
        ratios.append(out["next", "dressed_ratio"])
    stats = {"dressed_ratio": float(torch.stack(ratios).mean())}
    return torch.cat(rows), td, stats


def train_dagger(
    cfg: DAggerConfig,
    make_env: Callable[[], EnvBase],
    actor: ProbabilisticActor,
    teacher: Callable[[TensorDictBase], TensorDictBase],
    out_dir: str | Path,
    *,
    policy_config: dict[str, Any],
    evaluate: Callable[[ProbabilisticActor], dict[str, float]] | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Distils ``teacher`` into ``actor`` with DAgger (see the module docstring).

    Args:
        cfg: budgets and rates.
        make_env: builds the batched env; it must emit the teacher's privileged keys,
            the actor reads its policy keys only.
        actor: the student, a ``ProbabilisticActor`` (its mode acts).
        teacher: writes the teacher's ``action`` into a TensorDict of observations.
        out_dir: where ``last.pt``, ``best.pt``, the buffer and the logs go.
        policy_config: how to rebuild ``actor`` (stored in the checkpoints).
        evaluate: called with the actor; returns metrics with a ``"score"`` to keep
            the best checkpoint by.
        resume: continue from ``out_dir/last.pt``.
        progress: show a tqdm bar.

    Returns:
        ``iterations``, ``transitions``, ``updates``, ``best_score``, ``wall_s`` and paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    keys = sorted({k for m in actor.module for k in m.in_keys} - {"loc", "scale"})
    optim = torch.optim.Adam(actor.parameters(), lr=cfg.lr)
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(cfg.buffer_size), batch_size=cfg.batch_size
    )
    gen = torch.Generator().manual_seed(cfg.seed)
    start, updates, best, wall0 = 0, 0, -float("inf"), 0.0
    if resume:
        ckpt = load_checkpoint(out / "last.pt", "dagger")
        load_state(actor, ckpt["state"]["actor"], out / "last.pt")
        optim.load_state_dict(ckpt["state"]["optim"])
        gen.set_state(ckpt["state"]["generator"])
        torch.set_rng_state(ckpt["state"]["torch_rng"])
        meta = ckpt["meta"]
        start, updates, best, wall0 = (
            meta["iteration"],
            meta["updates"],
            meta["best"],
            meta["wall_s"],
        )
        buffer.loads(str(out / "buffer"))
    logger = get_logger(cfg.logger, logger_name=str(out), experiment_name="dagger")
    env = make_env()
    clock, commit = time.perf_counter(), git_commit()  # the code that runs, not a later HEAD

    def checkpoint(name: str, iteration: int) -> None:
        meta = {
            "iteration": iteration, "updates": updates, "best": best,
            "transitions": len(buffer), "commit": commit,
            "wall_s": wall0 + time.perf_counter() - clock,
        }  # fmt: skip
        state = {
            "actor": actor.state_dict(), "optim": optim.state_dict(),
            "generator": gen.get_state(), "torch_rng": torch.get_rng_state(),
        }  # fmt: skip
        config = {"policy": policy_config, "dagger": asdict(cfg)}
        if name == "last":  # the buffer first: a crash between the two leaves the old pair
            tmp = out / "buffer.tmp"
            shutil.rmtree(tmp, ignore_errors=True)
            buffer.dumps(str(tmp))
            shutil.rmtree(out / "buffer", ignore_errors=True)
            tmp.rename(out / "buffer")
        save_checkpoint(out / f"{name}.pt", "dagger", config, state, meta)

    bar = tqdm(range(start, cfg.iterations), desc="dagger", disable=not progress,
               initial=start, total=cfg.iterations)  # fmt: skip
    td = None
    for it in bar:
        beta = cfg.beta0 * cfg.beta_decay**it
        actor.eval()
        rows, td, stats = collect(env, actor, teacher, cfg.steps_per_iteration, beta, gen, keys, td)
        buffer.extend(rows)
        actor.train()
        losses = []
        for _ in range(cfg.updates_per_iteration):
            loss = teacher_nll(actor, buffer.sample())
            losses.append(guarded_step(optim, loss, actor.parameters(), cfg.grad_clip,
                                       "DAgger", f"update {updates}"))  # fmt: skip
            updates += 1
        logs = {
            "nll": sum(losses) / len(losses),
            "beta": beta,
            "collect_ratio": stats["dressed_ratio"],
            "transitions": float(len(buffer)),
        }
        last = it + 1 == cfg.iterations
        if evaluate is not None and cfg.eval_every and ((it + 1) % cfg.eval_every == 0 or last):
            actor.eval()
            scores = evaluate(actor)
            logs.update({f"eval/{k}": v for k, v in scores.items()})
            if scores["score"] > best:
                best = scores["score"]
                checkpoint("best", it + 1)
        for name, value in logs.items():
            logger.log_scalar(name, value, step=it + 1)
        bar.set_postfix(nll=f"{logs['nll']:.2f}", beta=f"{beta:.2f}")
        checkpoint("last", it + 1)
    if evaluate is None or not (out / "best.pt").exists():
        shutil.copyfile(out / "last.pt", out / "best.pt")
    return {
        "iterations": cfg.iterations,
        "transitions": len(buffer),
        "updates": updates,
        "best_score": best,
        "wall_s": wall0 + time.perf_counter() - clock,
        "last": str(out / "last.pt"),
        "best": str(out / "best.pt"),
    }
