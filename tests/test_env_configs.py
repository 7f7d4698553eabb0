"""The env configs (``configs/env/``): sim A and sim B share every line but their physics
(``_common.yaml``), ``load_env_config`` reads them as hydra composes them, and every command
takes env options one way (``env.<key>=``, ``+env.<key>=``)."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_module
from omegaconf import DictConfig, OmegaConf

from fcvp_rl.engine.rollout import schedule_env_options
from fcvp_rl.envs import PhysicsConfig, load_env_config

SETS = ("sim_a", "sim_b")


def _compose(command: str, *overrides: str) -> DictConfig:
    with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
        return compose(command, overrides=list(overrides))


@pytest.mark.parametrize("command", ["eval", "collect", "render", "train", "figure"])
def test_every_command_takes_env_options_as_env_keys(command: str) -> None:
    cfg = _compose(command, "env=sim_b", "env.tau=2.0", "+env.substeps=20")
    assert "options" not in cfg
    options = schedule_env_options(OmegaConf.to_container(cfg.env, resolve=True))
    assert options["tau"] == 2.0 and options["substeps"] == 20
    assert options["history"] == 5 and cfg.env.physics.name == "sim_b"


def test_sim_a_and_sim_b_differ_only_in_physics() -> None:
    a, b = (load_env_config(name) for name in SETS)
    assert a.pop("physics") != b.pop("physics")
    assert a == b and a["tau"] == 5.5 and a["history"] == 5


@pytest.mark.parametrize("name", SETS)
def test_load_env_config_reads_what_hydra_composes(name: str) -> None:
    composed = OmegaConf.to_container(_compose("eval", f"env={name}").env, resolve=True)
    loaded = load_env_config(name)
    assert list(loaded) == list(composed) and loaded == composed
    assert PhysicsConfig.from_name(name).name == name
    with pytest.raises(ValueError, match="unknown physics set '_common'"):
        load_env_config("_common")  # a shared part, not a set
