"""Evaluation on a fixed episode schedule, and ``fcvp-rl eval``.

:func:`evaluate` runs a policy once on every episode of a schedule
(:func:`fcvp_rl.splits.schedule`), ``num_envs`` episodes at a time, and returns one
record per episode plus its per-step forces; :func:`fcvp_rl.stats.summarize` averages
the records per region and then across regions; :func:`write_results` writes
``episodes.csv``, ``forces.csv``, ``metrics.json`` and ``table.md`` (with
:mod:`fcvp_rl.tables`, which :mod:`fcvp_rl.report` shares). :func:`run` is the
``fcvp-rl eval`` command (``configs/eval.yaml``). The schedule's env options, env and
rollout loop are :mod:`fcvp_rl.rollout`'s.

Every episode runs the full horizon with the safety stop off, and both evaluation
protocols are read off that run (:mod:`fcvp_rl.stats`): ``paper`` (no stop, the
average force violation ``1/T sum_{t=1..T} max(0, f_t - tau)`` over the horizon) and
``robot`` (the first step past the safety limit ends the episode, its violation held
for the remaining steps).
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from fcvp_rl.checkpoint import git_commit
from fcvp_rl.envs import DressingEnv, Episode, ScriptedController
from fcvp_rl.envs.keys import ACTION_DIM
from fcvp_rl.layout import REGIONS
from fcvp_rl.rng import uniform_actions
from fcvp_rl.rollout import (
    Policy,
    checked_schedule,
    schedule_env,
    schedule_env_options,
    step_slots,
)
from fcvp_rl.stats import episode_metrics, summarize
from fcvp_rl.tables import FORCE_COLUMNS, table_markdown, write_episodes_csv, write_forces_csv

log = logging.getLogger(__name__)

BUILTIN_POLICIES = ("scripted", "random")
"""Policy names :func:`make_policy` knows; anything else is a checkpoint path."""


_TRACED = ("dressed_ratio", "max_dressed_ratio", "success", "safety_stop", "force_violation")
_FCVP_TRACED = ("fcvp_filtered", "fcvp_feasible", "fcvp_decision_time", "fcvp_predicted_force")
"""Traced when the env records them (:class:`~fcvp_rl.transforms.FCVPTransform`)."""


class ActsInEnv(Protocol):
    """A method's acting hooks (a registered :class:`fcvp_rl.baselines.Method`)."""

    def wrap_env(self, env: EnvBase) -> EnvBase: ...

    def make_policy(self, env: EnvBase) -> Policy: ...


class RandomPolicy:
    """Uniform random actions in ``[-1, 1]^6`` from a seeded generator.

    Args:
        seed: seed of its own ``torch.Generator`` (the global RNG is left alone).
        action_dim: action size.

    Examples:
        >>> from tensordict import TensorDict
        >>> td = RandomPolicy(seed=0)(TensorDict(batch_size=[2]))
        >>> td["action"].shape, bool(td["action"].abs().max() <= 1)
        (torch.Size([2, 6]), True)
    """

    def __init__(self, seed: int = 0, action_dim: int = ACTION_DIM) -> None:
        self.generator = torch.Generator().manual_seed(seed)
        self.action_dim = action_dim

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        action = uniform_actions((*td.batch_size, self.action_dim), self.generator)
        td["action"] = action if td.device is None else action.to(td.device)
        return td


def check_policy_spec(spec: str) -> None:
    """Checks that ``spec`` names a built-in policy or an existing checkpoint file.

    Args:
        spec: ``"scripted"``, ``"random"`` or a checkpoint path.

    Raises:
        FileNotFoundError: for a path (it has a folder or a suffix) that does not exist.
        ValueError: for any other unknown name.

    Examples:
        >>> check_policy_spec("scripted")
        >>> check_policy_spec("scrpited")
        Traceback (most recent call last):
        ...
        ValueError: unknown policy 'scrpited': use one of ['scripted', 'random'] or ...
    """
    if spec in BUILTIN_POLICIES or Path(spec).is_file():
        return
    if os.sep in spec or "/" in spec or Path(spec).suffix:
        raise FileNotFoundError(f"policy checkpoint {spec!r} not found (no such file)")
    raise ValueError(
        f"unknown policy {spec!r}: use one of {list(BUILTIN_POLICIES)} or a checkpoint path"
    )


def make_policy(spec: str, env: DressingEnv, seed: int = 0) -> Policy:
    """A policy for ``env`` from its name or a checkpoint path.

    Args:
        spec: ``"scripted"`` (the privileged :class:`~fcvp_rl.envs.ScriptedController`,
            scaled to ``env``), ``"random"`` (:class:`RandomPolicy`), or a checkpoint
            file loaded by ``fcvp_rl.models.policies.load_policy`` (a ``TensorDictModule``
            reading only the env's policy keys).
        env: the env it acts in.
        seed: seed of the random policy.

    Returns:
        A callable ``TensorDict -> TensorDict`` that writes ``"action"``.

    Raises:
        FileNotFoundError: for a checkpoint path that does not exist.
        ValueError: for an unknown name.
        ImportError: for a checkpoint when ``fcvp_rl.models.policies`` is not installed.
    """
    check_policy_spec(spec)
    if spec == "scripted":
        return ScriptedController.for_env(env)
    if spec == "random":
        return RandomPolicy(seed)
    try:  # imported here: the policy module is optional for the built-ins
        from fcvp_rl.models.policies import load_policy
    except ModuleNotFoundError as err:
        if err.name != "fcvp_rl.models.policies":
            raise
        raise ImportError(
            f"loading the checkpoint {spec!r} needs fcvp_rl.models.policies.load_policy, "
            "which this install does not have"
        ) from err
    return load_policy(spec, device=str(env.device))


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
    ``stop_at_limit=True``; both protocols of :mod:`fcvp_rl.stats` are read off the
    full episode), or sooner at success with ``end_on_success``. A finished slot holds
    still (zero action) for the rest of its round and is not recorded further; in the
    last round the slots past the schedule's end are ignored. Under ``torch.no_grad``,
    with the global RNG seeded with ``seed`` inside (and restored after), so a sampling
    policy is reproducible.

    Args:
        policy: a callable ``TensorDict -> TensorDict`` writing ``"action"`` (a TorchRL
            ``TensorDictModule``), a name or checkpoint for :func:`make_policy`, or a
            method (:func:`fcvp_rl.baselines.make_method`): its ``wrap_env`` wraps the
            env and its ``make_policy`` makes the policy for the wrapped env.
        physics: a physics set (``"sim_a"``, ``"sim_b"``) or its mapping.
        episodes: the schedule, :class:`~fcvp_rl.envs.Episode` entries or tuples
            ``(region, body, garment[, elastic_scale])`` (see :mod:`fcvp_rl.splits`).
        num_envs: envs stepped together (fewer if the schedule is shorter).
        seed: the env's seed (point cloud noise) and the policy's (global RNG,
            :class:`RandomPolicy`).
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
        protocols' metrics (:func:`fcvp_rl.stats.episode_metrics`: ``dressed_ratio``,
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


# ---------------------------------------------------------------------------- fcvp-rl eval


def run(cfg) -> dict[str, Path]:
    """``fcvp-rl eval``: evaluates ``cfg.policy`` (and ``cfg.compare``) on a schedule.

    With ``method=<name>`` (``cfg.method``, a ``configs/method`` yaml) the registered
    method (:mod:`fcvp_rl.baselines`) takes the place of ``cfg.policy``, under its name.

    Writes :func:`write_results`' files to hydra's run folder and prints the table.

    Args:
        cfg: the composed ``configs/eval.yaml``.

    Returns:
        The written files, as :func:`write_results` returns them.
    """
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    commit = git_commit()  # the code that runs, not a later HEAD

    from fcvp_rl.splits import schedule

    out_dir = Path(HydraConfig.get().runtime.output_dir)
    episodes = schedule(cfg.split, cfg.size, regions=list(cfg.regions), garments=list(cfg.garments))
    first: Any = str(cfg.policy)  # what evaluate() runs, by its label
    method_cfg = OmegaConf.to_container(cfg.method, resolve=True) if cfg.get("method") else None
    if method_cfg is not None:
        from fcvp_rl.baselines import load_plugins, make_method  # only when asked

        load_plugins(list(cfg.plugins))

        if first != "scripted":
            raise ValueError(f"give policy= or method=, not both (policy={first!r})")
        first = make_method(method_cfg)  # before any episode runs: a bad option fails fast
    runs: dict[str, Any] = {getattr(first, "name", first): first}
    for spec in map(str, cfg.compare):
        if spec in runs:
            raise ValueError(f"policy (or method) and compare name {spec!r} twice")
        runs[spec] = spec
    for spec in runs.values():  # before any episode runs: a typo in `compare` fails fast
        if isinstance(spec, str):
            check_policy_spec(spec)
    specs = list(runs)
    env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
    # the env yaml's other keys (and env.<key> overrides) are env options; num_envs and the
    # sampling fields are ours
    options = schedule_env_options(env_cfg)
    seeds = config_seeds(cfg)
    summaries, records, forces, wall = {}, [], [], {}
    for spec, what in runs.items():
        start = time.perf_counter()

        def for_seed(seed: int, what=what):
            if isinstance(what, str) or "seed" not in method_cfg:
                return what  # a name, or a method that samples nothing
            return make_method({**method_cfg, "seed": seed})  # its sampling seeded with each seed

        recs, series = evaluate_seeds(
            for_seed,
            env_cfg["physics"],
            episodes,
            seeds,
            num_envs=cfg.num_envs,
            env_options=options,
            deterministic=cfg.deterministic,
            progress=cfg.progress,
        )
        wall[spec] = round(time.perf_counter() - start, 2)
        log.info("%s: %d episodes in %.1f s", spec, len(recs), wall[spec])
        summaries[spec] = summarize(recs)
        records += [{"policy": spec, **r} for r in recs]
        forces += series
    meta = {
        "policy": specs[0],
        "compare": specs[1:],
        "method": method_cfg,
        "physics": env_cfg["physics"]["name"],
        "split": cfg.split,
        "size": cfg.size,
        "regions": list(cfg.regions),
        "garments": list(cfg.garments),
        "seeds": seeds,
        "num_envs": cfg.num_envs,
        "deterministic": cfg.deterministic,
        "episodes": len(episodes),
        "env_options": options,
        "wall_time_s": round(sum(wall.values()), 2),
        "policy_wall_time_s": wall,
        "git_commit": commit,
    }
    paths = write_results(out_dir, records, forces, summaries, meta)
    print(paths["table"].read_text())
    print(f"wrote {', '.join(p.name for p in paths.values())} to {out_dir}")
    return paths


__all__ = [
    "BUILTIN_POLICIES",
    "RandomPolicy",
    "check_policy_spec",
    "config_seeds",
    "evaluate",
    "evaluate_seeds",
    "make_policy",
    "run",
    "write_results",
]
