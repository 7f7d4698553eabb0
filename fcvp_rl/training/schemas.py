"""Typed configs of the learning algorithms: hydra structured configs.

:data:`SCHEMAS` are the budget dataclasses that trainers read from a method's
``budgets.<scale>`` block (and the force model's): each is registered in hydra's
``ConfigStore`` (group ``schema``: a config's defaults list can place one, e.g.
``- /schema/sac@sac``), and :func:`structured` checks a block against it the way hydra
checks a structured config: an unknown key or a value of the wrong type is an error
naming it, before any work starts.

The model configs (``PolicyConfig``, ``HeadConfig``, ``ForceModelConfig``) and the env's
config groups keep :func:`fcvp_rl.envs.config.as_dataclass`: they are frozen dataclasses
with tuple fields, which ``OmegaConf.to_object`` returns as lists (then unhashable).

Examples:
    >>> from fcvp_rl.algos.sac import SACConfig
    >>> structured(SACConfig, {"total_frames": 20}, "sac").total_frames
    20
    >>> structured(SACConfig, {"lr_actr": 1e-4}, "sac")
    Traceback (most recent call last):
    ...
    ValueError: unknown sac key(s) ['lr_actr']; known: ...
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any, TypeVar

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

from fcvp_rl.algos.dagger import DAggerConfig
from fcvp_rl.algos.force_regression import ForceTrainConfig
from fcvp_rl.algos.sac import SACConfig

SCHEMAS = {"sac": SACConfig, "dagger": DAggerConfig, "force_regression": ForceTrainConfig}
"""Schema name (in hydra's ConfigStore, group ``schema``) -> the dataclass."""

for _name, _cls in SCHEMAS.items():
    ConfigStore.instance().store(group="schema", name=_name, node=_cls)

T = TypeVar("T")


def structured(cls: type[T], values: Mapping[str, Any], what: str) -> T:
    """``values`` as a ``cls``, checked as hydra checks a structured config.

    Args:
        cls: a dataclass of :data:`SCHEMAS` (any dataclass without tuple fields works).
        values: its fields, plain data (a budget block resolved by ``OmegaConf``).
        what: the block's name in error messages.

    Raises:
        ValueError: an unknown key (listing the known ones) or a value of the wrong type.
    """
    known = sorted(f.name for f in fields(cls))
    unknown = sorted(set(values) - set(known))
    if unknown:  # checked here too, to list them all at once and the known ones
        raise ValueError(f"unknown {what} key(s) {unknown}; known: {known}")
    try:
        return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(cls), dict(values)))
    except (ConfigKeyError, ValidationError) as err:
        raise ValueError(f"{what}.{err.key}: {str(err).splitlines()[0]}") from err


__all__ = ["SCHEMAS", "structured"]
