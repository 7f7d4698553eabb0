"""Reference scenes that check the solver's physics (tests, benchmarks, demos).

Each builder returns a :class:`Scene`: a model, a solver, an initial state,
colliders, and the gripper's scripted path. They involve no garment or body
models, only tubes, sheets and capsules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
from tensordict import TensorDict
from torch import Tensor

from .colliders import Colliders, capsule_sdf
from .mesh import ClothMesh, grid_mesh, tube_mesh
from .model import ClothModel, ClothParams
from .rotations import axis_angle_to_quat, quat_mul
from .solver import ClothSolver


@dataclass
class Scene:
    """A ready-to-step cloth scene, batched over ``B`` envs.

    Attributes:
        solver: the solver (its ``model`` holds the garments).
        state: the initial state.
        colliders: constant colliders.
        mesh: the (shared) mesh.
        info: scene-specific numbers (geometry, path speed, ...).
    """

    solver: ClothSolver
    state: TensorDict
    colliders: Colliders
    mesh: ClothMesh
    info: dict = field(default_factory=dict)

    def hold(self, state: TensorDict) -> tuple[TensorDict, TensorDict]:
        """One step with the gripper held at its last commanded pose."""
        return self.solver.step(state, state["target_pos"], state["target_quat"], self.colliders)

    def hold_for(self, steps: int, last: int, read) -> tuple[TensorDict, Tensor]:
        """Holds the gripper ``steps`` steps from :attr:`state`; returns the final state
        and the mean of ``read(forces)`` over the ``last`` steps."""
        state, readings = self.state, []
        for step in range(steps):
            state, forces = self.hold(state)
            if step >= steps - last:
                readings.append(read(forces))
        return state, torch.stack(readings).mean(0)


def min_capsule_distance(pos: Tensor, colliders: Colliders) -> float:
    """Smallest signed distance of any point ``(B, N, 3)`` to any capsule (< 0 inside)."""
    return min(
        capsule_sdf(
            pos,
            colliders.capsule_a[:, c, None],
            colliders.capsule_b[:, c, None],
            colliders.capsule_radius[:, c, None],
        )[0]
        .min()
        .item()
        for c in range(colliders.num_capsules)
    )


def _rotate_mesh(mesh: ClothMesh, rot: Tensor, shift: Tensor) -> ClothMesh:
    verts = mesh.vertices.double() @ rot.double().T + shift.double()
    return ClothMesh.from_triangles(verts, mesh.triangles)


def _solver(mesh, pins, params, num_envs, device, **solver_kw) -> ClothSolver:
    model = ClothModel.from_meshes(
        mesh,
        pins,
        params,
        num_envs=num_envs,
        relaxation=solver_kw.pop("relaxation", 1.5),
        device=device,
    )
    return ClothSolver(model, **solver_kw)


def hanging_tube(
    num_envs: int = 1,
    radius: float = 0.07,
    length: float = 0.5,
    n_around: int = 16,
    n_along: int = 25,
    params: ClothParams | None = None,
    device: str | torch.device = "cpu",
    **solver_kw,
) -> Scene:
    """A vertical sleeve held by a 3-particle patch on its top rim.

    The tube's axis points down from the origin; the gripper sits at the rim.
    """
    tube = tube_mesh(radius, length, n_around, n_along)
    down = torch.tensor([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # x axis -> -z
    mesh = _rotate_mesh(tube, down, torch.zeros(3))
    pins = torch.tensor([0, 1, n_around - 1])
    solver = _solver(mesh, pins, params or ClothParams(), num_envs, device, **solver_kw)
    colliders = Colliders.build(num_envs, device=device)
    return Scene(solver, solver.init_state(), colliders, mesh)


def draped_sheet(
    num_envs: int = 1,
    size: float = 0.4,
    n: int = 21,
    capsule_radius: float = 0.05,
    params: ClothParams | None = None,
    device: str | torch.device = "cpu",
    **solver_kw,
) -> Scene:
    """A free sheet (no grasp) dropped centred onto a long horizontal capsule along y."""
    params = params or ClothParams()
    lift = torch.tensor([0.0, 0.0, capsule_radius + params.thickness + 0.01])
    mesh = _rotate_mesh(grid_mesh(size, size, n, n), torch.eye(3), lift)
    solver = _solver(mesh, torch.zeros(0, dtype=torch.long), params, num_envs, device, **solver_kw)
    half = size  # the capsule sticks out of both sides of the sheet
    a = torch.tensor([0.0, -half, 0.0]).expand(num_envs, 1, 3)
    b = torch.tensor([0.0, half, 0.0]).expand(num_envs, 1, 3)
    colliders = Colliders.build(
        num_envs, capsules=(a, b, torch.full((num_envs, 1), capsule_radius)), device=device
    )
    return Scene(solver, solver.init_state(), colliders, mesh)


def bent_arm(
    num_envs: int = 1,
    bend_deg: float = 90.0,
    forearm: float = 0.28,
    upper_arm: float = 0.28,
    radius: float = 0.04,
    torso_radius: float = 0.12,
) -> tuple[Colliders, dict]:
    """Forearm, upper arm and torso capsules (colliders 0, 1, 2).

    The forearm runs along +x from the hand at the origin to the elbow; the
    upper arm is bent up by ``bend_deg`` in the xz plane; a vertical torso
    touches the shoulder, so a sleeve cannot slide off the arm's end.
    """
    ang = math.radians(bend_deg)
    hand = torch.zeros(3)
    elbow = torch.tensor([forearm, 0.0, 0.0])
    shoulder = elbow + upper_arm * torch.tensor([math.cos(ang), 0.0, math.sin(ang)])
    torso = shoulder + torch.tensor([torso_radius, 0.0, 0.0])
    torso_lo = torso - torch.tensor([0.0, 0.0, 0.5])
    torso_hi = torso + torch.tensor([0.0, 0.0, 0.1])
    a = torch.stack([hand, elbow, torso_lo]).expand(num_envs, 3, 3)
    b = torch.stack([elbow, shoulder, torso_hi]).expand(num_envs, 3, 3)
    r = torch.tensor([radius, radius, torso_radius]).expand(num_envs, 3)
    info = {"hand": hand, "elbow": elbow, "shoulder": shoulder, "radius": radius}
    return Colliders.build(num_envs, capsules=(a, b, r)), info


def sleeve_on_bent_arm(
    num_envs: int = 1,
    bend_deg: float = 90.0,
    sleeve_radius: float = 0.075,
    sleeve_length: float = 0.3,
    n_around: int = 20,
    n_along: int = 20,
    params: ClothParams | None = None,
    device: str | torch.device = "cpu",
    **solver_kw,
) -> Scene:
    """A sleeve around the forearm of :func:`bent_arm`, held at the top of its
    shoulder-side rim, like a gripper holding a sleeve's seam.

    The sleeve spans ``x`` in ``[-0.08, sleeve_length - 0.08]`` around the forearm axis.
    """
    colliders, info = bent_arm(num_envs, bend_deg)
    tube = tube_mesh(sleeve_radius, sleeve_length, n_around, n_along)
    mesh = _rotate_mesh(tube, torch.eye(3), torch.tensor([-0.08, 0.0, 0.0]))
    last_ring = (n_along - 1) * n_around
    pins = torch.tensor([last_ring, last_ring + 1, last_ring + n_around - 1])
    solver = _solver(mesh, pins, params or ClothParams(), num_envs, device, **solver_kw)
    info.update(sleeve_radius=sleeve_radius, bend_deg=bend_deg)
    return Scene(solver, solver.init_state(), colliders.to(device), mesh, info)


def random_pin_motion(
    state: TensorDict,
    generator: torch.Generator,
    max_translation: float = 0.05,
    max_rotation_deg: float = 10.0,
) -> tuple[Tensor, Tensor]:
    """A random gripper command: a translation up to ``max_translation`` metres
    and a rotation up to ``max_rotation_deg`` degrees from the last command."""
    B = state.batch_size[0]
    dev = state.device

    def rand_vec(scale: float) -> Tensor:
        direction = torch.randn(B, 3, generator=generator).to(dev)
        direction = direction / direction.norm(dim=-1, keepdim=True)
        return direction * scale * torch.rand(B, 1, generator=generator).to(dev)

    pos = state["target_pos"] + rand_vec(max_translation)
    quat = quat_mul(
        axis_angle_to_quat(rand_vec(math.radians(max_rotation_deg))), state["target_quat"]
    )
    return pos, quat
