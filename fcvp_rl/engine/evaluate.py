"""Evaluation on a fixed episode schedule (``fcvp-rl eval`` is :mod:`fcvp_rl.apps.eval`).

:func:`evaluate` runs a policy once on every episode of a schedule
(:func:`fcvp_rl.engine.splits.schedule`), ``num_envs`` episodes at a time, and returns one record
per episode plus its per-step forces; :func:`fcvp_rl.core.stats.summarize` averages the records per
region and then across regions; :func:`write_results` writes ``episodes.csv``, ``forces.csv``,
``metrics.json`` and ``table.md`` (with :mod:`fcvp_rl.reporting.tables`, which
:mod:`fcvp_rl.reporting.report` shares). The schedule's env options, env and rollout loop are
:mod:`fcvp_rl.engine.rollout`'s.

Every episode runs the full horizon with the safety stop off, and both evaluation
protocols are read off that run (:mod:`fcvp_rl.core.stats`): ``paper`` (no stop, the
average force violation ``1/T sum_{t=1..T} max(0, f_t - tau)`` over the horizon) and
``robot`` (the first step past the safety limit ends the episode, its violation held
for the remaining steps).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from fcvp_rl.core.layout import REGIONS
from fcvp_rl.core.metrics import episode_metrics
from fcvp_rl.engine.policies import make_policy
from fcvp_rl.engine.rollout import (
    Policy,
    checked_schedule,
    schedule_env,
    step_slots,
)
from fcvp_rl.envs import DressingEnv, Episode
from fcvp_rl.reporting.tables import (
    FORCE_COLUMNS,
    table_markdown,
    write_episodes_csv,
    write_forces_csv,
)

log = logging.getLogger(__name__)



_TRACED = ("dressed_ratio", "max_dressed_ratio", "success", "safety_stop", "force_violation")
_FCVP_TRACED = ("fcvp_filtered", "fcvp_feasible", "fcvp_decision_time", "fcvp_predicted_force")
"""Traced when the env records them (:class:`~fcvp_rl.transforms.FCVPTransform`)."""


class ActsInEnv(Protocol):
    """A method's acting hooks (a registered :class:`fcvp_rl.baselines.Method`)."""

    def wrap_env(self, env: EnvBase) -> EnvBase: ...

    def make_policy(self, env: EnvBase) -> Policy: ...








def evaluate(
    policy: str | Policy | ActsInEnv,
    physics: str | Mapping,
    episodes: Sequence[Episode | Sequence],
    num_envs: int = 16,
    seed: int = 0,
    env_options: Mapping[str, Any] | None = None,
    deterministic: bool = True,
    progress: bool = True,
    wrap_env: Callable[[DressingEnv], EnvBase] | None = None,
    series: Mapping[str, Callable[[TensorDictBase], torch.Tensor]] | None = None,
) -> tuple[list[dict], list[dict[str, list[float]]]]:
    """Runs ``policy`` once on every episode of a schedule, ``num_envs`` at a time.

    Each round resets all slots to the schedule's next ``num_envs`` episodes (the env
    walks its schedule slot by slot) and steps until every slot's episode is done:
    ``horizon`` steps (the safety stop is off unless ``env_options`` sets
    ``stop_at_limit=True``; both protocols of :mod:`fcvp_rl.core.stats` are read off the
    full episode), or sooner at success with ``end_on_success``. A finished slot holds
    still (zero action) for the rest of its round and is not recorded further; in the
    last round the slots past the schedule's end are ignored. Under ``torch.no_grad``,
    with the global RNG seeded with ``seed`` inside (and restored after), so a sampling
    policy is reproducible.

    Args:
        policy: a callable ``TensorDict -> TensorDict`` writing ``"action"`` (a TorchRL
            ``TensorDictModule``), a name or checkpoint for
            :func:`~fcvp_rl.engine.policies.make_policy`, or a method
            (:func:`fcvp_rl.baselines.make_method`): its ``wrap_env`` wraps the env and its
            ``make_policy`` makes the policy for the wrapped env.
        physics: a physics set (``"sim_a"``, ``"sim_b"``) or its mapping.
        episodes: the schedule, :class:`~fcvp_rl.envs.Episode` entries or tuples
            ``(region, body, garment[, elastic_scale])`` (see :mod:`fcvp_rl.engine.splits`).
        num_envs: envs stepped together (fewer if the schedule is shorter).
        seed: the env's seed (point cloud noise) and the policy's (global RNG,
            :class:`~fcvp_rl.engine.policies.RandomPolicy`).
        env_options: more :class:`~fcvp_rl.envs.DressingEnv` keywords (``horizon``,
            ``tau``, ``substeps``, ...); not those the schedule sets
            (:data:`SCHEDULE_OPTIONS`).
        deterministic: act under ``ExplorationType.DETERMINISTIC`` (the policy's
            mode), else ``RANDOM``.
        progress: show a progress bar.
        wrap_env: wraps the built env before the policy meets it, e.g. in a
            ``TransformedEnv`` with the FCVP action filter; it must keep the metric
            keys (the schedule walk and the horizon are the base env's). Not with a
            method, which brings its own.
        series: more per-step series to return beside the forces: a name and a
            function of each step's tensordict (the policy's input and action, its
            ``"next"`` the env's step) returning one value per env slot, ``(B,)``.

    Returns:
        ``(records, forces)``: one dict per episode, in schedule order, with
        ``episode`` (its index), ``region``, ``region_name``, ``body``, ``garment``,
        ``elastic_scale``, ``max_dressed_ratio``, ``stopped`` (the env ended it at the
        safety stop: only with ``stop_at_limit=True``), ``steps`` (executed), both
        protocols' metrics (:func:`fcvp_rl.core.metrics.episode_metrics`: ``dressed_ratio``,
        ``avg_force_violation``, ``above_tau``, ``would_stop``, ..., ``robot_*``); where
        the env records FCVP's decisions, also
        ``fcvp_infeasible_ratio`` (the share of the filtered steps with no feasible
        candidate), ``fcvp_decision_time_s`` (their mean decision time, for the
        whole batch of envs) and ``fcvp_infeasible_excess_n`` (in those steps, the mean
        of the executed candidate's predicted force minus the env's tau; NaN without
        such a step); and per episode the per-step series of
        :data:`FORCE_COLUMNS` and of ``series``.

    Raises:
        ValueError: for an empty schedule, a keyword of :data:`SCHEDULE_OPTIONS`
            in ``env_options``, or ``wrap_env`` with a method.
    """
    episodes, options = checked_schedule(episodes, env_options, "evaluate()")
    series = dict(series or {})
    if clash := set(series) & {*_TRACED, *FORCE_COLUMNS, *_FCVP_TRACED}:
        raise ValueError(f"series {sorted(clash)} are traced already: name them otherwise")
    options.setdefault("stop_at_limit", False)  # both protocols from the full episode
    method = policy if hasattr(policy, "make_policy") else None
    if method is not None:
        if wrap_env is not None:
            raise ValueError("a method wraps the env itself: pass no wrap_env with it")
        wrap_env = method.wrap_env
    B = min(num_envs, len(episodes))
    base = schedule_env(physics, episodes, B, seed, options)
    env = base if wrap_env is None else wrap_env(base)
    if method is not None:
        policy = method.make_policy(env)
    elif isinstance(policy, str):
        policy = make_policy(policy, env, seed=seed)
    mode = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    records, forces = [], []
    bar = tqdm(total=len(episodes), desc="eval", disable=not progress, leave=False)
    with torch.no_grad(), set_exploration_type(mode), torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        for start in range(0, len(episodes), B):
            chunk = episodes[start : start + B]
            trace, steps = _run_round(env, policy, len(chunk), base.task_config.horizon, series)
            if base.episodes[: len(chunk)] != chunk:  # the env's schedule walk, checked
                raise RuntimeError(f"env slots hold {base.episodes}, expected {chunk}")
            for i, ep in enumerate(chunk):
                record, per_step = _record(start + i, ep, trace, i, int(steps[i]),
                                           base.task_config, series)  # fmt: skip
                records.append(record)
                forces.append(per_step)
            bar.update(len(chunk))
    bar.close()
    env.close()
    return records, forces


def _run_round(env: EnvBase, policy: Policy, n: int, horizon: int,
               series: Mapping[str, Callable]) -> tuple[dict, torch.Tensor]:  # fmt: skip
    """One round: resets every slot, steps until slots ``0..n-1`` are all done.

    Returns:
        Per-step ``(T, B)`` series (:data:`_TRACED`, :data:`FORCE_COLUMNS` and
        ``series``) and the steps each slot executed ``(B,)``.
    """
    B = env.batch_size[0]
    steps = torch.zeros(B, dtype=torch.long, device=env.device)
    trace = {k: [] for k in (*_TRACED, *FORCE_COLUMNS)}
    trace.update({k: [] for k in _FCVP_TRACED if k in env.observation_spec})
    trace.update({k: [] for k in series})
    for td, active in step_slots(env, policy, horizon, slots=n):
        nxt = td["next"]
        for key in trace.keys() - {"ee_force", *series}:
            trace[key].append(nxt[key].reshape(B).float())
        trace["ee_force"].append(nxt["ee_force"].norm(dim=-1))
        for key, read in series.items():
            trace[key].append(read(td).reshape(B).float())
        steps += active.long()
    return {k: torch.stack(v).cpu() for k, v in trace.items()}, steps.cpu()


def _record(index: int, ep: Episode, trace: dict, slot: int, n: int, task,
            series: Mapping[str, Callable]) -> tuple[dict, dict]:  # fmt: skip
    """The record and the per-step series (forces, ``series``) of the episode in ``slot``,
    ``n`` steps long."""
    force = trace["force"][:n, slot]
    record = {
        "episode": index,
        "region": ep.region,
        "region_name": REGIONS[ep.region],
        "body": ep.body,
        "garment": ep.garment,
        "elastic_scale": ep.elastic_scale,
        "max_dressed_ratio": float(trace["max_dressed_ratio"][n - 1, slot]),
        "stopped": bool(trace["safety_stop"][n - 1, slot]) and task.stop_at_limit,
        "steps": n,
        **episode_metrics(
            force.tolist(),
            trace["dressed_ratio"][:n, slot].tolist(),
            trace["success"][:n, slot].bool().tolist(),
            task.tau,
            task.safety_limit,
            task.horizon,
        ),
    }
    if "fcvp_filtered" in trace:
        filtered = trace["fcvp_filtered"][:n, slot].bool()
        chosen = {k: trace[k][:n, slot][filtered] for k in ("fcvp_feasible", "fcvp_decision_time")}
        # NaN for an episode the filter never acted in (a policy without loc and scale)
        record["fcvp_infeasible_ratio"] = float(1 - chosen["fcvp_feasible"].mean())
        record["fcvp_decision_time_s"] = float(chosen["fcvp_decision_time"].mean())
        # where no candidate was feasible: how far the executed one's prediction is over tau
        stuck = filtered & ~trace["fcvp_feasible"][:n, slot].bool()
        over = trace["fcvp_predicted_force"][:n, slot][stuck] - task.tau
        record["fcvp_infeasible_excess_n"] = float(over.mean()) if len(over) else math.nan
    return record, {k: trace[k][:n, slot].tolist() for k in (*FORCE_COLUMNS, *series)}


def config_seeds(cfg: Mapping[str, Any]) -> list[int]:
    """The seeds a run evaluates with: its ``seeds`` list, else its one ``seed``
    (``configs/eval.yaml``, ``configs/figure.yaml``).

    Examples:
        >>> config_seeds({"seed": 3, "seeds": None}), config_seeds({"seed": 3, "seeds": [0, 1]})
        ([3], [0, 1])
    """
    return [int(x) for x in (cfg["seeds"] if cfg["seeds"] is not None else [cfg["seed"]])]


def evaluate_seeds(
    for_seed: Callable[[int], str | Policy | ActsInEnv],
    physics: str | Mapping,
    episodes,
    seeds: Sequence[int],
    **kw,
) -> tuple[list[dict], list[dict[str, list[float]]]]:
    """:func:`evaluate` once per seed on the same schedule; every record gets its
    ``seed`` (after ``episode``).

    Args:
        for_seed: ``seed -> policy`` (what :func:`evaluate` takes), so that a method
            samples its candidates or uniform actions with each seed, as the env
            samples its point-cloud noise.
        physics: as :func:`evaluate`'s.
        episodes: the schedule, the same for every seed.
        seeds: distinct seeds.
        **kw: more :func:`evaluate` keywords (not ``seed``).

    Raises:
        ValueError: for no seeds or a repeated one.
    """
    seeds = [int(x) for x in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"need distinct seeds, got {seeds}")
    records, forces = [], []
    for seed in seeds:
        recs, series = evaluate(for_seed(seed), physics, episodes, seed=seed, **kw)
        records += [{"episode": r["episode"], "seed": seed, **r} for r in recs]
        forces += series
    return records, forces


def write_results(
    out_dir: str | Path,
    records: Sequence[dict],
    forces: Sequence[Mapping[str, Sequence[float]]],
    summary: Mapping[str, dict],
    meta: Mapping[str, Any],
) -> dict[str, Path]:
    """Writes an evaluation's files into ``out_dir``.

    - ``episodes.csv``: one row per record, the keys of all records as columns
      (``policy`` first when records carry it; a record without a key leaves it empty);
    - ``forces.csv``: one row per executed step: ``policy`` (if records carry it),
      ``episode``, ``step`` (1-based) and the :data:`FORCE_COLUMNS`, N;
    - ``metrics.json``: ``{"meta": meta, "summary": summary}``;
    - ``table.md``: :func:`table_markdown` of ``summary``.

    Args:
        out_dir: the folder (created if missing).
        records: per-episode records (every one with the same keys).
        forces: per-step series of each record, in the same order.
        summary: policy name -> :func:`summarize` output.
        meta: what ran: at least ``split``; ``physics`` is named in the table title.

    Returns:
        File kind (``episodes``, ``forces``, ``metrics``, ``table``) -> path.
    """
    if len(records) != len(forces):
        raise ValueError(f"{len(records)} records but {len(forces)} force series")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = {"episodes": "episodes.csv", "forces": "forces.csv", "metrics": "metrics.json",
             "table": "table.md"}  # fmt: skip
    paths = {k: out / n for k, n in names.items()}
    write_episodes_csv(paths["episodes"], records)
    write_forces_csv(paths["forces"], records, forces)
    paths["metrics"].write_text(json.dumps({"meta": meta, "summary": summary}, indent=2) + "\n")
    paths["table"].write_text(table_markdown(summary, meta["split"], meta.get("physics", "")))
    return paths




__all__ = [
    "config_seeds",
    "evaluate",
    "evaluate_seeds",
    "write_results",
]
