"""``fcvp-rl methods``: the registered methods, how each trains and what it reuses."""

from __future__ import annotations

from fcvp_rl.baselines.registry import methods_table


def run(cfg) -> None:
    """``fcvp-rl methods``: prints :func:`methods_table`."""
    print(methods_table())
