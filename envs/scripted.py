"""A scripted, privileged dressing controller: the sanity baseline and demonstrator.

It reads the true arm polyline and armhole pose (privileged keys of the env's
observation, not the point cloud) and drives the armhole centre along the arm,
fingertip to shoulder, turning the armhole to face along the current limb.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase

from .task import polyline_lengths


def _point_at(polyline: torch.Tensor, cum: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """Points ``(B, 3)`` at arclength ``s`` ``(B,)`` along each polyline ``(B, V, 3)``."""
    seg = (torch.searchsorted(cum, s.unsqueeze(-1), right=True) - 1).clamp(0, cum.shape[1] - 2)
    seg = seg.squeeze(-1)
    b = torch.arange(polyline.shape[0], device=polyline.device)
    start, end = polyline[b, seg], polyline[b, seg + 1]
    length = (cum[b, seg + 1] - cum[b, seg]).clamp(min=1e-9)
    frac = ((s - cum[b, seg]) / length).clamp(0, 1)
    return start + frac.unsqueeze(-1) * (end - start)


def _project(polyline: torch.Tensor, cum: torch.Tensor, p: torch.Tensor) -> tuple:
    """Arclength ``(B,)`` of the closest polyline point to ``p`` and that segment's index."""
    a, b = polyline[:, :-1], polyline[:, 1:]
    ab = b - a
    t = (((p.unsqueeze(1) - a) * ab).sum(-1) / (ab * ab).sum(-1).clamp(min=1e-9)).clamp(0, 1)
    dist = (a + t.unsqueeze(-1) * ab - p.unsqueeze(1)).norm(dim=-1)
    seg = dist.argmin(-1)
    rows = torch.arange(p.shape[0], device=p.device)
    return cum[rows, seg] + t[rows, seg] * ab[rows, seg].norm(dim=-1), seg


class ScriptedController:
    """Moves the armhole along the arm polyline to the shoulder.

    Args:
        max_translation: the env's metres per unit of translation action.
        max_rotation_deg: the env's degrees per unit of rotation action.
        lookahead: how far ahead along the arm the armhole is aimed, m.
        speed: fraction of the maximum step to use (1: 2.5 cm per step).
        stop_short: where to stop before the shoulder, m.

    Examples:
        >>> from fcvp_rl.envs import DressingEnv, ScriptedController
        >>> env = DressingEnv(num_envs=1, garments=("gown",), settle_steps=2)
        >>> td = env.rollout(5, ScriptedController.for_env(env))
        >>> td["action"].shape
        torch.Size([1, 5, 6])
    """

    def __init__(
        self,
        max_translation: float = 0.025,
        max_rotation_deg: float = 5.0,
        lookahead: float = 0.06,
        speed: float = 1.0,
        stop_short: float = 0.0,
    ) -> None:
        self.max_translation = max_translation
        self.max_rotation = math.radians(max_rotation_deg)
        self.lookahead, self.speed, self.stop_short = lookahead, speed, stop_short

    @classmethod
    def for_env(cls, env, **kwargs) -> ScriptedController:
        """A controller scaled to ``env``'s action limits."""
        base = getattr(env, "base_env", env)
        return cls(base.max_translation, math.degrees(base.max_rotation), **kwargs)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        poly = td["arm_polyline"]
        centre, normal = td["armhole_center"], td["armhole_normal"]
        _, cum = polyline_lengths(poly)
        s, _ = _project(poly, cum, centre)
        goal_s = (s + self.lookahead).clamp(max=cum[:, -1] - self.stop_short)
        goal = _point_at(poly, cum, goal_s)
        move = goal - centre
        step = self.speed * self.max_translation
        norm = move.norm(dim=-1, keepdim=True)
        move = move * (step / norm.clamp(min=step))  # at most one full step
        # face the armhole along the limb it is on (its normal points distally)
        rows = torch.arange(poly.shape[0], device=poly.device)
        _, goal_seg = _project(poly, cum, goal)
        distal = poly[rows, goal_seg] - poly[rows, goal_seg + 1]
        distal = distal / distal.norm(dim=-1, keepdim=True).clamp(min=1e-9)
        axis = torch.linalg.cross(normal, distal)
        angle = torch.atan2(axis.norm(dim=-1), (normal * distal).sum(-1))
        rotvec = axis / axis.norm(dim=-1, keepdim=True).clamp(min=1e-9) * angle.unsqueeze(-1)
        action = torch.cat([move / self.max_translation, rotvec / self.max_rotation], -1)
        td["action"] = action.clamp(-1, 1)
        return td
