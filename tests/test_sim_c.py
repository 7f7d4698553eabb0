"""Sim C, the third domain: loadable, the same env as sim B but for its physics, each
physics parameter as far from sim B's as sim B's is from sim A's, and it steps."""

from __future__ import annotations

import math

import torch

from fcvp_rl.envs import ScriptedController, load_env_config, make_env_from_config
from fcvp_rl.envs.config import PhysicsConfig

SCALED = ("stiffness_scale", "density_scale", "damping", "grip_stiffness")
SHIFTED = ("friction_static", "friction_dynamic")


def test_sim_c_differs_from_sim_b_only_in_physics():
    b, c = load_env_config("sim_b"), load_env_config("sim_c")
    assert {k: v for k, v in b.items() if k != "physics"} == {
        k: v for k, v in c.items() if k != "physics"
    }
    a, b, c = (PhysicsConfig.from_name(n) for n in ("sim_a", "sim_b", "sim_c"))
    for key in SCALED:  # the same factor, either way
        step_ab = abs(math.log(getattr(b, key) / getattr(a, key)))
        step_bc = abs(math.log(getattr(c, key) / getattr(b, key)))
        assert step_bc == step_ab or math.isclose(step_bc, step_ab, rel_tol=1e-9), key
        assert getattr(c, key) != getattr(b, key) or step_ab == 0, key
    for key in SHIFTED:
        step_ab = getattr(b, key) - getattr(a, key)
        assert math.isclose(abs(getattr(c, key) - getattr(b, key)), abs(step_ab)), key
    assert c.grip_damping == b.grip_damping and c.tether_slack == b.tether_slack


def test_sim_c_dresses_a_few_steps():
    env = make_env_from_config(load_env_config("sim_c"), num_envs=2, settle_steps=2,
                               garments=("gown",), horizon=4, seed=0)  # fmt: skip
    td = env.rollout(4, ScriptedController.for_env(env))
    assert env.physics.name == "sim_c"
    assert torch.isfinite(td["next", "arm_force"]).all()
