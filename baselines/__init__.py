"""The compared methods, installed as ``fcvp_rl.baselines``.

One file per method, each a ``@register_method`` entry that says how the method is
trained and how it acts (:mod:`fcvp_rl.baselines.registry`): ``vision_only``
(:mod:`~fcvp_rl.baselines.vision_only`), ``vision_random``
(:mod:`~fcvp_rl.baselines.vision_random`), ``fcvp`` (:mod:`~fcvp_rl.baselines.fcvp`) and
``force_only`` (:mod:`~fcvp_rl.baselines.force_only`); ``multimodal``, ``force_residual``
and ``multimodal_safe_rl`` are to come. See DESIGN.md, section 6.

Examples:
    >>> from fcvp_rl.baselines import list_methods, make_method
    >>> list_methods()
    ['fcvp', 'force_only', 'vision_only', 'vision_random']
    >>> make_method("fcvp", num_candidates=256).training.sim_b_trajectories
    225
"""

# each module registers its method on import
from fcvp_rl.baselines import fcvp, force_only, vision_only, vision_random  # noqa: F401, I001
from fcvp_rl.baselines.registry import (
    METHODS,
    Method,
    Training,
    get_method,
    list_methods,
    make_method,
    register_method,
    unregister_method,
)

__all__ = [
    "METHODS",
    "Method",
    "Training",
    "get_method",
    "list_methods",
    "make_method",
    "register_method",
    "unregister_method",
]
