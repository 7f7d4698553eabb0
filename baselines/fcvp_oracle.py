"""FCVP with the oracle force model: the true next force of every candidate (privileged).

The vision policy ``pi_v`` behind :class:`~fcvp_rl.transforms.FCVPTransform`, as in
``fcvp``, with :class:`~fcvp_rl.models.oracle.SimulatorForceModel` in place of the learned force
model: each candidate is executed in a shadow copy of the simulator, from the slot's
state, and its true force (the largest over ``lookahead`` steps, the policy's mode after
the candidate) is held to ``tau``. It reads simulator state, so it runs in simulation
only: an upper bound on what a better force model could give at the same ``K``.
"""

from __future__ import annotations

from dataclasses import dataclass

from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase, TransformedEnv

from fcvp_rl.baselines.fcvp import env_tau
from fcvp_rl.baselines.registry import Method, Training, register_method
from fcvp_rl.baselines.vision_only import ModeActor, load_actor
from fcvp_rl.models.oracle import SimulatorForceModel
from fcvp_rl.transforms import FCVPTransform


@register_method("fcvp_oracle")
@dataclass
class FCVPOracle(Method):
    """The vision policy with FCVP's filter on the simulator's own forces.

    Args:
        policy_path: the vision policy checkpoint (``vision_only``'s ``policy.pt``).
        tau: the force threshold; ``None`` takes the env's (``task_config.tau``).
        num_candidates, uniform_prob, margin, resample_rounds, seed:
            :class:`~fcvp_rl.transforms.FCVPTransform`'s.
        lookahead: ``H``: a candidate's force is the largest over its step and ``H - 1``
            steps of the policy's mode after it (1: the next force, as FCVP's model).
        shadow_slots: slots of the shadow env; ``None``: ``num_envs x num_candidates``
            (:class:`~fcvp_rl.models.oracle.SimulatorForceModel`).
    """

    training = Training(
        sims=("sim_a",),
        data="none of its own: the vision_only policy; the simulator's own forces",
        sim_b_trajectories=0,
        uses=("vision_only",),
        privileged=True,
    )

    # the values live in configs/method/fcvp_oracle.yaml only (make_method fills them from it)
    policy_path: str | None
    tau: float | None
    num_candidates: int
    uniform_prob: float
    margin: float
    resample_rounds: int
    lookahead: int
    shadow_slots: int | None
    seed: int

    def wrap_env(self, env: EnvBase) -> EnvBase:
        # the lookahead follows the policy's mode, the policy's own actor
        actor = ModeActor(load_actor(self.policy_path, env)) if self.lookahead > 1 else None
        oracle = SimulatorForceModel(env, self.lookahead, actor, self.shadow_slots)
        transform = FCVPTransform(
            oracle,
            tau=env_tau(env) if self.tau is None else self.tau,
            num_candidates=self.num_candidates,
            uniform_prob=self.uniform_prob,
            margin=self.margin,
            resample_rounds=self.resample_rounds,
            seed=self.seed,
        )
        return TransformedEnv(env, transform, auto_unwrap=False)

    def make_policy(self, env: EnvBase) -> TensorDictModuleBase:
        # the filter reads the actor's loc and scale; its own action is only a proposal
        return load_actor(self.policy_path, env)


__all__ = ["FCVPOracle"]
