"""The env configs (``configs/env/``): every command takes env options one way
(``env.<key>=``, ``+env.<key>=``) and builds its env from them."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_module
from omegaconf import DictConfig, OmegaConf

from fcvp_rl.rollout import schedule_env_options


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
