"""Every docstring example in the installed package runs and shows what it says.

Run through the installed modules (``fcvp_rl.envs.*``), not ``pytest
--doctest-modules``, which would import ``envs/`` as a top-level package.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

PACKAGES = (
    "fcvp_rl",
    "fcvp_rl.core",
    "fcvp_rl.models",
    "fcvp_rl.models.nets",
    "fcvp_rl.transforms",
    "fcvp_rl.envs",
    "fcvp_rl.envs.cloth",
    "fcvp_rl.algos",
    "fcvp_rl.baselines",
)


def _modules() -> list[str]:
    # each package's own folder: the editable install maps subpackages to other folders
    names = set(PACKAGES)
    for pkg in PACKAGES:
        path = importlib.import_module(pkg).__path__
        names |= {f"{pkg}.{m.name}" for m in pkgutil.iter_modules(path) if not m.ispkg}
    return sorted(n for n in names if not n.endswith("__main__"))


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples_run(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
