"""The static side of the cloth solver: garment parameters and the batched model.

:class:`ClothModel` holds ``B`` garments' topology, masses, constraints and
per-env parameters as flat tables; :meth:`ClothModel.constraint_tables` derives
what every backend's substeps project (XPBD denominators for one substep
length). Build a model with :meth:`ClothModel.from_meshes`, or join cached
ones with :meth:`ClothModel.stack`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import torch
from tensordict import TensorDict
from torch import Tensor

from .mesh import ClothMesh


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


@dataclass(frozen=True)
class ConstraintTables:
    """A model's distance constraints, ready to project with substeps of length ``h``.

    Attributes:
        colors: per Gauss-Seidel colour, ``(i, j, rest, w_i, w_j, full)``: flat
            particle indices, rest lengths, inverse masses and the full-projection
            factor ``1 / (w_i + w_j + compliance / h^2)``.
        jacobi: ``(i, j, rest, unilateral, w_i, w_j, scale)`` of every other
            constraint, ``scale`` the relaxed factor ``relax / (w_i + w_j +
            compliance / h^2)``.
    """

    colors: list[tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]]
    jacobi: tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]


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

    def constraint_tables(self, h: Tensor) -> ConstraintTables:
        """The XPBD denominators for substeps of ``h`` seconds (a scalar tensor, whose
        dtype the factors take), computed once per solver, not per substep.

        Examples:
            >>> from fcvp_rl.envs.cloth import grid_mesh
            >>> model = ClothModel.from_meshes(grid_mesh(0.3, 0.3, 5, 5), torch.arange(2),
            ...                                num_envs=1)
            >>> tables = model.constraint_tables(torch.tensor(0.005))
            >>> len(tables.jacobi[0]) + sum(len(c[0]) for c in tables.colors) == len(model.con_i)
            True
        """
        w = self.inv_mass.reshape(-1)
        wi, wj = w.index_select(0, self.con_i), w.index_select(0, self.con_j)
        scale = self.con_relax / (wi + wj + self.con_compliance / h**2)
        colors = []
        num_colors = int(self.con_color.max()) + 1 if len(self.con_color) else 0
        for c in range(num_colors):
            sel = torch.nonzero(self.con_color == c).flatten()
            full = 1.0 / (wi[sel] + wj[sel] + self.con_compliance[sel] / h**2)
            colors.append(
                (self.con_i[sel], self.con_j[sel], self.con_rest[sel], wi[sel], wj[sel], full)
            )
        jac = torch.nonzero(self.con_color < 0).flatten()
        jacobi = (
            self.con_i[jac],
            self.con_j[jac],
            self.con_rest[jac],
            self.con_unilateral[jac],
            wi[jac],
            wj[jac],
            scale[jac],
        )
        return ConstraintTables(colors, jacobi)

    def to(self, device: torch.device | str) -> ClothModel:
        moved = {
            k: (v.to(device) if isinstance(v, Tensor | TensorDict) else v)
            for k, v in self.__dict__.items()
        }
        return ClothModel(**moved)
