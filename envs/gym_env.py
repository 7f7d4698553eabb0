"""``fcvp_rl/Dressing-v0``: one dressing env behind the gymnasium API."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDict

from .dressing import DressingEnv
from .keys import METRIC_KEYS, POLICY_KEYS, PRIVILEGED_KEYS

GYM_ID = "fcvp_rl/Dressing-v0"


class DressingGymEnv(gym.Env):
    """A single :class:`~fcvp_rl.envs.dressing.DressingEnv` as a ``gymnasium.Env``.

    The observation is the policy group (what a real robot senses), a ``Dict`` space of
    numpy arrays; ``info`` holds the metric and privileged groups (``dressed_ratio``,
    ``force``, ``success``, ``arm_polyline``, ...) as numpy arrays, so
    ``RecordEpisodeStatistics``-style wrappers and scripted teachers find them there.
    Every reset samples a body and a garment (or walks the ``episodes`` schedule).

    Args:
        **kwargs: :class:`~fcvp_rl.envs.dressing.DressingEnv` keywords (``num_envs`` is 1).

    Examples:
        >>> import gymnasium
        >>> import fcvp_rl.envs  # registers the id
        >>> env = gymnasium.make("fcvp_rl/Dressing-v0", settle_steps=2)
        >>> obs, info = env.reset(seed=0)
        >>> obs["pointcloud"].shape, info["dressed_ratio"].shape
        ((385, 3), (1,))
    """

    metadata = {"render_modes": [], "render_fps": 10}

    def __init__(self, **kwargs: Any) -> None:
        if kwargs.pop("num_envs", 1) != 1:
            raise ValueError("the gymnasium env is single; use make_env(...) for batches")
        self.env = DressingEnv(num_envs=1, **kwargs)
        spec = self.env.observation_spec
        space = {}
        for key in POLICY_KEYS:
            shape = tuple(spec[key].shape[1:])
            if spec[key].dtype == torch.bool:
                space[key] = gym.spaces.MultiBinary(shape)
            else:
                space[key] = gym.spaces.Box(-np.inf, np.inf, shape, np.float32)
        self.observation_space = gym.spaces.Dict(space)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (6,), np.float32)

    @staticmethod
    def _split(td: TensorDict) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        def arrays(keys):
            return {k: td[k][0].cpu().numpy().copy() for k in keys}

        return arrays(POLICY_KEYS), arrays((*METRIC_KEYS, *PRIVILEGED_KEYS))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(seed)
        return self._split(self.env.reset())

    def step(self, action):
        action = torch.as_tensor(np.asarray(action, dtype=np.float32)).reshape(1, -1)
        td = self.env.step(TensorDict({"action": action}, batch_size=[1]))["next"]
        obs, info = self._split(td)
        return (
            obs,
            float(td["reward"][0]),
            bool(td["terminated"][0]),
            bool(td["truncated"][0]),
            info,
        )
