"""The sim-B heads' trainer (``fcvp-rl train method=<head> env=sim_b``): an optional sim-A
stage, then SAC (or SAC-Lagrangian) fine-tuning in sim B of a head over the frozen vision
policy's feature and the force history (:class:`~fcvp_rl.baselines.sim_b_heads.HeadMethod`),
validated on training bodies under the paper's protocol; or a trained head adapted to
another domain (``method.checkpoint_path=<head>``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import EnvBase, TransformedEnv

from fcvp_rl.algos.sac import COST_METRICS, SACConfig, train_sac
from fcvp_rl.baselines.registry import budget
from fcvp_rl.baselines.sim_b_heads import COST_VALUE_KEY, vision_transforms
from fcvp_rl.core.checkpoint import load_checkpoint, load_state
from fcvp_rl.core.stats import score_interval
from fcvp_rl.engine.rollout import validation_options
from fcvp_rl.envs import Episode, load_env_config
from fcvp_rl.models.heads import HeadConfig, load_head_actor, make_head_actor, make_head_critic
from fcvp_rl.models.policies import load_policy, vision_net
from fcvp_rl.training.common import train_env_factory, validation_records
from fcvp_rl.training.schemas import structured


def train_head(cls: type, cfg: DictConfig, out: Path) -> dict[str, Any]:
    """Trains ``cfg.method``'s head, of ``cls``'s kind (a :class:`~fcvp_rl.baselines.
    sim_b_heads.HeadMethod`: its ``head_kind``, ``pretrained`` and ``constrained``);
    returns a summary."""
    kind, pretrained, constrained = cls.head_kind, cls.pretrained, cls.constrained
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

        train_env = train_env_factory(sim, int(cfg.num_envs), int(cfg.seed), horizon,
                                      reward=reward)  # fmt: skip

        def make_env(worker: int = 0, workers: int = 1) -> EnvBase:
            env = train_env(worker, workers)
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

        def acting_env(env: EnvBase) -> EnvBase:
            return TransformedEnv(env, vision_transforms(pi_v, residual_scale))

        def validate(policy) -> dict[str, Any]:
            records = validation_records(policy, sim["physics"], episodes, options,
                                         int(cfg.num_envs), int(cfg.seed),
                                         wrap_env=acting_env)  # fmt: skip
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
    path = result["paths"]["best"] or result["paths"]["last"]
    state = load_checkpoint(path, ("sac",))["state"]["actor"]
    load_state(actor, state, path)


__all__ = ["train_head"]
