"""Quaternion helpers (``wxyz``, SAPIEN's convention), batched."""

from __future__ import annotations

import torch
from torch import Tensor


def quat_to_matrix(q: Tensor) -> Tensor:
    """Rotation matrices ``(..., 3, 3)`` from unit quaternions ``(..., 4)`` (wxyz)."""
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        -1,
    ).reshape(*q.shape[:-1], 3, 3)


def axis_angle_to_quat(rotvec: Tensor) -> Tensor:
    """Unit quaternions (wxyz) from axis-angle vectors ``(..., 3)`` (radians)."""
    angle = rotvec.norm(dim=-1, keepdim=True)
    half = 0.5 * angle
    # sin(half)/angle -> 1/2 as angle -> 0
    scale = torch.where(angle > 1e-8, torch.sin(half) / angle.clamp(min=1e-8), 0.5 - angle**2 / 48)
    return torch.cat([torch.cos(half), rotvec * scale], -1)


def quat_mul(a: Tensor, b: Tensor) -> Tensor:
    """Hamilton product ``a * b`` of quaternions (wxyz)."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def slerp(q0: Tensor, q1: Tensor, frac: Tensor) -> Tensor:
    """Spherical interpolation between unit quaternions.

    Args:
        q0, q1: ``(B, 4)``.
        frac: ``(S,)`` fractions in [0, 1].

    Returns:
        ``(S, B, 4)`` unit quaternions along the shorter arc.
    """
    dot = (q0 * q1).sum(-1, keepdim=True)
    q1 = torch.where(dot < 0, -q1, q1)
    dot = dot.abs().clamp(max=1.0)
    theta = torch.acos(dot)  # (B, 1)
    t = frac.view(-1, 1, 1)
    sin_t = torch.sin(theta)
    small = sin_t < 1e-6
    w0 = torch.where(small, 1 - t, torch.sin((1 - t) * theta) / sin_t.clamp(min=1e-6))
    w1 = torch.where(small, t, torch.sin(t * theta) / sin_t.clamp(min=1e-6))
    q = w0 * q0 + w1 * q1
    return q / q.norm(dim=-1, keepdim=True)
