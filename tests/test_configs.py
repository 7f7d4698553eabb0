"""The ``sac`` blocks of every trained method at every scale (``configs/scale/*.yaml``) map
onto :class:`~fcvp_rl.algos.sac.SACConfig` the way the trainers read them: composed by
hydra (``fcvp-rl train scale=... method=...``), ``cfg.scale[cfg.method.name]`` resolved to
plain data, the non-SACConfig keys popped and checked by ``as_dataclass``. A misspelt key
would otherwise fail only when its stage starts, hours into a cpu or paper run (or never,
for a stage that is off)."""

from __future__ import annotations

import functools

import pytest
from hydra import compose, initialize_config_module
from omegaconf import DictConfig, OmegaConf

from fcvp_rl.algos.sac import SACConfig
from fcvp_rl.envs.config import as_dataclass
from fcvp_rl.finetune import SETUPS

SCALES = ("smoke", "cpu", "paper")
METHODS = ("vision_only", *SETUPS)


def _compose(scale: str, method: str, *overrides: str) -> DictConfig:
    with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
        return compose("train", overrides=[f"scale={scale}", f"method={method}", *overrides])


@functools.cache
def _composed(scale: str, method: str) -> DictConfig:
    return _compose(scale, method)


def sac_configs(cfg: DictConfig) -> dict[str, SACConfig]:
    """Every ``sac`` block of ``cfg.method`` at ``cfg.scale`` as its trainer parses it
    (``fcvp_rl.train.fine_tune``, ``fcvp_rl.finetune.train_sim_b_baseline``), by stage; a
    stage its trainer would skip (``total_frames: 0``) is parsed as well."""
    name = cfg.method.name
    budget = OmegaConf.to_container(cfg.scale[name], resolve=True)
    seed = int(cfg.seed)
    if name == "vision_only":
        sac = dict(budget["sac"])
        sac.pop("frozen_encoder", None)
        return {"sac": as_dataclass(SACConfig, {**sac, "seed": seed}, "sac")}
    _, pretrained, _ = SETUPS[name]
    out = {}
    for stage in ("pretrain", "finetune") if pretrained else ("finetune",):
        block = dict(budget[stage])
        out[stage] = as_dataclass(SACConfig, {**block.pop("sac"), "seed": seed}, "sac")
        block.pop("validation")
        block.pop("horizon", None)
        assert not block, f"unknown key(s) {sorted(block)} in scale.{name}.{stage}"
    return out


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("scale", SCALES)
def test_every_sac_block_parses_into_sacconfig(scale: str, method: str) -> None:
    cfg = _composed(scale, method)
    assert cfg.scale.name == scale and cfg.method.name == method
    configs = sac_configs(cfg)
    assert configs and all(isinstance(c, SACConfig) for c in configs.values())
    if method == "vision_only":
        return
    _, _, constrained = SETUPS[method]
    finetune = configs["finetune"]
    assert finetune.total_frames > 0  # the stage that makes the method's artifact runs
    for stage, sac in configs.items():
        assert sac.frames_per_batch > 0 and sac.batch_size > 0, stage
        # SAC-Lagrangian needs its per-step budget; 0 would forbid any force violation
        assert (sac.cost_limit > 0) == constrained, (stage, sac.cost_limit)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("scale", SCALES)
def test_a_misspelt_sac_key_raises(scale: str, method: str) -> None:
    stage = "sac" if method == "vision_only" else "finetune.sac"
    cfg = _compose(scale, method, f"+scale.{method}.{stage}.lr_actr=0.001")
    with pytest.raises(ValueError, match=r"unknown sac key\(s\) \['lr_actr'\]"):
        sac_configs(cfg)


def test_the_smoke_safe_rl_block_keeps_its_anchored_values() -> None:
    """The yaml merge keys (``<<: *smoke_sac``) resolve: the safe-RL block has the shared
    budget plus its own cost limit."""
    configs = sac_configs(_composed("smoke", "multimodal_safe_rl"))
    plain = sac_configs(_composed("smoke", "multimodal"))
    for stage in ("pretrain", "finetune"):
        assert configs[stage].cost_limit == pytest.approx(0.02)
        assert configs[stage].total_frames == plain[stage].total_frames == 20
        assert configs[stage].critic_warmup == plain[stage].critic_warmup == 1
