"""Batched rigid colliders for the cloth solver: capsules, spheres and boxes.

Every collider is convex, so its signed distance is convex along any segment;
the solver's swept test relies on that. A sphere is a capsule whose two end
points coincide. Boxes are constant within one env step; capsules may move
kinematically (a person's arm): given their end points' velocities, the solver moves
them linearly over the step's substeps, and the time-of-impact test, friction and
the keep-sides rule take their motion relative to the moving surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch
from torch import Tensor

from .constants import AXIS_EPS, EPS, PARALLEL_EPS


@dataclass
class Colliders:
    """A batch of colliders, ``B`` envs with fixed counts per type.

    Force outputs of the solver index colliders in the order: capsules, then
    boxes (spheres are stored as capsules, after the given capsules).

    Args:
        capsule_a: ``(B, Nc, 3)`` first end point of each capsule axis.
        capsule_b: ``(B, Nc, 3)`` second end point.
        capsule_radius: ``(B, Nc)`` radius, metres.
        capsule_active: ``(B, Nc)`` bool, ``False`` for padding (never collides).
        box_center: ``(B, Nb, 3)``.
        box_rot: ``(B, Nb, 3, 3)`` box axes as columns (world from box).
        box_half: ``(B, Nb, 3)`` half extents.
        box_active: ``(B, Nb)`` bool.
        capsule_vel_a: ``(B, Nc, 3)`` velocity of each ``capsule_a`` over the step that
            ends at these poses, m/s; ``None`` (with ``capsule_vel_b``): static capsules.
            The solver moves a capsule from ``capsule_a - dt * capsule_vel_a`` to
            ``capsule_a`` over the step (:meth:`moved_from` sets both).
        capsule_vel_b: ``(B, Nc, 3)`` the same for ``capsule_b``.

    Examples:
        >>> import torch
        >>> arm = Colliders.build(
        ...     batch=2,
        ...     capsules=(torch.zeros(2, 1, 3), torch.tensor([[[0.3, 0, 0]]]).expand(2, 1, 3),
        ...               torch.full((2, 1), 0.04)),
        ...     spheres=(torch.zeros(2, 1, 3), torch.full((2, 1), 0.05)),
        ... )
        >>> arm.num_colliders
        2
    """

    capsule_a: Tensor
    capsule_b: Tensor
    capsule_radius: Tensor
    capsule_active: Tensor
    box_center: Tensor
    box_rot: Tensor
    box_half: Tensor
    box_active: Tensor
    capsule_vel_a: Tensor | None = None
    capsule_vel_b: Tensor | None = None

    @property
    def moving(self) -> bool:
        """Whether the capsules carry velocities (move during the step)."""
        return self.capsule_vel_a is not None

    def moved_from(self, start: Colliders, dt: float) -> Colliders:
        """These colliders, their capsules moving over ``dt`` seconds from their poses in
        ``start`` (the same slots) to these: velocities ``(now - start) / dt``."""
        return replace(
            self,
            capsule_vel_a=(self.capsule_a - start.capsule_a) / dt,
            capsule_vel_b=(self.capsule_b - start.capsule_b) / dt,
        )

    @property
    def batch_size(self) -> int:
        return self.capsule_a.shape[0]

    @property
    def num_capsules(self) -> int:
        return self.capsule_a.shape[1]

    @property
    def num_boxes(self) -> int:
        return self.box_center.shape[1]

    @property
    def num_colliders(self) -> int:
        return self.num_capsules + self.num_boxes

    @classmethod
    def build(
        cls,
        batch: int,
        capsules: tuple[Tensor, Tensor, Tensor] | None = None,
        spheres: tuple[Tensor, Tensor] | None = None,
        boxes: tuple[Tensor, Tensor, Tensor] | None = None,
        device: torch.device | str | None = None,
    ) -> Colliders:
        """Assembles colliders from per-type tensors; any type may be omitted.

        Args:
            batch: number of envs ``B``.
            capsules: ``(a (B,Nc,3), b (B,Nc,3), radius (B,Nc))``.
            spheres: ``(center (B,Ns,3), radius (B,Ns))``, stored as capsules.
            boxes: ``(center (B,Nb,3), rot (B,Nb,3,3), half (B,Nb,3))``.
            device: where the tensors live (default: that of the inputs).
        """
        parts = [t for group in (capsules, spheres, boxes) if group for t in group]
        if device is None:
            device = parts[0].device if parts else "cpu"

        def f(x: Tensor) -> Tensor:
            return torch.as_tensor(x, dtype=torch.float32, device=device)

        ca, cb, cr = [], [], []
        if capsules is not None:
            ca.append(f(capsules[0]))
            cb.append(f(capsules[1]))
            cr.append(f(capsules[2]))
        if spheres is not None:
            ca.append(f(spheres[0]))
            cb.append(f(spheres[0]))
            cr.append(f(spheres[1]))
        empty3 = torch.zeros(batch, 0, 3, device=device)
        cap_a = torch.cat(ca, 1) if ca else empty3
        cap_b = torch.cat(cb, 1) if cb else empty3
        cap_r = torch.cat(cr, 1) if cr else torch.zeros(batch, 0, device=device)
        if boxes is not None:
            bc, br, bh = (f(t) for t in boxes)
        else:
            bc, br, bh = empty3, torch.zeros(batch, 0, 3, 3, device=device), empty3
        out = cls(
            capsule_a=cap_a,
            capsule_b=cap_b,
            capsule_radius=cap_r,
            capsule_active=torch.ones(cap_r.shape, dtype=torch.bool, device=device),
            box_center=bc,
            box_rot=br,
            box_half=bh,
            box_active=torch.ones(bc.shape[:2], dtype=torch.bool, device=device),
        )
        out.validate(batch)
        return out

    def validate(self, batch: int) -> None:
        """Checks shapes and values.

        Raises:
            ValueError: on a wrong shape, a negative size, or a NaN/inf value,
                naming the offending env indices.
        """
        nc, nb = self.num_capsules, self.num_boxes
        expected = {
            "capsule_a": (batch, nc, 3),
            "capsule_b": (batch, nc, 3),
            "capsule_radius": (batch, nc),
            "capsule_active": (batch, nc),
            "box_center": (batch, nb, 3),
            "box_rot": (batch, nb, 3, 3),
            "box_half": (batch, nb, 3),
            "box_active": (batch, nb),
        }
        if (self.capsule_vel_a is None) != (self.capsule_vel_b is None):
            raise ValueError("colliders: give both capsule_vel_a and capsule_vel_b, or neither")
        if self.moving:
            expected |= {"capsule_vel_a": (batch, nc, 3), "capsule_vel_b": (batch, nc, 3)}
        for name, shape in expected.items():
            got = tuple(getattr(self, name).shape)
            if got != shape:
                raise ValueError(f"colliders.{name} has shape {got}, expected {shape}")
        for name in (
            "capsule_a",
            "capsule_b",
            "capsule_radius",
            "box_center",
            "box_rot",
            "box_half",
            *(("capsule_vel_a", "capsule_vel_b") if self.moving else ()),
        ):
            value = getattr(self, name)
            bad = ~torch.isfinite(value.reshape(batch, -1)).all(-1)
            if bool(bad.any()):
                envs = torch.nonzero(bad).flatten().tolist()
                raise ValueError(f"colliders.{name} is NaN/inf in env(s) {envs}")
        for name in ("capsule_radius", "box_half"):
            bad = (getattr(self, name).reshape(batch, -1) < 0).any(-1)
            if bool(bad.any()):
                envs = torch.nonzero(bad).flatten().tolist()
                raise ValueError(f"colliders.{name} is negative in env(s) {envs}")

    def chunk(self, start: int, stop: int) -> Colliders:
        """The colliders of envs ``start:stop``."""
        return Colliders(
            **{k: None if v is None else v[start:stop] for k, v in self.__dict__.items()}
        )

    def to(self, device: torch.device | str) -> Colliders:
        return Colliders(
            **{k: None if v is None else v.to(device) for k, v in self.__dict__.items()}
        )


# Geometry below works on either layout: ``dim=-1`` for points as ``(..., 3)``, or
# ``dim=0`` for ``(3, ...)`` (structure of arrays), which the solver uses because
# compiled CPU kernels vectorise over contiguous coordinate planes (4x faster here).


def _dot(u: Tensor, v: Tensor, dim: int) -> Tensor:
    return (u * v).sum(dim)


def _box_axes(rot: Tensor, dim: int) -> tuple[Tensor, Tensor, Tensor]:
    """Box axes (world-from-box columns) laid out like the points."""
    col = -1 if dim == -1 else 1
    return rot.select(col, 0), rot.select(col, 1), rot.select(col, 2)


def capsule_sdf(
    x: Tensor, a: Tensor, b: Tensor, radius: Tensor, dim: int = -1
) -> tuple[Tensor, Tensor]:
    """Signed distance and outward normal of points to capsules (broadcasting).

    Args:
        x: points, ``(..., 3)`` (or ``(3, ...)`` with ``dim=0``).
        a, b: axis end points, broadcastable against ``x``.
        radius: broadcastable against the distance (``x`` without its vector axis).
        dim: the vector axis, ``-1`` or ``0``.

    Returns:
        ``(dist, normal)``; ``dist < 0`` inside.
    """
    ab = b - a
    ap = x - a
    t = capsule_axis_param(x, a, b, dim)
    diff = ap - t.unsqueeze(dim) * ab
    norm = _dot(diff, diff, dim).sqrt()
    # On the axis itself any perpendicular direction is an exit; pick a fixed one.
    ab_full = ab.expand_as(diff)
    fallback = torch.linalg.cross(ab_full, torch.ones_like(diff), dim=dim)
    fallback = fallback / (_dot(fallback, fallback, dim).sqrt().unsqueeze(dim) + EPS)
    safe = (norm > AXIS_EPS).unsqueeze(dim)
    normal = torch.where(safe, diff / (norm.unsqueeze(dim) + EPS), fallback)
    return norm - radius, normal


def capsule_axis_param(x: Tensor, a: Tensor, b: Tensor, dim: int = -1) -> Tensor:
    """Where on each capsule axis ``a -> b`` the point nearest ``x`` lies, in ``[0, 1]``
    (broadcasting, as :func:`capsule_sdf`)."""
    ab = b - a
    return (_dot(x - a, ab, dim) / (_dot(ab, ab, dim) + EPS)).clamp(0.0, 1.0)


def capsule_surface_motion(
    x: Tensor, a: Tensor, b: Tensor, da: Tensor, db: Tensor, dim: int = -1
) -> Tensor:
    """How far a moving capsule carries the surface nearest each point ``x``: the
    displacement of the axis point nearest ``x``, interpolated between the end points'
    displacements ``da`` and ``db`` (exact for translation, first order for rotation).

    Args:
        x: points, ``(..., 3)`` (or ``(3, ...)`` with ``dim=0``).
        a, b: the capsule axes (after the motion), broadcastable against ``x``.
        da, db: the displacements of ``a`` and ``b``, like ``a``.
        dim: the vector axis, ``-1`` or ``0``.

    Examples:
        >>> a, b = torch.zeros(3), torch.tensor([1.0, 0.0, 0.0])
        >>> up = torch.tensor([0.0, 0.0, 0.1])
        >>> capsule_surface_motion(torch.tensor([0.75, 0.5, 0.0]), a, b, 0 * up, up).tolist()
        [0.0, 0.0, 0.07500000298023224]
    """
    t = capsule_axis_param(x, a, b, dim).unsqueeze(dim)
    return da + t * (db - da)


def segment_capsule_sdf(
    p: Tensor, q: Tensor, a: Tensor, b: Tensor, radius: Tensor, dim: int = -1
) -> tuple[Tensor, Tensor, Tensor]:
    """Signed distance, normal and closest point of segments ``pq`` to capsules.

    The closest pair of points between each segment and each capsule axis
    (Ericson, *Real-Time Collision Detection*, 5.1.9, the axis parameter
    clamped first); a segment crossing a capsule whose end points both lie
    outside it is found here, not by :func:`capsule_sdf`.

    Args:
        p, q: segment end points, ``(..., 3)`` (or ``(3, ...)`` with ``dim=0``).
        a, b: capsule axis end points, broadcastable against ``p``.
        radius: broadcastable against the distance.
        dim: the vector axis, ``-1`` or ``0``.

    Returns:
        ``(dist, normal, s)``: ``dist < 0`` where the segment enters the capsule;
        the outward normal at the segment's closest point ``p + s (q - p)``
        (zero if that point lies on the axis).

    Examples:
        >>> p, q = torch.tensor([-1.0, 0.5, 0.0]), torch.tensor([1.0, 0.5, 0.0])
        >>> a, b = torch.tensor([0.0, 0.0, -1.0]), torch.tensor([0.0, 0.0, 1.0])
        >>> d, n, s = segment_capsule_sdf(p, q, a, b, torch.tensor(0.6))
        >>> round(d.item(), 3), n.tolist(), s.item()
        (-0.1, [0.0, 1.0, 0.0], 0.5)
    """
    d1, d2, r = q - p, b - a, p - a
    aa, ee, bb = _dot(d1, d1, dim), _dot(d2, d2, dim), _dot(d1, d2, dim)
    cc, ff = _dot(d1, r, dim), _dot(d2, r, dim)
    s = ((bb * ff - cc * ee) / (aa * ee - bb * bb).clamp(min=PARALLEL_EPS)).clamp(0.0, 1.0)
    t = ((bb * s + ff) / ee.clamp(min=PARALLEL_EPS)).clamp(0.0, 1.0)
    s = ((bb * t - cc) / aa.clamp(min=PARALLEL_EPS)).clamp(0.0, 1.0)
    diff = r + s.unsqueeze(dim) * d1 - t.unsqueeze(dim) * d2
    dist = _dot(diff, diff, dim).sqrt()
    return dist - radius, diff / dist.clamp(min=EPS).unsqueeze(dim), s


def segment_triangle_hit(
    start: Tensor, move: Tensor, v0: Tensor, v1: Tensor, v2: Tensor, dim: int = -1
) -> tuple[Tensor, Tensor, Tensor]:
    """Where segments ``start -> start + move`` pass through triangles (Moeller-Trumbore).

    Args:
        start, move: ``(..., 3)`` (or ``(3, ...)`` with ``dim=0``), broadcastable
            against the triangle corners ``v0, v1, v2``.
        dim: the vector axis, ``-1`` or ``0``.

    Returns:
        ``(hit, t, det)``, the broadcast shape without the vector axis: whether the
        segment passes through, its parameter there (``start + t move``), and the
        determinant ``e1 . (move x e2)``, whose sign says the side it comes from
        (positive against the triangle's normal ``e1 x e2``).
    """
    e1, e2 = v1 - v0, v2 - v0
    shape = torch.broadcast_shapes(move.shape, e2.shape)
    h = torch.linalg.cross(move.expand(shape), e2.expand(shape), dim=dim)
    a = _dot(e1, h, dim)
    ok = a.abs() > PARALLEL_EPS
    inv = 1.0 / torch.where(ok, a, torch.ones_like(a))
    s = start - v0
    u = inv * _dot(s, h, dim)
    q = torch.linalg.cross(s.expand(shape), e1.expand(shape), dim=dim)
    v = inv * _dot(move, q, dim)
    t = inv * _dot(e2, q, dim)
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1), t, a


def segment_crosses_triangle(
    start: Tensor, move: Tensor, v0: Tensor, v1: Tensor, v2: Tensor, dim: int = -1
) -> Tensor:
    """Whether segments ``start -> start + move`` pass through triangles
    (:func:`segment_triangle_hit`'s ``hit``).

    Examples:
        >>> tri = [torch.tensor(v) for v in ([0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0])]
        >>> start, move = torch.tensor([0.2, 0.2, -1.0]), torch.tensor([0.0, 0.0, 2.0])
        >>> segment_crosses_triangle(start, move, *tri).item()
        True
    """
    return segment_triangle_hit(start, move, v0, v1, v2, dim)[0]


def box_sdf(
    x: Tensor, center: Tensor, rot: Tensor, half: Tensor, dim: int = -1
) -> tuple[Tensor, Tensor]:
    """Signed distance and outward normal of points to oriented boxes (broadcasting).

    Args:
        x: points, ``(..., 3)`` (or ``(3, ...)`` with ``dim=0``).
        center: like ``x``; half: half extents, like ``x``.
        rot: world-from-box rotation, ``(..., 3, 3)`` (or ``(3, 3, ...)`` with ``dim=0``).
        dim: the vector axis, ``-1`` or ``0``.

    Returns:
        ``(dist, normal)``; ``dist < 0`` inside.
    """
    rel = x - center
    axes = _box_axes(rot, dim)
    q = [_dot(u, rel, dim) for u in axes]  # box-frame coordinates
    h = [half.select(dim, j) for j in range(3)]
    excess = [q[j].abs() - h[j] for j in range(3)]
    outside = [e.clamp(min=0.0) for e in excess]
    out_dist = (outside[0] ** 2 + outside[1] ** 2 + outside[2] ** 2).sqrt()
    deepest = torch.maximum(excess[0], torch.maximum(excess[1], excess[2]))
    in_dist = deepest.clamp(max=0.0)
    is_out = out_dist > 0
    normal = 0.0
    for j in range(3):
        # inside: push out through the face nearest the surface; outside: the gradient
        face = ((excess[j] >= deepest) & ~is_out).to(x.dtype) * torch.sign(q[j] + EPS)
        grad = torch.where(is_out, torch.sign(q[j]) * outside[j] / (out_dist + EPS), face)
        normal = normal + grad.unsqueeze(dim) * axes[j]
    return out_dist + in_dist, normal


def _first_root(a2: Tensor, b1: Tensor, c0: Tensor) -> Tensor:
    """Smaller root of ``a2 t^2 + 2 b1 t + c0 = 0``; ``inf`` where there is none."""
    disc = b1 * b1 - a2 * c0
    root = (-b1 - disc.clamp(min=0.0).sqrt()) / a2.clamp(min=EPS)
    return torch.where((disc >= 0) & (a2 > EPS), root, torch.full_like(root, math.inf))


def capsule_time_of_impact(
    start: Tensor, move: Tensor, a: Tensor, b: Tensor, radius: Tensor, dim: int = -1
) -> Tensor:
    """When points moving along segments first touch capsules (analytic, no iteration).

    Args:
        start: segment starts (outside the capsules), e.g. ``(B, K, 1, 3)``.
        move: displacements, like ``start``.
        a, b: capsule axes, broadcastable, e.g. ``(B, 1, C, 3)``; radius: ``(B, 1, C)``.
        dim: the vector axis, ``-1`` or ``0``.

    Returns:
        The fraction of the move at first contact (``(B, K, C)``), ``inf`` if none
        in ``[0, inf)``.
    """
    axis = b - a
    length = _dot(axis, axis, dim).sqrt()
    u = axis / (length.unsqueeze(dim) + EPS)
    rel = start - a
    r2 = radius * radius
    # the cylinder's side, where the axial coordinate lies within the segment
    d_perp = move - _dot(move, u, dim).unsqueeze(dim) * u
    m_perp = rel - _dot(rel, u, dim).unsqueeze(dim) * u
    t_side = _first_root(
        _dot(d_perp, d_perp, dim), _dot(d_perp, m_perp, dim), _dot(m_perp, m_perp, dim) - r2
    )
    s = _dot(rel + t_side.clamp(max=1e6).unsqueeze(dim) * move, u, dim)
    t_side = torch.where((s >= 0) & (s <= length), t_side, torch.full_like(t_side, math.inf))
    # the end caps
    dd = _dot(move, move, dim)
    rb = start - b
    t_a = _first_root(dd, _dot(move, rel, dim), _dot(rel, rel, dim) - r2)
    t_b = _first_root(dd, _dot(move, rb, dim), _dot(rb, rb, dim) - r2)
    t = torch.minimum(t_side, torch.minimum(t_a, t_b))
    return torch.where(t >= 0, t, torch.full_like(t, math.inf))


def box_time_of_impact(
    start: Tensor, move: Tensor, center: Tensor, rot: Tensor, half: Tensor, dim: int = -1
) -> Tensor:
    """When points moving along segments first enter boxes (slab test).

    Args:
        start, move: e.g. ``(B, K, 1, 3)``.
        center: e.g. ``(B, 1, C, 3)``; rot: ``(B, 1, C, 3, 3)``; half: ``(B, 1, C, 3)``.
        dim: the vector axis, ``-1`` or ``0`` (then ``rot`` is ``(3, 3, ...)``).

    Returns:
        The fraction of the move at first contact, ``inf`` if none.
    """
    rel = start - center
    t_in, t_out = None, None
    for j, u in enumerate(_box_axes(rot, dim)):
        p = _dot(u, rel, dim)
        d = _dot(u, move, dim)
        inv = 1.0 / torch.where(d.abs() < EPS, torch.full_like(d, EPS), d)
        h = half.select(dim, j)
        t1, t2 = (-h - p) * inv, (h - p) * inv
        lo, hi = torch.minimum(t1, t2), torch.maximum(t1, t2)
        t_in = lo if t_in is None else torch.maximum(t_in, lo)
        t_out = hi if t_out is None else torch.minimum(t_out, hi)
    hit = (t_in <= t_out) & (t_out >= 0)
    return torch.where(hit & (t_in >= 0), t_in, torch.full_like(t_in, math.inf))
