"""Arm motion during an episode: joint-space trajectories of the shoulder and the elbow.

The person's arm (:mod:`fcvp_rl.envs.bodies`) is posed by three joint angles:
shoulder flexion, shoulder abduction and the elbow angle. A motion family moves them
during the episode from the body's own pose ``q0``; the capsules follow kinematically,
posed each control step, and the cloth solver moves them linearly over the step's
substeps as moving colliders (:class:`~fcvp_rl.envs.cloth.Colliders`). Families
(:data:`MOTION_FAMILIES`):

- ``none``: the arm holds still (the default; the env runs as it always did).
- ``drift``: a slow drift to another pose of the body's region, drawn uniformly from
  its ranges (:data:`~fcvp_rl.envs.bodies.POSE_RANGES`), eased in and out over
  ``drift_duration`` seconds.
- ``lift``: at a step drawn from ``lift_steps``, the person lifts the arm by
  ``lift_deg`` (or, drawn as often, withdraws it by as much), eased over
  ``lift_duration`` seconds.
- ``tremor``: a sinusoidal oscillation of ``tremor_deg`` about ``q0`` at ``tremor_hz``,
  along a direction in joint space drawn per episode.

Every trajectory starts at ``q0`` (the garment settles on the still arm) and the elbow
never overextends (its angle stays ``>= 0``). What one episode draws (the drift's
target, the lift's step and sign, the tremor's direction) follows from its
``motion_seed`` (:class:`~fcvp_rl.envs.config.Episode`), so a schedule fixes it.

**Speed bound.** A joint moves at most :data:`MAX_JOINT_SPEED_DEG` (60 deg/s, a brisk
human arm movement); :meth:`MotionConfig.peak_joint_speed` is each family's worst case
over the episodes it can draw, and a config beyond the bound is a ``ValueError``. The
fingertip, at most :data:`SHOULDER_REACH` from the shoulder and :data:`ELBOW_REACH`
from the elbow, then moves at most ``w_flex * 0.83 + w_abd * 0.83 + w_elbow * 0.49``
m/s (:meth:`MotionConfig.peak_surface_speed`, 2.25 m/s with all three at the bound).
The cloth solver keeps a particle ahead of a limb outside it while the limb moves less
than its radius in a substep: the env requires at most :data:`MAX_SUBSTEP_TRAVEL`
(half the thinnest hand's radius) of surface travel per substep, and raises a
``ValueError`` naming the substeps a config needs (at the bound, 21 at ``dt = 0.1``).

Examples:
    >>> cfg = MotionConfig("tremor", tremor_deg=2.0, tremor_hz=1.5)
    >>> round(max(cfg.peak_joint_speed()), 1)
    18.8
    >>> MotionConfig("tremor", tremor_deg=10.0, tremor_hz=2.5)
    Traceback (most recent call last):
    ...
    ValueError: motion 'tremor' moves a joint at up to 157.1 deg/s; the bound is 60.0 deg/s
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from .bodies import ANTHROPOMETRY, POSE_RANGES
from .cloth import capsule_sdf

MOTION_FAMILIES = ("none", "drift", "lift", "tremor")
"""The arm motion families (:class:`MotionConfig`'s ``family``)."""

JOINTS = ("flexion", "abduction", "elbow")
"""The joint angles a motion moves, in the order of its vectors."""

MAX_JOINT_SPEED_DEG = 60.0
"""The fastest any joint may move, deg/s."""

MAX_TREMOR_HZ = 2.5
"""The fastest tremor: four control steps (10 per second) per period, so the poses the
env sets each step sample the oscillation rather than alias it."""

MAX_SUBSTEP_TRAVEL = 0.5 * ANTHROPOMETRY["hand_radius"][0]
"""Metres the arm's surface may move in one cloth substep: half the thinnest hand's
radius, so the discrete collision pass pushes cloth ahead of a limb out on its own side."""

SHOULDER_REACH = sum(ANTHROPOMETRY[k][1] for k in ("upper_arm_length", "forearm_length",
                                                   "hand_length"))  # fmt: skip
"""The farthest a fingertip lies from its shoulder joint, m."""

ELBOW_REACH = sum(ANTHROPOMETRY[k][1] for k in ("forearm_length", "hand_length"))
"""The farthest a fingertip lies from its elbow, m."""


@dataclass(frozen=True)
class MotionConfig:
    """How the person's arm moves during an episode (see the module notes).

    Args:
        family: one of :data:`MOTION_FAMILIES`.
        drift_duration: seconds the ``drift`` takes to reach its target pose.
        lift_deg: the ``lift``'s change of (flexion, abduction, elbow), degrees; a
            withdrawal is its negative.
        lift_duration: seconds the ``lift`` takes.
        lift_steps: ``(first, last)`` env step at which the ``lift`` may start.
        tremor_deg: amplitude of the ``tremor`` in joint space, degrees.
        tremor_hz: its frequency, at most :data:`MAX_TREMOR_HZ`.

    Raises:
        ValueError: for an unknown family, non-positive durations or frequency, an empty
            step window, or a joint speed over :data:`MAX_JOINT_SPEED_DEG`.
    """

    family: str = "none"
    drift_duration: float = 8.0
    lift_deg: tuple[float, float, float] = (20.0, 0.0, 0.0)
    lift_duration: float = 0.6
    lift_steps: tuple[int, int] = (5, 40)
    tremor_deg: float = 3.0
    tremor_hz: float = 2.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: normalise once (yaml lists as tuples)
        set_(self, "lift_deg", tuple(float(d) for d in self.lift_deg))
        set_(self, "lift_steps", tuple(int(s) for s in self.lift_steps))
        if self.family not in MOTION_FAMILIES:
            raise ValueError(f"motion family must be one of {MOTION_FAMILIES}, got {self.family!r}")
        if len(self.lift_deg) != len(JOINTS):
            raise ValueError(f"lift_deg gives one angle per joint {JOINTS}, got {self.lift_deg}")
        if min(self.drift_duration, self.lift_duration, self.tremor_hz) <= 0:
            raise ValueError("drift_duration, lift_duration and tremor_hz must be positive")
        if self.tremor_hz > MAX_TREMOR_HZ:
            raise ValueError(f"tremor_hz must be <= {MAX_TREMOR_HZ}, got {self.tremor_hz}")
        first, last = self.lift_steps
        if not 0 <= first <= last:
            raise ValueError(f"lift_steps must be (first, last) with 0 <= first <= last, got "
                             f"{self.lift_steps}")  # fmt: skip
        peak = max(self.peak_joint_speed())
        if peak > MAX_JOINT_SPEED_DEG + 1e-9:
            raise ValueError(
                f"motion {self.family!r} moves a joint at up to {peak:.1f} deg/s; "
                f"the bound is {MAX_JOINT_SPEED_DEG} deg/s"
            )

    @property
    def moving(self) -> bool:
        """Whether the arm moves at all (any family but ``none``)."""
        return self.family != "none"

    def peak_joint_speed(self) -> tuple[float, float, float]:
        """The fastest each joint moves, deg/s, over every episode this config draws (an
        eased move of ``d`` in ``T`` seconds peaks at ``pi d / (2 T)``)."""
        if self.family == "drift":  # to another pose of the region: at most its span
            span = [max(r[j][1] - r[j][0] for r in POSE_RANGES) for j in JOINTS]
            return tuple(math.pi * d / (2 * self.drift_duration) for d in span)
        if self.family == "lift":
            return tuple(math.pi * abs(d) / (2 * self.lift_duration) for d in self.lift_deg)
        if self.family == "tremor":  # along a unit direction: no joint beyond the amplitude
            return (2 * math.pi * self.tremor_hz * self.tremor_deg,) * len(JOINTS)
        return (0.0,) * len(JOINTS)

    def peak_surface_speed(self) -> float:
        """An upper bound of the fingertip's speed (the fastest point of the arm), m/s."""
        flex, abd, elbow = (math.radians(w) for w in self.peak_joint_speed())
        return (flex + abd) * SHOULDER_REACH + elbow * ELBOW_REACH

    def check_substeps(self, dt: float, substeps: int) -> None:
        """Raises a ``ValueError`` where the arm's surface can move more than
        :data:`MAX_SUBSTEP_TRAVEL` in one of ``substeps`` cloth substeps of a ``dt`` step."""
        travel = self.peak_surface_speed() * dt / substeps
        if travel > MAX_SUBSTEP_TRAVEL:
            need = math.ceil(self.peak_surface_speed() * dt / MAX_SUBSTEP_TRAVEL)
            raise ValueError(
                f"motion {self.family!r} moves the arm's surface up to "
                f"{self.peak_surface_speed():.2f} m/s, {1e3 * travel:.1f} mm per substep at "
                f"substeps={substeps}; the bound is {1e3 * MAX_SUBSTEP_TRAVEL:.1f} mm: slow "
                f"the motion or use substeps >= {need}"
            )


def plan_motion(config: MotionConfig, region: int, q0: Tensor, seed: int, dt: float) -> Tensor:
    """What one episode's motion draws: ``(5,)`` float64, the joint change ``(3,)``
    (radians; for ``tremor`` the amplitude along its direction), its onset and its
    duration (seconds), as :func:`joint_angles` reads them.

    Args:
        config: the family and its parameters.
        region: the body's arm-pose region (``drift`` draws a target pose in it).
        q0: ``(3,)`` the body's own joint angles, radians.
        seed: the episode's ``motion_seed``.
        dt: seconds per env step (``lift_steps`` are steps).
    """
    gen = torch.Generator().manual_seed(int(seed))
    u = torch.rand(len(JOINTS), generator=gen, dtype=torch.float64)
    zero = torch.zeros(len(JOINTS), dtype=torch.float64)
    if config.family == "drift":
        lo, hi = (torch.tensor([POSE_RANGES[region][j][k] for j in JOINTS]) for k in (0, 1))
        target = torch.deg2rad(lo + (hi - lo) * u).double()
        return torch.cat([target - q0.double(), torch.tensor([0.0, config.drift_duration])])
    if config.family == "lift":
        first, last = config.lift_steps
        step = first + min(int(u[0] * (last - first + 1)), last - first)
        sign = 1.0 if u[1] < 0.5 else -1.0  # a lift, or a withdrawal
        change = sign * torch.deg2rad(torch.tensor(config.lift_deg, dtype=torch.float64))
        return torch.cat([change, torch.tensor([step * dt, config.lift_duration])])
    if config.family == "tremor":
        direction = torch.randn(len(JOINTS), generator=gen, dtype=torch.float64)
        amplitude = math.radians(config.tremor_deg) * direction / direction.norm()
        return torch.cat([amplitude, torch.tensor([0.0, 1.0 / config.tremor_hz])])
    return torch.cat([zero, torch.tensor([0.0, 1.0])])


def joint_angles(family: str, q0: Tensor, plan: Tensor, t: Tensor) -> Tensor:
    """The joint angles ``(B, 3)`` (radians, float64) at time ``t`` ``(B,)`` seconds.

    Args:
        family: the motion family.
        q0: ``(B, 3)`` the bodies' own joint angles.
        plan: ``(B, 5)`` each episode's :func:`plan_motion`.
        t: ``(B,)`` seconds since the episode's reset.
    """
    change, onset, duration = plan[:, :3], plan[:, 3], plan[:, 4]
    if family == "tremor":  # duration: the period
        ease = torch.sin(2 * math.pi * t / duration)
    else:  # eased in and out: zero speed at both ends
        ease = (1 - torch.cos(math.pi * ((t - onset) / duration).clamp(0, 1))) / 2
    q = q0 + ease.unsqueeze(-1) * change
    return torch.cat([q[:, :2], q[:, 2:].clamp(min=0.0)], -1)  # no overextended elbow


def carry_with_capsules(
    points: Tensor, a0: Tensor, b0: Tensor, radius: Tensor, a1: Tensor, b1: Tensor
) -> Tensor:
    """Points on capsules' surfaces moved with the capsules, rigidly: the arm cloud of a
    moving arm.

    Each point goes with the capsule whose surface it lies on (nearest in ``|distance|``),
    turned by the shortest rotation from the old axis direction to the new one about
    the axis start, which moves from ``a0`` to ``a1`` (capsules are round: their twist
    about the axis does not show).

    Args:
        points: ``(B, N, 3)`` on the capsules at ``a0 -> b0``.
        a0, b0: ``(B, C, 3)`` the capsule axes before.
        radius: ``(B, C)``.
        a1, b1: ``(B, C, 3)`` the axes after.

    Returns:
        ``(B, N, 3)``.

    Examples:
        >>> a, b = torch.zeros(1, 1, 3), torch.tensor([[[1.0, 0.0, 0.0]]])
        >>> up = torch.tensor([[[0.0, 0.0, 1.0]]])
        >>> p = torch.tensor([[[1.0, 0.1, 0.0]]])
        >>> carry_with_capsules(p, a, b, torch.full((1, 1), 0.1), a, up)
        tensor([[[0.0000, 0.1000, 1.0000]]])
    """
    dist, _ = capsule_sdf(points.unsqueeze(2), a0.unsqueeze(1), b0.unsqueeze(1),
                          radius.unsqueeze(1))  # fmt: skip
    on = dist.abs().argmin(-1, keepdim=True).expand(*points.shape)  # (B, N, 3)
    start0, start1 = a0.gather(1, on), a1.gather(1, on)
    u0, u1 = (
        (b.gather(1, on) - a) / (b.gather(1, on) - a).norm(dim=-1, keepdim=True).clamp(min=1e-12)
        for a, b in ((start0, b0), (start1, b1))
    )
    rel = points - start0
    axis, cos = torch.linalg.cross(u0, u1), (u0 * u1).sum(-1, keepdim=True)
    # Rodrigues for the rotation taking u0 onto u1: no angle needed
    turned = (cos * rel + torch.linalg.cross(axis, rel)
              + axis * (axis * rel).sum(-1, keepdim=True) / (1 + cos).clamp(min=1e-12))  # fmt: skip
    return start1 + turned
