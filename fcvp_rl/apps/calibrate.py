"""``fcvp-rl calibrate-tau`` (``configs/calibrate_tau.yaml``): tau as a percentile of the
per-step force in collected sim-B data (:func:`~fcvp_rl.engine.calibrate.calibrate_tau`)."""

from __future__ import annotations

import json
from pathlib import Path

from hydra.core.hydra_config import HydraConfig

from fcvp_rl.core.checkpoint import git_commit
from fcvp_rl.engine.calibrate import calibrate_tau


def run(cfg) -> Path:
    """``fcvp-rl calibrate-tau data=<folder>``: prints the percentiles, writes ``tau.json``."""
    if cfg.data is None:
        raise ValueError("give the collected data: fcvp-rl calibrate-tau data=<folder>")
    result = calibrate_tau(cfg.data, float(cfg.percentile))
    result = {"command": f"fcvp-rl calibrate-tau data={cfg.data} percentile={cfg.percentile}",
              "commit": git_commit(), "data": str(cfg.data), **result}  # fmt: skip
    out = Path(HydraConfig.get().runtime.output_dir) / "tau.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    levels = ", ".join(f"{k} {v:.2f}" for k, v in result["percentiles"].items())
    print(f"per-step force in {result['without_stop']} of {result['trajectories']} trajectories "
          f"without a stop ({result['steps']} steps), N: {levels}")  # fmt: skip
    print(f"tau = p{result['percentile']:g} = {result['tau']:.2f} N; wrote {out}")
    return out
