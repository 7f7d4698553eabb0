"""``fcvp-rl curves runs=[...] out=<folder>`` (``configs/curves.yaml``): a head's learning
curves over its training seeds (:func:`~fcvp_rl.reporting.curves.write_curves`)."""

from __future__ import annotations

from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from fcvp_rl.reporting.curves import write_curves


def run(cfg: DictConfig) -> dict[str, Path]:
    """The ``fcvp-rl curves`` app (``configs/curves.yaml``)."""
    out = cfg.out or HydraConfig.get().runtime.output_dir
    paths = write_curves(list(cfg.runs), out, str(cfg.stage), cfg.get("title"))
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return paths
