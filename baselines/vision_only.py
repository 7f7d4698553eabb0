"""Vision Only (the paper's Sec. V-A; Wang et al., RSS 2023): the vision policy's mode.

The vision policy ``pi_v``, trained in sim A, acts in sim B as it is: no fine-tuning,
no force. It executes its most likely action, ``tanh(loc)``, whatever the exploration
type.

Training (``fcvp-rl train method=vision_only env=sim_a``,
:func:`fcvp_rl.training.vision.train_vision`): DAgger from the scripted privileged teacher on
training bodies, best checkpoint by the dressed ratio on a validation schedule of training bodies
(held-out bodies are for reporting only), then optional SAC fine-tuning (BC term on the teacher's
labels; the frozen-encoder mode trains the output layer and a critic on the gripper-point feature).
Writes ``policy.pt`` (the better of the two stages' best actors), ``dagger/`` and ``sac/``
(checkpoints, buffers, CSV logs) to the run folder. The actor's widths are the yaml's ``net`` block
(:class:`~fcvp_rl.models.policies.PolicyConfig`), the budgets its ``budgets.<scale>``. """

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor

from fcvp_rl.baselines.registry import Method, Training, register_method
from fcvp_rl.core.paper import sim_b_trajectories


def load_actor(path: str | Path | None, env: EnvBase) -> ProbabilisticActor:
    """The vision actor of a policy checkpoint, on ``env``'s device.

    Raises:
        ValueError: when no path is configured.
        fcvp_rl.core.checkpoint.CheckpointError: missing, unreadable or mismatched checkpoint.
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
        trainer="fcvp_rl.training.vision:train_vision",
    )
    training_keys = ("net",)  # the PolicyConfig block the trainer builds the actor from

    policy_path: str | None  # its value lives in configs/method/vision_only.yaml only

    def make_policy(self, env: EnvBase) -> TensorDictModuleBase:
        return ModeActor(load_actor(self.policy_path, env))


__all__ = ["ModeActor", "VisionOnly", "load_actor"]
