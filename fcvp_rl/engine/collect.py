"""Transitions for the force dynamics model (paper, Sec. IV-A), as ``fcvp-rl collect``
(:mod:`fcvp_rl.apps.collect`) gathers them.

A policy (the vision policy ``pi_v`` from a checkpoint, or the ``scripted`` or
``random`` built-ins) acts in a physics set (sim B by default, the stand-in for the
real world); at every step its action is replaced, with probability ``p`` (0.1 in the
paper), by one drawn uniformly from ``[-1, 1]^6``, so the model also sees actions the
policy would not take (FCVP later scores candidates from the same mixture). The
policy samples from its ``TanhNormal`` by default (``sample=True``), as the paper's
``a_t ~ pi_v(o_t)``: the data then covers the spread of actions FCVP proposes, not
only the mode.

One trajectory per episode of a schedule (:func:`collect_schedule`: per region, body
and garment, as the paper's "one trajectory per human mesh and garment"), run
``num_envs`` at a time (a *round*); every trajectory runs the env's horizon unless the
safety stop ends it. The transitions go to a dataset folder (:mod:`fcvp_rl.data.dataset`:
the schema, ``meta.json``). While it runs, finished rounds are kept as chunk datasets
in ``<out>.partial/chunks/``; at the end they are joined into ``<out>`` (written to a
temporary folder and renamed) and the partial folder is removed. ``resume=True``
continues an interrupted run from its finished rounds; every round is seeded from
``(seed, round)`` alone and runs in an env of its own, so a resumed collection holds
the same data as an uninterrupted one.

Sizes (``split="train"``; ``heldout`` for a report-only set of new people):

- ``smoke``: bodies 0 and 30 (a training and a validation body), one garment per
  region and body: 8 trajectories over the 4 regions;
- ``cpu``: bodies 0, 5, 10, 15, 20, 25, 29 (training) and 30, 35 (validation for
  early stopping) x 5 garments x 4 regions = 180 trajectories (held out: bodies 36,
  40, 44, 60 trajectories);
- ``paper``: every body of the split: 45 x 5 x 4 = 900, the paper's 225 per region
  (one trajectory per body mesh and garment; held out: 180). Collect it as the paper
  protocol scores, to the horizon: ``+env.stop_at_limit=false`` (``docs/training.md``).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import math
import os
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from fcvp_rl.core.checkpoint import git_commit
from fcvp_rl.core.rng import mix_uniform
from fcvp_rl.data.dataset import MAX_PAST_ACTIONS, load_dataset, write_dataset
from fcvp_rl.engine.policies import BUILTIN_POLICIES, check_policy_spec, make_policy
from fcvp_rl.engine.rollout import (
    Policy,
    checked_schedule,
    schedule_env,
    step_slots,
)
from fcvp_rl.engine.splits import schedule, split_bodies
from fcvp_rl.envs import POLICY_KEYS, DressingEnv, Episode
from fcvp_rl.envs.config import ALL_GARMENTS, TaskConfig, as_physics
from fcvp_rl.envs.keys import ACTION_DIM, PAST_ACTIONS_KEY

log = logging.getLogger(__name__)

COLLECT_BODIES: dict[str, dict[str, tuple[int, ...]]] = {
    "train": {"smoke": (0, 30), "cpu": (0, 5, 10, 15, 20, 25, 29, 30, 35)},
    "heldout": {"smoke": (36,), "cpu": (36, 40, 44)},
}
"""Split -> size -> bodies (``paper``: every body of the split). The training sizes
include bodies of 30-35, the force model's validation bodies."""

_ROUND_SEED = 100_003  # round r of seed s is seeded s * _ROUND_SEED + r


def collect_schedule(
    split: str = "train",
    size: str = "cpu",
    regions: Sequence[int] = (0, 1, 2, 3),
    garments: Sequence[str] = ALL_GARMENTS,
    bodies: Sequence[int] | None = None,
) -> list[Episode]:
    """The trajectories to collect: one per region, body and garment (see the module doc).

    Args:
        split: ``"train"`` (bodies 0-35, 45-53) or ``"heldout"`` (36-44, for reporting only).
        size: ``"smoke"``, ``"cpu"`` or ``"paper"``.
        regions: arm-pose regions.
        garments: garment names; ``smoke`` takes one per (region, body), cycling.
        bodies: bodies of the split to use instead of the size's.

    Returns:
        The episodes, region-major, then body, then garment.

    Raises:
        ValueError: for an unknown split, size, region or garment, or a body outside
            the split.

    Examples:
        >>> len(collect_schedule("train", "cpu")), len(collect_schedule("heldout", "paper"))
        (180, 180)
        >>> [(e.region, e.body, e.garment) for e in collect_schedule("train", "smoke", [0, 1])]
        [(0, 0, 'gown'), (0, 30, 'cardigan_1'), (1, 0, 'cardigan_2'), (1, 30, 'cardigan_3')]
        >>> collect_schedule("train", "cpu", bodies=[3, 40])
        Traceback (most recent call last):
        ...
        ValueError: bodies [40] are not in the 'train' split
    """
    allowed = split_bodies(split)
    full = schedule(split, "paper", regions, garments)  # validates regions and garments
    if size not in ("smoke", "cpu", "paper"):
        raise ValueError(f"unknown size {size!r}; known: ['smoke', 'cpu', 'paper']")
    if bodies is None:
        bodies = allowed if size == "paper" else COLLECT_BODIES[split][size]
    bodies = sorted({int(b) for b in bodies})
    outside = sorted(set(bodies) - set(allowed))
    if outside or not bodies:
        raise ValueError(f"bodies {outside} are not in the {split!r} split")
    if size == "smoke":
        pairs = itertools.product(dict.fromkeys(int(r) for r in regions), bodies)
        return [Episode(r, b, garments[i % len(garments)]) for i, (r, b) in enumerate(pairs)]
    return [e for e in full if e.body in bodies]


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file (a policy checkpoint's identity in ``meta.json``)."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _run_round(
    env: DressingEnv, policy: Policy, first: int, p: float, generator: torch.Generator
) -> TensorDict:
    """Every slot's trajectory in ``env``, ``[T]`` transitions ordered by episode, step."""
    B, horizon = env.batch_size[0], env.task_config.horizon
    past = torch.zeros(B, MAX_PAST_ACTIONS, ACTION_DIM, device=env.device)
    episode = torch.arange(first, first + B, device=env.device).unsqueeze(-1)
    at_t = (*POLICY_KEYS, "force", "arm_force", "region", "body", "garment", "elastic_scale")

    def act(td: TensorDict) -> TensorDict:
        proposed = policy(td.copy())["action"].detach().clamp(-1, 1)  # the env clips the same
        action, uniform = mix_uniform(proposed, p, generator)
        return td.set("action", action).set("uniform", uniform.unsqueeze(-1))

    rows = []
    for t, (td, active) in enumerate(step_slots(env, act, horizon)):
        row = td.select(*at_t).update({
            "action": td["action"], "uniform": td["uniform"], PAST_ACTIONS_KEY: past,
            "episode": episode, "step": torch.full_like(episode, t),
            "next": td["next"].select("force", "arm_force", "ee_force", "done", "safety_stop"),
        })  # fmt: skip
        rows.append(row[active])
        past = torch.cat([past[:, 1:], td["action"].unsqueeze(1)], 1)
    rows = torch.cat(rows)
    order = (rows["episode"] * horizon + rows["step"]).reshape(-1).argsort()
    return rows[order]


def collect(
    out: str | Path,
    policy: str,
    physics: str | Mapping,
    episodes: Sequence[Episode | Sequence],
    *,
    p: float = 0.1,
    sample: bool = True,
    num_envs: int = 16,
    seed: int = 0,
    env_options: Mapping[str, Any] | None = None,
    resume: bool = False,
    progress: bool = True,
    info: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Collects one trajectory per episode into the dataset folder ``out``.

    Args:
        out: the dataset folder (must not exist, unless ``resume`` and complete).
        policy: ``"scripted"``, ``"random"`` or a vision-policy checkpoint path
            (:func:`fcvp_rl.engine.evaluate.make_policy`).
        physics: a physics set name or mapping (``"sim_b"``).
        episodes: the schedule (:func:`collect_schedule`).
        p: probability that an executed action is uniform from ``[-1, 1]^6``.
        sample: the policy samples its action distribution (else acts in its mode).
        num_envs: trajectories stepped together (a round, and a chunk on disk).
        seed: seeds every round (env, mixing draws, policy sampling).
        env_options: more :class:`~fcvp_rl.envs.DressingEnv` keywords (``horizon``,
            ``substeps``, ...), not the schedule's
            (:data:`fcvp_rl.engine.rollout.SCHEDULE_OPTIONS`).
        resume: continue the interrupted collection in ``<out>.partial``.
        progress: show a progress bar.
        info: more fields for ``meta.json`` (``split``, ``size``).

    Returns:
        The dataset's ``meta.json`` content: the collection's settings (``policy`` and
        ``policy_sha256``, ``physics``, ``p``, ``sample``, ``seed``, ``num_envs``,
        ``env_options``, ``schedule``), ``force_key``, ``history``, ``horizon``, the
        counts (``trajectories``, ``steps``, ``uniform_steps``, ``safety_stops``), what
        the collection cost the person (``training_cost``, :func:`collection_cost`),
        ``commits`` and ``wall_s``.

    Raises:
        FileExistsError: ``out`` exists, or an interrupted collection is there and
            ``resume`` is off.
        ValueError: a bad ``p`` or schedule, or a resume whose settings differ.
    """
    out = Path(out)
    partial = out.with_name(out.name + ".partial")
    if out.exists():
        if resume and (out / "meta.json").is_file():
            log.info("%s is complete already", out)
            return load_dataset(out)[1]
        raise FileExistsError(f"{out} exists; collect into a new folder")
    if not 0 <= p <= 1:
        raise ValueError(f"p must lie in [0, 1], got {p}")
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    episodes, options = checked_schedule(episodes, env_options, "collect()")
    check_policy_spec(policy)
    settings = {
        "policy": policy,
        "policy_sha256": None if policy in BUILTIN_POLICIES else file_sha256(policy),
        "physics": asdict(as_physics(physics)),
        "p": float(p),
        "sample": bool(sample),
        "seed": int(seed),
        "num_envs": int(num_envs),
        "env_options": options,
        "schedule": [[e.region, e.body, e.garment, e.elastic_scale] for e in episodes],
    }
    settings = json.loads(json.dumps(settings))  # as it reads back from collect.json
    _start_or_resume(partial, settings, resume)
    B = min(num_envs, len(episodes))
    rounds = math.ceil(len(episodes) / B)
    chunk_dir = partial / "chunks"
    bar = tqdm(total=rounds, desc="collect", disable=not progress)
    commit = git_commit()  # the code that runs, not a later HEAD
    for r in range(rounds):
        chunk = chunk_dir / f"{r:05d}"
        if (chunk / "meta.json").is_file():
            bar.update()
            continue
        start = time.perf_counter()
        part = episodes[r * B : (r + 1) * B]
        round_seed = seed * _ROUND_SEED + r
        env = schedule_env(physics, part, len(part), round_seed, options)
        actor = make_policy(policy, env, seed=round_seed)
        mode = ExplorationType.RANDOM if sample else ExplorationType.DETERMINISTIC
        with torch.no_grad(), set_exploration_type(mode), torch.random.fork_rng(devices=[]):
            torch.manual_seed(round_seed)
            generator = torch.Generator().manual_seed(round_seed)
            rows = _run_round(env, actor, r * B, p, generator)
        write_dataset(chunk, [rows], {
            "force_key": env.task_config.force_key, "horizon": env.task_config.horizon,
            "round": r, "commit": commit, "wall_s": time.perf_counter() - start,
        })  # fmt: skip
        env.close()
        bar.update()
    bar.close()
    chunks = [load_dataset(chunk_dir / f"{r:05d}") for r in range(rounds)]
    data = [c[0] for c in chunks]
    meta = {
        **settings,
        **dict(info or {}),
        "force_key": chunks[0][1]["force_key"],
        "horizon": chunks[0][1]["horizon"],
        "uniform_steps": sum(int(d["uniform"].sum()) for d in data),
        "safety_stops": sum(int(d["next", "safety_stop"].sum()) for d in data),
        "training_cost": collection_cost(
            data, settings["env_options"].get("tau", TaskConfig.tau)
        ),
        "commits": sorted({c[1]["commit"] for c in chunks}),
        "wall_s": round(sum(c[1]["wall_s"] for c in chunks), 2),
    }
    write_dataset(out, data, meta)
    shutil.rmtree(partial)
    return load_dataset(out)[1]


def collection_cost(parts: list, tau: float) -> dict[str, float | int]:
    """What a collection's steps cost the person, as a trainer's
    (:data:`~fcvp_rl.algos.sac.TRAINING_COST`): the summed violation of every step's
    force ``max(0, f_{t+1} - tau)``, N, the steps past the safety limit, and the peak
    force, N."""
    force = [d["next", "force"].reshape(-1) for d in parts]
    return {
        "violation_sum": float(sum((f - tau).clamp(min=0).sum() for f in force)),
        "limit_passes": int(sum(d["next", "safety_stop"].sum() for d in parts)),
        "peak_force": float(max(f.max() for f in force)),
    }


def _start_or_resume(partial: Path, settings: dict[str, Any], resume: bool) -> None:
    """Creates ``partial`` with ``collect.json``, or checks a resumed run's settings."""
    record = partial / "collect.json"
    if record.is_file():
        if not resume:
            raise FileExistsError(f"an interrupted collection is at {partial}: pass "
                                  "resume=true to continue it, or delete it")  # fmt: skip
        saved = json.loads(record.read_text())
        differ = sorted(k for k in settings if saved.get(k) != settings[k])
        if differ:
            raise ValueError(f"cannot resume {partial}: its {differ} differ from this run's")
        return
    partial.mkdir(parents=True, exist_ok=True)
    tmp = record.with_name(record.name + ".tmp")
    tmp.write_text(json.dumps(settings, indent=2) + "\n")
    os.replace(tmp, record)




__all__ = ["COLLECT_BODIES", "collect", "collect_schedule", "file_sha256"]
