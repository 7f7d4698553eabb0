"""fcvp-rl: Force-Constrained Visual Policy (Sun et al., RA-L 2024) on TorchRL.

A point-cloud SAC policy trained in one simulator, a force dynamics model learned
in a second one, and a random-shooting action filter that keeps the predicted
force under a threshold, on a batched XPBD cloth solver inside SAPIEN scenes.

Layers, lowest first (``docs/architecture.md``; each imports only those below it):
:mod:`fcvp_rl.core` (regions, the paper's numbers, metrics, intervals, checkpoints),
:mod:`fcvp_rl.reporting` (JSON to markdown and PNG, no torch), :mod:`fcvp_rl.envs` (the
dressing simulation), :mod:`fcvp_rl.data` and :mod:`fcvp_rl.models` (PointNet++ policies,
heads, the force model), :mod:`fcvp_rl.algos` and :mod:`fcvp_rl.transforms` (learning
algorithms, the FCVP action filter), :mod:`fcvp_rl.baselines` (the compared methods),
:mod:`fcvp_rl.engine` (evaluation and collection on schedules), :mod:`fcvp_rl.training`
(the trainers), :mod:`fcvp_rl.pipeline` (the figure's rows, stages and cache) and
:mod:`fcvp_rl.apps` (one per subcommand of :mod:`fcvp_rl.cli`, the ``fcvp-rl`` command).

``FCVPTransform`` and ``ForceDynamicsModel`` are imported on first use, so
``import fcvp_rl`` (and ``fcvp-rl --help``) stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "FCVPTransform": "fcvp_rl.transforms",
    "ForceDynamicsModel": "fcvp_rl.models.force_model",
}
"""Public name -> the module that defines it, imported when the name is first read."""

__all__ = ["FCVPTransform", "ForceDynamicsModel", "__version__"]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value  # later reads skip this hook
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
