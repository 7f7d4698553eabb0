"""The oracle force model: each candidate executed in a shadow copy of the simulator.

:class:`SimulatorForceModel` has the interface of
:class:`~fcvp_rl.transforms.fcvp.ForceModel`, so :class:`~fcvp_rl.transforms.FCVPTransform`
runs it unchanged: FCVP with the true next force in place of a learned prediction, the
upper bound of what a better model could do at the same ``K`` (the ``fcvp_oracle``
method). It reads simulator state a robot cannot have: sim only.

**How it reaches the state.** The transform hands a force model the observation only,
so the oracle holds a reference to the real :class:`~fcvp_rl.envs.DressingEnv` and reads
the state there. :meth:`~SimulatorForceModel.encode` runs in the transform's inverse
pass, before the env steps, when the env is at the state the observation shows: it
takes a :meth:`~fcvp_rl.envs.DressingEnv.get_state` snapshot and returns each row's
slot index as its "latent". The transform slices latents along with the rows it
plans for (``latent[todo]``), so :meth:`~SimulatorForceModel.predict` knows which slot
each row's candidates start from. The learned-model path is untouched.

**The shadow env.** A second ``DressingEnv`` with the real env's options and
``shadow_slots`` slots (by default ``num_envs x K``: every candidate of every slot in
one batched step); each (slot, candidate) pair gets one shadow slot, the slot's state
copied in with :meth:`~fcvp_rl.envs.DressingEnv.set_state`, and the candidate is
executed. Slots step independently and the solver is deterministic, so the next force
is the one the real env then reads when it executes that candidate (the tests check it
bit for bit). With ``lookahead = H > 1`` the shadow goes on ``H - 1`` steps with the
policy's mode, ``tanh(loc)`` of ``actor`` on the shadow's observation, and the
prediction is the largest ``force`` of the ``H`` steps. The point cloud the actor sees
there may differ from the one the real env would give where the sensor draws random
numbers (noise, dropout, subsampling: one generator for the whole batch), so only
``H = 1`` is exact in every case.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from fcvp_rl.envs import DressingEnv


@dataclass(frozen=True)
class OracleConfig:
    """What :class:`~fcvp_rl.transforms.FCVPTransform` reads of a force model's config.

    Args:
        lookahead: ``H``, steps a candidate is followed for (1: the next force).
        past_actions: past executed actions read (none: the state holds the past).
    """

    lookahead: int = 1
    past_actions: int = 0


def dressing_env(env: EnvBase) -> DressingEnv:
    """The :class:`~fcvp_rl.envs.DressingEnv` under ``env``'s transforms.

    Raises:
        TypeError: for an env with no ``DressingEnv`` underneath.
    """
    base = env
    while not isinstance(base, DressingEnv) and hasattr(base, "base_env"):
        base = base.base_env
    if not isinstance(base, DressingEnv):
        raise TypeError(f"the oracle needs a DressingEnv underneath, got {type(env).__name__}")
    return base


class SimulatorForceModel:
    """The true next force of each candidate, from the simulator (see the module notes).

    Args:
        env: the env the filter acts in (a ``DressingEnv`` or any ``TransformedEnv`` of
            one, a policy view included: the oracle reads the env underneath).
        lookahead: ``H``; the prediction is the largest ``force`` over the candidate's
            step and ``H - 1`` steps of ``actor``'s mode after it.
        actor: writes ``loc`` from a ``DressingEnv`` observation (the vision actor);
            needed for ``H > 1``.
        shadow_slots: slots of the shadow env; ``None``: ``num_envs x K`` at the first
            :meth:`predict` (fewer run the pairs in chunks, at the cost of rebuilding
            the shadow's garment mix where the chunks' garments differ).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from fcvp_rl.envs import DressingEnv
        >>> env = DressingEnv(num_envs=2, garments=("gown",), settle_steps=2, substeps=10)
        >>> obs = env.reset()
        >>> oracle = SimulatorForceModel(env)
        >>> latent = oracle.encode(obs["pointcloud"], obs["point_class"], obs["point_mask"])
        >>> candidates = torch.zeros(2, 3, 6)
        >>> candidates[:, 1, 2] = 1.0  # up
        >>> force, std = oracle.predict(latent, obs["force_history"], candidates)
        >>> force.shape, bool((std == 0).all()), bool((force[:, 0] == force[:, 2]).all())
        (torch.Size([2, 3]), True, True)
        >>> nxt = env.step(obs.set("action", candidates[:, 1]))["next"]
        >>> torch.equal(nxt["force"][:, 0], force[:, 1])
        True
    """

    in_keys = ["pointcloud", "point_class", "point_mask", "force_history"]

    def __init__(
        self,
        env: EnvBase,
        lookahead: int = 1,
        actor: TensorDictModuleBase | None = None,
        shadow_slots: int | None = None,
    ) -> None:
        if lookahead < 1:
            raise ValueError(f"lookahead must be >= 1, got {lookahead}")
        if lookahead > 1 and actor is None:
            raise ValueError("lookahead > 1 follows the policy's mode: pass the actor")
        if shadow_slots is not None and shadow_slots < 1:
            raise ValueError(f"shadow_slots must be >= 1, got {shadow_slots}")
        self.env = dressing_env(env)
        self.config = OracleConfig(lookahead=int(lookahead))
        self.actor = actor
        self.shadow_slots = shadow_slots
        self.shadow: DressingEnv | None = None
        self._snapshot: TensorDict | None = None

    def encode(
        self, pointcloud: Tensor, point_class: Tensor, point_mask: Tensor, geometry=None
    ) -> Tensor:
        """Snapshots the real env's state; the latent ``(B, 1)`` is each row's slot.

        The rows must be the env's slots in order, at the env's current state (as in the
        transform's inverse pass); only their number is read.

        Raises:
            ValueError: when the rows are not one per slot.
        """
        B = self.env.num_envs
        if pointcloud.shape[0] != B:
            raise ValueError(
                f"the oracle plans for the env's {B} slots in order, got {pointcloud.shape[0]} rows"
            )
        self._snapshot = self.env.get_state()
        return torch.arange(B, device=pointcloud.device, dtype=pointcloud.dtype).unsqueeze(-1)

    @torch.no_grad()
    def predict(
        self,
        latent: Tensor,
        force_history: Tensor,
        actions: Tensor,
        past_actions: Tensor | None = None,
    ) -> tuple[Tensor, Tensor]:
        """The force each candidate leads to, ``(mean, std)`` ``(n, K)``, std zero.

        Args:
            latent: ``(n, 1)`` slot indices from :meth:`encode` (any subset, any order).
            force_history: unused: the state holds it.
            actions: ``(n, K, 6)`` candidates.
            past_actions: unused.

        Raises:
            RuntimeError: before :meth:`encode`.
        """
        if self._snapshot is None:
            raise RuntimeError("SimulatorForceModel.predict before encode: no state to start from")
        n, K, _ = actions.shape
        slot = latent[:, 0].round().long().repeat_interleave(K).cpu()
        flat = actions.reshape(n * K, -1)
        shadow = self._shadow(self.shadow_slots or self.env.num_envs * K)
        S, total = shadow.num_envs, n * K
        out = []
        for start in range(0, total, S):
            rows = torch.arange(start, min(start + S, total))
            # a short chunk fills the spare shadow slots with copies of its last pair
            rows = torch.cat([rows, rows[-1:].expand(S - len(rows))])
            force = self._rollout(shadow, slot[rows], flat[rows.to(flat.device)])
            out.append(force[: total - start])
        force = torch.cat(out).reshape(n, K).to(actions)
        return force, torch.zeros_like(force)

    def _shadow(self, slots: int) -> DressingEnv:
        if self.shadow is None or self.shadow.num_envs != slots:
            env = self.env
            self.shadow = DressingEnv(
                num_envs=slots,
                physics=env.physics,
                scenario=env.scenario,
                task=env.task_config,
                sensor=env.sensor_config,
                cloth=env.cloth_config,
                device=env.device,
            )
        return self.shadow

    def _rollout(self, shadow: DressingEnv, slot: Tensor, action: Tensor) -> Tensor:
        """The largest ``force`` ``(S,)`` over ``H`` shadow steps from the slots' states."""
        shadow.set_state(self._snapshot[slot.to(self._snapshot.device)])
        td = self._step(shadow, action)
        force = td["force"][:, 0]
        for _ in range(self.config.lookahead - 1):
            with set_exploration_type(ExplorationType.DETERMINISTIC):  # no global RNG draw
                loc = self.actor(td)["loc"]
            td = self._step(shadow, loc.tanh())
            force = torch.maximum(force, td["force"][:, 0])
        return force

    @staticmethod
    def _step(shadow: DressingEnv, action: Tensor) -> TensorDictBase:
        td = TensorDict(action=action.to(shadow.device), batch_size=[shadow.num_envs])
        return shadow.step(td)["next"]

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(lookahead={self.config.lookahead}, "
            f"shadow_slots={self.shadow_slots})"
        )


__all__ = ["OracleConfig", "SimulatorForceModel", "dressing_env"]
