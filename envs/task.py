"""Task quantities of dressing, batched over envs: dressed distance, reward, proximity.

The arm is a polyline fingertip -> wrist -> elbow -> shoulder. The armhole is a
ring of cloth with a centre, a unit normal pointing into the sleeve (toward the
part of the arm already dressed) and a radius. The arm is dressed from the
fingertip up to where the polyline leaves the sleeve side of the armhole plane
inside the opening.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from .cloth import capsule_sdf, segment_crosses_triangle

_EPS = 1e-9


def polyline_lengths(polyline: Tensor) -> tuple[Tensor, Tensor]:
    """Segment lengths ``(..., S)`` and cumulative lengths at the vertices ``(..., S + 1)``."""
    seg = (polyline[..., 1:, :] - polyline[..., :-1, :]).norm(dim=-1)
    cum = torch.cat([torch.zeros_like(seg[..., :1]), seg.cumsum(-1)], -1)
    return seg, cum


def dressed_distance(
    polyline: Tensor,
    centre: Tensor,
    normal: Tensor,
    radius: Tensor,
    reach: float = 1.1,
) -> Tensor:
    """Arm length inside the sleeve, measured along the polyline from its first vertex.

    The dressed point is where the polyline passes from the sleeve side of the
    armhole plane (``normal . (p - centre) > 0``) to the other side within
    ``reach * radius`` of the centre (the crossing nearest the centre, should a
    bent arm cross the plane twice). An arm whose every
    vertex is on the sleeve side with the opening at its last vertex (pulled to
    the shoulder) is fully dressed; one that never enters the opening has 0.

    Args:
        polyline: ``(B, V, 3)`` arm vertices, fingertip first, shoulder last.
        centre: ``(B, 3)`` armhole centre.
        normal: ``(B, 3)`` unit armhole normal, pointing into the sleeve.
        radius: ``(B,)`` armhole radius.
        reach: how far from the centre, in radii, a crossing still counts as
            inside the opening (the ring deforms into an ellipse under load).

    Returns:
        ``(B,)`` dressed distance, metres.

    Examples:
        >>> arm = torch.tensor([[[0.0, 0, 0], [0.2, 0, 0], [0.5, 0, 0]]])
        >>> ring = torch.tensor([[0.3, 0, 0]]), torch.tensor([[-1.0, 0, 0]]), torch.tensor([0.1])
        >>> dressed_distance(arm, *ring)
        tensor([0.3000])
    """
    side = ((polyline - centre.unsqueeze(1)) * normal.unsqueeze(1)).sum(-1)  # (B, V)
    s0, s1 = side[:, :-1], side[:, 1:]
    seg, cum = polyline_lengths(polyline)
    t = (s0 / (s0 - s1).clamp(min=_EPS)).clamp(0, 1)
    hit = polyline[:, :-1] + t.unsqueeze(-1) * (polyline[:, 1:] - polyline[:, :-1])
    inside = (hit - centre.unsqueeze(1)).norm(dim=-1) <= reach * radius.unsqueeze(1)
    crossing = (s0 > 0) & (s1 <= 0) & inside
    along = cum[:, :-1] + t * seg
    # a bent arm can cross the plane twice; the arm passes through the opening nearest its centre
    off = torch.where(crossing, (hit - centre.unsqueeze(1)).norm(dim=-1), torch.inf)
    nearest = off.argmin(-1, keepdim=True)
    dressed = torch.where(crossing, along, torch.zeros_like(along)).gather(1, nearest).squeeze(1)
    at_end = (side > 0).all(-1) & ((polyline[:, -1] - centre).norm(dim=-1) <= reach * radius)
    return torch.where(at_end, cum[:, -1], dressed)


def capsule_distance(
    points: Tensor, a: Tensor, b: Tensor, radius: Tensor, active: Tensor
) -> Tensor:
    """Signed distance ``(B,)`` of one point per env ``(B, 3)`` to the nearest
    active capsule ``(B, C, ...)`` surface (``inf`` with none)."""
    dist, _ = capsule_sdf(points.unsqueeze(1), a, b, radius)
    return torch.where(active, dist, torch.full_like(dist, float("inf"))).amin(-1)


def push_out_of_capsules(
    points: Tensor, a: Tensor, b: Tensor, radius: Tensor, active: Tensor, margin: float
) -> Tensor:
    """Moves each point ``(B, 3)`` out of every active capsule inflated by ``margin``.

    Capsules are treated one after another (a limb and the torso can both be
    close); a point on an axis is pushed straight up.
    """
    out = points
    up = torch.tensor([0.0, 0.0, 1.0], device=points.device, dtype=points.dtype)
    for c in range(a.shape[1]):
        dist, normal = capsule_sdf(out, a[:, c], b[:, c], radius[:, c])
        axis_dist = (dist + radius[:, c]).unsqueeze(-1)
        direction = torch.where(axis_dist > 1e-6, normal, up)
        need = radius[:, c : c + 1] + margin
        inside = (axis_dist < need) & active[:, c : c + 1]
        out = torch.where(inside, out + direction * (need - axis_dist), out)
    return out


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the dressing reward (after Wang et al., RSS 2023).

    Args:
        upper_arm_weight: weight of progress along the upper arm, relative to
            the forearm (the harder, more valuable part).
        proximity_distance: gripper-to-body distance below which proximity
            is penalised, m.
        proximity_weight: penalty at contact, per step (linear in the
            intrusion into ``proximity_distance``).
        force_threshold: force above which the force penalty starts, N; ``None``
            for the env's constraint threshold ``tau``.
        force_weight: penalty per newton above ``force_threshold``.
    """

    upper_arm_weight: float = 2.0
    proximity_distance: float = 0.04
    proximity_weight: float = 0.1
    force_threshold: float | None = None
    force_weight: float = 0.05


def dressing_reward(
    dressed: Tensor,
    entered: Tensor,
    fingertip_gap: Tensor,
    forearm_length: Tensor,
    gripper_gap: Tensor,
    force: Tensor,
    config: RewardConfig,
) -> Tensor:
    """Per-step reward ``(B,)``.

    Before the fingertip enters the armhole it is minus the fingertip-to-armhole
    distance; then the dressed distance along the hand and forearm; past the
    elbow the forearm length plus ``upper_arm_weight`` times the distance up
    the upper arm. Minus penalties for gripper-body proximity and for force
    above a threshold.

    Args:
        dressed: ``(B,)`` dressed distance from the fingertip, m.
        entered: ``(B,)`` bool, the fingertip is inside the sleeve.
        fingertip_gap: ``(B,)`` fingertip to armhole-centre distance, m.
        forearm_length: ``(B,)`` fingertip-to-elbow polyline length, m.
        gripper_gap: ``(B,)`` gripper to body surface distance, m.
        force: ``(B,)`` the constrained force, N.
        config: the weights.
    """
    upper = (dressed - forearm_length).clamp(min=0)
    progress = torch.minimum(dressed, forearm_length) + config.upper_arm_weight * upper
    task = torch.where(entered, progress, -fingertip_gap)
    intrusion = (1 - gripper_gap / config.proximity_distance).clamp(0, 1)
    if config.force_threshold is None:
        raise ValueError("RewardConfig.force_threshold is None: resolve it to the env's tau first")
    over = (force - config.force_threshold).clamp(min=0)
    return task - config.proximity_weight * intrusion - config.force_weight * over


def polyline_face_crossings(
    polyline: Tensor, pos: Tensor, triangles: Tensor, tri_mask: Tensor
) -> Tensor:
    """How many cloth faces the arm polyline passes through, per env ``(B,)``.

    An arm dressed properly runs inside the sleeve and crosses no face (it
    enters through the armhole, an opening); a count above 0 means the arm
    pokes through the cloth (a limitation of particle-based collision).

    Args:
        polyline: ``(B, V, 3)`` arm vertices.
        pos: ``(B, P, 3)`` cloth particles.
        triangles: ``(B, T, 3)`` long, per env.
        tri_mask: ``(B, T)`` bool, real triangles.
    """
    B = pos.shape[0]
    rows = torch.arange(B, device=pos.device).view(B, 1)
    v0, v1, v2 = (pos[rows, triangles[..., k]].unsqueeze(1) for k in range(3))  # (B, 1, T, 3)
    start = polyline[:, :-1].unsqueeze(2)  # (B, S, 1, 3): every segment against every face
    hit = segment_crosses_triangle(start, polyline[:, 1:].unsqueeze(2) - start, v0, v1, v2)
    return (hit & tri_mask.unsqueeze(1)).sum((1, 2))
