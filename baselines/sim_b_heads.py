"""The RL baselines that learn from sim-B interaction: :class:`HeadMethod` and its trainer.

``multimodal``, ``force_residual`` and ``multimodal_safe_rl`` (one file each in
``baselines/``, each a :class:`HeadMethod` that says its head kind, whether it is
pretrained in sim A and whether it is constrained) start from the shipped
vision policy ``pi_v`` and train a head (:mod:`fcvp_rl.models.heads`) over its frozen
gripper-point feature and the wrist force history, with SAC
(:func:`fcvp_rl.algos.sac.train_sac`) or SAC-Lagrangian (a cost critic on the env's
``cost``). The PointNet++ runs once per env step inside the env
(:class:`~fcvp_rl.transforms.vision.VisionFeatures`), so the replay buffer holds
features: the frozen-encoder mode that makes RL affordable on a CPU.

Stages, each a block of the method's budget (``budgets.<scale>`` of its
``configs/method/<name>.yaml``):

1. ``pretrain`` (multimodal, safe RL): SAC in sim A, training bodies;
   ``total_frames: 0`` skips it (the head then starts as ``pi_v`` itself).
2. ``finetune``: SAC in sim B (``env=sim_b``), training bodies, until the convergence
   rule stops it (:class:`~fcvp_rl.algos.sac.Convergence`, ``patience``) or the frame
   cap. Its episodes are the method's sim-B trajectories.

With ``sac.bc_weight > 0`` the actor's loss gains ``bc_weight`` times the negative
log-likelihood of ``pi_v``'s action (multimodal heads) or of a zero residual
(:class:`~fcvp_rl.transforms.vision.AnchorAction`): an anchor to the pretrained policy
that small fine-tuning budgets need (plain SAC on a fresh critic first undoes it).

Validation (best checkpoint, convergence) runs a small fixed schedule of training
bodies in the stage's sim on the paper's protocol (no safety stop: every episode runs
the horizon, as the figure scores it, so a head that snags and pulls on pays for it);
its score is ``dressed ratio - violation / tau``, with its 95% interval over episodes:
a violation of ``tau`` newtons per step costs as much as a whole dressed arm.
Writes ``policy.pt`` (the fine-tuning's best head), ``pretrain/`` and ``finetune/``
(checkpoints, buffers, CSV logs) to the run folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import Compose, EnvBase, TransformedEnv

from fcvp_rl.baselines.registry import Method, budget
from fcvp_rl.baselines.vision_only import ModeActor, load_actor
from fcvp_rl.transforms.vision import (
    VISION_ACTION_KEY,
    AnchorAction,
    ResidualAction,
    VisionFeatures,
)

COST_VALUE_KEY = "state_action_cost_value"


@dataclass
class HeadMethod(Method):
    """A head trained by :meth:`train` behind the frozen vision policy.

    Subclasses set ``head_kind`` (``"multimodal"``: ``pi_v``'s output layer plus a force
    branch; ``"residual"``: a residual on ``pi_v``'s action), ``pretrained`` (a sim-A
    stage before sim B) and ``constrained`` (SAC-Lagrangian on the env's ``cost``).

    Args:
        policy_path: the vision policy checkpoint (``vision_only``'s ``policy.pt``).
        checkpoint_path: the trained head (``policy.pt`` of ``fcvp-rl train
            method=<name>``).
    """

    head_kind: ClassVar[str] = "multimodal"
    pretrained: ClassVar[bool] = True
    constrained: ClassVar[bool] = False
    training_keys = ("head", "force_weight")

    policy_path: str | None = None
    checkpoint_path: str | None = None

    residual_scale = None  # a residual method's reach; None: the head's action is executed

    def wrap_env(self, env: EnvBase) -> EnvBase:
        transforms = vision_transforms(load_actor(self.policy_path, env), self.residual_scale)
        return TransformedEnv(env, transforms, auto_unwrap=False)

    def make_policy(self, env: EnvBase) -> TensorDictModuleBase:
        if self.checkpoint_path is None:
            raise ValueError(
                f"set checkpoint_path: the head trained by fcvp-rl train method={self.name}"
            )
        from fcvp_rl.models.heads import load_head_actor

        actor = load_head_actor(self.checkpoint_path, str(env.device), self.residual_scale)
        return ModeActor(actor)

    def _checkpoint_meta(self) -> dict[str, Any]:
        """The head checkpoint's meta (``episodes``, ``frames``, ``training_cost``)."""
        if self.checkpoint_path is None:
            return {}
        from fcvp_rl.checkpoint import load_checkpoint

        return load_checkpoint(self.checkpoint_path, "sac")["meta"]

    def _checkpoint_count(self, key: str) -> int | None:
        value = self._checkpoint_meta().get(key)
        return None if value is None else int(value)

    def used_sim_b_trajectories(self) -> int | None:
        return self._checkpoint_count("episodes")

    def used_sim_b_frames(self) -> int | None:
        return self._checkpoint_count("frames")

    def used_sim_b_cost(self) -> dict[str, float] | None:
        # the fine-tuning's episodes up to the checkpoint (a head checkpointed before the
        # cost was recorded has none)
        return self._checkpoint_meta().get("training_cost")

    @classmethod
    def train(cls, cfg: DictConfig, out: Path) -> dict[str, Any]:
        return train_head(cfg, out, cls.head_kind, cls.pretrained, cls.constrained)


def vision_transforms(actor, residual_scale: float | None = None, anchor: bool = False) -> Compose:
    """The env transforms a head acts behind: ``pi_v``'s features (and the residual's sum);
    with ``anchor``, the action its behaviour-cloning term pulls it toward."""
    parts = [VisionFeatures(actor)]
    if anchor:
        parts.append(AnchorAction(None if residual_scale is not None else VISION_ACTION_KEY))
    if residual_scale is not None:
        parts.append(ResidualAction(residual_scale))
    return Compose(*parts)


def train_head(
    cfg: DictConfig, out: Path, kind: str, pretrained: bool, constrained: bool
) -> dict[str, Any]:
    """Trains ``cfg.method``'s head (see :class:`HeadMethod`); returns a summary."""
    from fcvp_rl import splits
    from fcvp_rl.algos.sac import COST_METRICS, SACConfig, train_sac, worker_share
    from fcvp_rl.envs import Episode, load_env_config, make_env_from_config
    from fcvp_rl.evaluate import evaluate
    from fcvp_rl.models.heads import HeadConfig, make_head_actor, make_head_critic
    from fcvp_rl.models.policies import load_policy, vision_net
    from fcvp_rl.rollout import validation_options
    from fcvp_rl.schemas import structured
    from fcvp_rl.stats import score_interval

    name = cfg.method.name
    adapting = cfg.method.get("checkpoint_path") is not None  # a trained head, to a new domain
    sim_name = cfg.env.physics.name
    if sim_name == "sim_a" or (sim_name != "sim_b" and not adapting):
        raise ValueError(f"{name} fine-tunes in sim B (env=sim_b), or adapts a head trained "
                         "there to another domain (env=sim_c method.checkpoint_path=<head>); "
                         f"got env {sim_name}")  # fmt: skip
    if cfg.method.policy_path is None:
        raise ValueError(f"{name} starts from the vision policy: set method.policy_path=...")
    stages = budget(cfg)
    method = OmegaConf.to_container(cfg.method, resolve=True)
    pi_v = load_policy(method["policy_path"])
    net = vision_net(pi_v)
    shape = {"kind": kind, "feature_dim": net.net.feature_dim, "history": int(cfg.env.history)}
    if kind == "multimodal":  # pi_v's scale offset, so the head starts as pi_v exactly
        shape |= {"init_scale": net.config.init_scale, "min_scale": net.config.min_scale}
    head_cfg = HeadConfig.from_dict({**method.get("head", {}), **shape})
    residual_scale = float(method["residual_scale"]) if kind == "residual" else None
    actor = make_head_actor(head_cfg, net if kind == "multimodal" else None)
    policy_config = {"head": head_cfg.to_dict(), "vision_policy": str(method["policy_path"]),
                     "residual_scale": residual_scale}  # fmt: skip
    if adapting:  # from the trained head's weights (of this kind and reach), no sim-A stage
        from fcvp_rl.models.heads import load_head_actor

        trained = load_head_actor(method["checkpoint_path"], residual_scale=residual_scale)
        actor.load_state_dict(trained.state_dict())
        policy_config["init_from"] = str(method["checkpoint_path"])
    reward = {"force_weight": float(method["force_weight"])} if "force_weight" in method else {}
    torch.manual_seed(int(cfg.seed))

    def stage(sim: dict, block: dict, folder: str) -> dict[str, Any]:
        block = dict(block)
        frames_cfg = structured(SACConfig, {**block.pop("sac"), "seed": int(cfg.seed)}, "sac")
        validation = block.pop("validation")
        horizon = int(block.pop("horizon", sim.get("horizon", 150)))
        if block:
            raise ValueError(
                f"unknown key(s) {sorted(block)} in method.budgets.{cfg.scale.name}.{folder}"
            )

        def make_env(worker: int = 0, workers: int = 1) -> EnvBase:
            share = worker_share(int(cfg.num_envs), int(cfg.seed), worker, workers)
            env = make_env_from_config(sim, horizon=horizon, body_indices=splits.TRAIN_BODIES,
                                       reward=reward, **share)  # fmt: skip
            # the cost the training pays in sim B (algos.sac.TRAINING_COST), beside safe
            # RL's signal; the replay buffer stores only what the learner reads
            keep = ("cost",) * constrained + COST_METRICS
            view = env.policy_view(keep=keep)
            view.append_transform(vision_transforms(pi_v, residual_scale,
                                                    anchor=frames_cfg.bc_weight > 0))  # fmt: skip
            return view

        episodes = [Episode(r, b, g) for r in range(4) for b in validation["bodies"]
                    for g in validation["garments"]]  # fmt: skip
        # the paper's protocol, as the figure scores: no stop, the violation over the horizon
        options = validation_options(sim, validation.get("horizon", horizon), reward=reward,
                                     stop_at_limit=False)  # fmt: skip

        def validate(policy) -> dict[str, Any]:
            records, _ = evaluate(policy, sim["physics"], episodes, num_envs=int(cfg.num_envs),
                                  seed=int(cfg.seed), env_options=options, progress=False,
                                  wrap_env=lambda env: TransformedEnv(
                                      env, vision_transforms(pi_v, residual_scale)))  # fmt: skip
            tau = float(sim.get("tau", 1.0))
            metrics = {
                "score": lambda r: r["dressed_ratio"] - r["avg_force_violation"] / tau,
                "dressed_ratio": lambda r: r["dressed_ratio"],
                "force_violation": lambda r: r["avg_force_violation"],
                "success": lambda r: float(r["success"]),
                "stop_rate": lambda r: float(r["would_stop"]),
            }
            scores: dict[str, Any] = {}
            for name, value in metrics.items():  # each with its 95% interval: the curves'
                stats = score_interval(records, value)
                scores[name] = stats["value"]
                scores[f"{name}_low"], scores[f"{name}_high"] = stats["ci"]
            # the convergence rule compares these episode by episode (algos.sac.Convergence)
            scores["episodes"] = [metrics["score"](r) for r in records]
            scores["regions"] = [int(r["region"]) for r in records]
            return scores

        critic = make_head_critic(head_cfg)
        cost = make_head_critic(head_cfg, COST_VALUE_KEY) if constrained else None
        resume = bool(cfg.resume) and (out / folder / "last.pt").exists()
        return train_sac(frames_cfg, make_env, actor, critic, out / folder,
                         policy_config=policy_config, cost_critic=cost, evaluate=validate,
                         resume=resume, progress=bool(cfg.progress))  # fmt: skip

    summary: dict[str, Any] = {}
    sim_b = OmegaConf.to_container(cfg.env, resolve=True)
    if pretrained and not adapting and int(stages["pretrain"]["sac"].get("total_frames", 0)) > 0:
        # sim A's physics, every other option the stage's (tau, history, the safety limit)
        sim_a = {**sim_b, "physics": load_env_config("sim_a")["physics"]}
        summary["pretrain"] = stage(sim_a, stages["pretrain"], "pretrain")
        _load_best(actor, summary["pretrain"])
    summary["finetune"] = stage(sim_b, stages["finetune"], "finetune")
    best = summary["finetune"]["paths"]["best"] or summary["finetune"]["paths"]["last"]
    (out / "policy.pt").write_bytes(Path(best).read_bytes())
    summary["sim_b_trajectories"] = summary["finetune"]["episodes"]
    summary["artifact"] = str(out / "policy.pt")
    return summary


def _load_best(actor, result: dict[str, Any]) -> None:
    """Puts a stage's best (else last) actor weights into ``actor``."""
    from fcvp_rl.checkpoint import load_checkpoint, load_state

    path = result["paths"]["best"] or result["paths"]["last"]
    state = load_checkpoint(path, ("sac",))["state"]["actor"]
    load_state(actor, state, path)


__all__ = ["COST_VALUE_KEY", "HeadMethod", "train_head", "vision_transforms"]
