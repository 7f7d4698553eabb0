"""``fcvp-rl render`` (``configs/render.yaml``): simulates a cloth scene (``source=sleeve``)
or a dressing episode (``source=env``) and writes a GIF and the per-step forces
(:mod:`fcvp_rl.engine.render`)."""

from __future__ import annotations

import csv
import logging
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from fcvp_rl.engine.render import render_gif, simulate, simulate_env

log = logging.getLogger(__name__)


def run(cfg: DictConfig) -> Path:
    """Simulates and renders; returns the GIF's path."""
    if cfg.source not in ("env", "sleeve"):
        raise ValueError(f"source must be 'env' or 'sleeve', got {cfg.source!r}")
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    rec = simulate_env(cfg) if cfg.source == "env" else simulate(cfg)
    with open(out_dir / "forces.csv", "w", newline="") as f:
        writer = csv.writer(f)
        names = list(rec.forces) + list(rec.extra)
        writer.writerow(["step", "time_s", *names])
        series = [*rec.forces.values(), *rec.extra.values()]
        for i in range(len(rec.frames)):
            values = [f"{s[i]:.4f}" for s in series]
            writer.writerow([i, round(rec.dt * (i + 1), 3), *values])
    gif = out_dir / cfg.output
    render_gif(rec, gif, cfg.fps)
    peaks = ", ".join(f"{k} {max(v):.2f} N" for k, v in rec.forces.items())
    log.info("peak force: %s", peaks)
    print(f"wrote {gif}")
    return gif
