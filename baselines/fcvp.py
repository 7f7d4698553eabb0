"""FCVP (the paper's method): the vision policy behind the force-constrained action filter.

The vision policy ``pi_v`` is ``vision_only``'s (trained in sim A); the force dynamics
model is learned in sim B from one ``vision_random`` trajectory per body and garment
(225 per pose region). Acting, the env is wrapped in
:class:`~fcvp_rl.transforms.FCVPTransform`, which replaces each of ``pi_v``'s actions by
the most likely one predicted to keep the force under ``tau``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import Compose, EnvBase, TransformedEnv

from fcvp_rl.baselines.registry import Method, Training, register_method
from fcvp_rl.baselines.vision_only import load_actor
from fcvp_rl.core.checkpoint import load_checkpoint
from fcvp_rl.core.paper import sim_b_trajectories
from fcvp_rl.models import force_model
from fcvp_rl.models.heads import load_head_actor
from fcvp_rl.transforms import FCVPTransform, ForceModel
from fcvp_rl.transforms.vision import VisionFeatures


def load_force_model(path: str | Path, device: torch.device) -> ForceModel:
    """A trained force dynamics model (:func:`fcvp_rl.models.force_model.load_force_model`)."""
    return force_model.load_force_model(path, device=device)


def force_model_trajectories(path: str | Path | None, count: str = "trajectories") -> int | None:
    """The sim-B trajectories (``count="steps"``: their env steps) a force model
    checkpoint was trained on (its data's ``meta.json``, recorded in the checkpoint);
    ``None`` without a path or a record."""
    value = _data_meta(path).get(count)
    return None if value is None else int(value)


def force_model_cost(path: str | Path | None) -> dict[str, float] | None:
    """What collecting a force model's training data cost the person in sim B (the
    collection's ``training_cost``, :func:`fcvp_rl.engine.collect.collection_cost`); ``None``
    without a path or a record (data collected before the cost was recorded)."""
    return _data_meta(path).get("training_cost")


def _data_meta(path: str | Path | None) -> dict[str, Any]:
    if path is None:
        return {}

    return load_checkpoint(path, "force_model")["config"].get("data_meta", {})


def env_tau(env: EnvBase) -> float:
    """The env's own force threshold (``DressingEnv.task_config.tau``).

    Raises:
        ValueError: for an env without one.
    """
    task = getattr(env, "task_config", None)  # a TransformedEnv forwards to its base env
    if task is None or not hasattr(task, "tau"):
        raise ValueError(f"{type(env).__name__} has no task_config.tau: set the method's tau")
    return float(task.tau)


@register_method("fcvp")
@dataclass
class FCVP(Method):
    """The vision policy with FCVP's random-shooting filter on its env.

    Args:
        policy_path: the vision policy checkpoint (``vision_only``'s ``policy.pt``).
        force_model_path: the force dynamics model checkpoint.
        proposal_path: a sim-B head's checkpoint (``multimodal``, ``multimodal_safe_rl``):
            the filter samples that head's action distribution instead of ``pi_v``'s, as a
            safety layer over another policy (``None``: ``pi_v``, the paper's FCVP). A
            residual head is refused: its distribution is over its residual, not over
            the executed action the force model predicts for.
        tau: the force threshold; ``None`` takes the env's (``task_config.tau``), which
            needs a model of the env's constrained force (``force_key``). A model of the
            wrist force (``ee_force``) in an env that scores the arm force takes its own
            tau: FCVP constrains what a robot senses, the metrics read the arm.
        num_candidates, uniform_prob, margin, kappa, resample_rounds, seed:
            :class:`~fcvp_rl.transforms.FCVPTransform`'s.
        force_model_loader: ``(path, device) -> force model``; tests inject stand-ins.
    """

    training = Training(
        sims=("sim_a", "sim_b"),
        data=(
            "pi_v: the vision_only policy (sim A); force model: one sim-B trajectory per "
            "body and garment from vision_random (p = 0.1), 225 per region"
        ),
        sim_b_trajectories=sim_b_trajectories("fcvp"),
        uses=("vision_only", "force_model"),
    )

    # the values live in configs/method/fcvp.yaml only (make_method fills them from it)
    policy_path: str | None
    force_model_path: str | None
    proposal_path: str | None
    tau: float | None
    num_candidates: int
    uniform_prob: float
    margin: float
    kappa: float | None
    resample_rounds: int
    seed: int
    force_model_loader: Callable[[str, torch.device], ForceModel] = field(
        default=load_force_model, repr=False
    )

    def wrap_env(self, env: EnvBase) -> EnvBase:
        if self.force_model_path is None:
            raise ValueError("set force_model_path: the force dynamics model checkpoint")
        model = self.force_model_loader(self.force_model_path, env.device)
        if self.tau is None:  # the env's tau is a threshold of the env's constrained force
            # (a stand-in model without a config's force_key is taken at its word)
            predicted = getattr(getattr(model, "config", None), "force_key", None)
            constrained = getattr(getattr(env, "task_config", None), "force_key", predicted)
            if predicted is not None and predicted != constrained:
                raise ValueError(
                    f"the force model predicts {predicted} but the env constrains {constrained}: "
                    f"the env's tau is not a threshold of {predicted}; set the method's tau "
                    f"(fcvp-rl calibrate-tau on {predicted} data)"
                )
        transform = FCVPTransform(
            model,
            tau=env_tau(env) if self.tau is None else self.tau,
            num_candidates=self.num_candidates,
            uniform_prob=self.uniform_prob,
            margin=self.margin,
            kappa=self.kappa,
            resample_rounds=self.resample_rounds,
            seed=self.seed,
        )
        if self.proposal_path is not None:  # the head reads pi_v's feature, as it trained
            transform = Compose(VisionFeatures(load_actor(self.policy_path, env)), transform)
        return TransformedEnv(env, transform, auto_unwrap=False)

    def _proposal_meta(self) -> dict[str, Any]:
        """The proposal head's checkpoint meta (its sim-B frames, episodes and cost)."""

        return load_checkpoint(self.proposal_path, "sac")["meta"]

    def used_sim_b_trajectories(self) -> int | None:
        own = force_model_trajectories(self.force_model_path)
        if self.proposal_path is None or own is None:
            return own
        episodes = self._proposal_meta().get("episodes")  # the head learned from its own
        return None if episodes is None else own + int(episodes)

    def used_sim_b_frames(self) -> int | None:
        own = force_model_trajectories(self.force_model_path, "steps")
        if self.proposal_path is None or own is None:
            return own
        frames = self._proposal_meta().get("frames")
        return None if frames is None else own + int(frames)

    def used_sim_b_cost(self) -> dict[str, float] | None:
        own = force_model_cost(self.force_model_path)
        if self.proposal_path is None or own is None:
            return own
        head = self._proposal_meta().get("training_cost")
        if head is None:
            return None
        return {"violation_sum": own["violation_sum"] + head["violation_sum"],
                "limit_passes": own["limit_passes"] + head["limit_passes"],
                "peak_force": max(own["peak_force"], head["peak_force"])}  # fmt: skip

    def is_privileged(self) -> bool:
        # a learned model with a simulator-only input (the unsensed arm force) is sim only
        if self.training.privileged or self.force_model_path is None:
            return self.training.privileged
        model = self.force_model_loader(self.force_model_path, torch.device("cpu"))
        return bool(getattr(model, "simulator_only", False))

    def make_policy(self, env: EnvBase) -> TensorDictModuleBase:
        # the filter reads the actor's loc and scale; its own action is only a proposal
        if self.proposal_path is None:
            return load_actor(self.policy_path, env)

        try:
            return load_head_actor(self.proposal_path, str(env.device))
        except ValueError as err:  # a residual head's checkpoint records its reach
            raise ValueError(
                f"proposal_path {self.proposal_path}: a residual head's distribution is over "
                "its residual, not the executed action the filter predicts for: propose "
                "with a multimodal or multimodal_safe_rl head"
            ) from err


__all__ = ["FCVP", "env_tau", "force_model_trajectories", "load_force_model"]
