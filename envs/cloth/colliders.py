"""Batched rigid colliders for the cloth solver: capsules, spheres and boxes.

Every collider is convex, so its signed distance is convex along any segment;
the solver's swept test relies on that. A sphere is a capsule whose two end
points coincide. Colliders are constant within one env step (kinematic bodies
that move between steps).
"""

from __future__ import annotations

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
    """Signed distance and outward normal of points to one capsule per env.

    Args:
        x: ``(B, K, 3)`` points.
        a, b: ``(B, 3)`` axis end points.
        radius: ``(B,)``.

    Returns:
        ``(dist (B, K), normal (B, K, 3))``; ``dist < 0`` inside.
    """
    ab = (b - a).unsqueeze(1)
    ap = x - a.unsqueeze(1)
    t = ((ap * ab).sum(-1) / ((ab * ab).sum(-1) + _EPS)).clamp(0.0, 1.0)
    diff = ap - t.unsqueeze(-1) * ab
    norm = diff.norm(dim=-1)
    # On the axis itself any perpendicular direction is an exit; pick a fixed one.
    fallback = torch.linalg.cross(ab.expand_as(diff), torch.ones_like(diff))
    fallback = fallback / (fallback.norm(dim=-1, keepdim=True) + _EPS)
    normal = torch.where((norm > 1e-7).unsqueeze(-1), diff / (norm.unsqueeze(-1) + _EPS), fallback)
    return norm - radius.unsqueeze(1), normal


def box_sdf(x: Tensor, center: Tensor, rot: Tensor, half: Tensor) -> tuple[Tensor, Tensor]:
    """Signed distance and outward normal of points to one oriented box per env.

    Args:
        x: ``(B, K, 3)`` points.
        center: ``(B, 3)``; rot: ``(B, 3, 3)`` world-from-box; half: ``(B, 3)``.

    Returns:
        ``(dist (B, K), normal (B, K, 3))``; ``dist < 0`` inside.
    """
    q = torch.einsum("bji,bkj->bki", rot, x - center.unsqueeze(1))  # box frame
    h = half.unsqueeze(1)
    excess = q.abs() - h
    outside = excess.clamp(min=0.0)
    out_dist = outside.norm(dim=-1)
    in_dist = excess.max(dim=-1).values.clamp(max=0.0)
    axis = torch.nn.functional.one_hot(excess.argmax(dim=-1), 3).to(x.dtype)
    grad_in = axis * torch.sign(q + _EPS)
    grad_out = torch.sign(q) * outside / (out_dist.unsqueeze(-1) + _EPS)
    grad = torch.where((out_dist > 0).unsqueeze(-1), grad_out, grad_in)
    normal = torch.einsum("bij,bkj->bki", rot, grad)
    return out_dist + in_dist, normal
