"""The ``sac`` blocks of every trained method at every scale (``budgets.<scale>`` of
``configs/method/<name>.yaml``) map onto :class:`~fcvp_rl.algos.sac.SACConfig` the way the
trainers read them: composed by hydra (``fcvp-rl train scale=... method=...``),
:func:`~fcvp_rl.baselines.budget` resolved to plain data, the non-SACConfig keys popped
and checked by :func:`~fcvp_rl.training.schemas.structured`. A misspelt key
would otherwise fail only when its stage starts, hours into a cpu or paper run (or never,
for a stage that is off)."""

from __future__ import annotations

import functools

import pytest
from hydra import compose, initialize_config_module
from omegaconf import DictConfig

from fcvp_rl.algos.sac import SACConfig
from fcvp_rl.baselines import budget, get_method, list_methods
from fcvp_rl.baselines.sim_b_heads import HeadMethod
from fcvp_rl.training.schemas import structured
from fcvp_rl.training.vision import SAC_NETWORK_OPTIONS

SCALES = ("smoke", "cpu", "paper")
HEADS = tuple(n for n in list_methods() if issubclass(get_method(n), HeadMethod))
METHODS = ("vision_only", *HEADS)


def _compose(scale: str, method: str, *overrides: str) -> DictConfig:
    with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
        return compose("train", overrides=[f"scale={scale}", f"method={method}", *overrides])


@functools.cache
def _composed(scale: str, method: str) -> DictConfig:
    return _compose(scale, method)


def sac_configs(cfg: DictConfig) -> dict[str, SACConfig]:
    """Every ``sac`` block of ``cfg.method`` at ``cfg.scale`` as its trainer parses it
    (``VisionOnly.train``, ``sim_b_heads.train_head``), by stage; a stage its trainer would
    skip (``total_frames: 0``) is parsed as well."""
    name = cfg.method.name
    stages = budget(cfg)
    seed = int(cfg.seed)
    if name == "vision_only":
        sac = {k: v for k, v in stages["sac"].items() if k not in SAC_NETWORK_OPTIONS}
        return {"sac": structured(SACConfig, {**sac, "seed": seed}, "sac")}
    out = {}
    for stage in ("pretrain", "finetune") if get_method(name).pretrained else ("finetune",):
        block = dict(stages[stage])
        out[stage] = structured(SACConfig, {**block.pop("sac"), "seed": seed}, "sac")
        block.pop("validation")
        block.pop("horizon", None)
        assert not block, f"unknown key(s) {sorted(block)} in budgets.{cfg.scale.name}.{stage}"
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
    constrained = get_method(method).constrained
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
    cfg = _compose(scale, method, f"+method.budgets.{scale}.{stage}.lr_actr=0.001")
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


def test_a_wrongly_typed_budget_value_raises() -> None:
    """Budgets are typed (hydra structured configs): a value of the wrong type is an error
    naming its key, not a crash hours later."""
    cfg = _compose("smoke", "multimodal", "method.budgets.smoke.finetune.sac.total_frames=lots")
    with pytest.raises(ValueError, match="total_frames"):
        sac_configs(cfg)
