"""The compared methods, installed as ``fcvp_rl.baselines``.

One file per method, each a ``@register_method`` entry that says how the method is
trained (and, if it trains something of its own, its ``train`` hook) and how it acts
(:mod:`fcvp_rl.baselines.registry`); :mod:`fcvp_rl.baselines.sim_b_heads` holds the
trainer the three sim-B RL heads share. Every module of this
package is imported here, so a new file registers its method with no other edit; a
method outside the package comes in through :func:`load_plugins` (the ``plugins=``
option of ``fcvp-rl eval`` and ``fcvp-rl figure``). See docs/architecture.md.

Examples:
    >>> from fcvp_rl.baselines import list_methods, make_method
    >>> list_methods()  # doctest: +NORMALIZE_WHITESPACE
    ['fcvp', 'fcvp_oracle', 'force_only', 'force_residual', 'multimodal',
     'multimodal_safe_rl', 'vision_only', 'vision_random']
    >>> make_method("fcvp", num_candidates=256).training.sim_b_trajectories
    225
"""

import importlib
import pkgutil

from fcvp_rl.baselines.registry import (
    METHODS,
    PART_OPTIONS,
    Method,
    Training,
    budget,
    get_method,
    list_methods,
    load_plugins,
    make_method,
    register_method,
    unregister_method,
)

# each module registers its method on import
for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_module}")

__all__ = [
    "METHODS",
    "PART_OPTIONS",
    "Method",
    "Training",
    "budget",
    "get_method",
    "list_methods",
    "load_plugins",
    "make_method",
    "register_method",
    "unregister_method",
]
