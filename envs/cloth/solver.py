"""Batched XPBD cloth with an impedance-controlled gripper and measured forces.

One env step of ``dt`` seconds is ``substeps`` XPBD substeps with one
constraint iteration each ("small steps", Macklin et al. 2019). Per substep:

1. predict: velocity damping, gravity, speed cap, explicit position update;
2. gripper: a proxy body (gravity-compensated, like a robot's impedance
   controller) is pulled to the commanded pose by a compliant XPBD pin; the
   grasped patch of cloth moves with it as one rigid body;
3. stretch, shear, bending (and optional tether) distance constraints: the
   stretch edges between free particles Gauss-Seidel, colour by colour, the rest
   Jacobi with a per-constraint relaxation ``omega / max(n_i, n_j)``; both keep the
   corrections momentum-conserving, so measured forces balance exactly;
4. swept (continuous) collision of the grasped patch's motion against the
   colliders, collide-and-slide with Coulomb friction: a gripper cannot drag
   cloth through a limb, however hard it pulls;
5. discrete collision of every other particle with a thickness margin and
   Coulomb friction (static and dynamic), collider by collider; then (with
   ``edge_collision``) every mesh edge against its nearest capsule, and the
   keep-sides rule: no triangle may newly cross a capsule's axis;
6. velocities from positions.

Forces come from the corrections the solver applied, ``f = m dx / h^2``,
averaged over the substeps of the step.

The torch code below is the reference; ``backend="cpp"`` runs the same substeps
from ``csrc/substeps.cpp`` (see :mod:`.native`), and the tests compare the two.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import torch
from tensordict import TensorDict
from torch import Tensor

from .colliders import (
    Colliders,
    box_sdf,
    box_time_of_impact,
    capsule_sdf,
    capsule_time_of_impact,
    segment_capsule_sdf,
    segment_crosses_triangle,
)
from .mesh import ClothMesh
from .native import NativeSubsteps
from .rotations import quat_to_matrix, slerp

_EPS = 1e-9
FACE_CANDIDATES = 64  # faces per env tested against the limbs' axes, the nearest to crossing
SIDE_PASSES = 3


@dataclass
class ClothParams:
    """Physical parameters of one garment and the gripper that holds it.

    Args:
        density: areal density, kg/m^2 (cotton shirting ~0.15-0.3).
        stretch_modulus: in-plane (2D) Young's modulus ``E * thickness``, N/m.
            An edge of rest length ``L`` carrying area ``A`` gets the spring
            constant ``k = modulus * A / L^2`` (equal strain energy density),
            compliance ``1 / k``.
        bend_modulus: the same mapping for the distance constraint across each
            hinge (opposite vertices of two triangles), N/m; keep it well
            below ``stretch_modulus``.
        stiffness_scale: multiplies both moduli (the elastic garment family).
        damping: velocity damping rate, 1/s (air drag and internal losses).
        friction_static: Coulomb coefficient below which contact sticks.
        friction_dynamic: Coulomb coefficient while sliding.
        thickness: collision margin kept between cloth and colliders, m.
        grip_stiffness: impedance of the gripper, N/m; ``math.inf`` pins hard.
        grip_damping: damper of the gripper relative to its target, N s/m.
        grip_mass: proxy mass of the gripper body, kg.
        tether_slack: ``None`` for no tethers; otherwise every particle may be
            at most ``(1 + slack)`` times its rest geodesic distance from the
            nearest grasped particle.
        max_speed: particle speed cap, m/s (a safety net, far above dressing
            speeds).

    Examples:
        >>> ClothParams(density=0.3).stretch_modulus
        500.0
    """

    density: float = 0.2
    stretch_modulus: float = 500.0
    bend_modulus: float = 1.0
    stiffness_scale: float = 1.0
    damping: float = 0.5
    friction_static: float = 0.5
    friction_dynamic: float = 0.4
    thickness: float = 0.005
    grip_stiffness: float = 200.0
    grip_damping: float = 12.0
    grip_mass: float = 0.2
    tether_slack: float | None = None
    max_speed: float = 10.0

    def __post_init__(self) -> None:
        positive = (
            "density",
            "stretch_modulus",
            "stiffness_scale",
            "grip_stiffness",
            "grip_mass",
            "max_speed",
        )
        for name in positive:
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"ClothParams.{name} must be > 0, got {value}")
        for name in (
            "bend_modulus",
            "damping",
            "friction_static",
            "friction_dynamic",
            "thickness",
            "grip_damping",
        ):
            value = getattr(self, name)
            if not value >= 0 or math.isinf(value):
                raise ValueError(f"ClothParams.{name} must be finite and >= 0, got {value}")
        if self.tether_slack is not None and not self.tether_slack >= 0:
            raise ValueError(f"ClothParams.tether_slack must be >= 0, got {self.tether_slack}")


def _geodesic_from(mesh: ClothMesh, sources: Tensor) -> Tensor:
    """Edge-graph distances ``(len(sources), P)`` from each source vertex."""
    i, j = mesh.edges.unbind(-1)
    length = (mesh.vertices[i] - mesh.vertices[j]).norm(dim=-1)
    dist = torch.full((len(sources), mesh.num_particles), math.inf)
    dist[torch.arange(len(sources)), sources] = 0.0
    src = torch.cat([i, j])
    dst = torch.cat([j, i])
    step = torch.cat([length, length])
    for _ in range(mesh.num_particles):  # Bellman-Ford, vectorised over edges and sources
        cand = dist[:, src] + step
        new = dist.scatter_reduce(1, dst.expand_as(cand), cand, reduce="amin")
        if torch.equal(new, dist):
            break
        dist = new
    return dist


def _planar(t: Tensor) -> Tensor:
    """A row-major copy of ``t``, size-1 dims included: ``contiguous()`` keeps a
    transposed ``(3, 1)`` as it is, and compiled code guards on those strides too
    (a B=1 batch recompiled the substep on its second call)."""
    return torch.empty(t.shape, dtype=t.dtype, device=t.device).copy_(t)


def _color_edges(pairs: Tensor) -> Tensor:
    """Greedy edge colouring: ``(E,)`` colours such that no two edges of one colour
    share a particle (at most ``2 * max_degree - 1`` colours)."""
    used: dict[int, int] = {}  # particle -> bitmask of the colours at it
    colors = []
    for i, j in pairs.tolist():
        taken = used.get(i, 0) | used.get(j, 0)
        c = (~taken & (taken + 1)).bit_length() - 1  # lowest free colour
        used[i] = used.get(i, 0) | (1 << c)
        used[j] = used.get(j, 0) | (1 << c)
        colors.append(c)
    return torch.tensor(colors, dtype=torch.long)


def _padded(largest: int, size: int | None, name: str) -> int:
    """``size`` (``largest`` where ``None``), checked to hold ``largest``."""
    if size is None:
        return largest
    if size < largest:
        raise ValueError(f"{name}={size} is smaller than the largest, {largest}")
    return size


@dataclass
class ClothModel:
    """Static, batched description of ``B`` garments: topology, masses, parameters.

    Envs may hold different meshes; particle and pin counts are padded to the
    largest (or to given sizes). Build it with :meth:`from_meshes`, or join models
    with :meth:`stack`.
    """

    num_envs: int
    num_particles: int
    num_pins: int
    rest_positions: Tensor  # (B, P, 3)
    mass: Tensor  # (B, P), cloth mass of each particle (0 for padding)
    inv_mass: Tensor  # (B, P), 1/M of the gripper body for grasped particles, 0 for padding
    free: Tensor  # (B, P) bool: simulated particle, neither grasped nor padding
    con_i: Tensor  # (N,) flat particle index b * P + i
    con_j: Tensor
    con_rest: Tensor
    con_compliance: Tensor
    con_relax: Tensor
    con_unilateral: Tensor  # bool: tethers only resist stretching
    con_color: Tensor  # (N,) long: Gauss-Seidel colour of a stretch edge, -1 for Jacobi
    edges: Tensor  # (B, E, 2) mesh edges, particle indices within the env (padding: 0, 0)
    faces: Tensor  # (B, T, 3) triangles, particle indices within the env (padding: 0, 0, 0)
    pin_index: Tensor  # (B, K) particle index within the env (0 for padding)
    pin_mask: Tensor  # (B, K) bool
    body_mass: Tensor  # (B,) gripper proxy mass + grasped cloth mass
    patch_mass: Tensor  # (B,)
    params: TensorDict  # per-env scalars, batch [B]
    params_list: list[ClothParams] = field(repr=False)

    @property
    def device(self) -> torch.device:
        return self.mass.device

    @property
    def cloth_mass(self) -> Tensor:
        """``(B,)`` total cloth mass of each env, kg."""
        return self.mass.sum(-1)

    @classmethod
    def from_meshes(
        cls,
        meshes: ClothMesh | Sequence[ClothMesh],
        pin_indices: Tensor | Sequence[Tensor],
        params: ClothParams | Sequence[ClothParams] = ClothParams(),  # noqa: B008
        num_envs: int | None = None,
        relaxation: float = 1.5,
        gauss_seidel: bool = True,
        device: torch.device | str = "cpu",
        num_particles: int | None = None,
        num_pins: int | None = None,
    ) -> ClothModel:
        """Builds the batched model.

        Args:
            meshes: one mesh for every env, or a sequence of ``B`` meshes.
            pin_indices: the grasped particles (1D long tensor), shared or per env.
            params: shared or per-env :class:`ClothParams`.
            num_envs: ``B`` when everything above is shared.
            relaxation: Jacobi over-relaxation ``omega`` (1.5 converges faster than 1
                and stays stable; 3 diverges).
            gauss_seidel: solve the stretch edges between free particles
                Gauss-Seidel, colour by colour (edges of one colour share no
                particle, so each colour is one batched projection); the bending
                pairs, tethers and edges at the grasp stay Jacobi. Jacobi's
                averaging leaves light cloth soft under a concentrated load
                (``~ omega m / h^2`` per particle): a fingertip then stretches a
                cardigan's sleeve around itself. Colouring made it 4-5x stiffer
                per substep.
            device: torch device for every tensor.
            num_particles: pad particles to this ``P`` (default: the largest mesh's).
            num_pins: pad the grasped patches to this ``K`` (default: the largest).

        Raises:
            ValueError: on inconsistent env counts, bad pin indices, or a padding
                smaller than the largest mesh or patch.

        Examples:
            >>> from fcvp_rl.envs.cloth import tube_mesh
            >>> mesh = tube_mesh(0.06, 0.3, 12, 10)
            >>> model = ClothModel.from_meshes(mesh, torch.arange(12), num_envs=4)
            >>> model.num_envs, model.num_particles, model.num_pins
            (4, 120, 12)
        """

        def as_list(x, kind):  # None where one value is shared by every env
            return None if isinstance(x, kind) else list(x)

        mesh_list = as_list(meshes, ClothMesh)
        pin_list = as_list(pin_indices, Tensor)
        param_list = as_list(params, ClothParams)
        sizes = {len(x) for x in (mesh_list, pin_list, param_list) if x is not None}
        if num_envs is not None:
            sizes.add(num_envs)
        if len(sizes) > 1:
            raise ValueError(f"inconsistent numbers of envs: {sorted(sizes)}")
        if not sizes:
            raise ValueError("num_envs is required when meshes, pins and params are shared")
        num = sizes.pop()
        mesh_list = mesh_list or [meshes] * num
        pin_list = pin_list or [pin_indices] * num
        param_list = param_list or [params] * num

        P = _padded(max(m.num_particles for m in mesh_list), num_particles, "num_particles")
        K = _padded(max(len(p) for p in pin_list), num_pins, "num_pins")
        rest = torch.zeros(num, P, 3)
        mass = torch.zeros(num, P)
        inv_mass = torch.zeros(num, P)
        free = torch.zeros(num, P, dtype=torch.bool)
        pin_index = torch.zeros(num, K, dtype=torch.long)
        pin_mask = torch.zeros(num, K, dtype=torch.bool)
        body_mass = torch.zeros(num)
        patch_mass = torch.zeros(num)
        cons: list[tuple[Tensor, ...]] = []
        edges: list[Tensor] = []
        faces: list[Tensor] = []
        for b, (mesh, pins, prm) in enumerate(zip(mesh_list, pin_list, param_list, strict=True)):
            pins = torch.as_tensor(pins, dtype=torch.long).flatten()
            n = mesh.num_particles
            if len(pins) and (pins.min() < 0 or pins.max() >= n):
                raise ValueError(f"env {b}: pin indices must lie in [0, {n})")
            if len(torch.unique(pins)) != len(pins):
                raise ValueError(f"env {b}: pin indices repeat")
            rest[b, :n] = mesh.vertices
            mass[b, :n] = prm.density * mesh.vertex_area
            patch_mass[b] = mass[b, pins].sum()
            body_mass[b] = prm.grip_mass + patch_mass[b]
            inv_mass[b, :n] = 1.0 / mass[b, :n]
            inv_mass[b, pins] = 1.0 / body_mass[b]
            free[b, :n] = True
            free[b, pins] = False
            pin_index[b, : len(pins)] = pins
            pin_mask[b, : len(pins)] = True

            edges.append(mesh.edges)
            faces.append(mesh.triangles)
            # (pairs, area or max length, modulus, unilateral, counts towards relaxation)
            scale = prm.stiffness_scale
            groups = [
                (mesh.edges, mesh.edge_area, prm.stretch_modulus * scale, False, True),
                (mesh.bend_pairs, mesh.bend_area / 3, prm.bend_modulus * scale, False, False),
            ]
            if prm.tether_slack is not None:
                reach, nearest = _geodesic_from(mesh, pins).min(0)
                others = torch.nonzero(~torch.isin(torch.arange(n), pins)).flatten()
                tether = torch.stack([others, pins[nearest[others]]], -1)
                groups.append((tether, reach[others] * (1 + prm.tether_slack), 0.0, True, True))
            for pairs, area_or_len, modulus, unilateral, stiff in groups:
                if len(pairs) == 0:
                    continue
                i, j = pairs[:, 0], pairs[:, 1]
                if unilateral:
                    rest_len = area_or_len
                    compliance = torch.zeros_like(rest_len)
                else:
                    rest_len = (mesh.vertices[i] - mesh.vertices[j]).norm(dim=-1)
                    k = modulus * area_or_len / rest_len**2
                    compliance = torch.where(k > 0, 1.0 / k.clamp(min=1e-30), math.inf)
                flag = torch.ones(len(i), dtype=torch.bool)
                color = torch.full((len(i),), -1, dtype=torch.long)
                if gauss_seidel and pairs is mesh.edges:
                    both_free = free[b, i] & free[b, j]
                    color[both_free] = _color_edges(pairs[both_free])
                cons.append(
                    (
                        i + b * P,
                        j + b * P,
                        rest_len,
                        compliance,
                        flag & unilateral,
                        flag & stiff,
                        color,
                    )
                )
        con_i, con_j, con_rest, con_compliance, con_unilateral, con_stiff, con_color = (
            torch.cat([c[k] for c in cons]) for k in range(7)
        )
        con_rest, con_compliance = con_rest.float(), con_compliance.float()
        # Relaxation from the number of stiff (stretch/tether) constraints at each end; one
        # factor per constraint keeps sum(m dx) = 0, so measured forces balance. Grasped
        # particles are one heavy rigid body that barely moves per constraint: counting the
        # constraints (tethers!) anchored there would starve the edges that carry the load.
        # Edges solved Gauss-Seidel are projected whole and do not count.
        jacobi = con_stiff & (con_color < 0)
        count = torch.bincount(torch.cat([con_i[jacobi], con_j[jacobi]]), minlength=num * P).float()
        count = torch.where(free.flatten(), count, torch.ones_like(count)).clamp(min=1)
        con_relax = relaxation / torch.maximum(count[con_i], count[con_j])
        keep = torch.isfinite(con_compliance)
        table = {
            "damping": [p.damping for p in param_list],
            "friction_static": [p.friction_static for p in param_list],
            "friction_dynamic": [p.friction_dynamic for p in param_list],
            "thickness": [p.thickness for p in param_list],
            "grip_compliance": [1.0 / p.grip_stiffness for p in param_list],
            "grip_damping": [p.grip_damping for p in param_list],
            "max_speed": [p.max_speed for p in param_list],
        }
        prm_td = TensorDict({k: torch.tensor(v) for k, v in table.items()}, batch_size=[num])
        model = cls(
            num_envs=num,
            num_particles=P,
            num_pins=K,
            rest_positions=rest,
            mass=mass,
            inv_mass=inv_mass,
            free=free,
            con_i=con_i[keep],
            con_j=con_j[keep],
            con_rest=con_rest[keep],
            con_compliance=con_compliance[keep],
            con_relax=con_relax[keep],
            con_unilateral=con_unilateral[keep],
            con_color=con_color[keep],
            edges=torch.nn.utils.rnn.pad_sequence(edges, batch_first=True),
            faces=torch.nn.utils.rnn.pad_sequence(faces, batch_first=True),
            pin_index=pin_index,
            pin_mask=pin_mask,
            body_mass=body_mass,
            patch_mass=patch_mass,
            params=prm_td,
            params_list=param_list,
        )
        return model.to(device)

    @classmethod
    def stack(
        cls,
        models: Sequence[ClothModel],
        num_particles: int | None = None,
        num_pins: int | None = None,
    ) -> ClothModel:
        """One batched model of ``models``' envs, in order: the inverse of :meth:`chunk`.

        No table is recomputed: the flat constraint indices are re-indexed and the
        per-env arrays padded, so stacking cached single-env models is cheap. Gauss-Seidel
        colours of different envs merge (envs share no particles) and the relaxation
        factors are per env, so every env steps as it did in its own model.

        Args:
            models: models of any batch size, on one device.
            num_particles: pad particles to this ``P`` (default: the largest model's).
            num_pins: pad the grasped patches to this ``K`` (default: the largest).

        Raises:
            ValueError: for no models, models on different devices, or a padding
                smaller than a model's.

        Examples:
            >>> from fcvp_rl.envs.cloth import grid_mesh, tube_mesh
            >>> tube = ClothModel.from_meshes(tube_mesh(0.06, 0.3, 12, 10), torch.arange(3),
            ...                               num_envs=1)
            >>> sheet = ClothModel.from_meshes(grid_mesh(0.3, 0.3, 9, 9), torch.arange(2),
            ...                                num_envs=2)
            >>> model = ClothModel.stack([tube, sheet], num_particles=128)
            >>> model.num_envs, model.num_particles, model.num_pins
            (3, 128, 3)
        """
        models = list(models)
        if not models:
            raise ValueError("need at least one model to stack")
        if len({m.device for m in models}) > 1:
            raise ValueError(f"models are on different devices: {[m.device for m in models]}")
        P = _padded(max(m.num_particles for m in models), num_particles, "num_particles")
        K = _padded(max(m.num_pins for m in models), num_pins, "num_pins")
        E = max(m.edges.shape[1] for m in models)
        T = max(m.faces.shape[1] for m in models)

        def pad(t: Tensor, size: int) -> Tensor:  # zeros (padding) up to `size` along dim 1
            shape = (t.shape[0], size - t.shape[1], *t.shape[2:])
            return torch.cat([t, t.new_zeros(shape)], 1)

        def flat(index: Tensor, m: ClothModel, first_env: int) -> Tensor:
            return (index // m.num_particles + first_env) * P + index % m.num_particles

        starts = [0]  # first env of each model
        for m in models[:-1]:
            starts.append(starts[-1] + m.num_envs)
        per_env = {
            "rest_positions": P,
            "mass": P,
            "inv_mass": P,
            "free": P,
            "edges": E,
            "faces": T,
            "pin_index": K,
            "pin_mask": K,
        }
        return cls(
            num_envs=sum(m.num_envs for m in models),
            num_particles=P,
            num_pins=K,
            con_i=torch.cat([flat(m.con_i, m, b) for m, b in zip(models, starts, strict=True)]),
            con_j=torch.cat([flat(m.con_j, m, b) for m, b in zip(models, starts, strict=True)]),
            **{
                name: torch.cat([getattr(m, name) for m in models])
                for name in (
                    "con_rest",
                    "con_compliance",
                    "con_relax",
                    "con_unilateral",
                    "con_color",
                    "body_mass",
                    "patch_mass",
                )
            },
            **{
                name: torch.cat([pad(getattr(m, name), size) for m in models])
                for name, size in per_env.items()
            },
            params=torch.cat([m.params for m in models]),
            params_list=[p for m in models for p in m.params_list],
        )

    def chunk(self, start: int, stop: int) -> ClothModel:
        """The model of envs ``start:stop`` alone (same padding ``P``, ``K``); :meth:`stack`
        joins chunks back."""
        if not 0 <= start < stop <= self.num_envs:
            raise ValueError(f"need 0 <= start < stop <= {self.num_envs}, got {start}, {stop}")
        P = self.num_particles
        lo, hi = start * P, stop * P
        own = (self.con_i >= lo) & (self.con_i < hi)  # constraints never span envs
        per_con = {
            name: getattr(self, name)[own]
            for name in ("con_rest", "con_compliance", "con_relax", "con_unilateral", "con_color")
        }
        per_env = {
            name: getattr(self, name)[start:stop]
            for name in (
                "rest_positions",
                "mass",
                "inv_mass",
                "free",
                "edges",
                "faces",
                "pin_index",
                "pin_mask",
                "body_mass",
                "patch_mass",
                "params",
            )
        }
        return ClothModel(
            num_envs=stop - start,
            num_particles=P,
            num_pins=self.num_pins,
            con_i=self.con_i[own] - lo,
            con_j=self.con_j[own] - lo,
            params_list=self.params_list[start:stop],
            **per_con,
            **per_env,
        )

    def to(self, device: torch.device | str) -> ClothModel:
        moved = {
            k: (v.to(device) if isinstance(v, Tensor | TensorDict) else v)
            for k, v in self.__dict__.items()
        }
        return ClothModel(**moved)


class ClothSolver:
    """Steps a :class:`ClothModel` forward, env-batched, on any torch device.

    The solver is functional: :meth:`step` returns a new state and never
    modifies its inputs, so an env can keep cached states (settled garments)
    and reset any subset of the batch with ``state[idx] = cached[idx]``.

    Args:
        model: the batched garments.
        dt: simulated seconds per env step.
        substeps: XPBD substeps per env step. 20 at ``dt = 0.1`` keeps particle
            corrections well below limb radii.
        iterations: Jacobi constraint iterations per substep; stretch under load
            falls roughly in proportion (1 is cheapest, 2 halves the sag).
        compile: compile the substep with ``torch.compile`` (3-5x faster on
            CPU); falls back to eager with a warning if compilation fails.
        kernel_threads: CPU threads of the compiled kernels (inductor's
            ``cpp.threads``); ``None`` uses torch's. A substep is many small
            kernels, which on a 2-core machine ran 1.8x faster (B=1) and 1.25x
            faster (B=16) on one thread than on two.
        edge_collision: collide mesh edges with capsules and keep every triangle on
            its side of each capsule's axis (see :meth:`_keep_sides`): without it a
            capsule thinner than the mesh spacing slips between particles. About
            2.5x the cost of a substep without it.
        backend: ``"torch"`` (any device; ``compile`` applies) or ``"cpp"``: the same
            substeps in C++ (:mod:`~fcvp_rl.envs.cloth.native`, CPU only, built in
            seconds on first use and cached), which tests exactly the faces that
            may cross an axis instead of ``FACE_CANDIDATES`` per env.
        workers: step the batch as this many chunks of envs, each in its own
            thread (at most one chunk per env). Compiled CPU kernels release the
            GIL, so on 2 cores 2 workers ran a 16-env batch 1.5-1.8x faster; each
            chunk compiles its own kernels, so the first step takes longer.

    State keys (batch ``[B]``): ``pos`` ``(P, 3)``, ``vel`` ``(P, 3)``,
    ``grip_pos`` ``(3,)`` and ``grip_vel`` ``(3,)`` of the gripper body,
    ``pin_offset`` ``(K, 3)`` grasped particles in the gripper frame,
    ``target_pos`` ``(3,)`` and ``target_quat`` ``(4,)`` (wxyz) last command.

    Force keys returned by :meth:`step` (means over the step's substeps, N):
    ``pin_force`` ``(3,)`` the force the cloth exerts on the gripper, as its
    wrist sensor reads it (impedance spring and damper, gravity-compensated);
    ``contact_force`` ``(C, 3)`` the vector force the cloth exerts on each
    collider; ``contact_force_mag`` ``(C,)`` the sum of per-particle force
    magnitudes (normal and friction) on each collider.

    Examples:
        >>> import torch
        >>> from fcvp_rl.envs.cloth import ClothModel, ClothSolver, Colliders, tube_mesh
        >>> mesh = tube_mesh(radius=0.06, length=0.3, n_around=12, n_along=10)
        >>> model = ClothModel.from_meshes(mesh, torch.arange(12), num_envs=2)
        >>> solver = ClothSolver(model)
        >>> state = solver.init_state()
        >>> arm = Colliders.build(2, capsules=(torch.zeros(2, 1, 3),
        ...     torch.tensor([[[0.4, 0.0, 0.0]]]).repeat(2, 1, 1), torch.full((2, 1), 0.03)))
        >>> state, forces = solver.step(state, state["target_pos"], state["target_quat"], arm)
        >>> forces["pin_force"].shape, forces["contact_force"].shape
        (torch.Size([2, 3]), torch.Size([2, 1, 3]))
    """

    def __init__(
        self,
        model: ClothModel,
        dt: float = 0.1,
        substeps: int = 20,
        iterations: int = 1,
        compile: bool = False,
        kernel_threads: int | None = 1,
        edge_collision: bool = True,
        workers: int = 1,
        backend: str = "torch",
    ) -> None:
        if backend not in ("torch", "cpp"):
            raise ValueError(f"backend must be 'torch' or 'cpp', got {backend!r}")
        if backend == "cpp" and model.device.type != "cpu":
            raise ValueError(f"the cpp backend runs on the CPU, the model is on {model.device}")
        if iterations < 1:
            raise ValueError(f"need iterations >= 1, got {iterations}")
        if workers < 1:
            raise ValueError(f"need workers >= 1, got {workers}")
        self.iterations = iterations
        self.edge_collision = edge_collision
        if substeps < 1 or not dt > 0:
            raise ValueError(f"need substeps >= 1 and dt > 0, got {substeps}, {dt}")
        self.model = model
        self.dt = dt
        self.substeps = substeps
        dev = model.device
        self._h = torch.tensor(dt / substeps, device=dev)
        B, K = model.num_envs, model.num_pins
        pin_flat = model.pin_index + torch.arange(B, device=dev).unsqueeze(1) * model.num_particles
        valid = model.pin_mask.flatten()
        self._pin_particles = pin_flat.flatten()[valid]  # flat particle index of each real pin
        self._pin_slots = torch.nonzero(valid).flatten()  # its slot in the (B*K) pin table
        self._pin_maskf = model.pin_mask.float()  # (B, K)
        self._pin_shape = (B, K)
        self._compiled = None
        self._native: NativeSubsteps | None = None
        self._parts: list[tuple[int, int, ClothSolver]] = []
        workers = min(workers, B)
        if workers > 1:
            bounds = [round(k * B / workers) for k in range(workers + 1)]
            for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
                part = ClothSolver(
                    model.chunk(lo, hi),
                    dt,
                    substeps,
                    iterations,
                    compile,
                    kernel_threads,
                    edge_collision,
                    backend=backend,
                )
                self._parts.append((lo, hi, part))
            self._pool = ThreadPoolExecutor(workers, thread_name_prefix="cloth")
            self._warm: set[int] = set()  # collider counts every part has compiled for
            return  # the parts hold the constraint tables and kernels
        # XPBD denominators depend only on the model and h: computed once, not per substep
        w = model.inv_mass.reshape(-1)
        wi, wj = w.index_select(0, model.con_i), w.index_select(0, model.con_j)
        scale = model.con_relax / (wi + wj + model.con_compliance / self._h**2)
        # Gauss-Seidel colours: (i, j, rest, w_i, w_j, full-projection scale) each
        self._colors = []
        num_colors = int(model.con_color.max()) + 1 if len(model.con_color) else 0
        for c in range(num_colors):
            sel = torch.nonzero(model.con_color == c).flatten()
            full = 1.0 / (wi[sel] + wj[sel] + model.con_compliance[sel] / self._h**2)
            self._colors.append(
                (
                    model.con_i[sel],
                    model.con_j[sel],
                    model.con_rest[sel],
                    wi[sel],
                    wj[sel],
                    full,
                )
            )
        jac = torch.nonzero(model.con_color < 0).flatten()
        self._jac = (
            model.con_i[jac],
            model.con_j[jac],
            model.con_rest[jac],
            model.con_unilateral[jac],
            wi[jac],
            wj[jac],
            scale[jac],
        )
        # a plain dict: guarding a TensorDict's internals made each compiled call 2x dearer
        self._params = dict(model.params.items())
        self._fracs = torch.arange(1, substeps + 1, device=dev, dtype=torch.float32) / substeps
        self.gravity = torch.tensor([0.0, 0.0, -9.81], device=dev)
        if backend == "cpp":
            self._native = self._native_tables()
        elif compile:
            # Every (B, P, colliders) shape is its own graph of one shared function; past
            # dynamo's default limit of 8 it would silently fall back to eager.
            limit = torch._dynamo.config.recompile_limit
            torch._dynamo.config.recompile_limit = max(limit, 64)
            options = {} if kernel_threads is None else {"cpp.threads": kernel_threads}
            # launch the substep's many small kernels from C++, not Python: 1.4-1.8x on CPU
            options["cpp_wrapper"] = model.device.type == "cpu"
            self._compiled = {
                fn: torch.compile(fn, dynamic=False, options=options)
                for fn in (self._substep, self._keep_sides)
            }

    @property
    def backend(self) -> str:
        """``"cpp"`` where the C++ substeps run, else ``"torch"`` (also after a failed
        C++ build)."""
        solvers = [part for _, _, part in self._parts] or [self]
        return "cpp" if all(sol._native is not None for sol in solvers) else "torch"

    def _native_tables(self) -> NativeSubsteps | None:
        """The model's tables for the C++ substeps; ``None`` (and a warning) where the
        C++ code cannot be built, so the torch path runs instead."""
        m = self.model
        prm = self._params
        cs = self._colors
        color_start = torch.tensor([0] + [len(c[0]) for c in cs]).cumsum(0)
        gs = [torch.cat([c[k] for c in cs]) if cs else torch.zeros(0) for k in range(6)]
        ci, cj, rest, unilateral, wi, wj, scale = self._jac
        tables = {
            "mass": m.mass,
            "free": m.free.float(),
            "pin_index": m.pin_index,
            "pin_mask": m.pin_mask,
            "body_mass": m.body_mass,
            "patch_mass": m.patch_mass,
            "damping": prm["damping"],
            "mu_s": prm["friction_static"],
            "mu_k": prm["friction_dynamic"],
            "thickness": prm["thickness"],
            "grip_compliance": prm["grip_compliance"],
            "grip_damping": prm["grip_damping"],
            "max_speed": prm["max_speed"],
            "color_start": color_start,
            "gs_i": gs[0].long(),
            "gs_j": gs[1].long(),
            "gs_rest": gs[2],
            "gs_wi": gs[3],
            "gs_wj": gs[4],
            "gs_full": gs[5],
            "jac_i": ci,
            "jac_j": cj,
            "jac_rest": rest,
            "jac_wi": wi,
            "jac_wj": wj,
            "jac_scale": scale,
            "jac_unilateral": unilateral,
            "edges": m.edges,
            "faces": m.faces,
        }
        tables = {k: v.float() if v.is_floating_point() else v for k, v in tables.items()}
        sizes = {
            "B": m.num_envs,
            "P": m.num_particles,
            "K": m.num_pins,
            "E": m.edges.shape[1],
            "T": m.faces.shape[1],
            "num_colors": len(cs),
            "num_jacobi": len(ci),
            "iterations": self.iterations,
            "edge_collision": int(self.edge_collision),
        }
        try:
            return NativeSubsteps(tables, sizes)
        except (RuntimeError, OSError) as err:
            warnings.warn(
                f"C++ cloth substeps unavailable ({err}); running torch",
                RuntimeWarning,
                stacklevel=3,
            )
            return None

    # ------------------------------------------------------------------ state

    def init_state(
        self,
        pos: Tensor | None = None,
        grip_pos: Tensor | None = None,
        grip_quat: Tensor | None = None,
    ) -> TensorDict:
        """A state at rest, the gripper holding the pinned particles where they are.

        Args:
            pos: ``(B, P, 3)`` particle positions (default: the rest meshes).
            grip_pos: ``(B, 3)`` gripper position (default: the grasped patch centroid).
            grip_quat: ``(B, 4)`` gripper orientation, wxyz (default: identity).
        """
        m = self.model
        B, dev = m.num_envs, m.device
        pos = m.rest_positions.clone() if pos is None else torch.as_tensor(pos).to(dev).float()
        if pos.shape != m.rest_positions.shape:
            raise ValueError(f"pos must be {tuple(m.rest_positions.shape)}, got {tuple(pos.shape)}")
        index = m.pin_index.unsqueeze(-1).expand(B, m.num_pins, 3)
        pins = pos.gather(1, index) * self._pin_maskf.unsqueeze(-1)
        if grip_pos is None:
            mask = self._pin_maskf.unsqueeze(-1)
            grip_pos = (pins * mask).sum(1) / mask.sum(1).clamp(min=1)
        if grip_quat is None:
            grip_quat = torch.tensor([1.0, 0.0, 0.0, 0.0], device=dev).repeat(B, 1)
        grip_pos = torch.as_tensor(grip_pos, dtype=torch.float32, device=dev)
        grip_quat = self._check_pose(grip_pos, grip_quat, "grip")
        rot = quat_to_matrix(grip_quat)
        offset = torch.einsum("bji,bkj->bki", rot, pins - grip_pos.unsqueeze(1))
        return TensorDict(
            {
                "pos": pos,
                "vel": torch.zeros_like(pos),
                "grip_pos": grip_pos.clone(),
                "grip_vel": torch.zeros_like(grip_pos),
                "pin_offset": offset * self._pin_maskf.unsqueeze(-1),
                "target_pos": grip_pos.clone(),
                "target_quat": grip_quat.clone(),
            },
            batch_size=[B],
            device=dev,
        )

    def _gather_pins(self, x: Tensor) -> Tensor:
        """``(3, B, K)`` grasped particles of ``x`` ``(3, B, P)`` (zeros in padding)."""
        B, K = self._pin_shape
        flat = torch.zeros(3, B * K, dtype=x.dtype, device=x.device)
        flat = flat.index_copy(
            1, self._pin_slots, x.reshape(3, -1).index_select(1, self._pin_particles)
        )
        return flat.view(3, B, K)

    def _scatter_pins(self, x: Tensor, pins: Tensor) -> Tensor:
        """``x`` ``(3, B, P)`` with the grasped particles set from ``pins`` ``(3, B, K)``."""
        flat = x.reshape(3, -1).index_copy(
            1, self._pin_particles, pins.reshape(3, -1).index_select(1, self._pin_slots)
        )
        return flat.view_as(x)

    def _check_pose(self, pos: Tensor, quat: Tensor, name: str) -> Tensor:
        B = self.model.num_envs
        quat = torch.as_tensor(quat, dtype=torch.float32, device=self.model.device)
        if pos.shape != (B, 3) or quat.shape != (B, 4):
            raise ValueError(
                f"{name} pose must have shapes pos (B={B}, 3) and quat (B={B}, 4), got "
                f"{tuple(pos.shape)} and {tuple(quat.shape)}"
            )
        bad = ~(torch.isfinite(pos).all(-1) & torch.isfinite(quat).all(-1))
        if bool(bad.any()):
            raise ValueError(
                f"{name} pose is NaN/inf in env(s) {torch.nonzero(bad).flatten().tolist()}"
            )
        norm = quat.norm(dim=-1, keepdim=True)
        bad = (norm < 1e-6).flatten()
        if bool(bad.any()):
            raise ValueError(
                f"{name} quaternion has zero norm in env(s) {torch.nonzero(bad).flatten().tolist()}"
            )
        return quat / norm

    # ------------------------------------------------------------------ step

    def step(
        self,
        state: TensorDict,
        target_pos: Tensor,
        target_quat: Tensor,
        colliders: Colliders,
    ) -> tuple[TensorDict, TensorDict]:
        """Advances every env by ``dt``.

        The gripper target moves linearly (position) and by slerp (orientation)
        from the previous command to this one over the substeps.

        Args:
            state: the current state (see the class docstring); not modified.
            target_pos: ``(B, 3)`` commanded gripper position at the end of the step.
            target_quat: ``(B, 4)`` commanded orientation (wxyz; normalised here).
            colliders: the scene's colliders, constant during the step.

        Returns:
            ``(new_state, forces)``, both TensorDicts with batch ``[B]``.

        Raises:
            ValueError: on NaN/inf or wrongly shaped inputs, naming the env
                indices; nothing is simulated then, so no env's state changes.
        """
        m = self.model
        B = m.num_envs
        target_pos = torch.as_tensor(target_pos, dtype=torch.float32, device=m.device)
        target_quat = self._check_pose(target_pos, target_quat, "gripper target")
        if colliders.batch_size != B:
            raise ValueError(f"colliders are batched for {colliders.batch_size} envs, not {B}")
        colliders.validate(B)
        colliders = colliders.to(m.device)
        bad = ~torch.isfinite(state["pos"].reshape(B, -1)).all(-1)
        if bool(bad.any()):
            raise ValueError(
                f"cloth state is NaN/inf in env(s) {torch.nonzero(bad).flatten().tolist()}"
            )
        if not self._parts:
            return self._advance(state, target_pos, target_quat, colliders)

        def run(part: tuple[int, int, ClothSolver]) -> tuple[TensorDict, TensorDict]:
            lo, hi, solver = part
            return solver._advance(
                state[lo:hi], target_pos[lo:hi], target_quat[lo:hi], colliders.chunk(lo, hi)
            )

        if self.backend == "cpp" or colliders.num_colliders in self._warm:
            outs = list(self._pool.map(run, self._parts))
        else:  # compiling is not thread-safe: on torch, a new collider count steps serially
            outs = [run(part) for part in self._parts]
            self._warm.add(colliders.num_colliders)
        states, forces = zip(*outs, strict=True)
        return torch.cat(states), torch.cat(forces)

    def _advance(
        self, state: TensorDict, target_pos: Tensor, target_quat: Tensor, colliders: Colliders
    ) -> tuple[TensorDict, TensorDict]:
        """:meth:`step` on checked inputs, one thread."""
        if self._native is not None:
            return self._advance_native(state, target_pos, target_quat, colliders)
        m = self.model
        B = m.num_envs
        # Inside the substeps everything is structure-of-arrays, (3, B, ...).
        S = self.substeps
        start_pos = state["target_pos"]
        targets = (start_pos + self._fracs.view(S, 1, 1) * (target_pos - start_pos)).transpose(1, 2)
        rots = quat_to_matrix(slerp(state["target_quat"], target_quat, self._fracs))
        offset = state["pin_offset"]
        rels = torch.einsum("sbij,bkj->sibk", rots, offset).contiguous()  # (S, 3, B, K)
        v_target = ((target_pos - start_pos) / self.dt).T.contiguous()
        x = _planar(state["pos"].permute(2, 0, 1))
        v = _planar(state["vel"].permute(2, 0, 1))
        gp = _planar(state["grip_pos"].T)
        gv = _planar(state["grip_vel"].T)
        cols = (
            colliders.capsule_a.permute(2, 0, 1).contiguous(),
            colliders.capsule_b.permute(2, 0, 1).contiguous(),
            colliders.capsule_radius,
            colliders.capsule_active,
            colliders.box_center.permute(2, 0, 1).contiguous(),
            colliders.box_rot.permute(2, 3, 0, 1).contiguous(),
            colliders.box_half.permute(2, 0, 1).contiguous(),
            colliders.box_active,
        )
        f_pin = torch.zeros(3, B, device=m.device)
        f_vec = torch.zeros(3, B, colliders.num_colliders, device=m.device)
        f_mag = torch.zeros(B, colliders.num_colliders, device=m.device)
        for s in range(S):
            x, v, gp, gv, fp, fv, fm = self._run_substep(
                x, v, gp, gv, rels[s], targets[s], v_target, cols, self._h
            )
            f_pin = f_pin + fp
            f_vec = f_vec + fv
            f_mag = f_mag + fm
        return self._results(
            state,
            target_pos,
            target_quat,
            (x.permute(1, 2, 0), v.permute(1, 2, 0), gp.T, gv.T),
            (f_pin.T, f_vec.permute(1, 2, 0), f_mag),
        )

    def _results(
        self,
        state: TensorDict,
        target_pos: Tensor,
        target_quat: Tensor,
        motion: tuple[Tensor, Tensor, Tensor, Tensor],
        force_sums: tuple[Tensor, Tensor, Tensor],
    ) -> tuple[TensorDict, TensorDict]:
        """The new state (``motion``: positions, velocities, gripper position and
        velocity, laid out ``(..., 3)``) and the step's mean forces (``force_sums``
        over the substeps: pin, contact vector, contact magnitude)."""
        B, S, dev = self.model.num_envs, self.substeps, self.model.device
        pos, vel, grip_pos, grip_vel = (t.contiguous() for t in motion)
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
        f_pin, f_vec, f_mag = (f / S for f in force_sums)
        forces = TensorDict(
            {"pin_force": f_pin, "contact_force": f_vec, "contact_force_mag": f_mag},
            batch_size=[B],
            device=dev,
        )
        return new_state, forces

    def _advance_native(
        self, state: TensorDict, target_pos: Tensor, target_quat: Tensor, colliders: Colliders
    ) -> tuple[TensorDict, TensorDict]:
        """:meth:`_advance` in C++: the same targets and offsets, laid out ``(..., 3)``."""
        m = self.model
        B, S, C = m.num_envs, self.substeps, colliders.num_colliders
        start_pos = state["target_pos"]
        targets = start_pos + self._fracs.view(S, 1, 1) * (target_pos - start_pos)  # (S, B, 3)
        rots = quat_to_matrix(slerp(state["target_quat"], target_quat, self._fracs))
        offset = state["pin_offset"]

        def read(t: Tensor, dtype: torch.dtype = torch.float32) -> Tensor:  # C-ready input
            return t.detach().to(dtype).contiguous()

        def own(t: Tensor) -> Tensor:  # a private copy, which the C++ updates in place
            return read(t).clone()

        arrays = {
            "gravity": read(self.gravity),
            "x": own(state["pos"]),
            "v": own(state["vel"]),
            "gp": own(state["grip_pos"]),
            "gv": own(state["grip_vel"]),
            "rels": read(torch.einsum("sbij,bkj->sbki", rots, offset)),  # (S, B, K, 3)
            "targets": read(targets),
            "v_target": read((target_pos - start_pos) / self.dt),
            "cap_a": read(colliders.capsule_a),
            "cap_b": read(colliders.capsule_b),
            "cap_r": read(colliders.capsule_radius),
            "cap_on": read(colliders.capsule_active, torch.uint8),
            "box_c": read(colliders.box_center),
            "box_rot": read(colliders.box_rot),
            "box_half": read(colliders.box_half),
            "box_on": read(colliders.box_active, torch.uint8),
            "f_pin": torch.zeros(B, 3),
            "f_vec": torch.zeros(B, C, 3),
            "f_mag": torch.zeros(B, C),
        }
        sizes = {
            "S": S,
            "Nc": colliders.num_capsules,
            "Nb": colliders.num_boxes,
            "h": float(self._h),
        }
        self._native.advance(sizes, arrays)
        return self._results(
            state,
            target_pos,
            target_quat,
            tuple(arrays[k] for k in ("x", "v", "gp", "gv")),
            tuple(arrays[k] for k in ("f_pin", "f_vec", "f_mag")),
        )

    def _run_substep(self, x, v, gp, gv, rel, target, v_target, cols, h):
        xp, gpp, f_robot, f_vec, f_mag, crossings = self._call(
            self._substep, x, v, gp, gv, rel, target, v_target, cols, h
        )
        # the passes that undo crossings run only in a chunk where the first found one
        if crossings is not None and bool(crossings[-1].any()):
            xp, f_vec, f_mag = self._call(
                self._keep_sides, x, xp, cols, f_vec, f_mag, 1.0 / (h * h), *crossings
            )
        v = (xp - x) / h
        gv = (gpp - gp) / h
        return xp, v, gpp, gv, f_robot, f_vec, f_mag

    def _call(self, fn, *args):
        """``fn(*args)``, compiled where it compiles."""
        if self._compiled is not None:
            try:
                return self._compiled[fn](*args)
            except Exception as err:  # noqa: BLE001 - any compiler failure means: run eager
                warnings.warn(
                    f"torch.compile of the cloth substep failed ({type(err).__name__}: {err}); "
                    "running eager",
                    RuntimeWarning,
                    stacklevel=3,
                )
                self._compiled = None
        return fn(*args)

    def _sdf(self, pts: Tensor, cols: tuple, c: int) -> tuple[Tensor, Tensor, Tensor]:
        """Distance ``(B, K)``, normal ``(3, B, K)`` and activity ``(B,)`` of collider
        ``c`` (capsules first) for points ``(3, B, K)``."""
        cap_a, cap_b, cap_r, cap_on, box_c, box_r, box_h, box_on = cols
        nc = cap_a.shape[-1]
        if c < nc:
            d, n = capsule_sdf(
                pts, cap_a[..., c, None], cap_b[..., c, None], cap_r[:, c, None], dim=0
            )
            return d, n, cap_on[:, c]
        c -= nc
        d, n = box_sdf(pts, box_c[..., c, None], box_r[..., c, None], box_h[..., c, None], dim=0)
        return d, n, box_on[:, c]

    def _sweep(self, start: Tensor, move: Tensor, cols: tuple, thick: Tensor):
        """First contact of the grasped patch's motion with any collider.

        Args: ``start``, ``move`` ``(3, B, K)``; ``thick`` ``(B, 1)``.

        Returns ``(toi (B,), normal (3, B), collider index (B,))``; ``toi = inf`` for
        no contact. A particle already touching a collider (within the margin) and
        moving into it is in contact at ``toi = 0``.
        """
        cap_a, cap_b, cap_r, cap_on, box_c, box_r, box_h, box_on = cols
        B = start.shape[1]
        s, d = start.unsqueeze(-1), move.unsqueeze(-1)  # (3, B, K, 1) against (3, B, 1, C)
        toi, touch, on = [], [], []
        if cap_a.shape[-1]:
            a, b = cap_a.unsqueeze(2), cap_b.unsqueeze(2)
            r = (cap_r + thick).unsqueeze(1)
            toi.append(capsule_time_of_impact(s, d, a, b, r, dim=0))
            dist, n = capsule_sdf(s, a, b, r, dim=0)
            touch.append((dist < 1e-5) & ((d * n).sum(0) < 0))
            on.append(cap_on)
        if box_c.shape[-1]:
            c, rot = box_c.unsqueeze(2), box_r.unsqueeze(3)
            half = (box_h + thick).unsqueeze(2)
            toi.append(box_time_of_impact(s, d, c, rot, half, dim=0))
            dist, n = box_sdf(s, c, rot, half, dim=0)
            touch.append((dist < 1e-5) & ((d * n).sum(0) < 0))
            on.append(box_on)
        toi = torch.where(
            torch.cat(touch, -1), torch.zeros_like(toi[0][..., :1]), torch.cat(toi, -1)
        )
        active = torch.cat(on, -1).unsqueeze(1) & self.model.pin_mask.unsqueeze(-1)
        toi = torch.where(active, toi, torch.full_like(toi, math.inf)).reshape(B, -1)
        t_min, arg = toi.min(-1)  # over (K, C)
        num_cols = cap_a.shape[-1] + box_c.shape[-1]
        k, ci = arg // num_cols, arg % num_cols
        index = k.view(1, B, 1).expand(3, B, 1)
        hit_pin = start.gather(2, index).squeeze(-1)
        hit_move = move.gather(2, index).squeeze(-1)
        point = (hit_pin + t_min.clamp(max=1.0) * hit_move).unsqueeze(-1)
        normal = torch.zeros_like(hit_pin)
        for c in range(num_cols):  # only the argmin's normal matters; C is small
            n = self._sdf(point, cols, c)[1].squeeze(-1)
            normal = torch.where(ci == c, n, normal)
        return t_min, normal, ci

    def _collide_edges(self, xp, cols, near_d, near_c, f_vec, f_mag, inv_h2):
        """Pushes mesh edges out of the capsule nearest their nearer end point.

        Particle collision alone lets a capsule slip between two particles
        that both sit on its surface (a fingertip through a stretched edge).
        This finds each edge's closest point to the axis of the active capsule
        nearest to its nearer end point (``near_d``, ``near_c`` ``(B, P)``, from
        the particle pass; testing every capsule per edge cost a quarter of the
        substep) and, where that point lies inside the capsule itself (not just
        its thickness margin: a chord between two particles resting on the margin
        dips into it), moves the edge's free end points out along the normal,
        split by their barycentric weights (averaged over the edges that push a
        particle).
        """
        m = self.model
        B, P = m.num_envs, m.num_particles
        E = m.edges.shape[1]
        i, j = m.edges[..., 0], m.edges[..., 1]  # (B, E)
        p = xp.gather(2, i.unsqueeze(0).expand(3, B, E))
        q = xp.gather(2, j.unsqueeze(0).expand(3, B, E))
        cap_a, cap_b, cap_r, cap_on = cols[:4]
        c = torch.where(
            near_d.gather(1, i) <= near_d.gather(1, j), near_c.gather(1, i), near_c.gather(1, j)
        )
        pick = c.unsqueeze(0).expand(3, B, E)
        dist, nrm, s = segment_capsule_sdf(
            p,
            q,
            cap_a.gather(2, pick),
            cap_b.gather(2, pick),
            cap_r.gather(1, c),
            dim=0,
        )
        on = cap_on.gather(1, c)
        wi, wj = m.free.float().gather(1, i), m.free.float().gather(1, j)
        # an end point in contact is the particle pass's; only the span between counts
        pen = (-dist).clamp(min=0.0) * (on & (s > 0.0) & (s < 1.0)).float()
        denom = ((1 - s) ** 2 * wi + s**2 * wj).clamp(min=_EPS)
        # next to a grasped end the free end would move pen / (1 - s): cap it at 2 pen
        move_i = ((1 - s) * wi / denom).clamp(max=2.0) * pen
        move_j = (s * wj / denom).clamp(max=2.0) * pen
        hit = (pen > 0).float()
        count = torch.zeros(B, P, device=xp.device).scatter_add(1, i, hit).scatter_add(1, j, hit)
        move_i = move_i / count.gather(1, i).clamp(min=1.0)  # averaged over a particle's edges
        move_j = move_j / count.gather(1, j).clamp(min=1.0)
        dx = torch.zeros_like(xp)
        dx = dx.scatter_add(2, i.unsqueeze(0).expand(3, B, E), nrm * move_i)
        dx = dx.scatter_add(2, j.unsqueeze(0).expand(3, B, E), nrm * move_j)
        # the force of each edge's push goes to its capsule
        push = m.mass.gather(1, i) * move_i + m.mass.gather(1, j) * move_j  # (B, E)
        nc = cap_a.shape[-1]
        f_cap = torch.zeros(3, B, nc, device=xp.device).scatter_add(
            2, c.unsqueeze(0).expand(3, B, E), nrm * push
        )
        f_vec = f_vec.clone()
        f_vec[..., :nc] -= f_cap * inv_h2
        f_mag = f_mag.clone()
        f_mag[:, :nc] += torch.zeros(B, nc, device=xp.device).scatter_add(1, c, push) * inv_h2
        return xp + dx, f_vec, f_mag

    def _face_candidates(self, x: Tensor, xp: Tensor, cols: tuple) -> Tensor:
        """``(B, 3K)`` corners of the ``FACE_CANDIDATES`` faces nearest to containing a
        point of a capsule axis, for any mix of corners at ``x`` and at ``xp``.

        The keep-sides passes move some corners back from ``xp`` to ``x``, so the
        triangles they test lie in the hull of their six possible corners; every
        point of that hull is within ``R`` (the farthest corner) of the six
        corners' centroid. A face can cross an axis only where the centroid's
        distance to that axis minus ``R`` is <= 0; faces are ranked by that slack
        (over the active capsules), smallest first, once per substep.
        """
        m = self.model
        B = m.num_envs
        tri = m.faces.reshape(B, -1)  # (B, 3T)
        T = tri.shape[1] // 3
        index = tri.unsqueeze(0).expand(3, B, -1)
        v = torch.cat([x.gather(2, index), xp.gather(2, index)], 0).view(2, 3, B, T, 3)
        centre = v.mean((0, 4))  # (3, B, T)
        off = v - centre.view(1, 3, B, T, 1)
        reach = (off * off).sum(1).amax(dim=(0, 3)).sqrt()  # (B, T)
        a, b = cols[0].unsqueeze(2), cols[1].unsqueeze(2)  # (3, B, 1, C)
        ab, ac = b - a, centre.unsqueeze(-1) - a  # axis, centre from its start
        t = ((ac * ab).sum(0) / ((ab * ab).sum(0) + _EPS)).clamp(0.0, 1.0)
        d = ac - t * ab
        slack = (d * d).sum(0).sqrt() - reach.unsqueeze(-1)  # (B, T, C)
        slack = torch.where(cols[3].unsqueeze(1), slack, torch.full_like(slack, math.inf))
        idx = slack.amin(-1).topk(min(FACE_CANDIDATES, T), dim=-1, largest=False).indices
        rows = torch.arange(B, device=x.device).unsqueeze(-1)
        return tri.view(B, T, 3)[rows, idx].reshape(B, -1)

    def _crossings(self, pos: Tensor, cols: tuple, flat: Tensor) -> Tensor:
        """``(B, K, C)`` bool: candidate face ``k`` (corners ``flat``) contains a point
        of active capsule ``c``'s axis."""
        B = self.model.num_envs
        a, b = cols[0].unsqueeze(2), cols[1].unsqueeze(2)  # (3, B, 1, C)
        corner = pos.gather(2, flat.unsqueeze(0).expand(3, B, -1)).view(3, B, -1, 3, 1)
        hit = segment_crosses_triangle(a, b - a, *corner.unbind(3), dim=0)
        return hit & cols[3].unsqueeze(1)

    def _keep_sides(self, x, xp, cols, f_vec, f_mag, inv_h2, flat, before, new):
        """Undoes this substep's motion of the triangles that a capsule axis newly passes
        through, so cloth stays on its side of a limb however far it stretches.

        Corners of crossing faces are undone in ``SIDE_PASSES`` passes (undoing one
        face's corners can make a neighbour cross); an env where a face still
        crosses after them keeps all its cloth where it was for this substep.
        Every pass tests the same :meth:`_face_candidates` (corners ``flat``), which
        hold every face that can cross at any mix of ``x`` and ``xp``; ``before``
        says which crossed at ``x``, ``new`` which newly cross at ``xp``.
        """
        m = self.model
        B, P = m.num_envs, m.num_particles
        free = m.free
        held = torch.zeros(B, cols[0].shape[-1], device=x.device)  # undone, per capsule
        stuck = torch.zeros(B, P, dtype=torch.bool, device=x.device)
        out = xp
        for k in range(SIDE_PASSES):  # undoing some corners may make a neighbour cross
            if k > 0:
                new = self._crossings(out, cols, flat) & ~before
            hit = new.float()
            held = held + hit.sum(1)
            corners = hit.amax(-1).repeat_interleave(3, dim=1)  # (B, 3K)
            stuck = stuck | (torch.zeros(B, P, device=x.device).scatter_add(1, flat, corners) > 0)
            out = torch.where((stuck & free).unsqueeze(0), x, xp)
        # still crossing after the passes: that env's cloth does not move this substep
        left = (self._crossings(out, cols, flat) & ~before).float().sum(1)  # (B, C)
        frozen = (left.sum(-1, keepdim=True) > 0) & free
        out = torch.where(frozen.unsqueeze(0), x, out)
        held = held + left
        # the force of what was held back goes to the capsules crossed, per env
        C = held.shape[-1]
        share = held / held.sum(-1, keepdim=True).clamp(min=1.0)  # (B, C)
        f = (m.mass * (out - xp)).sum(-1)  # (3, B)
        f_vec = f_vec.clone()
        f_vec[..., :C] -= f.unsqueeze(-1) * share * inv_h2
        f_mag = f_mag.clone()
        f_mag[:, :C] += (m.mass * (out - xp).norm(dim=0)).sum(-1, keepdim=True) * share * inv_h2
        return out, f_vec, f_mag

    def _substep(self, x, v, gp, gv, rel, target, v_target, cols, h):
        """Steps 1-5 of a substep on structure-of-arrays tensors: particles ``(3, B, P)``,
        gripper ``(3, B)``, grasped offsets ``rel`` ``(3, B, K)``. Returns the new
        positions before the keep-sides passes, the forces, and that rule's first
        pass (``None`` without edge collision); :meth:`_run_substep` does the rest."""
        m = self.model
        prm = self._params
        B, P = m.num_envs, m.num_particles
        inv_h2 = 1.0 / (h * h)
        M = m.body_mass  # (B,)
        free = m.free.float()  # (B, P)
        mass = m.mass
        thick = prm["thickness"].unsqueeze(-1)  # (B, 1)
        mu_s = prm["friction_static"].unsqueeze(-1)
        mu_k = prm["friction_dynamic"].unsqueeze(-1)
        g = self.gravity.view(3, 1, 1)
        num_cols = cols[0].shape[-1] + cols[4].shape[-1]

        # 1. predict the free particles
        v = v * torch.exp(-prm["damping"] * h).view(1, B, 1) + g * h * free
        speed = (v * v).sum(0).sqrt()
        v = v * (prm["max_speed"].unsqueeze(-1) / (speed + _EPS)).clamp(max=1.0)
        xp = x + v * h * free

        # 2. gripper body: damper towards the target velocity (implicit), gravity on the
        #    grasped cloth only, then the compliant pin to the target
        gv_damped = v_target + (gv - v_target) / (1.0 + prm["grip_damping"] * h / M)
        f_robot = M * (gv_damped - gv) / h
        gv = gv_damped + g.view(3, 1) * h * (m.patch_mass / M)
        gpp = gp + gv * h
        dl = -(gpp - target) / (1.0 / M + prm["grip_compliance"] * inv_h2)
        gpp = gpp + dl / M
        f_robot = f_robot + dl * inv_h2
        xp = self._scatter_pins(xp, gpp.unsqueeze(-1) + rel)

        # 3. distance constraints: free-free stretch edges Gauss-Seidel by colour, the rest
        #    Jacobi; grasped particles respond as the gripper body
        ci_, cj_, rest_, unilateral, wi, wj, scale = self._jac
        for _ in range(self.iterations):
            xf = xp.reshape(3, -1)
            for i, j, rest, w_i, w_j, full in self._colors:  # free-free edges, whole
                d = xf.index_select(1, i) - xf.index_select(1, j)
                length = (d * d).sum(0).sqrt()
                impulse = (-(length - rest) * full / (length + _EPS)) * d
                xf = xf.index_add(1, i, w_i * impulse).index_add(1, j, -w_j * impulse)
            xp = xf.view(3, B, P)
            d = xf.index_select(1, ci_) - xf.index_select(1, cj_)
            length = (d * d).sum(0).sqrt()
            c = length - rest_
            c = torch.where(unilateral, c.clamp(min=0.0), c)
            impulse = (-c * scale / (length + _EPS)) * d
            dx = torch.zeros_like(xf)
            dx = dx.index_add(1, ci_, wi * impulse)
            dx = dx.index_add(1, cj_, -wj * impulse)
            dx = dx.view(3, B, P)
            gpp = gpp + (self._gather_pins(dx) * self._pin_maskf).sum(-1)
            xp = self._scatter_pins(xp + dx, gpp.unsqueeze(-1) + rel)

        # 4. swept collision of the grasped patch (collide and slide)
        f_vec = torch.zeros(3, B, num_cols, device=x.device)
        f_mag = torch.zeros(B, num_cols, device=x.device)
        if num_cols > 0 and m.num_pins > 0:
            patch_old = self._gather_pins(x)
            t_min, normal, which = self._sweep(
                patch_old, gpp.unsqueeze(-1) + rel - patch_old, cols, thick
            )
            t_min = t_min.clamp(max=1.0)
            move = gpp - gp
            rest = (1.0 - t_min) * move
            into = (rest * normal).sum(0).clamp(max=0.0)
            tangent = rest - into * normal
            t_len = (tangent * tangent).sum(0).sqrt()
            load = -into
            keep = torch.where(
                t_len < mu_s.squeeze(-1) * load,
                torch.zeros_like(t_len),
                (1.0 - mu_k.squeeze(-1) * load / (t_len + _EPS)).clamp(min=0.0),
            )
            new_gpp = torch.where(t_min < 1.0, gp + t_min * move + tangent * keep, gpp)
            blocked = gpp - new_gpp  # motion the collider refused, pointing into it
            onehot = torch.nn.functional.one_hot(which, num_cols).float()  # (B, C)
            f_patch = M * blocked * inv_h2  # (3, B)
            f_vec = f_vec + onehot * f_patch.unsqueeze(-1)
            f_mag = f_mag + onehot * (f_patch * f_patch).sum(0).sqrt().unsqueeze(-1)
            gpp = new_gpp
        patch = gpp.unsqueeze(-1) + rel

        # 5. discrete collision and friction, collider by collider; each particle's
        #    nearest active capsule is kept for the edge pass
        num_caps = cols[0].shape[-1]
        near_d = torch.full((B, P), math.inf, device=x.device)
        near_c = torch.zeros(B, P, dtype=torch.long, device=x.device)
        for ci in range(num_cols):
            if m.num_pins > 0:
                # the patch first: its rotation may still press it in; push the body out
                dist, nrm, on = self._sdf(patch, cols, ci)
                pen = (thick - dist).clamp(min=0.0) * (on.unsqueeze(-1) & m.pin_mask).float()
                deepest = pen.argmax(-1, keepdim=True)  # (B, 1)
                push = pen.gather(1, deepest).squeeze(-1) * nrm.gather(
                    2, deepest.unsqueeze(0).expand(3, B, 1)
                ).squeeze(-1)
                gpp = gpp + push
                patch = patch + push.unsqueeze(-1)
                f_vec[:, :, ci] -= M * push * inv_h2
                f_mag[:, ci] += (M * push * inv_h2).norm(dim=0)

            dist, nrm, on = self._sdf(xp, cols, ci)
            if ci < num_caps:
                nearer = on.unsqueeze(-1) & (dist < near_d)
                near_d = torch.where(nearer, dist, near_d)
                near_c = torch.where(nearer, ci, near_c)
            pen = (thick - dist).clamp(min=0.0) * on.unsqueeze(-1).float() * free  # (B, P)
            xp = xp + nrm * pen
            disp = xp - x
            tangent = disp - (disp * nrm).sum(0) * nrm
            t_len = (tangent * tangent).sum(0).sqrt()
            frac = (
                torch.where(
                    t_len < mu_s * pen,
                    torch.ones_like(t_len),
                    (mu_k * pen / (t_len + _EPS)).clamp(max=1.0),
                )
                * (pen > 0).float()
            )
            xp = xp - tangent * frac
            corr = nrm * pen - tangent * frac
            f_vec[:, :, ci] -= (mass * corr).sum(-1) * inv_h2
            f_mag[:, ci] += (mass * (corr * corr).sum(0).sqrt()).sum(-1) * inv_h2
        sides = self.edge_collision and num_caps > 0
        if sides:
            xp, f_vec, f_mag = self._collide_edges(xp, cols, near_d, near_c, f_vec, f_mag, inv_h2)
        xp = self._scatter_pins(xp, patch)
        crossings = None  # the keep-sides rule's first pass; the rest runs where it found any
        if sides:
            flat = self._face_candidates(x, xp, cols)
            before = self._crossings(x, cols, flat)
            crossings = (flat, before, self._crossings(xp, cols, flat) & ~before)
        return xp, gpp, -f_robot, f_vec, f_mag, crossings
