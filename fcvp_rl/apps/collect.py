"""``fcvp-rl collect`` (``configs/collect.yaml``): sim-B transitions for the force model,
:func:`~fcvp_rl.engine.collect.collect` on a schedule, to a dataset folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

from fcvp_rl.engine.collect import collect, collect_schedule
from fcvp_rl.engine.rollout import schedule_env_options
from fcvp_rl.engine.splits import cycle_scales


def run(cfg) -> dict[str, Any]:
    """``fcvp-rl collect``: :func:`collect` on ``configs/collect.yaml``; prints the counts.

    Args:
        cfg: the composed config.

    Returns:
        The dataset's ``meta.json`` content.
    """
    out = Path(cfg.out) if cfg.out else Path(HydraConfig.get().runtime.output_dir) / "dataset"
    bodies = None if cfg.bodies is None else list(cfg.bodies)
    episodes = collect_schedule(cfg.split, cfg.size, list(cfg.regions), list(cfg.garments), bodies)
    if cfg.elastic_scales is not None:  # one scale per trajectory, in turn
        episodes = cycle_scales(episodes, list(cfg.elastic_scales))
    env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
    options = schedule_env_options(env_cfg)  # the env yaml's other keys, env.<key> overrides
    meta = collect(
        out,
        str(cfg.policy),
        env_cfg["physics"],
        episodes,
        p=float(cfg.p),
        sample=bool(cfg.sample),
        num_envs=int(cfg.num_envs),
        seed=int(cfg.seed),
        env_options=options,
        resume=bool(cfg.resume),
        progress=bool(cfg.progress),
        info={"split": cfg.split, "size": cfg.size},
    )
    print(
        f"collected {meta['trajectories']} trajectories, {meta['steps']} steps "
        f"({meta['uniform_steps']} uniform, {meta['safety_stops']} safety stops) "
        f"in {meta['physics']['name']} to {out}"
    )
    return meta
