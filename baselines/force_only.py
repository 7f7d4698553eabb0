"""Force Only (the paper's Sec. V-A): the force dynamics model alone, no vision policy.

After Erickson et al. (2018), each step samples ``K`` candidate actions inside a forward
task-progression cone and executes the one of lowest predicted force. The force model is
FCVP's (learned in sim B from ``vision_random`` data, 225 trajectories per region); the
cone's axis is the direction along the arm, toward the shoulder, near the gripper, read
off the point cloud by :func:`progression_axis` (the policy view only).

**The axis.** The arm cloud (``point_class`` column 1) is sampled over the whole arm's
surface at reset and does not change during the episode, so a cue read off it holds for
the whole episode (the gripper, which starts at the hand, does not: it moves to the
shoulder). The arm's two ends are its two farthest-apart points (fingertip and shoulder
end in every pose region, the bent arm included); the **shoulder end is the thicker
one**: the upper arm's radius (4.0-5.5 cm) always exceeds the hand's (2.2-3.0 cm), and
the thickness is the spread across the arm of the points near each end (the two smaller
eigenvalues of their Gaussian-weighted covariance). Near the gripper, the principal axis
of the arm points nearest to it, refined on the piece of limb along it, runs along the
limb under the gripper; its sign is the one pointing from the hand end toward the
shoulder end. On the default cloud (128 arm points) the ends were told apart on all 180
bodies x 10 cloud samples (64 arm points: 1 in 1800 swapped; 32: 1.4%). Over the first
6 steps of scripted dressing (15 sim-B bodies per region) the axis was within 3.2, 7.0,
4.2 and 3.5 degrees of the true hand-to-shoulder direction of the limb under the gripper
(forward, bent, abducted, lowered); over 30 steps, within 11, 47, 11 and 15 degrees, the
47 (and 17 of 450 steps over 25) beside the bent elbow, where the direction turns by
65-90 degrees.

**The candidates.** Candidate translations (``action[..., :3]``, in units of the env's
``max_translation``) point uniformly on the spherical cap within ``cone_angle_deg`` of
the axis, with lengths uniform in ``[min_step, 1]``: by default every one is a full step
(``min_step = 1``), because the force model's lowest prediction would otherwise tend to
be the shortest step, and the robot would stall rather than choose a safer direction.
Their rotations (``action[..., 3:]``) are uniform in ``[-rotation_scale,
rotation_scale]^3``, zero by default: the baseline chooses where to move, the garment
keeps the orientation it was grasped with. With ``include_axis`` candidate 0 is the axis
itself, a full step with no rotation, so the policy goes straight along the arm when no
candidate is predicted lower (``argmin`` keeps the first of equals).

**The end.** The cone points along the arm however far the gripper has come, so without
a stop the gripper drives on past the shoulder into the torso: on 8 sim-B training
episodes (2 per region, full physics) every one dressed and then hit the safety stop.
So the progression ends ``stop_short`` (5 cm, about the upper arm's radius: the arm's
shoulder end is the outside of its shoulder cap) before the shoulder end, measured along
the axis: each candidate's translation is shortened so that no step goes past it, and
the gripper holds still there. With it 6 of those 8 episodes ran their 150 steps with no
violation (dressed ratio 0.88-0.96); the two bent-arm ones caught at the elbow (one
stopped, one pushed on at 7 N average violation).
``stop_short = None`` gives the bare cone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor
from torchrl.envs import EnvBase

from fcvp_rl.baselines.fcvp import force_model_cost, force_model_trajectories, load_force_model
from fcvp_rl.baselines.registry import Method, Training, register_method
from fcvp_rl.core.options import method_options
from fcvp_rl.core.paper import sim_b_trajectories
from fcvp_rl.core.rng import LazyGenerator
from fcvp_rl.transforms import ForceModel

ARM_CLASS = 1
"""``point_class`` column of the arm points."""

TUBE_RADIUS = 0.06
"""Radial width of the piece of limb :func:`progression_axis` refines its axis on, m: just
over the thickest limb's radius (the upper arm's, at most 5.5 cm)."""
REFINE_STEPS = 2

DEFAULTS = method_options("force_only")
"""The planner's default options (:class:`ForceOnlyPolicy`, :func:`progression_axis`,
:func:`arm_ends`): ``configs/method/force_only.yaml``'s values (``${seed}`` at 0), read
once at import, so each is written only there."""

GRIPPER_KEY = "gripper_pos"
RECORDED_KEYS = ("force_only_predicted_force", "force_only_predicted_force_std", "force_only_axis")
"""What :class:`ForceOnlyPolicy` writes beside ``action``: the executed candidate's
prediction and std ``(*B, 1)`` and the cone's axis ``(*B, 3)``."""


def _weighted_cov(points: Tensor, weight: Tensor) -> tuple[Tensor, Tensor]:
    """Means ``(B, *S, 3)`` and covariances ``(B, *S, 3, 3)`` of ``points (B, Np, 3)``
    under ``weight (B, *S, Np)``."""
    extra = weight.dim() - 2  # sets of weights per env
    points = points.reshape(points.shape[0], *([1] * extra), *points.shape[1:])
    total = weight.sum(-1, keepdim=True).clamp_min(1e-12)
    mean = (weight.unsqueeze(-1) * points).sum(-2) / total
    centred = points - mean.unsqueeze(-2)
    cov = torch.einsum("...n,...ni,...nj->...ij", weight, centred, centred)
    return mean, cov / total.unsqueeze(-1)


def _principal(points: Tensor, weight: Tensor) -> tuple[Tensor, Tensor]:
    """The weighted centroid ``(B, 3)`` and principal axis ``(B, 3)`` (either sign)."""
    mean, cov = _weighted_cov(points, weight)
    return mean, torch.linalg.eigh(cov).eigenvectors[..., -1]


def _arm_mask(point_class: Tensor, point_mask: Tensor) -> Tensor:
    arm = (point_class[..., ARM_CLASS] > 0) & point_mask
    if not bool(arm.any(-1).all()):
        bad = torch.nonzero(~arm.any(-1)).flatten().tolist()
        raise ValueError(f"cloud(s) {bad} have no arm points (point_class column {ARM_CLASS})")
    return arm


def arm_ends(
    pointcloud: Tensor,
    point_class: Tensor,
    point_mask: Tensor,
    end_radius: float = DEFAULTS["end_radius"],
) -> tuple[Tensor, Tensor]:
    """The hand end and the shoulder end of each arm cloud.

    The ends are the two farthest-apart arm points; the shoulder end is the one where the
    arm is thicker: the larger sum of the two smaller eigenvalues of the covariance of
    the arm points weighted by ``exp(-d^2 / (2 end_radius^2))``, ``d`` their distance
    to that end.

    Args:
        pointcloud: ``(B, Np, 3)`` world-frame points.
        point_class: ``(B, Np, 3)`` one-hot garment / arm / gripper.
        point_mask: ``(B, Np)`` bool, True for real points.
        end_radius: the radius over which the thickness at an end is measured, m.

    Returns:
        ``hand (B, 3)`` and ``shoulder (B, 3)``, each an arm point.

    Raises:
        ValueError: for a cloud without arm points.
    """
    arm = _arm_mask(point_class, point_mask)
    B, Np, _ = pointcloud.shape
    pair = arm.unsqueeze(-1) & arm.unsqueeze(-2)
    far = torch.cdist(pointcloud, pointcloud).masked_fill(~pair, -1.0).flatten(1).argmax(-1)
    rows = torch.arange(B, device=pointcloud.device)
    ends = torch.stack([pointcloud[rows, far // Np], pointcloud[rows, far % Np]], 1)  # (B, 2, 3)
    dist = (pointcloud.unsqueeze(1) - ends.unsqueeze(2)).norm(dim=-1)  # (B, 2, Np)
    weight = torch.exp(-0.5 * (dist / end_radius) ** 2) * arm.unsqueeze(1)
    # across the limb: its axis is the largest spread of a limb piece end_radius long
    thickness = torch.linalg.eigvalsh(_weighted_cov(pointcloud, weight)[1])[..., :2].sum(-1)
    first = (thickness[:, 0] >= thickness[:, 1]).unsqueeze(-1)
    return torch.where(first, ends[:, 1], ends[:, 0]), torch.where(first, ends[:, 0], ends[:, 1])


def progression_axis(
    pointcloud: Tensor,
    point_class: Tensor,
    point_mask: Tensor,
    gripper_pos: Tensor,
    local_radius: float = DEFAULTS["local_radius"],
    local_length: float = DEFAULTS["local_length"],
    end_radius: float = DEFAULTS["end_radius"],
) -> Tensor:
    """The task-progression direction: along the arm near the gripper, toward the shoulder.

    First the principal axis of the arm points nearest the gripper, weighted by
    ``exp(-(d - d_min)^2 / (2 local_radius^2))`` (``d`` their distance to the gripper,
    ``d_min`` the nearest one's: the gripper rides some centimetres off the arm). Then,
    :data:`REFINE_STEPS` times, the principal axis of the piece of limb along that line:
    the arm points weighted by a Gaussian in their distance from the line
    (:data:`TUBE_RADIUS`) and along it from the gripper's foot on it (``local_length``).
    The refinement matters where the gripper sits between two limbs (beside the elbow
    of a bent arm, where the shell alone takes in both). Oriented from the hand end
    toward the shoulder end of :func:`arm_ends`. Batched over envs; policy-group keys only.

    Args:
        pointcloud: ``(B, Np, 3)`` world-frame points.
        point_class: ``(B, Np, 3)`` one-hot garment / arm / gripper.
        point_mask: ``(B, Np)`` bool.
        gripper_pos: ``(B, 3)``.
        local_radius: the width of the shell of arm points nearest the gripper, m.
        local_length: the half-length of the piece of limb the axis is refined on, m.
        end_radius: :func:`arm_ends`'s.

    Returns:
        ``(B, 3)`` unit vectors.

    Raises:
        ValueError: for a cloud without arm points.

    Examples:
        A thick upper arm along x from 0 to 0.3 m, a thin forearm from 0.3 to 0.6 m, the
        gripper above the forearm:

        >>> from fcvp_rl.envs.pointcloud import sample_capsule_surface
        >>> a, b = torch.tensor([[[0.0, 0, 0], [0.3, 0, 0]]]), torch.tensor([[[0.3, 0, 0],
        ...                                                                    [0.6, 0, 0]]])
        >>> arm = sample_capsule_surface(a, b, torch.tensor([[0.05, 0.025]]),
        ...     torch.ones(1, 2, dtype=torch.bool), 128, generator=torch.Generator().manual_seed(0))
        >>> grip = torch.tensor([[0.5, 0.0, 0.1]])
        >>> cloud = torch.cat([arm, grip.unsqueeze(1)], 1)
        >>> cls = torch.eye(3)[torch.tensor([1] * 128 + [2])].unsqueeze(0)
        >>> axis = progression_axis(cloud, cls, torch.ones(1, 129, dtype=torch.bool), grip)
        >>> bool(axis[0, 0] < -0.99)  # along the arm, toward its thick end at x = 0
        True
    """
    return _axis_and_ends(pointcloud, point_class, point_mask, gripper_pos, local_radius,
                          local_length, end_radius)[0]  # fmt: skip


def _axis_and_ends(
    pointcloud: Tensor,
    point_class: Tensor,
    point_mask: Tensor,
    gripper_pos: Tensor,
    local_radius: float,
    local_length: float,
    end_radius: float,
) -> tuple[Tensor, Tensor, Tensor]:
    """:func:`progression_axis` and :func:`arm_ends`' hand and shoulder ends."""
    arm = _arm_mask(point_class, point_mask)
    hand, shoulder = arm_ends(pointcloud, point_class, point_mask, end_radius)
    dist = (pointcloud - gripper_pos.unsqueeze(1)).norm(dim=-1).masked_fill(~arm, math.inf)
    beyond = dist - dist.min(-1, keepdim=True).values
    centre, axis = _principal(pointcloud, torch.exp(-0.5 * (beyond / local_radius) ** 2) * arm)
    for _ in range(REFINE_STEPS):
        foot = centre + ((gripper_pos - centre) * axis).sum(-1, keepdim=True) * axis
        rel = pointcloud - foot.unsqueeze(1)
        along = (rel * axis.unsqueeze(1)).sum(-1)
        across = (rel - along.unsqueeze(-1) * axis.unsqueeze(1)).norm(dim=-1)
        weight = torch.exp(-0.5 * (across / TUBE_RADIUS) ** 2 - 0.5 * (along / local_length) ** 2)
        weight = weight * arm
        new_centre, new_axis = _principal(pointcloud, weight)
        # a gripper far off the arm's end may leave no weight: keep the line found
        kept = weight.sum(-1, keepdim=True) > 1e-6
        centre, axis = torch.where(kept, new_centre, centre), torch.where(kept, new_axis, axis)
    flip = ((axis * (shoulder - hand)).sum(-1, keepdim=True) < 0).to(axis.dtype)
    return axis * (1 - 2 * flip), hand, shoulder


def _orthonormal(axis: Tensor) -> tuple[Tensor, Tensor]:
    """Two unit vectors ``(B, 3)`` completing ``axis`` ``(B, 3)`` to an orthonormal frame."""
    helper = torch.nn.functional.one_hot(axis.abs().argmin(-1), 3).to(axis.dtype)
    e1 = torch.linalg.cross(axis, helper)
    e1 = e1 / e1.norm(dim=-1, keepdim=True)
    return e1, torch.linalg.cross(axis, e1)


class ForceOnlyPolicy(TensorDictModuleBase):
    """Samples actions in the progression cone and writes the one of lowest predicted force.

    Per env, batched over envs and candidates: the cone's axis from
    :func:`progression_axis`; ``num_candidates`` candidates inside the cone (see the
    module docstring), shortened near the shoulder (``stop_short``); the cloud encoded
    once, every candidate's next force predicted in one call; ``action`` the candidate
    of lowest predicted mean (a NaN prediction is never chosen). Also writes
    :data:`RECORDED_KEYS`. The candidates come from the policy's own ``torch.Generator``
    (seeded with ``seed``, made on the data's device; the global RNG is left alone);
    :meth:`choose` returns every candidate.

    Its options' defaults (all but ``max_translation``, the env's) are the
    ``force_only`` method's values in ``configs/method/force_only.yaml``
    (:data:`DEFAULTS`, read at import): the values live there only.

    Args:
        force_model: a :class:`~fcvp_rl.transforms.ForceModel` reading no past actions
            (``config.past_actions == 0``); an ``nn.Module`` is registered as a submodule.
        num_candidates: ``K``.
        cone_angle_deg: the cone's half-angle around the axis, degrees, in ``[0, 90]``.
        min_step: candidate translation lengths are uniform in ``[min_step, 1]`` (units
            of the env's ``max_translation``), ``0 < min_step <= 1``.
        rotation_scale: candidate rotations are uniform in ``[-rotation_scale,
            rotation_scale]^3``, in ``[0, 1]``.
        include_axis: candidate 0 is the axis, a full step without rotation.
        local_radius, local_length, end_radius: :func:`progression_axis`'s.
        stop_short: where the progression ends, m short of the arm's shoulder end along
            the axis: every candidate's translation is shortened so the gripper stops
            there (zero once it is there); ``None``: never shortened.
        max_translation: the env's metres per unit of translation action (for
            ``stop_short``).
        seed: seed of the candidate generator.

    Raises:
        ValueError: for options out of range, or a force model that reads past actions
            (this policy keeps no record of executed actions: FCVPTransform does).

    Examples:
        A stand-in force model predicting ``|a - a*|``, with ``a*`` a full step along
        ``-x``; the arm of :func:`progression_axis`'s example runs along ``-x`` too.

        >>> from types import SimpleNamespace
        >>> from fcvp_rl.envs.pointcloud import sample_capsule_surface
        >>> class Distance:
        ...     in_keys = ["pointcloud", "point_class", "point_mask", "force_history"]
        ...     config = SimpleNamespace(past_actions=0)
        ...     def encode(self, pointcloud, point_class, point_mask, geometry=None):
        ...         return pointcloud.new_zeros(pointcloud.shape[0], 1)
        ...     def predict(self, latent, force_history, actions, past_actions=None):
        ...         target = torch.tensor([-0.9, 0.3, 0.3, 0.0, 0.0, 0.0])
        ...         force = (actions - target).norm(dim=-1)
        ...         return force, torch.zeros_like(force)
        >>> a, b = torch.tensor([[[0.0, 0, 0], [0.3, 0, 0]]]), torch.tensor([[[0.3, 0, 0],
        ...                                                                    [0.6, 0, 0]]])
        >>> arm = sample_capsule_surface(a, b, torch.tensor([[0.05, 0.025]]),
        ...     torch.ones(1, 2, dtype=torch.bool), 128, generator=torch.Generator().manual_seed(0))
        >>> grip = torch.tensor([[0.5, 0.0, 0.1]])
        >>> obs = TensorDict(pointcloud=torch.cat([arm, grip.unsqueeze(1)], 1),
        ...     point_class=torch.eye(3)[torch.tensor([1] * 128 + [2])].unsqueeze(0),
        ...     point_mask=torch.ones(1, 129, dtype=torch.bool), gripper_pos=grip,
        ...     force_history=torch.zeros(1, 5, 3), batch_size=[1])
        >>> policy = ForceOnlyPolicy(Distance(), num_candidates=256, cone_angle_deg=30)
        >>> decision = policy.choose(obs)
        >>> decision["candidates"].shape
        torch.Size([1, 256, 6])
        >>> best = decision["candidate_force"].argmin(-1)
        >>> torch.equal(decision["action"], decision["candidates"][0, best])
        True
        >>> again = ForceOnlyPolicy(Distance(), num_candidates=256, cone_angle_deg=30)
        >>> torch.equal(again(obs)["action"], decision["action"])  # the same seed
        True
    """

    def __init__(
        self,
        force_model: ForceModel,
        num_candidates: int = DEFAULTS["num_candidates"],
        cone_angle_deg: float = DEFAULTS["cone_angle_deg"],
        min_step: float = DEFAULTS["min_step"],
        rotation_scale: float = DEFAULTS["rotation_scale"],
        include_axis: bool = DEFAULTS["include_axis"],
        local_radius: float = DEFAULTS["local_radius"],
        local_length: float = DEFAULTS["local_length"],
        end_radius: float = DEFAULTS["end_radius"],
        stop_short: float | None = DEFAULTS["stop_short"],
        max_translation: float = 0.025,
        seed: int = DEFAULTS["seed"],
    ) -> None:
        if num_candidates < 1:
            raise ValueError(f"num_candidates must be >= 1, got {num_candidates}")
        if not 0.0 <= cone_angle_deg <= 90.0:
            raise ValueError(f"cone_angle_deg must lie in [0, 90], got {cone_angle_deg}")
        if not 0.0 < min_step <= 1.0:
            raise ValueError(f"min_step must lie in (0, 1], got {min_step}")
        if not 0.0 <= rotation_scale <= 1.0:
            raise ValueError(f"rotation_scale must lie in [0, 1], got {rotation_scale}")
        lengths = dict(local_radius=local_radius, local_length=local_length,
                       end_radius=end_radius, max_translation=max_translation)  # fmt: skip
        if min(lengths.values()) <= 0:
            raise ValueError(f"{', '.join(lengths)} must be > 0, got {lengths}")
        keys = list(force_model.in_keys)
        if len(keys) != 4:
            raise ValueError(
                "force_model.in_keys must name the cloud, its classes, its mask and the "
                f"force history, in that order; got {keys}"
            )
        past = int(getattr(getattr(force_model, "config", None), "past_actions", 0) or 0)
        if past:
            raise ValueError(
                f"force_only needs a force model that reads no past actions (it keeps "
                f"none); this one reads {past}: train one with model.past_actions=0"
            )
        super().__init__()
        self.force_model = force_model
        self.model_keys = keys
        self.in_keys = [*dict.fromkeys([*keys, GRIPPER_KEY])]
        self.out_keys = ["action", *RECORDED_KEYS]
        self.num_candidates = int(num_candidates)
        self.cone_angle_deg = float(cone_angle_deg)
        self.min_step = float(min_step)
        self.rotation_scale = float(rotation_scale)
        self.include_axis = bool(include_axis)
        self.local_radius, self.local_length = float(local_radius), float(local_length)
        self.end_radius = float(end_radius)
        self.stop_short = None if stop_short is None else float(stop_short)
        self.max_translation = float(max_translation)
        self.set_seed(seed)

    def set_seed(self, seed: int) -> None:
        """Restarts the candidate generator from ``seed``."""
        self.seed = int(seed)
        self._generator = LazyGenerator(seed)

    def sample(self, axis: Tensor) -> Tensor:
        """``(B, K, 6)`` candidates in the cone around each ``axis`` ``(B, 3)`` (unit)."""
        B, K = axis.shape[0], self.num_candidates
        kw = dict(generator=self._generator.on(axis.device), device=axis.device, dtype=axis.dtype)
        u = torch.rand(B, K, 4, **kw)
        rotation = self.rotation_scale * (2 * torch.rand(B, K, 3, **kw) - 1)
        # uniform on the cap: cos(theta) uniform in [cos(angle), 1], the azimuth uniform
        cos = 1 - u[..., 0] * (1 - math.cos(math.radians(self.cone_angle_deg)))
        sin = (1 - cos * cos).clamp_min(0).sqrt()
        phi = 2 * math.pi * u[..., 1]
        e1, e2 = _orthonormal(axis)
        direction = (
            cos.unsqueeze(-1) * axis.unsqueeze(1)
            + (sin * phi.cos()).unsqueeze(-1) * e1.unsqueeze(1)
            + (sin * phi.sin()).unsqueeze(-1) * e2.unsqueeze(1)
        )
        length = self.min_step + (1 - self.min_step) * u[..., 2]
        candidates = torch.cat([length.unsqueeze(-1) * direction, rotation], -1)
        if self.include_axis:
            candidates[:, 0] = torch.cat([axis, torch.zeros_like(axis)], -1)
        return candidates.clamp(-1.0, 1.0)  # a unit direction times <= 1: inside already

    @torch.no_grad()
    def choose(self, tensordict: TensorDictBase) -> TensorDict:
        """The decision on ``tensordict`` (the model's keys and ``gripper_pos``).

        Args:
            tensordict: batch ``*B``.

        Returns:
            A TensorDict of batch ``*B``: ``action`` ``(6,)``, ``index`` (into the
            candidates), ``axis`` ``(3,)``, ``remaining`` (m from the gripper to the
            shoulder end along the axis), ``predicted_force`` and
            ``predicted_force_std``; and every candidate, ``candidates`` ``(K, 6)``,
            ``candidate_force`` and ``candidate_force_std`` ``(K,)``.

        Raises:
            KeyError: naming the keys the policy needs that ``tensordict`` lacks.
            ValueError: for a cloud without arm points.
        """
        missing = [k for k in self.in_keys if k not in tensordict.keys(True)]
        if missing:
            raise KeyError(f"ForceOnlyPolicy needs {missing}, missing from the TensorDict")
        lead = tensordict.batch_size

        def flat(key) -> Tensor:
            x = tensordict.get(key)
            return x.reshape(-1, *x.shape[len(lead) :])

        *cloud_keys, history_key = self.model_keys
        cloud = [flat(k) for k in cloud_keys]
        gripper = flat(GRIPPER_KEY)
        axis, _, shoulder = _axis_and_ends(
            *cloud, gripper, self.local_radius, self.local_length, self.end_radius
        )
        candidates = self.sample(axis)
        # the progression ends at the shoulder: no step takes the gripper past it
        remaining = ((shoulder - gripper) * axis).sum(-1)
        if self.stop_short is not None:
            cap = ((remaining - self.stop_short) / self.max_translation).clamp(0, 1)
            candidates[..., :3] *= cap.view(-1, 1, 1)
        latent = self.force_model.encode(*cloud)  # once per env, shared by its candidates
        mean, std = self.force_model.predict(latent, flat(history_key), candidates)
        index = mean.nan_to_num(nan=math.inf).argmin(-1)
        rows = torch.arange(candidates.shape[0], device=candidates.device)
        decision = TensorDict(
            action=candidates[rows, index],
            index=index,
            axis=axis,
            remaining=remaining,
            predicted_force=mean[rows, index],
            predicted_force_std=std[rows, index],
            candidates=candidates,
            candidate_force=mean,
            candidate_force_std=std,
            batch_size=[candidates.shape[0]],
            device=tensordict.device,
        )
        return decision.reshape(lead)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        decision = self.choose(tensordict)
        tensordict.set("action", decision["action"])
        tensordict.set(RECORDED_KEYS[0], decision["predicted_force"].unsqueeze(-1))
        tensordict.set(RECORDED_KEYS[1], decision["predicted_force_std"].unsqueeze(-1))
        return tensordict.set(RECORDED_KEYS[2], decision["axis"])

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(num_candidates={self.num_candidates}, "
            f"cone_angle_deg={self.cone_angle_deg}, min_step={self.min_step}, "
            f"rotation_scale={self.rotation_scale}, include_axis={self.include_axis}, "
            f"seed={self.seed})"
        )


def env_max_translation(env: EnvBase) -> float:
    """The env's metres per unit of translation action (``DressingEnv.max_translation``).

    Raises:
        ValueError: for an env without one.
    """
    value = getattr(env, "max_translation", None)  # a TransformedEnv forwards to its base env
    if value is None:
        raise ValueError(f"{type(env).__name__} has no max_translation (m per action unit)")
    return float(value)


@register_method("force_only")
@dataclass
class ForceOnly(Method):
    """FCVP's force dynamics model alone: the lowest predicted force in the progression cone.

    Args:
        force_model_path: the force dynamics model checkpoint (FCVP's).
        num_candidates, cone_angle_deg, min_step, rotation_scale, include_axis,
            local_radius, local_length, end_radius, stop_short, seed:
            :class:`ForceOnlyPolicy`'s
            (``max_translation`` is the env's).
        force_model_loader: ``(path, device) -> force model``; tests inject stand-ins.
    """

    training = Training(
        sims=("sim_b",),
        data=(
            "none of its own: FCVP's force model, learned from one sim-B trajectory per "
            "body and garment from vision_random (p = 0.1), 225 per region"
        ),
        sim_b_trajectories=sim_b_trajectories("force_only"),
        uses=("force_model",),
    )

    # the values live in configs/method/force_only.yaml only (make_method fills them from it)
    force_model_path: str | None
    num_candidates: int
    cone_angle_deg: float
    min_step: float
    rotation_scale: float
    include_axis: bool
    local_radius: float
    local_length: float
    end_radius: float
    stop_short: float | None
    seed: int
    force_model_loader: Callable[[str, torch.device], ForceModel] = field(
        default=load_force_model, repr=False
    )

    def used_sim_b_trajectories(self) -> int | None:
        return force_model_trajectories(self.force_model_path)

    def used_sim_b_frames(self) -> int | None:
        return force_model_trajectories(self.force_model_path, "steps")

    def used_sim_b_cost(self) -> dict[str, float] | None:
        return force_model_cost(self.force_model_path)

    def make_policy(self, env: EnvBase) -> TensorDictModuleBase:
        if self.force_model_path is None:
            raise ValueError("set force_model_path: the force dynamics model checkpoint")
        return ForceOnlyPolicy(
            self.force_model_loader(self.force_model_path, env.device),
            num_candidates=self.num_candidates,
            cone_angle_deg=self.cone_angle_deg,
            min_step=self.min_step,
            rotation_scale=self.rotation_scale,
            include_axis=self.include_axis,
            local_radius=self.local_radius,
            local_length=self.local_length,
            end_radius=self.end_radius,
            stop_short=self.stop_short,
            max_translation=env_max_translation(env),
            seed=self.seed,
        )


__all__ = [
    "RECORDED_KEYS",
    "ForceOnly",
    "ForceOnlyPolicy",
    "arm_ends",
    "env_max_translation",
    "progression_axis",
]
