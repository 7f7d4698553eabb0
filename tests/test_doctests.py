"""Every docstring example in the installed package runs and shows what it says.

Run through the installed modules (``fcvp_rl.envs.*``), not ``pytest
--doctest-modules``, which would import ``envs/`` as a top-level package.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

ROOTS = ("fcvp_rl", "fcvp_rl.envs", "fcvp_rl.algos", "fcvp_rl.baselines")
"""The installed package's roots: ``fcvp_rl`` and the folders pyproject.toml maps into it."""


def _modules() -> list[str]:
    """Every module under the roots, sub-packages found by walking (a new one is included)."""
    names = set(ROOTS)
    for root in ROOTS:
        path = importlib.import_module(root).__path__
        names |= {m.name for m in pkgutil.walk_packages(path, prefix=f"{root}.")}
    return sorted(n for n in names if not n.endswith("__main__"))


def test_the_walk_finds_every_layer() -> None:
    found = {n.split(".")[1] for n in _modules() if n.count(".") >= 1}
    assert found >= {"apps", "core", "data", "engine", "models", "pipeline", "reporting",
                     "training", "transforms", "envs", "algos", "baselines"}  # fmt: skip


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples_run(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
