"""``fcvp-rl eval`` (``configs/eval.yaml``): a policy, or a registered method, on a fixed
schedule; writes :func:`~fcvp_rl.engine.evaluate.write_results`' files to hydra's run
folder and prints the per-region table."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

from fcvp_rl.baselines import load_plugins, make_method
from fcvp_rl.core.checkpoint import git_commit
from fcvp_rl.core.stats import summarize
from fcvp_rl.engine.evaluate import config_seeds, evaluate_seeds, write_results
from fcvp_rl.engine.policies import check_policy_spec
from fcvp_rl.engine.rollout import schedule_env_options
from fcvp_rl.engine.splits import schedule

log = logging.getLogger(__name__)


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
    commit = git_commit()  # the code that runs, not a later HEAD

    out_dir = Path(HydraConfig.get().runtime.output_dir)
    episodes = schedule(cfg.split, cfg.size, regions=list(cfg.regions), garments=list(cfg.garments))
    first: Any = str(cfg.policy)  # what evaluate() runs, by its label
    method_cfg = OmegaConf.to_container(cfg.method, resolve=True) if cfg.get("method") else None
    if method_cfg is not None:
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
