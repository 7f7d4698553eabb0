"""Batched rigid colliders for the cloth solver: capsules, spheres and boxes.

Every collider is convex, so its signed distance is convex along any segment;
the solver's swept test relies on that. A sphere is a capsule whose two end
points coincide. Colliders are constant within one env step (kinematic bodies
that move between steps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

_EPS = 1e-9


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

    def to(self, device: torch.device | str) -> Colliders:
        return Colliders(**{k: v.to(device) for k, v in self.__dict__.items()})


def capsule_sdf(x: Tensor, a: Tensor, b: Tensor, radius: Tensor) -> tuple[Tensor, Tensor]:
    """Signed distance and outward normal of points to capsules (broadcasting).

    Args:
        x: ``(..., 3)`` points.
        a, b: ``(..., 3)`` axis end points, broadcastable against ``x``.
        radius: ``(...)``, broadcastable against ``x[..., 0]``.

    Returns:
        ``(dist (...), normal (..., 3))``; ``dist < 0`` inside.
    """
    ab = b - a
    ap = x - a
    t = ((ap * ab).sum(-1) / ((ab * ab).sum(-1) + _EPS)).clamp(0.0, 1.0)
    diff = ap - t.unsqueeze(-1) * ab
    norm = diff.norm(dim=-1)
    # On the axis itself any perpendicular direction is an exit; pick a fixed one.
    fallback = torch.linalg.cross(ab.expand_as(diff), torch.ones_like(diff))
    fallback = fallback / (fallback.norm(dim=-1, keepdim=True) + _EPS)
    normal = torch.where((norm > 1e-7).unsqueeze(-1), diff / (norm.unsqueeze(-1) + _EPS), fallback)
    return norm - radius, normal


def box_sdf(x: Tensor, center: Tensor, rot: Tensor, half: Tensor) -> tuple[Tensor, Tensor]:
    """Signed distance and outward normal of points to oriented boxes (broadcasting).

    Args:
        x: ``(..., 3)`` points.
        center: ``(..., 3)``; rot: ``(..., 3, 3)`` world-from-box; half: ``(..., 3)``.

    Returns:
        ``(dist (...), normal (..., 3))``; ``dist < 0`` inside.
    """
    q = ((x - center).unsqueeze(-1) * rot).sum(-2)  # box frame: R^T (x - c)
    excess = q.abs() - half
    outside = excess.clamp(min=0.0)
    out_dist = outside.norm(dim=-1)
    in_dist = excess.max(dim=-1).values.clamp(max=0.0)
    axis = torch.nn.functional.one_hot(excess.argmax(dim=-1), 3).to(x.dtype)
    grad_in = axis * torch.sign(q + _EPS)
    grad_out = torch.sign(q) * outside / (out_dist.unsqueeze(-1) + _EPS)
    grad = torch.where((out_dist > 0).unsqueeze(-1), grad_out, grad_in)
    normal = (rot * grad.unsqueeze(-2)).sum(-1)
    return out_dist + in_dist, normal


def _first_root(a2: Tensor, b1: Tensor, c0: Tensor) -> Tensor:
    """Smaller root of ``a2 t^2 + 2 b1 t + c0 = 0``; ``inf`` where there is none."""
    disc = b1 * b1 - a2 * c0
    root = (-b1 - disc.clamp(min=0.0).sqrt()) / a2.clamp(min=_EPS)
    return torch.where((disc >= 0) & (a2 > _EPS), root, torch.full_like(root, math.inf))


def capsule_time_of_impact(
    start: Tensor, move: Tensor, a: Tensor, b: Tensor, radius: Tensor
) -> Tensor:
    """When points moving along segments first touch capsules (analytic, no iteration).

    Args:
        start: ``(B, K, 1, 3)`` segment starts (outside the capsules).
        move: ``(B, K, 1, 3)`` displacements.
        a, b: ``(B, 1, C, 3)`` capsule axes; radius: ``(B, 1, C)``.

    Returns:
        ``(B, K, C)`` fraction of the move at first contact, ``inf`` if none in ``[0, inf)``.
    """
    axis = b - a
    length = axis.norm(dim=-1)
    u = axis / (length.unsqueeze(-1) + _EPS)
    rel = start - a
    r2 = radius * radius
    # the cylinder's side, where the axial coordinate lies within the segment
    d_perp = move - (move * u).sum(-1, keepdim=True) * u
    m_perp = rel - (rel * u).sum(-1, keepdim=True) * u
    t_side = _first_root(
        (d_perp * d_perp).sum(-1), (d_perp * m_perp).sum(-1), (m_perp * m_perp).sum(-1) - r2
    )
    s = ((rel + t_side.clamp(max=1e6).unsqueeze(-1) * move) * u).sum(-1)
    t_side = torch.where((s >= 0) & (s <= length), t_side, torch.full_like(t_side, math.inf))
    # the end caps
    dd = (move * move).sum(-1)
    rb = start - b
    t_a = _first_root(dd, (move * rel).sum(-1), (rel * rel).sum(-1) - r2)
    t_b = _first_root(dd, (move * rb).sum(-1), (rb * rb).sum(-1) - r2)
    t = torch.minimum(t_side, torch.minimum(t_a, t_b))
    return torch.where(t >= 0, t, torch.full_like(t, math.inf))


def box_time_of_impact(
    start: Tensor, move: Tensor, center: Tensor, rot: Tensor, half: Tensor
) -> Tensor:
    """When points moving along segments first enter boxes (slab test).

    Args:
        start, move: ``(B, K, 1, 3)``.
        center: ``(B, 1, C, 3)``; rot: ``(B, 1, C, 3, 3)``; half: ``(B, 1, C, 3)``.

    Returns:
        ``(B, K, C)`` fraction of the move at first contact, ``inf`` if none.
    """
    p = ((start - center).unsqueeze(-1) * rot).sum(-2)  # box frame: R^T (x - c)
    d = (move.unsqueeze(-1) * rot).sum(-2)
    inv = 1.0 / torch.where(d.abs() < _EPS, torch.full_like(d, _EPS), d)
    t1 = (-half - p) * inv
    t2 = (half - p) * inv
    t_in = torch.minimum(t1, t2).amax(-1)
    t_out = torch.maximum(t1, t2).amin(-1)
    hit = (t_in <= t_out) & (t_out >= 0)
    return torch.where(hit & (t_in >= 0), t_in, torch.full_like(t_in, math.inf))
