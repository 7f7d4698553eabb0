"""The force threshold ``tau`` from collected sim-B data.

The rule, after the paper (which took its 5.4 N from successful, safe trials on people): a
percentile (the 90th) of the per-step force ``f_t`` in the trajectories that never passed the safety
limit, on training bodies. :func:`calibrate_tau` computes it from a
:func:`fcvp_rl.data.dataset.load_dataset` folder; ``fcvp-rl calibrate-tau``
(:mod:`fcvp_rl.apps.calibrate`) prints the percentiles and writes them, with the data's provenance,
to ``tau.json`` in hydra's run folder. """

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from fcvp_rl.data.dataset import DatasetError, load_dataset
from fcvp_rl.engine.splits import TRAIN_BODIES

PERCENTILES = (50, 75, 90, 95)
"""The percentiles reported beside the rule's."""


def calibrate_tau(data_dir: str | Path, percentile: float = 90.0) -> dict[str, Any]:
    """``tau`` by the rule, and the percentiles of ``f_t`` it is read from.

    Args:
        data_dir: a collected dataset folder (``fcvp-rl collect``).
        percentile: the rule's percentile of per-step force.

    Returns:
        ``tau`` (N, the rule's percentile), ``percentiles`` (:data:`PERCENTILES` and the
        rule's, N), ``trajectories``, ``without_stop`` (those used), ``steps`` (their
        steps), ``percentile`` and the data's ``policy``, ``physics``, ``split``,
        ``size`` and ``commits``.

    Raises:
        DatasetError: a folder that is not a dataset, one with held-out bodies, or one
            where every trajectory stopped.
    """
    td, meta = load_dataset(data_dir)
    bodies = set(td["body"].unique().tolist())
    if not bodies <= set(TRAIN_BODIES):
        raise DatasetError(f"{data_dir} has held-out bodies {sorted(bodies - set(TRAIN_BODIES))}:"
                           " tau is tuned on training bodies")  # fmt: skip
    episode = td["episode"].reshape(-1)
    stops = td["next", "safety_stop"].reshape(-1)
    ids = episode.unique()
    stopped = ids[torch.isin(ids, episode[stops])]
    keep = ~torch.isin(episode, stopped)
    if not keep.any():
        raise DatasetError(f"every trajectory of {data_dir} passed the safety limit")
    force = td["next", "force"].reshape(-1)[keep].double()
    levels = sorted({*PERCENTILES, percentile})
    values = torch.quantile(force, torch.tensor(levels, dtype=torch.double) / 100).tolist()
    table = {f"p{q:g}": round(v, 4) for q, v in zip(levels, values, strict=True)}
    return {
        "tau": table[f"p{percentile:g}"],
        "percentile": percentile,
        "percentiles": table,
        "trajectories": len(ids),
        "without_stop": len(ids) - len(stopped),
        "steps": int(keep.sum()),
        **{k: meta.get(k) for k in ("policy", "physics", "split", "size", "commits")},
    }




__all__ = ["PERCENTILES", "calibrate_tau"]
