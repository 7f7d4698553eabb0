"""The interface every cloth backend implements, and what they share.

A backend steps a :class:`~fcvp_rl.envs.cloth.model.ClothModel` on checked inputs:
:class:`~fcvp_rl.envs.cloth.torch_backend.TorchBackend` (any device, optionally
compiled), :class:`~fcvp_rl.envs.cloth.cpp_backend.CppBackend` (the same substeps
in C++) and :class:`~fcvp_rl.envs.cloth.chunked.ChunkedBackend` (chunks of envs
in threads, one backend each). :class:`~fcvp_rl.envs.cloth.ClothSolver` checks
inputs and hands them to its backend.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import torch
from tensordict import TensorDict
from torch import Tensor

from .colliders import Colliders
from .model import ClothModel

GRAVITY = (0.0, 0.0, -9.81)


@dataclass(frozen=True)
class StepConfig:
    """How an env step is divided (see :class:`~fcvp_rl.envs.cloth.ClothSolver`).

    Args:
        dt: simulated seconds per env step.
        substeps: XPBD substeps per env step.
        iterations: constraint iterations per substep.
        edge_collision: collide mesh edges and keep faces on their side of capsules.

    Raises:
        ValueError: for ``substeps`` or ``iterations`` below 1, or ``dt <= 0``.

    Examples:
        >>> StepConfig(dt=0.1, substeps=20).h(torch.device("cpu"))
        tensor(0.0050)
    """

    dt: float = 0.1
    substeps: int = 20
    iterations: int = 1
    edge_collision: bool = True

    def __post_init__(self) -> None:
        if self.iterations < 1:
            raise ValueError(f"need iterations >= 1, got {self.iterations}")
        if self.substeps < 1 or not self.dt > 0:
            raise ValueError(f"need substeps >= 1 and dt > 0, got {self.substeps}, {self.dt}")

    def h(self, device: torch.device) -> Tensor:
        """The substep length, a float32 scalar: every table and substep uses this value."""
        return torch.tensor(self.dt / self.substeps, device=device)

    def fracs(self, device: torch.device) -> Tensor:
        """``(S,)`` the fraction of the step done after each substep."""
        S = self.substeps
        return torch.arange(1, S + 1, device=device, dtype=torch.float32) / S


class Backend(abc.ABC):
    """Steps one model; inputs are checked (finite, shaped, on the model's device).

    Args:
        model: the envs it steps.
        config: how a step is divided.
    """

    name: str
    """``"torch"`` or ``"cpp"``: whose substeps run."""

    def __init__(self, model: ClothModel, config: StepConfig) -> None:
        self.model = model
        self.config = config

    @property
    def compiles(self) -> bool:
        """Whether a new input shape compiles code (not thread-safe), so a caller
        stepping several backends in threads steps a new shape serially first."""
        return False

    @abc.abstractmethod
    def advance(
        self, state: TensorDict, target_pos: Tensor, target_quat: Tensor, colliders: Colliders
    ) -> tuple[TensorDict, TensorDict]:
        """One env step: see :meth:`~fcvp_rl.envs.cloth.ClothSolver.step`."""


def capsule_path(colliders: Colliders, config: StepConfig) -> tuple[Tensor, Tensor] | None:
    """Where moving capsules are at the substeps' boundaries: ``(S + 1, B, Nc, 3)`` axis
    end points ``a`` and ``b``, from the step's start (``a - dt * vel``) to its end (the
    colliders' poses, exactly), linear in time; ``None`` for static colliders. Every
    backend reads its substeps' capsules (and their displacements, successive
    differences) from these tables, so they move the same.
    """
    if not colliders.moving:
        return None
    dev = colliders.capsule_a.device
    fracs = torch.cat([torch.zeros(1, device=dev), config.fracs(dev)])
    back = ((1.0 - fracs) * config.dt).view(-1, 1, 1, 1)
    return (
        colliders.capsule_a.unsqueeze(0) - back * colliders.capsule_vel_a.unsqueeze(0),
        colliders.capsule_b.unsqueeze(0) - back * colliders.capsule_vel_b.unsqueeze(0),
    )


def step_results(
    state: TensorDict,
    target_pos: Tensor,
    target_quat: Tensor,
    motion: tuple[Tensor, Tensor, Tensor, Tensor],
    force_sums: tuple[Tensor, Tensor, Tensor],
    sides_undone: Tensor,
    substeps: int,
) -> tuple[TensorDict, TensorDict]:
    """The new state and the step's forces, as every backend returns them.

    Args:
        state: the state the step started from (its grasp offsets carry over).
        target_pos: ``(B, 3)`` the step's command, the new state's last command.
        target_quat: ``(B, 4)``, normalised.
        motion: positions, velocities, gripper position and velocity, laid out
            ``(..., 3)``.
        force_sums: pin, contact vector and contact magnitude forces summed over
            the ``substeps``; the forces are their means.
        sides_undone: ``(B,)`` face-axis crossings the keep-sides rule undid over
            the substeps (a count, returned as it is).
        substeps: substeps per step.
    """
    pos, vel, grip_pos, grip_vel = (t.contiguous() for t in motion)
    B, dev = pos.shape[0], pos.device
    new_state = TensorDict(
        {
            "pos": pos,
            "vel": vel,
            "grip_pos": grip_pos,
            "grip_vel": grip_vel,
            "pin_offset": state["pin_offset"],
            "target_pos": target_pos,
            "target_quat": target_quat,
        },
        batch_size=[B],
        device=dev,
    )
    f_pin, f_vec, f_mag = (f / substeps for f in force_sums)
    forces = TensorDict(
        {
            "pin_force": f_pin,
            "contact_force": f_vec,
            "contact_force_mag": f_mag,
            "sides_undone": sides_undone,
        },
        batch_size=[B],
        device=dev,
    )
    return new_state, forces
