"""The env registry (ManiSkill style): ``@register_env`` and ``make_env``."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from torchrl.envs import EnvBase

_REGISTRY: dict[str, tuple[Callable[..., EnvBase], dict[str, Any]]] = {}


def register_env(name: str, **defaults: Any) -> Callable:
    """Registers an env class or factory under ``name``, with default keywords.

    Args:
        name: the id users pass to :func:`make_env`, e.g. ``"Dressing-v0"``.
        **defaults: keywords applied before the caller's.

    Examples:
        >>> from fcvp_rl.envs import DressingEnv
        >>> @register_env("DressingGown-v0", garments=("gown",))
        ... def gown_env(**kw):
        ...     return DressingEnv(**kw)
        >>> "DressingGown-v0" in list_envs()
        True
    """

    def decorator(factory: Callable[..., EnvBase]) -> Callable[..., EnvBase]:
        if name in _REGISTRY and _REGISTRY[name][0] is not factory:
            raise ValueError(f"env {name!r} is already registered")
        _REGISTRY[name] = (factory, defaults)
        return factory

    return decorator


def make_env(name: str, **kwargs: Any) -> EnvBase:
    """Builds a registered env.

    Args:
        name: a registered id (see :func:`list_envs`).
        **kwargs: keywords of the env, over the registered defaults.

    Raises:
        ValueError: for an unknown id, listing the known ones.

    Examples:
        >>> env = make_env("Dressing-v0", num_envs=2, physics="sim_a", seed=0, settle_steps=2)
        >>> env.batch_size
        torch.Size([2])
    """
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; registered: {list_envs()}")
    factory, defaults = _REGISTRY[name]
    return factory(**{**defaults, **kwargs})


def list_envs() -> list[str]:
    """The registered env ids, sorted."""
    return sorted(_REGISTRY)


def make_env_from_config(config: Mapping[str, Any], **overrides: Any) -> EnvBase:
    """Builds an env from a config of ``configs/env/`` (its ``id`` and keywords).

    Args:
        config: a mapping with ``id`` (a registered env) and the env's keywords, such
            as :func:`~fcvp_rl.envs.dressing.load_env_config` or hydra's ``cfg.env``
            (convert with ``OmegaConf.to_container`` first).
        **overrides: keywords over the config's.

    Examples:
        >>> from fcvp_rl.envs import load_env_config
        >>> env = make_env_from_config(load_env_config("sim_b"), settle_steps=2)
        >>> env.physics.name
        'sim_b'
    """
    options = dict(config)
    if "id" not in options:
        raise ValueError("an env config needs an 'id', e.g. id: Dressing-v0")
    name = options.pop("id")
    return make_env(name, **{**options, **overrides})
