"""The dressing task, batched over envs: :class:`DressingTask` (episode rule, metrics,
cost, reward) and the geometry it rests on (dressed distance, proximity, piercing).

The arm is a polyline fingertip -> wrist -> elbow -> shoulder. The armhole is a
ring of cloth particles with a centre and a unit normal pointing into the sleeve
(toward the part of the arm already dressed). The arm is dressed from the fingertip
up to where the polyline leaves the sleeve side of the armhole plane through the
opening: inside the ring itself, however the ring is stretched.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch
from torch import Tensor

from .cloth import capsule_sdf, segment_crosses_triangle, segment_triangle_hit

_EPS = 1e-9

SNAG_MARGIN = 0.02
"""Metres the cone test (:func:`dressed_distance`) widens the ring by: less than any
limb's radius (the hand's is at least 0.022 m), so an arm axis that passes this close
to the ring passes through the cloth's edge, which is caught on the arm."""


def polyline_lengths(polyline: Tensor) -> tuple[Tensor, Tensor]:
    """Segment lengths ``(..., S)`` and cumulative lengths at the vertices ``(..., S + 1)``."""
    seg = (polyline[..., 1:, :] - polyline[..., :-1, :]).norm(dim=-1)
    cum = torch.cat([torch.zeros_like(seg[..., :1]), seg.cumsum(-1)], -1)
    return seg, cum


def armhole(ring: Tensor, weight: Tensor, sign: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Centre ``(B, 3)``, unit normal into the sleeve ``(B, 3)`` and mean radius ``(B,)``.

    Args:
        ring: ``(B, R, 3)`` armhole ring vertices in order (padding repeats the last).
        weight: ``(B, R)`` float, 1 for real vertices, 0 for padding.
        sign: ``(B,)`` +-1 that turns the ring's vector area into the sleeve direction.
    """
    w = weight.unsqueeze(-1)
    centre = (ring * w).sum(1) / w.sum(1)
    rel = ring - centre.unsqueeze(1)
    area = torch.linalg.cross(rel, rel.roll(-1, dims=1)).sum(1)  # vector area of the polygon
    normal = sign.unsqueeze(-1) * area / area.norm(dim=-1, keepdim=True).clamp(min=_EPS)
    radius = (rel.norm(dim=-1) * weight).sum(1) / weight.sum(1)
    return centre, normal, radius


def winding_number(points: Tensor, ring: Tensor, centre: Tensor, normal: Tensor) -> Tensor:
    """How often the ring winds around each point, seen along ``normal``.

    The ring is projected onto its plane (through ``centre``, normal ``normal``) and the
    signed angles its edges subtend at each projected point are summed: about +-1 inside
    the opening however the ring is stretched or creased, 0 outside. A padded ring
    (last vertex repeated) adds zero-length edges, which subtend nothing.

    Args:
        points: ``(B, S, 3)``.
        ring: ``(B, R, 3)`` ring vertices in order.
        centre: ``(B, 3)``.
        normal: ``(B, 3)`` unit.

    Returns:
        ``(B, S)`` winding numbers.
    """
    helper = torch.where(
        normal[:, :1].abs() < 0.9,
        torch.tensor([1.0, 0.0, 0.0], device=normal.device).expand_as(normal),
        torch.tensor([0.0, 1.0, 0.0], device=normal.device).expand_as(normal),
    )
    u = torch.linalg.cross(normal, helper)
    u = u / u.norm(dim=-1, keepdim=True).clamp(min=_EPS)
    v = torch.linalg.cross(normal, u)
    basis = torch.stack([u, v], -1)  # (B, 3, 2)
    p2 = (points - centre.unsqueeze(1)) @ basis  # (B, S, 2)
    r2 = (ring - centre.unsqueeze(1)) @ basis  # (B, R, 2)
    a = r2.unsqueeze(1) - p2.unsqueeze(2)  # (B, S, R, 2)
    b = a.roll(-1, dims=2)
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = (a * b).sum(-1)
    return torch.atan2(cross, dot).sum(-1) / (2 * torch.pi)


def plane_crossing(polyline: Tensor, ring: Tensor, centre: Tensor, normal: Tensor) -> Tensor:
    """The dressed distance where the arm crosses the armhole's fitted plane inside the
    projected ring (the measure for a ring that lies in its plane; see
    :func:`dressed_distance`)."""
    side = ((polyline - centre.unsqueeze(1)) * normal.unsqueeze(1)).sum(-1)  # (B, V)
    s0, s1 = side[:, :-1], side[:, 1:]
    seg, cum = polyline_lengths(polyline)
    t = (s0 / (s0 - s1).clamp(min=_EPS)).clamp(0, 1)
    hit = polyline[:, :-1] + t.unsqueeze(-1) * (polyline[:, 1:] - polyline[:, :-1])
    inside = winding_number(torch.cat([hit, polyline[:, -1:]], 1), ring, centre, normal)
    inside = inside.abs() > 0.5
    crossing = (s0 > 0) & (s1 <= 0) & inside[:, :-1]
    dressed = _nearest_crossing(cum[:, :-1] + t * seg, crossing, hit, centre)
    at_end = (side > 0).all(-1) & inside[:, -1]
    return torch.where(at_end, cum[:, -1], dressed)


def cone_crossing(polyline: Tensor, ring: Tensor, centre: Tensor, normal: Tensor) -> Tensor:
    """The dressed distance where the arm passes, out of the sleeve, through the cone
    that the ring spans from its centre: the fan of triangles ``(centre, r_j, r_j+1)``,
    each ring vertex pushed :data:`SNAG_MARGIN` further out
    (:func:`~fcvp_rl.envs.cloth.segment_triangle_hit`)."""
    seg, cum = polyline_lengths(polyline)
    out = ring - centre.unsqueeze(1)
    ring = ring + SNAG_MARGIN * out / out.norm(dim=-1, keepdim=True).clamp(min=_EPS)
    start = polyline[:, :-1].unsqueeze(2)  # (B, S, 1, 3): every segment, every fan triangle
    move = (polyline[:, 1:] - polyline[:, :-1]).unsqueeze(2)
    apex = centre[:, None, None]  # (B, 1, 1, 3)
    rim, rim_next = ring.unsqueeze(1), ring.roll(-1, dims=1).unsqueeze(1)  # (B, 1, R, 3)
    hit, t, det = segment_triangle_hit(start, move, apex, rim, rim_next)  # (B, S, R)
    # out of the sleeve: the segment runs against the fan's normal, which the ring's
    # vector area orients along ``normal`` (det > 0 then, for either winding order)
    area = torch.linalg.cross(rim - apex, rim_next - apex).sum(2, keepdim=True)  # (B, 1, 1, 3)
    hit = hit & (det * (area * normal[:, None, None]).sum(-1).sign() > 0)
    crossing = hit.any(-1)  # (B, S)
    t = torch.where(hit, t, torch.inf).amin(-1).clamp(max=1.0)
    point = polyline[:, :-1] + t.unsqueeze(-1) * (polyline[:, 1:] - polyline[:, :-1])
    return _nearest_crossing(cum[:, :-1] + t * seg, crossing, point, centre)


def _nearest_crossing(along: Tensor, crossing: Tensor, point: Tensor, centre: Tensor) -> Tensor:
    """``along`` ``(B, S)`` at the counted crossing nearest the centre, 0 with none."""
    off = torch.where(crossing, (point - centre.unsqueeze(1)).norm(dim=-1), torch.inf)
    nearest = off.argmin(-1, keepdim=True)
    return torch.where(crossing, along, torch.zeros_like(along)).gather(1, nearest).squeeze(1)


def dressed_distance(polyline: Tensor, ring: Tensor, centre: Tensor, normal: Tensor) -> Tensor:
    """Arm length inside the sleeve, measured along the polyline from its first vertex.

    The dressed point is where the polyline passes out of the sleeve through the
    opening. Two tests find it, the second only where the first finds nothing:

    1. **The plane.** The crossing from the sleeve side of the armhole's fitted plane
       (``normal . (p - centre) > 0``) to the other side, where the ring winds around
       the crossing point (:func:`winding_number`), so a ring stretched out of round
       still counts and a crossing beside the garment does not. Should a bent arm
       cross the plane through the opening twice, the crossing nearest the centre
       counts. An arm whose every vertex is on the sleeve side with its last vertex
       (the shoulder) inside the opening is fully dressed.
    2. **The cone.** A sleeve snagged on the arm and pulled hard bends its ring out of
       any plane: the fitted plane tilts until it lies almost along the arm, and the
       arm crosses it outside the projected opening although the ring is still around
       the arm (the dressed ratio fell from 0.55 to 0 in one step while the force on
       the arm kept rising). The cone the ring spans from its centre is a surface
       whose boundary is the ring itself, so the arm cannot stop passing through it
       without the ring passing over the arm: the outward crossing nearest the
       centre counts. A snagged ring's edge often runs through the arm itself (the
       limb pokes between two stretched ring particles), so the cone is widened by
       :data:`SNAG_MARGIN`, less than any limb's radius. For a flat ring the cone is
       the opening in the plane and the two tests agree but for the margin; the
       plane's value is kept where it has one, so a round ring reads as it did.

    An arm that passes through neither (the garment not yet on, or pulled back past
    the fingertips) has 0.

    Args:
        polyline: ``(B, V, 3)`` arm vertices, fingertip first, shoulder last.
        ring: ``(B, R, 3)`` armhole ring vertices in order (padding repeats the last).
        centre: ``(B, 3)`` armhole centre.
        normal: ``(B, 3)`` unit armhole normal, pointing into the sleeve.

    Returns:
        ``(B,)`` dressed distance, metres.

    Examples:
        >>> arm = torch.tensor([[[0.0, 0, 0], [0.2, 0, 0], [0.5, 0, 0]]])
        >>> t = torch.linspace(0, 2 * torch.pi, 13)[:-1]
        >>> ring = torch.stack([0.3 + 0 * t, 0.1 * t.cos(), 0.1 * t.sin()], -1)[None]
        >>> dressed_distance(arm, ring, torch.tensor([[0.3, 0, 0]]), torch.tensor([[-1.0, 0, 0]]))
        tensor([0.3000])
    """
    plane = plane_crossing(polyline, ring, centre, normal)
    return torch.where(plane > 0, plane, cone_crossing(polyline, ring, centre, normal))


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
        entry_gap_cap: the pre-entry term is minus the fingertip-to-armhole distance,
            capped at this many metres, so the worst step of an episode is bounded.
        proximity_distance: gripper-to-body distance below which proximity
            is penalised, m.
        proximity_weight: penalty at contact, per step (linear in the
            intrusion into ``proximity_distance``).
        force_threshold: force above which the force penalty starts, N; ``None``
            for the env's constraint threshold ``tau``.
        force_weight: penalty per newton above ``force_threshold``.
    """

    upper_arm_weight: float = 2.0
    entry_gap_cap: float = 0.3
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
    distance (capped); then the dressed distance along the hand and forearm; past the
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
    task = torch.where(entered, progress, -fingertip_gap.clamp(max=config.entry_gap_cap))
    intrusion = (1 - gripper_gap / config.proximity_distance).clamp(0, 1)
    if config.force_threshold is None:
        raise ValueError("RewardConfig.force_threshold is None: resolve it to the env's tau first")
    over = (force - config.force_threshold).clamp(min=0)
    return task - config.proximity_weight * intrusion - config.force_weight * over


class DressingTask:
    """The dressing task: episode rules, metrics, the force constraint and the reward.

    ManiSkill's split: :meth:`evaluate` turns what the simulation measured into the
    metrics (dressed ratio, success, forces, cost, the safety stop),
    :meth:`compute_dense_reward` turns them into the reward, and :meth:`dones`
    applies the episode rule. It keeps the per-env episode statistics (steps taken,
    best dressed ratio) that the metrics need.

    **Episode rule.** Every episode runs ``horizon`` steps (``truncated``), as the
    paper's trials do; ``success`` is a metric, set from the first step at which
    ``dressed_ratio >= success_ratio`` and kept (``max_dressed_ratio`` holds the best
    ratio, ``dressed_ratio`` the current one). Only the hard safety stop,
    ``force > safety_limit``, terminates early (``terminated``; not with
    ``stop_at_limit=False``, where ``safety_stop`` only flags the step), or success with
    ``end_on_success``. A step that is both a success and a safety stop reports both
    ``success`` and ``safety_stop`` true and is ``terminated``: the stop wins, as on a
    real robot, and the evaluation counts the episode as stopped with its ratio at the
    stop.

    **Why there is no incentive to stall.** The dense reward is a level, paid every
    step of a fixed horizon: its value grows with the dressed distance (upper arm
    weighted double), so a policy that dresses further sooner collects more on every
    remaining step, and nothing ends the episode at success (with success terminal and
    no bonus, stopping just short of the success ratio paid more). The safety stop does
    end it: the stop step pays minus the worst reward the remaining steps could have
    paid (the capped pre-entry gap, full proximity and the force penalty up to the
    limit), so a stop is never a cheaper way out of negative rewards.

    Args:
        config: the task's :class:`~fcvp_rl.envs.config.TaskConfig`.
        num_envs: batch size ``B``.
        device: where the statistics live.
    """

    def __init__(self, config, num_envs: int, device: torch.device | str = "cpu") -> None:
        self.config = config
        reward = config.reward
        if reward.force_threshold is None:
            reward = replace(reward, force_threshold=config.tau)
        self.reward_config = reward
        self.steps = torch.zeros(num_envs, dtype=torch.long, device=device)
        self.max_ratio = torch.zeros(num_envs, device=device)

    @property
    def worst_step(self) -> float:
        """The lowest reward one step can pay before the safety stop."""
        r = self.reward_config
        over = max(self.config.safety_limit - r.force_threshold, 0.0)
        return -(r.entry_gap_cap + r.proximity_weight + r.force_weight * over)

    def reset(self, envs: Tensor) -> None:
        """Starts new episodes in the envs of the index tensor ``envs``."""
        self.steps[envs] = 0
        self.max_ratio[envs] = 0.0

    def evaluate(
        self,
        polyline: Tensor,
        ring: Tensor,
        ring_weight: Tensor,
        ring_sign: Tensor,
        ee_force: Tensor,
        arm_force: Tensor,
        advance: bool,
    ) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        """The metrics of the current state and the geometry the reward needs.

        Args:
            polyline: ``(B, 4, 3)`` the arm, fingertip to shoulder.
            ring: ``(B, R, 3)`` the armhole ring's particles (padding repeats the last).
            ring_weight: ``(B, R)`` float, 1 for real ring vertices.
            ring_sign: ``(B,)`` turns the ring's vector area into the sleeve direction.
            ee_force: ``(B, 3)`` the tared wrist force, N.
            arm_force: ``(B,)`` the summed contact force on the body, N.
            advance: count this as a step of the episode (``False`` at reset).

        Returns:
            Metrics ``(B, 1)`` each: ``dressed_ratio``, ``max_dressed_ratio``,
            ``success``, ``safety_stop``, ``arm_force``, ``force``, ``force_violation``,
            ``cost``; and the geometry: ``armhole_center``, ``armhole_normal``
            ``(B, 3)``, ``dressed``, ``fingertip_gap``, ``forearm_length`` ``(B,)``.
        """
        cfg = self.config
        if advance:
            self.steps += 1
        centre, normal, _ = armhole(ring, ring_weight, ring_sign)
        dressed = dressed_distance(polyline, ring, centre, normal)
        _, cum = polyline_lengths(polyline)
        ratio = (dressed / cum[:, -1]).clamp(0, 1)
        self.max_ratio = torch.maximum(self.max_ratio, ratio)
        arm_force = arm_force.unsqueeze(-1)
        force = arm_force if cfg.force_key == "arm_force" else ee_force.norm(dim=-1, keepdim=True)
        violation = (force - cfg.tau).clamp(min=0)
        metrics = {
            "dressed_ratio": ratio.unsqueeze(-1),
            "max_dressed_ratio": self.max_ratio.unsqueeze(-1).clone(),
            "success": (self.max_ratio >= cfg.success_ratio).unsqueeze(-1),
            "safety_stop": force > cfg.safety_limit,
            "arm_force": arm_force,
            "force": force,
            "force_violation": violation,
            "cost": violation if cfg.cost_type == "hinge" else (force > cfg.tau).float(),
        }
        geometry = {
            "armhole_center": centre,
            "armhole_normal": normal,
            "dressed": dressed,
            "fingertip_gap": (polyline[:, 0] - centre).norm(dim=-1),
            "forearm_length": cum[:, 2],  # fingertip -> wrist -> elbow
        }
        return metrics, geometry

    def compute_dense_reward(
        self, metrics: dict[str, Tensor], geometry: dict[str, Tensor], gripper_gap: Tensor
    ) -> Tensor:
        """Reward ``(B, 1)`` of a step (see :func:`dressing_reward` and the class notes).

        Args:
            metrics: from :meth:`evaluate`.
            geometry: from :meth:`evaluate`.
            gripper_gap: ``(B,)`` gripper to body surface distance, m.
        """
        reward = dressing_reward(
            geometry["dressed"],
            geometry["dressed"] > 0,
            geometry["fingertip_gap"],
            geometry["forearm_length"],
            gripper_gap,
            metrics["force"].squeeze(-1),
            self.reward_config,
        )
        remaining = (self.config.horizon - self.steps).clamp(min=0).float()
        stop = metrics["safety_stop"].squeeze(-1) & self.config.stop_at_limit
        return torch.where(stop, reward + remaining * self.worst_step, reward).unsqueeze(-1)

    def dones(self, metrics: dict[str, Tensor]) -> dict[str, Tensor]:
        """``terminated``, ``truncated`` and ``done``, ``(B, 1)`` bool."""
        terminated = metrics["safety_stop"] & self.config.stop_at_limit
        if self.config.end_on_success:
            terminated = terminated | metrics["success"]
        truncated = (self.steps >= self.config.horizon).unsqueeze(-1) & ~terminated
        return {"terminated": terminated, "truncated": truncated, "done": terminated | truncated}


TIP_CLEARANCE = 0.01  # m beyond the hand's radius behind the fingertip


def arm_through_cloth(
    polyline: Tensor, hand_radius: Tensor, pos: Tensor, triangles: Tensor, tri_mask: Tensor
) -> Tensor:
    """How many cloth faces the arm passes through, ``(B, 1)`` float: 0 while the arm is
    inside the sleeve as it should be (particle collision can let a limb poke through).

    Counted from ``TIP_CLEARANCE`` behind the fingertip's rounded end: cloth capping
    the fingertip (pushed along, as it should be) is not cloth the hand poked through.

    Args:
        polyline: ``(B, V, 3)`` arm vertices, fingertip first.
        hand_radius: ``(B,)`` radius of the hand capsule, m.
        pos: ``(B, P, 3)`` cloth particles.
        triangles: ``(B, T, 3)`` long.
        tri_mask: ``(B, T)`` bool, real triangles.
    """
    tip = polyline[:, 1] - polyline[:, 0]
    inner = polyline.clone()
    back = (hand_radius + TIP_CLEARANCE).unsqueeze(-1) * tip / tip.norm(dim=-1, keepdim=True)
    inner[:, 0] = polyline[:, 0] + back
    return polyline_face_crossings(inner, pos, triangles, tri_mask).float().unsqueeze(-1)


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
