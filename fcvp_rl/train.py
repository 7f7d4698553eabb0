"""``fcvp-rl train``: train a method from a config (``configs/train.yaml``).

``method=vision_only``: the vision policy in the configured sim (sim A): DAgger from the
scripted privileged teacher on training bodies, best checkpoint by the dressed ratio on
a validation schedule of training bodies (held-out bodies are for reporting only),
then optional SAC fine-tuning (BC term on the teacher's labels; the frozen-encoder
mode trains the output layer and a critic on the gripper-point feature). Writes
``policy.pt`` (the better of the two stages' best actors, to evaluate), ``dagger/`` and
``sac/`` (checkpoints, buffers, CSV logs) and ``train.json`` (commit, wall time,
budgets) to the run folder.

``method=force_model``: the force dynamics model on a dataset written by ``fcvp-rl
collect`` (``data=<folder>``; sim B, training bodies), validated on the dataset's rows
of ``method.val_bodies`` (early stopping), optionally scored on a held-out-bodies
dataset (``heldout_data=<folder>``, reporting only). Writes ``force_model.pt``, the
trainer's ``force_model/`` folder (``last.pt``, ``best.pt``, CSV log) and ``train.json``.

``method=multimodal | force_residual | multimodal_safe_rl`` (``env=sim_b``): heads over
the frozen vision policy trained with SAC or SAC-Lagrangian from sim-B interaction
(:mod:`fcvp_rl.finetune`). Writes ``policy.pt`` (the head), ``pretrain/``,
``finetune/`` and ``train.json``.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import TransformedEnv

from fcvp_rl import splits
from fcvp_rl.algos.dagger import DAggerConfig, train_dagger
from fcvp_rl.algos.force_model import ForceTrainConfig, train_force_model
from fcvp_rl.algos.sac import SACConfig, train_sac
from fcvp_rl.algos.teacher import TeacherLabel
from fcvp_rl.checkpoint import git_commit
from fcvp_rl.envs import ScriptedController, make_env_from_config
from fcvp_rl.envs.config import as_dataclass
from fcvp_rl.evaluate import evaluate, validation_options
from fcvp_rl.finetune import SETUPS, train_sim_b_baseline
from fcvp_rl.force_model import ForceModelConfig
from fcvp_rl.policies import (
    PolicyConfig,
    check_policy_inputs,
    frozen_heads,
    load_policy,
    make_actor,
    make_critic,
    policy_config_dict,
)
from fcvp_rl.stats import region_mean


def train_vision_only(cfg: DictConfig, out: Path) -> dict[str, Any]:
    """DAgger (then optional SAC) for the vision policy; returns a summary."""
    env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
    budget = OmegaConf.to_container(cfg.scale.vision_only, resolve=True)
    dagger = as_dataclass(DAggerConfig, {**budget["dagger"], "seed": int(cfg.seed)}, "dagger")
    policy = PolicyConfig.from_dict(OmegaConf.to_container(cfg.method.policy, resolve=True))
    torch.manual_seed(int(cfg.seed))

    def make_env():
        return make_env_from_config(
            env_cfg,
            num_envs=int(cfg.num_envs),
            body_indices=splits.TRAIN_BODIES,
            horizon=int(budget["horizon"]),
            seed=int(cfg.seed),
        )

    validation = splits.schedule("train", budget["validation"]["size"])
    physics = env_cfg["physics"]
    options = validation_options(env_cfg, budget["validation"].get("horizon", 150))

    def validate(actor) -> dict[str, float]:
        records, _ = evaluate(actor, physics, validation, num_envs=int(cfg.num_envs),
                              seed=int(cfg.seed), env_options=options, progress=False)  # fmt: skip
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
    sac = dict(budget["sac"])
    if int(sac.get("total_frames", 0)) > 0:
        summary["sac"] = fine_tune(cfg, sac, policy, best, make_env, teacher, validate, out)
        if summary["sac"]["best_score"] > result["best_score"]:
            best = Path(summary["sac"]["paths"]["best"])
    shutil.copyfile(best, out / "policy.pt")
    summary["policy"] = summary["artifact"] = str(out / "policy.pt")
    summary["policy_from"] = str(best)
    return summary


def fine_tune(cfg, sac: dict, policy: PolicyConfig, start: Path, make_env, teacher, validate, out):
    """SAC from a DAgger checkpoint in the same sim, with a BC term on the teacher's labels.

    ``frozen_encoder`` (a field of the yaml block, not of SACConfig) trains the actor's
    output layer and a critic on its gripper-point feature only, the PointNet++ frozen
    and run once per collected transition.
    """
    frozen = bool(sac.pop("frozen_encoder", False))
    sac_cfg = as_dataclass(SACConfig, {**sac, "seed": int(cfg.seed)}, "sac")
    actor = load_policy(start).train()

    def make_sac_env():
        env = make_env()
        return TransformedEnv(env, TeacherLabel(teacher)) if sac_cfg.bc_weight > 0 else env

    resume = bool(cfg.resume) and (out / "sac" / "last.pt").exists()
    common = {"policy_config": policy_config_dict(policy), "evaluate": validate,
              "resume": resume, "progress": bool(cfg.progress)}  # fmt: skip
    if frozen:
        encoder, head, critic = frozen_heads(actor, policy)
        return train_sac(sac_cfg, make_sac_env, head, critic, out / "sac",
                         collect_policy=actor, encoder=encoder, **common)  # fmt: skip
    return train_sac(sac_cfg, make_sac_env, actor, make_critic(policy), out / "sac", **common)


def train_force_model_method(cfg: DictConfig, out: Path) -> dict[str, Any]:
    """The force dynamics model on ``cfg.data``; returns the trainer's summary."""
    if cfg.data is None:
        raise ValueError("method=force_model needs data=<a dataset folder from fcvp-rl collect>")
    budget = OmegaConf.to_container(cfg.scale.force_model, resolve=True)
    train_cfg = as_dataclass(ForceTrainConfig, {**budget, "seed": int(cfg.seed)}, "force_model")
    model = ForceModelConfig.from_dict(OmegaConf.to_container(cfg.method.model, resolve=True))
    summary = train_force_model(
        train_cfg,
        model,
        Path(cfg.data),
        out / "force_model",
        val_bodies=list(cfg.method.val_bodies),
        heldout_path=None if cfg.heldout_data is None else Path(cfg.heldout_data),
        resume=bool(cfg.resume),
        progress=bool(cfg.progress),
    )
    shutil.copyfile(summary["force_model"], out / "force_model.pt")
    summary["artifact"] = str(out / "force_model.pt")
    l1 = ", ".join(f"{k} {v:.4f}" for k, v in summary["l1"].items())
    print(f"force model L1 error (N): {l1}")
    return summary


TRAINERS = {
    "vision_only": train_vision_only,
    "force_model": train_force_model_method,
    **dict.fromkeys(SETUPS, train_sim_b_baseline),
}
"""Method name -> trainer(cfg, out_dir) -> summary."""


def run(cfg: DictConfig) -> None:
    """The ``fcvp-rl train`` app."""
    from hydra.core.hydra_config import HydraConfig

    name = cfg.method.name
    if name not in TRAINERS:
        raise ValueError(f"no trainer for method {name!r}; trainable: {sorted(TRAINERS)}")
    out = Path(HydraConfig.get().runtime.output_dir)
    start, commit = time.perf_counter(), git_commit()  # the code that runs, not a later HEAD
    summary = TRAINERS[name](cfg, out)
    card = {
        "method": name,
        "command": " ".join(["fcvp-rl train", *sys.argv[1:]]),
        "commit": commit,
        "wall_s": time.perf_counter() - start,
        "seed": int(cfg.seed),
        "config": OmegaConf.to_container(cfg, resolve=True),
        "result": summary,
    }
    (out / "train.json").write_text(json.dumps(card, indent=2, default=str))
    print(f"trained {name} in {card['wall_s']:.0f} s: {summary['artifact']}")
    if cfg.publish:
        publish(out, Path(cfg.publish), Path(summary["artifact"]))


def publish(run: Path, folder: Path, artifact: Path) -> None:
    """Copies what a results card needs from a run folder: the trained model (``artifact``:
    ``policy.pt``, ``force_model.pt``), ``train.json`` and the CSV logs (not the replay
    buffers)."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(artifact, folder / artifact.name)
    shutil.copyfile(run / "train.json", folder / "train.json")
    for log in run.rglob("*.csv"):
        target = folder / "logs" / log.relative_to(run)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(log, target)
    print(f"published to {folder}")
