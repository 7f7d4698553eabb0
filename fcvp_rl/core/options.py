"""A built-in method's options, read from the one place they are declared: its packaged
``configs/method/<name>.yaml`` (package ``fcvp_rl.configs``).

A method's dataclass fields (:mod:`fcvp_rl.baselines`) carry no defaults, and the
defaults of the transforms and planners they build (FCVP's filter, Force Only's
candidates) are read from here, so a value is written once, in the yaml, beside its
comment. The yaml is read as a file, not imported: ``core`` stays below every other layer.

Examples:
    >>> options = method_options("vision_random", seed=7)
    >>> options["uniform_prob"], options["seed"]
    (0.1, 7)
    >>> "name" in options or "budgets" in method_options("force_residual")
    False
    >>> method_options("no_such_method")
    Traceback (most recent call last):
    ...
    FileNotFoundError: no packaged configs/method/no_such_method.yaml (fcvp_rl.configs)
"""

from __future__ import annotations

import importlib.resources
from typing import TYPE_CHECKING, Any

from omegaconf import OmegaConf

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

NOT_OPTIONS = ("name", "budgets")
"""Keys of a method's yaml that are no options: its registered name and its training
budgets (the trainer's ``training_keys`` are the method class's to drop)."""


def method_yaml(name: str) -> str:
    """Where method ``name``'s packaged yaml lives, for messages:
    ``configs/method/<name>.yaml``."""
    return f"configs/method/{name}.yaml"


def _packaged(name: str) -> Traversable:
    return importlib.resources.files("fcvp_rl.configs").joinpath("method", f"{name}.yaml")


def has_method_yaml(name: str) -> bool:
    """Whether the package ships ``configs/method/<name>.yaml`` (the built-in methods do,
    a plugin's need not)."""
    return _packaged(name).is_file()


def method_options(name: str, seed: int = 0) -> dict[str, Any]:
    """The options of method ``name``, as its packaged yaml gives them.

    Args:
        name: the method's registered name (its yaml's file name).
        seed: what ``${seed}`` (the run's seed) resolves to.

    Returns:
        The yaml's keys less :data:`NOT_OPTIONS`, as plain data: the acting options and
        any key only the method's trainer reads.

    Raises:
        FileNotFoundError: when the package ships no yaml of that name.
    """
    if not has_method_yaml(name):
        raise FileNotFoundError(f"no packaged {method_yaml(name)} (fcvp_rl.configs)")
    method = OmegaConf.create(_packaged(name).read_text())
    for key in NOT_OPTIONS:  # dropped before resolving: the budgets are not needed here
        method.pop(key, None)
    # the yaml is composed under the run's config, whose `seed` its `${seed}` reads
    cfg = OmegaConf.merge({"seed": int(seed)}, {"method": method})
    return OmegaConf.to_container(cfg.method, resolve=True)


__all__ = ["NOT_OPTIONS", "has_method_yaml", "method_options", "method_yaml"]
