"""The built-in policies evaluation and collection know by name (``scripted``, ``random``)
and the policy a checkpoint path names."""

from __future__ import annotations

import os
from pathlib import Path

import torch
from tensordict import TensorDictBase

from fcvp_rl.core.rng import uniform_actions
from fcvp_rl.engine.rollout import Policy
from fcvp_rl.envs import DressingEnv, ScriptedController
from fcvp_rl.envs.keys import ACTION_DIM
from fcvp_rl.models.policies import load_policy

BUILTIN_POLICIES = ("scripted", "random")
"""Policy names :func:`make_policy` knows; anything else is a checkpoint path."""



class RandomPolicy:
    """Uniform random actions in ``[-1, 1]^6`` from a seeded generator.

    Args:
        seed: seed of its own ``torch.Generator`` (the global RNG is left alone).
        action_dim: action size.

    Examples:
        >>> from tensordict import TensorDict
        >>> td = RandomPolicy(seed=0)(TensorDict(batch_size=[2]))
        >>> td["action"].shape, bool(td["action"].abs().max() <= 1)
        (torch.Size([2, 6]), True)
    """

    def __init__(self, seed: int = 0, action_dim: int = ACTION_DIM) -> None:
        self.generator = torch.Generator().manual_seed(seed)
        self.action_dim = action_dim

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        action = uniform_actions((*td.batch_size, self.action_dim), self.generator)
        td["action"] = action if td.device is None else action.to(td.device)
        return td



def check_policy_spec(spec: str) -> None:
    """Checks that ``spec`` names a built-in policy or an existing checkpoint file.

    Args:
        spec: ``"scripted"``, ``"random"`` or a checkpoint path.

    Raises:
        FileNotFoundError: for a path (it has a folder or a suffix) that does not exist.
        ValueError: for any other unknown name.

    Examples:
        >>> check_policy_spec("scripted")
        >>> check_policy_spec("scrpited")
        Traceback (most recent call last):
        ...
        ValueError: unknown policy 'scrpited': use one of ['scripted', 'random'] or ...
    """
    if spec in BUILTIN_POLICIES or Path(spec).is_file():
        return
    if os.sep in spec or "/" in spec or Path(spec).suffix:
        raise FileNotFoundError(f"policy checkpoint {spec!r} not found (no such file)")
    raise ValueError(
        f"unknown policy {spec!r}: use one of {list(BUILTIN_POLICIES)} or a checkpoint path"
    )



def make_policy(spec: str, env: DressingEnv, seed: int = 0) -> Policy:
    """A policy for ``env`` from its name or a checkpoint path.

    Args:
        spec: ``"scripted"`` (the privileged :class:`~fcvp_rl.envs.ScriptedController`,
            scaled to ``env``), ``"random"`` (:class:`RandomPolicy`), or a checkpoint
            file loaded by ``fcvp_rl.models.policies.load_policy`` (a ``TensorDictModule``
            reading only the env's policy keys).
        env: the env it acts in.
        seed: seed of the random policy.

    Returns:
        A callable ``TensorDict -> TensorDict`` that writes ``"action"``.

    Raises:
        FileNotFoundError: for a checkpoint path that does not exist.
        ValueError: for an unknown name.
    """
    check_policy_spec(spec)
    if spec == "scripted":
        return ScriptedController.for_env(env)
    if spec == "random":
        return RandomPolicy(seed)
    return load_policy(spec, device=str(env.device))


__all__ = ["BUILTIN_POLICIES", "RandomPolicy", "check_policy_spec", "make_policy"]
