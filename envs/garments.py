"""Procedural garments as triangle meshes: a hospital gown and four cardigans.

Every garment is a sleeve (a tapered tube) with a body panel sewn to part of its
armhole, built in one canonical frame:

- the **armhole** (the opening the hand enters first, where the sleeve joins the
  body) is a ring of vertices in the plane ``x = 0`` centred at the origin,
  ordered counter-clockwise seen from ``+x`` (so its vector area points along
  ``+x``), vertex 0 on top (``+z``);
- the **sleeve** runs along ``+x`` from the armhole to the **cuff** at
  ``x = sleeve_length``, its radius tapering linearly;
- the **grasp** patch (what the gripper holds, the shoulder seam) is the few
  ring vertices around the top;
- the **body panel** (front and back merged into one sheet) is sewn to the
  lower half of the armhole and extends towards ``-x``, flaring from the
  half-ring into a flat sheet below the armhole, so it never covers the opening:
  an arm along the ``x`` axis passes through the ring.

The meshes only hold geometry; :meth:`Garment.params` gives the matching
:class:`~fcvp_rl.envs.cloth.ClothParams` for the solver.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from torch import Tensor

from .cloth import ClothMesh, ClothParams

if TYPE_CHECKING:
    from .bodies import Body

__all__ = [
    "GARMENTS",
    "Garment",
    "GarmentSpec",
    "armhole_frame",
    "elastic_family",
    "garment_placement",
    "make_garment",
]


@dataclass(frozen=True)
class GarmentSpec:
    """Shape and material of one garment.

    Args:
        name: the garment's name (a key of :data:`GARMENTS` for the built-in ones).
        sleeve_length: armhole to cuff along the sleeve axis, m.
        armhole_radius: radius of the armhole ring, m.
        cuff_radius: radius of the cuff ring, m (the sleeve tapers linearly).
        panel_width: width of the body panel's far edge, measured across, m.
        panel_length: how far the body panel extends from the armhole (towards ``-x``), m.
        density: areal density, kg/m^2.
        stretch_modulus: in-plane modulus, N/m (see :class:`ClothParams`).
        bend_modulus: bending modulus, N/m (see :class:`ClothParams`).
        resolution: target edge length, m; every vertex count derives from it.
        grasp_size: number of armhole vertices around the top that the gripper holds.

    Examples:
        >>> import dataclasses
        >>> spec = dataclasses.replace(GARMENTS["cardigan_1"], name="long", sleeve_length=0.6)
        >>> make_garment(spec).spec.sleeve_length
        0.6
    """

    name: str
    sleeve_length: float
    armhole_radius: float
    cuff_radius: float
    panel_width: float
    panel_length: float
    density: float
    stretch_modulus: float
    bend_modulus: float
    resolution: float = 0.028
    grasp_size: int = 3

    def __post_init__(self) -> None:
        for name in (
            "sleeve_length",
            "armhole_radius",
            "cuff_radius",
            "panel_width",
            "panel_length",
            "density",
            "stretch_modulus",
            "resolution",
        ):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"GarmentSpec.{name} must be finite and > 0, got {value}")
        if not (self.bend_modulus >= 0 and math.isfinite(self.bend_modulus)):
            raise ValueError(f"GarmentSpec.bend_modulus must be >= 0, got {self.bend_modulus}")
        if not 1 <= self.grasp_size <= 6:
            raise ValueError(f"GarmentSpec.grasp_size must be in [1, 6], got {self.grasp_size}")

    @property
    def n_around(self) -> int:
        """Vertices around every sleeve ring: a multiple of 4, so the body panel's
        half-ring starts and ends on ring vertices at the sides (``z = 0``)."""
        circumference = 2 * math.pi * self.armhole_radius
        return max(8, 4 * round(circumference / self.resolution / 4))

    @property
    def n_along(self) -> int:
        """Rings along the sleeve, armhole and cuff included."""
        return max(2, round(self.sleeve_length / self.resolution) + 1)

    @property
    def n_rows(self) -> int:
        """Rows of the body panel, the armhole's half-ring included."""
        return max(2, round(self.panel_length / self.resolution) + 1)


GARMENTS: dict[str, GarmentSpec] = {
    # A hospital gown: a short, wide sleeve, heavy stiff fabric and a big body panel.
    "gown": GarmentSpec(
        name="gown",
        sleeve_length=0.22,
        armhole_radius=0.11,
        cuff_radius=0.095,
        panel_width=0.60,
        panel_length=0.50,
        density=0.30,
        stretch_modulus=600.0,
        bend_modulus=1.5,
    ),
    # Cardigans: long, narrower, tapered sleeves of lighter, more elastic knits.
    "cardigan_1": GarmentSpec(
        name="cardigan_1",
        sleeve_length=0.50,
        armhole_radius=0.085,
        cuff_radius=0.055,
        panel_width=0.36,
        panel_length=0.32,
        density=0.20,
        stretch_modulus=300.0,
        bend_modulus=0.8,
    ),
    "cardigan_2": GarmentSpec(
        name="cardigan_2",
        sleeve_length=0.55,
        armhole_radius=0.080,
        cuff_radius=0.050,
        panel_width=0.32,
        panel_length=0.30,
        density=0.18,
        stretch_modulus=240.0,
        bend_modulus=0.6,
    ),
    "cardigan_3": GarmentSpec(
        name="cardigan_3",
        sleeve_length=0.60,
        armhole_radius=0.092,
        cuff_radius=0.058,
        panel_width=0.40,
        panel_length=0.28,
        density=0.22,
        stretch_modulus=330.0,
        bend_modulus=0.9,
    ),
    "cardigan_4": GarmentSpec(
        name="cardigan_4",
        sleeve_length=0.46,
        armhole_radius=0.076,
        cuff_radius=0.046,
        panel_width=0.30,
        panel_length=0.34,
        density=0.16,
        stretch_modulus=200.0,
        bend_modulus=0.5,
    ),
}


@dataclass(frozen=True)
class Garment:
    """A garment mesh in its canonical frame, with its named vertex sets.

    Args:
        spec: the shape and material it was built from.
        mesh: the triangle mesh (canonical frame, see the module docstring).
        armhole: ``(R,)`` armhole ring vertices, in order around the ring.
        cuff: ``(Rc,)`` cuff ring vertices, in order around the ring.
        grasp: ``(K,)`` the grasped patch, the armhole vertices around the top.
        sleeve: ``(Ps,)`` vertices of the sleeve tube, armhole and cuff included.
        panel: ``(Pb,)`` vertices of the body panel not on the armhole.
        stiffness_scale: multiplies both moduli (the elastic garment family).

    Examples:
        >>> g = make_garment("gown")
        >>> g.mesh.vertices[g.armhole, 0].abs().max().item()
        0.0
        >>> g.params(damping=2.0).density
        0.3
    """

    spec: GarmentSpec
    mesh: ClothMesh
    armhole: Tensor
    cuff: Tensor
    grasp: Tensor
    sleeve: Tensor
    panel: Tensor
    stiffness_scale: float = 1.0

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def num_particles(self) -> int:
        return self.mesh.num_particles

    @property
    def mass(self) -> float:
        """Total cloth mass, kg."""
        return float(self.spec.density * self.mesh.vertex_area.double().sum())

    def params(self, **overrides) -> ClothParams:
        """Solver parameters of this garment.

        Args:
            **overrides: any :class:`ClothParams` field (damping, friction,
                ``stiffness_scale``, ...), replacing the garment's value.

        Returns:
            ``ClothParams`` with the spec's density and moduli and this garment's
            stiffness scale, then the overrides.
        """
        values = {
            "density": self.spec.density,
            "stretch_modulus": self.spec.stretch_modulus,
            "bend_modulus": self.spec.bend_modulus,
            "stiffness_scale": self.stiffness_scale,
        }
        values.update(overrides)
        return ClothParams(**values)


def _ring_points(radius: float, n: int, x: float) -> Tensor:
    """``(n, 3)`` ring at ``x``: vertex 0 on top, counter-clockwise seen from ``+x``."""
    phi = torch.arange(n, dtype=torch.float64) * (2 * math.pi / n)
    return torch.stack([torch.full_like(phi, x), -radius * phi.sin(), radius * phi.cos()], -1)


def _tube_triangles(n_rings: int, n_around: int) -> Tensor:
    """Triangles between consecutive closed rings, alternating diagonals."""
    r, c = torch.meshgrid(torch.arange(n_rings - 1), torch.arange(n_around), indexing="ij")
    v00 = r * n_around + c
    v01 = r * n_around + (c + 1) % n_around
    v10 = v00 + n_around
    v11 = v01 + n_around
    flip = ((r + c) % 2 == 1).unsqueeze(-1)
    t1 = torch.where(flip, torch.stack([v00, v01, v11], -1), torch.stack([v00, v01, v10], -1))
    t2 = torch.where(flip, torch.stack([v00, v11, v10], -1), torch.stack([v01, v11, v10], -1))
    return torch.cat([t1.reshape(-1, 3), t2.reshape(-1, 3)])


def _stitch(a: Tensor, b: Tensor, verts: Tensor) -> list[list[int]]:
    """Triangulates the strip between two open polylines of any vertex counts.

    Walks both from their first vertex, each time closing the triangle whose new
    diagonal is shorter (the usual zipper), with one winding throughout.
    """
    a_list, b_list = a.tolist(), b.tolist()
    xyz = verts.tolist()  # plain floats: this walk is scalar code
    i = j = 0
    tris = []
    while i < len(a_list) - 1 or j < len(b_list) - 1:
        if j == len(b_list) - 1:
            advance_a = True
        elif i == len(a_list) - 1:
            advance_a = False
        else:
            diag_a = math.dist(xyz[a_list[i + 1]], xyz[b_list[j]])
            diag_b = math.dist(xyz[a_list[i]], xyz[b_list[j + 1]])
            advance_a = diag_a <= diag_b
        if advance_a:
            tris.append([a_list[i], a_list[i + 1], b_list[j]])
            i += 1
        else:
            tris.append([a_list[i], b_list[j + 1], b_list[j]])
            j += 1
    return tris


def _build(spec: GarmentSpec, stiffness_scale: float) -> Garment:
    n, n_along, res = spec.n_around, spec.n_along, spec.resolution
    if spec.grasp_size > n // 4:
        raise ValueError(
            f"{spec.name}: grasp_size {spec.grasp_size} reaches the body panel "
            f"(the armhole has {n} vertices); use a finer resolution or a smaller patch"
        )
    # Sleeve: rings 0 (armhole, x = 0) .. n_along - 1 (cuff), radius tapering linearly.
    t_sleeve = torch.linspace(0.0, 1.0, n_along, dtype=torch.float64).tolist()
    rings = [
        _ring_points(
            spec.armhole_radius + t * (spec.cuff_radius - spec.armhole_radius),
            n,
            t * spec.sleeve_length,
        )
        for t in t_sleeve
    ]
    sleeve_verts = torch.cat(rings)
    sleeve_tris = _tube_triangles(n_along, n)

    # Body panel: row 0 is the armhole's lower half-ring (vertices n/4 .. 3n/4, from -y
    # under the arm to +y); each further row blends that half-circle into a flat sheet
    # of width panel_width at z = -armhole_radius, so the panel stays below the opening.
    r = spec.armhole_radius
    arc = torch.arange(n // 4, 3 * n // 4 + 1)
    rows = [arc]
    verts = [sleeve_verts]
    count = sleeve_verts.shape[0]
    n_rows = spec.n_rows
    for j in range(1, n_rows):
        t = j / (n_rows - 1)
        blend = 1.0 - (1.0 - t) ** 2  # flattens quickly away from the armhole
        width = (1 - blend) * math.pi * r + blend * spec.panel_width
        m = max(3, round(width / res) + 1)
        u = torch.linspace(0.0, 1.0, m, dtype=torch.float64)
        phi = math.pi / 2 + math.pi * u
        circle_y, circle_z = -r * phi.sin(), r * phi.cos()
        flat_y, flat_z = spec.panel_width * (u - 0.5), torch.full_like(u, -r)
        row = torch.stack(
            [
                torch.full_like(u, -t * spec.panel_length),
                (1 - blend) * circle_y + blend * flat_y,
                (1 - blend) * circle_z + blend * flat_z,
            ],
            -1,
        )
        verts.append(row)
        rows.append(torch.arange(count, count + m))
        count += m
    all_verts = torch.cat(verts)
    panel_tris = [
        tri for a, b in zip(rows[:-1], rows[1:], strict=True) for tri in _stitch(a, b, all_verts)
    ]
    triangles = torch.cat([sleeve_tris, torch.tensor(panel_tris, dtype=torch.long)])
    mesh = ClothMesh.from_triangles(all_verts, triangles)

    offsets = torch.arange(spec.grasp_size) - (spec.grasp_size - 1) // 2
    return Garment(
        spec=spec,
        mesh=mesh,
        armhole=torch.arange(n),
        cuff=torch.arange((n_along - 1) * n, n_along * n),
        grasp=offsets % n,
        sleeve=torch.arange(n_along * n),
        panel=torch.arange(n_along * n, count),
        stiffness_scale=stiffness_scale,
    )


def make_garment(name_or_spec: str | GarmentSpec, stiffness_scale: float = 1.0) -> Garment:
    """Builds a garment mesh in the canonical frame.

    Args:
        name_or_spec: a key of :data:`GARMENTS` (``"gown"``, ``"cardigan_1"`` ..
            ``"cardigan_4"``) or a custom :class:`GarmentSpec`.
        stiffness_scale: multiplies the stretch and bending moduli
            (``ClothParams.stiffness_scale``), in ``(0, inf)``.

    Returns:
        The :class:`Garment`.

    Raises:
        ValueError: on an unknown name or a stiffness scale outside ``(0, inf)``.

    Examples:
        >>> g = make_garment("cardigan_2", stiffness_scale=0.5)
        >>> g.params().stiffness_scale, len(g.grasp)
        (0.5, 3)
    """
    if isinstance(name_or_spec, GarmentSpec):
        spec = name_or_spec
    elif name_or_spec in GARMENTS:
        spec = GARMENTS[name_or_spec]
    else:
        raise ValueError(f"unknown garment {name_or_spec!r}; choose one of {sorted(GARMENTS)}")
    if not (stiffness_scale > 0 and math.isfinite(stiffness_scale)):
        raise ValueError(f"stiffness_scale must be in (0, inf), got {stiffness_scale}")
    return _build(spec, float(stiffness_scale))


def elastic_family(
    n: int = 50,
    seed: int = 0,
    low: float = 0.3,
    high: float = 1.5,
    names: Sequence[str] | None = None,
) -> list[tuple[str, float]]:
    """The elastic garments of the generalisation study: ``(name, spring scale)`` pairs.

    Names cycle over ``names`` (every garment equally often, give or take one) in a
    seeded random order; scales are uniform in ``[low, high]``. Pass each pair to
    :func:`make_garment`.

    Args:
        n: number of variants.
        seed: the same seed gives the same list.
        low: smallest stiffness scale, > 0.
        high: largest stiffness scale, >= ``low``.
        names: garments to draw from (default: every key of :data:`GARMENTS`).

    Returns:
        ``n`` pairs ``(garment name, stiffness scale)``.

    Raises:
        ValueError: on ``n < 0``, a bad range or an unknown garment name.

    Examples:
        >>> family = elastic_family(10, seed=1)
        >>> family == elastic_family(10, seed=1), all(0.3 <= s <= 1.5 for _, s in family)
        (True, True)
        >>> garment = make_garment(*family[0])
    """
    names = list(GARMENTS) if names is None else list(names)
    unknown = [x for x in names if x not in GARMENTS]
    if unknown or not names:
        raise ValueError(f"unknown garments {unknown}; choose from {sorted(GARMENTS)}")
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    if not (0 < low <= high and math.isfinite(high)):
        raise ValueError(f"need 0 < low <= high < inf, got low={low}, high={high}")
    gen = torch.Generator().manual_seed(seed)
    order = torch.randperm(len(names), generator=gen).tolist()
    scales = low + (high - low) * torch.rand(n, generator=gen, dtype=torch.float64)
    return [(names[order[k % len(names)]], float(s)) for k, s in enumerate(scales)]


def armhole_frame(pos: Tensor, armhole: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Centre, normal and radius of the armhole opening, batched.

    The normal is that of the ring polygon's vector area (robust to a crumpled,
    non-planar ring), so it follows the ring's vertex order: along ``+x``, into the
    sleeve, on the canonical rest mesh, and rotating with the garment.

    Args:
        pos: ``(..., P, 3)`` particle positions.
        armhole: ``(R,)`` the armhole ring vertex indices, in order (``Garment.armhole``).

    Returns:
        ``centre`` ``(..., 3)`` the mean of the ring vertices; ``normal`` ``(..., 3)``
        unit normal; ``radius`` ``(...,)`` mean distance of the ring vertices to
        the centre.

    Examples:
        >>> g = make_garment("gown")
        >>> centre, normal, radius = armhole_frame(g.mesh.vertices, g.armhole)
        >>> [round(v, 3) for v in normal.tolist()], round(radius.item(), 3)
        ([1.0, 0.0, 0.0], 0.11)
    """
    ring = pos.index_select(-2, armhole.to(pos.device))  # (..., R, 3)
    centre = ring.mean(-2)
    rel = ring - centre.unsqueeze(-2)
    area = 0.5 * torch.linalg.cross(rel, rel.roll(-1, dims=-2), dim=-1).sum(-2)
    normal = area / area.norm(dim=-1, keepdim=True).clamp(min=1e-12)
    radius = rel.norm(dim=-1).mean(-1)
    return centre, normal, radius


def _frame_quat(rot: torch.Tensor) -> torch.Tensor:
    """wxyz quaternion of a rotation matrix ``(3, 3)`` (Shepperd's method, via scipy-free math)."""
    m = rot.double()
    tr = m.trace()
    if tr > 0:
        s = math.sqrt(float(tr) + 1.0) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(torch.argmax(torch.diagonal(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(float(1.0 + m[i, i] - m[j, j] - m[k, k])) * 2
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = torch.tensor([float(x) for x in q])
    return (q / q.norm()).float()


def garment_placement(body: Body, insert_depth: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Rotation ``(3, 3)`` and translation ``(3,)`` from the garment frame to the world.

    The armhole ring (the garment frame's x = 0 plane) sits ``insert_depth``
    behind the fingertip around the fingers, its normal (garment +x, into the
    sleeve) along the hand toward the fingertip, and the grasped shoulder seam
    (garment +z) as far up as the arm allows.
    """
    x = body.fingertip - body.wrist
    x = x / x.norm()
    up = torch.tensor([0.0, 0.0, 1.0])
    z = up - (up @ x) * x
    if z.norm() < 0.2:  # hand pointing almost straight up or down: seam toward the body's back
        back = torch.tensor([0.0, -1.0, 0.0])
        z = back - (back @ x) * x
    z = z / z.norm()
    y = torch.linalg.cross(z, x)
    rot = torch.stack([x, y, z], dim=1)
    return rot, body.fingertip - insert_depth * x
