"""The compared methods, installed as ``fcvp_rl.baselines``.

It will hold one file per method (``fcvp``, ``vision_only``, ``vision_random``,
``force_only``, ``multimodal``, ``force_residual``, ``multimodal_safe_rl``),
each a ``@register_method`` entry that says how the method is trained and how
it acts, and the registry itself (``register_method``, ``list_methods``). See
DESIGN.md, section 6.
"""
