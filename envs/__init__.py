"""The dressing simulation, installed as ``fcvp_rl.envs``.

The batched XPBD cloth solver (:mod:`fcvp_rl.envs.cloth`; torch, C++ on the CPU), procedural
bodies (:mod:`~fcvp_rl.envs.bodies`) and garments (:mod:`~fcvp_rl.envs.garments`),
the point cloud sensor (:mod:`~fcvp_rl.envs.pointcloud`), the task: rules, metrics and
reward (:mod:`~fcvp_rl.envs.task`), the key groups (:mod:`~fcvp_rl.envs.keys`), the
option dataclasses (:mod:`~fcvp_rl.envs.config`), the batched TorchRL env
(:class:`~fcvp_rl.envs.dressing.DressingEnv`, built from :mod:`~fcvp_rl.envs.slots`,
:mod:`~fcvp_rl.envs.scene_batch` and :mod:`~fcvp_rl.envs.settled`), the env registry
(:func:`make_env`, :func:`register_env`), the gymnasium id
``fcvp_rl/Dressing-v0`` and a scripted privileged controller. See docs/architecture.md.
"""

import gymnasium

from .config import (
    ClothConfig,
    Episode,
    PhysicsConfig,
    ScenarioConfig,
    SensorConfig,
    TaskConfig,
    load_env_config,
)
from .dressing import DressingEnv
from .gym_env import GYM_ID, DressingGymEnv
from .keys import METRIC_KEYS, POLICY_KEYS, PRIVILEGED_KEYS
from .registry import list_envs, make_env, make_env_from_config, register_env
from .scripted import ScriptedController

register_env("Dressing-v0")(DressingEnv)

if GYM_ID not in gymnasium.registry:
    gymnasium.register(id=GYM_ID, entry_point="fcvp_rl.envs.gym_env:DressingGymEnv")

__all__ = [
    "METRIC_KEYS",
    "POLICY_KEYS",
    "PRIVILEGED_KEYS",
    "ClothConfig",
    "DressingEnv",
    "Episode",
    "ScenarioConfig",
    "SensorConfig",
    "TaskConfig",
    "DressingGymEnv",
    "PhysicsConfig",
    "ScriptedController",
    "list_envs",
    "load_env_config",
    "make_env",
    "make_env_from_config",
    "register_env",
]
