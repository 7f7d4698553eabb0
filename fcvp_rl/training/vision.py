"""The vision policy's trainer (``fcvp-rl train method=vision_only env=sim_a``): DAgger from
the privileged scripted teacher, then optional SAC fine-tuning with a behaviour-cloning
term, in sim A, validated on the training split's validation bodies."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import TransformedEnv

from fcvp_rl.algos.dagger import DAggerConfig, train_dagger
from fcvp_rl.algos.sac import SACConfig, train_sac
from fcvp_rl.algos.teacher import TeacherLabel
from fcvp_rl.baselines.registry import budget
from fcvp_rl.core.stats import region_mean
from fcvp_rl.engine.rollout import validation_options
from fcvp_rl.engine.splits import schedule
from fcvp_rl.envs import ScriptedController
from fcvp_rl.models.policies import (
    PolicyConfig,
    check_policy_inputs,
    cloud_geometry,
    frozen_heads,
    load_policy,
    make_actor,
    make_critic,
    policy_config_dict,
    with_geometry,
)
from fcvp_rl.training.common import train_env_factory, validation_records
from fcvp_rl.training.schemas import structured

SAC_NETWORK_OPTIONS = {"frozen_encoder": False, "shared_encoder": False, "store_geometry": True}
"""Fields of the vision budget's ``sac`` block that pick the networks, not SACConfig's, with
their defaults (:func:`fine_tune`)."""


def train_vision(cls: type, cfg: DictConfig, out: Path) -> dict[str, Any]:
    """DAgger, then optional SAC; returns a summary (the :class:`~fcvp_rl.baselines.
    vision_only.VisionOnly` method's trainer, ``cls``)."""
    env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
    stages = budget(cfg)
    dagger = structured(DAggerConfig, {**stages["dagger"], "seed": int(cfg.seed)}, "dagger")
    policy = PolicyConfig.from_dict(OmegaConf.to_container(cfg.method.net, resolve=True))
    torch.manual_seed(int(cfg.seed))
    make_env = train_env_factory(env_cfg, int(cfg.num_envs), int(cfg.seed), int(stages["horizon"]))
    validation = schedule("train", stages["validation"]["size"])
    options = validation_options(env_cfg, stages["validation"].get("horizon", 150))

    def validate(actor) -> dict[str, float]:
        records = validation_records(actor, env_cfg["physics"], validation, options,
                                     int(cfg.num_envs), int(cfg.seed))  # fmt: skip
        ratio = region_mean(records, "dressed_ratio")
        return {
            "score": ratio,
            "dressed_ratio": ratio,
            "force_violation": region_mean(records, "avg_force_violation"),
        }

    actor = check_policy_inputs(make_actor(policy))
    teacher = ScriptedController.for_env(make_env())
    result = train_dagger(
        dagger,
        make_env,
        actor,
        teacher,
        out / "dagger",
        policy_config=policy_config_dict(policy),
        evaluate=validate,
        resume=bool(cfg.resume),
        progress=bool(cfg.progress),
    )
    summary = {"dagger": result}
    best = Path(result["best"])
    sac = dict(stages["sac"])
    if int(sac.get("total_frames", 0)) > 0:
        summary["sac"] = fine_tune(cfg, sac, policy, best, make_env, teacher, validate, out)
        if summary["sac"]["best_score"] > result["best_score"]:
            best = Path(summary["sac"]["paths"]["best"])
    shutil.copyfile(best, out / "policy.pt")
    summary["policy"] = summary["artifact"] = str(out / "policy.pt")
    summary["policy_from"] = str(best)
    return summary


def fine_tune(cfg, sac: dict, policy, start: Path, make_env, teacher, validate, out: Path):
    """SAC from a DAgger checkpoint in the same sim, with a BC term on the teacher's labels.

    Three fields of the budget's ``sac`` block (:data:`SAC_NETWORK_OPTIONS`, not of
    SACConfig) pick the networks:
    ``frozen_encoder`` trains the actor's output layer and a critic on its gripper-point
    feature only, the PointNet++ frozen and run once per collected transition;
    ``shared_encoder`` trains the whole actor end to end with the critics as heads on its
    gripper-point feature (:class:`~fcvp_rl.algos.sac.SharedEncoderSACLoss`); neither:
    end to end with the policy's own critic. ``store_geometry`` (default true; end to
    end only) keeps each transition's PointNet++ geometry in the replay buffer, about
    17 kB more a transition, so no update recomputes it (same outputs).
    """
    frozen, shared, geometry = (bool(sac.pop(k, v)) for k, v in SAC_NETWORK_OPTIONS.items())
    geometry = geometry and not frozen
    if frozen and shared:
        raise ValueError("sac: frozen_encoder and shared_encoder exclude each other")
    sac_cfg = structured(SACConfig, {**sac, "seed": int(cfg.seed)}, "sac")
    actor = load_policy(start).train()

    def make_sac_env(**worker):  # a collector worker's share (worker, workers), if any
        env = make_env(**worker)
        return TransformedEnv(env, TeacherLabel(teacher)) if sac_cfg.bc_weight > 0 else env

    resume = bool(cfg.resume) and (out / "sac" / "last.pt").exists()
    common = {"policy_config": policy_config_dict(policy), "evaluate": validate,
              "resume": resume, "progress": bool(cfg.progress), "collect_policy": actor,
              "encoder": cloud_geometry(actor) if geometry else None}  # fmt: skip
    if frozen:
        encoder, head, critic = frozen_heads(actor, policy)
        common["encoder"] = encoder
        return train_sac(sac_cfg, make_sac_env, head, critic, out / "sac", **common)
    if shared:
        encoder, head, critic = frozen_heads(actor, policy, shared=True, geometry=geometry)
        return train_sac(sac_cfg, make_sac_env, head, critic, out / "sac",
                         shared_encoder=encoder, **common)  # fmt: skip
    loss_actor = with_geometry(actor) if geometry else actor
    return train_sac(sac_cfg, make_sac_env, loss_actor, make_critic(policy, geometry),
                     out / "sac", **common)  # fmt: skip


__all__ = ["SAC_NETWORK_OPTIONS", "fine_tune", "train_vision"]
