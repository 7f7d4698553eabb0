"""One way to run a fixed schedule: its env options, its env and its rollout loop.

:func:`schedule_env_options` reads the env options of a ``configs/env`` mapping (every
key but the physics, overrides included); :func:`validation_options` adds a trainer's
validation rule; :func:`schedule_env` builds the :class:`~fcvp_rl.envs.DressingEnv` that
walks a schedule; :func:`step_slots` resets an env and steps it until the episodes of its
active slots are done. ``fcvp-rl eval`` (:func:`fcvp_rl.engine.evaluate.evaluate`, which every
trainer's validation and ``fcvp-rl figure`` call), ``fcvp-rl collect`` and
``fcvp-rl render`` run through them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import step_mdp

from fcvp_rl.envs import DressingEnv, Episode, make_env

DEFAULT_ENV = "Dressing-v0"
"""The registered env a schedule runs in when its options name none (``configs/env``'s
``id``)."""

Policy = Callable[[TensorDictBase], TensorDictBase]
"""What acts in an env: reads a TensorDict of observations and writes ``"action"``."""

SCHEDULE_OPTIONS = frozenset(
    {"num_envs", "physics", "seed", "episodes", "garments", "regions", "body_indices",
     "elastic_scales"}
)  # fmt: skip
"""Env keywords a run on a schedule sets itself (from its arguments and the schedule)."""


def schedule_env_options(env_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The env options of a ``configs/env`` mapping for a run on a fixed schedule: every
    key but ``physics`` and :data:`SCHEDULE_OPTIONS` (the registered env's ``id``,
    ``tau``, ``horizon``, ``history``, ``env.<key>`` overrides, ...), for
    :func:`schedule_env`.

    Examples:
        >>> schedule_env_options({"id": "Dressing-v0", "physics": {}, "num_envs": 1, "tau": 5.5})
        {'id': 'Dressing-v0', 'tau': 5.5}
    """
    return {k: v for k, v in env_cfg.items() if k not in {"physics"} | SCHEDULE_OPTIONS}


def validation_options(env_cfg: Mapping[str, Any], horizon: int, **extra: Any) -> dict[str, Any]:
    """The env options of a trainer's validation: every option of the stage's env config
    (:func:`schedule_env_options`: ``tau``, ``history``, ``safety_limit``, overrides),
    the validation's ``horizon``, and the training episode rule (the safety stop ends an
    episode: ``stop_at_limit=True``); ``extra`` on top.

    Examples:
        >>> validation_options({"physics": {}, "tau": 5.5, "history": 3}, 150)
        {'tau': 5.5, 'history': 3, 'horizon': 150, 'stop_at_limit': True}
    """
    return {**schedule_env_options(env_cfg), "horizon": int(horizon), "stop_at_limit": True,
            **extra}  # fmt: skip


def checked_schedule(
    episodes: Sequence[Episode | Sequence], env_options: Mapping[str, Any] | None, caller: str
) -> tuple[list[Episode], dict[str, Any]]:
    """The schedule as :class:`~fcvp_rl.envs.Episode` entries and a copy of ``env_options``.

    Raises:
        ValueError: for an empty schedule, or ``env_options`` setting what ``caller``
            sets itself (:data:`SCHEDULE_OPTIONS`).
    """
    episodes = [Episode.parse(e) for e in episodes]
    if not episodes:
        raise ValueError("the schedule has no episodes")
    options = dict(env_options or {})
    clash = sorted(SCHEDULE_OPTIONS & set(options))
    if clash:
        raise ValueError(f"env_options may not set {clash}: {caller} sets them itself")
    return episodes, options


def schedule_env(
    physics: str | Mapping,
    episodes: Sequence[Episode],
    num_envs: int,
    seed: int,
    options: Mapping[str, Any],
) -> DressingEnv:
    """The env that runs ``episodes`` in order, ``num_envs`` slots at a time.

    Args:
        physics: a physics set (``"sim_a"``, ``"sim_b"``) or its mapping.
        episodes: the schedule the env walks slot by slot.
        num_envs: slots stepped together.
        seed: the env's seed (point-cloud noise).
        options: the other env keywords (:func:`schedule_env_options`), not
            :data:`SCHEDULE_OPTIONS`; ``id`` names the registered env to build
            (:func:`fcvp_rl.envs.make_env`; default :data:`DEFAULT_ENV`), so evaluation
            builds what training builds for that id.
    """
    options = dict(options)
    return make_env(
        options.pop("id", DEFAULT_ENV),
        num_envs=num_envs,
        physics=physics,
        episodes=episodes,
        # sampling fields, unused with a schedule: only the schedule's garments are padded
        garments=tuple(dict.fromkeys(e.garment for e in episodes)),
        regions=tuple(dict.fromkeys(e.region for e in episodes)),
        seed=seed,
        **options,
    )


def step_slots(
    env: EnvBase, act: Policy, horizon: int, slots: int | None = None
) -> Iterator[tuple[TensorDictBase, torch.Tensor]]:
    """Resets every slot of ``env`` and steps until the active slots' episodes are done.

    Each step, ``act`` writes ``"action"`` (and whatever else the env or the caller reads)
    into the TensorDict; a slot that is not active holds still (zero action); then the env
    steps. A slot drops out once its episode is done, and the loop ends when none is left
    or after ``horizon`` steps.

    Args:
        env: a batched env (``batch_size == (B,)``).
        act: ``TensorDict -> TensorDict`` writing ``"action"``; the TensorDict it returns
            is the one stepped.
        horizon: steps at most.
        slots: the first ``slots`` slots are active (the rest lie past a schedule's end);
            ``None``: all of them.

    Yields:
        ``(td, active)`` after every step: ``td`` holds the step's ``"next"``, ``active``
        ``(B,)`` the slots that acted in it.
    """
    B = env.batch_size[0]
    td = env.reset()
    active = torch.arange(B, device=env.device) < (B if slots is None else slots)
    for _ in range(horizon):
        td = act(td)
        td["action"] = torch.where(active.unsqueeze(-1), td["action"], 0.0)
        td = env.step(td)
        yield td, active
        active = active & ~td["next", "done"].reshape(B)
        if not active.any():
            return
        td = step_mdp(td)


__all__ = [
    "DEFAULT_ENV",
    "SCHEDULE_OPTIONS",
    "Policy",
    "checked_schedule",
    "schedule_env",
    "schedule_env_options",
    "step_slots",
    "validation_options",
]
