"""Vision Only (the paper's Sec. V-A; Wang et al., RSS 2023): the vision policy's mode.

The vision policy ``pi_v``, trained in sim A, acts in sim B as it is: no fine-tuning,
no force. It executes its most likely action, ``tanh(loc)``, whatever the exploration
type.

Training (``fcvp-rl train method=vision_only env=sim_a``, :meth:`VisionOnly.train`):
DAgger from the scripted privileged teacher on training bodies, best checkpoint by the
dressed ratio on a validation schedule of training bodies (held-out bodies are for
reporting only), then optional SAC fine-tuning (BC term on the teacher's labels; the
frozen-encoder mode trains the output layer and a critic on the gripper-point feature).
Writes ``policy.pt`` (the better of the two stages' best actors), ``dagger/`` and
``sac/`` (checkpoints, buffers, CSV logs) to the run folder. The actor's widths are the
yaml's ``net`` block (:class:`~fcvp_rl.models.policies.PolicyConfig`), the budgets its
``budgets.<scale>``.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor

from fcvp_rl.baselines.registry import Method, Training, budget, register_method
from fcvp_rl.paper import sim_b_trajectories


def load_actor(path: str | Path | None, env: EnvBase) -> ProbabilisticActor:
    """The vision actor of a policy checkpoint, on ``env``'s device.

    Raises:
        ValueError: when no path is configured.
        fcvp_rl.checkpoint.CheckpointError: missing, unreadable or mismatched checkpoint.
    """
    if path is None:
        raise ValueError(
            "set policy_path: the vision policy checkpoint (fcvp-rl train's policy.pt)"
        )
    from fcvp_rl.models.policies import load_policy  # the PointNet++ stack, only when acting

    return load_policy(path, device=str(env.device))


class ModeActor(TensorDictModuleBase):
    """Runs ``actor`` under ``ExplorationType.DETERMINISTIC``: its action is its mode.

    Args:
        actor: a ``ProbabilisticActor`` (the vision actor).
    """

    def __init__(self, actor: ProbabilisticActor) -> None:
        super().__init__()
        self.actor = actor
        self.in_keys, self.out_keys = list(actor.in_keys), list(actor.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            return self.actor(tensordict)


@register_method("vision_only")
@dataclass
class VisionOnly(Method):
    """The vision policy trained in sim A, executed in its mode.

    Args:
        policy_path: the policy checkpoint (``policy.pt`` of ``fcvp-rl train``).
    """

    training = Training(
        sims=("sim_a",),
        data="DAgger from the privileged scripted teacher, then SAC, on sim-A training bodies",
        sim_b_trajectories=sim_b_trajectories("vision_only"),
    )
    training_keys = ("net",)  # the PolicyConfig block the trainer builds the actor from

    policy_path: str | None = None

    def make_policy(self, env: EnvBase) -> TensorDictModuleBase:
        return ModeActor(load_actor(self.policy_path, env))

    @classmethod
    def train(cls, cfg: DictConfig, out: Path) -> dict[str, Any]:
        """DAgger, then optional SAC; returns a summary."""
        import torch

        from fcvp_rl import splits
        from fcvp_rl.algos.dagger import DAggerConfig, train_dagger
        from fcvp_rl.algos.sac import worker_share
        from fcvp_rl.envs import ScriptedController, make_env_from_config
        from fcvp_rl.evaluate import evaluate
        from fcvp_rl.models.policies import (
            PolicyConfig,
            check_policy_inputs,
            make_actor,
            policy_config_dict,
        )
        from fcvp_rl.rollout import validation_options
        from fcvp_rl.schemas import structured
        from fcvp_rl.stats import region_mean

        env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
        stages = budget(cfg)
        dagger = structured(DAggerConfig, {**stages["dagger"], "seed": int(cfg.seed)}, "dagger")
        policy = PolicyConfig.from_dict(OmegaConf.to_container(cfg.method.net, resolve=True))
        torch.manual_seed(int(cfg.seed))

        def make_env(worker: int = 0, workers: int = 1):
            share = worker_share(int(cfg.num_envs), int(cfg.seed), worker, workers)
            return make_env_from_config(env_cfg, body_indices=splits.TRAIN_BODIES,
                                        horizon=int(stages["horizon"]), **share)  # fmt: skip

        validation = splits.schedule("train", stages["validation"]["size"])
        physics = env_cfg["physics"]
        options = validation_options(env_cfg, stages["validation"].get("horizon", 150))

        def validate(actor) -> dict[str, float]:
            records, _ = evaluate(actor, physics, validation, num_envs=int(cfg.num_envs),
                                  seed=int(cfg.seed), env_options=options,
                                  progress=False)  # fmt: skip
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
            summary["sac"] = _fine_tune(cfg, sac, policy, best, make_env, teacher, validate, out)
            if summary["sac"]["best_score"] > result["best_score"]:
                best = Path(summary["sac"]["paths"]["best"])
        shutil.copyfile(best, out / "policy.pt")
        summary["policy"] = summary["artifact"] = str(out / "policy.pt")
        summary["policy_from"] = str(best)
        return summary


# fields of the vision budget's ``sac`` block that pick the networks, not SACConfig's
SAC_NETWORK_OPTIONS = {"frozen_encoder": False, "shared_encoder": False, "store_geometry": True}


def _fine_tune(cfg, sac: dict, policy, start: Path, make_env, teacher, validate, out: Path):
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
    from torchrl.envs import TransformedEnv

    from fcvp_rl.algos.sac import SACConfig, train_sac
    from fcvp_rl.algos.teacher import TeacherLabel
    from fcvp_rl.models.policies import (
        cloud_geometry,
        frozen_heads,
        load_policy,
        make_critic,
        policy_config_dict,
        with_geometry,
    )
    from fcvp_rl.schemas import structured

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


__all__ = ["SAC_NETWORK_OPTIONS", "ModeActor", "VisionOnly", "load_actor"]
