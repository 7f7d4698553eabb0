"""The TensorDict keys of the dressing env, in three groups, and their specs; the action's
size and the past-actions key.

- **policy**: what a real robot senses; learned actors, critics and force models read
  only these.
- **privileged**: simulator ground truth, for scripted teachers and asymmetric critics
  in sim A, never for a deployed policy.
- **metrics**: what rewards, costs and evaluation use.
"""

from __future__ import annotations

import torch
from torchrl.data import Bounded, Composite, Unbounded

ACTION_DIM = 6
"""The action's size: a world-frame delta of the gripper target in ``[-1, 1]^6``,
translation then axis-angle rotation."""

PAST_ACTIONS_KEY = "past_actions"
"""The last ``M`` executed actions ``(*B, M, 6)``, newest last, zeros before an episode's
first step. Not an env key: a collected dataset's column (``M = 5``) and what
:class:`~fcvp_rl.transforms.FCVPTransform` keeps for a force model that reads them."""

POLICY_KEYS = (
    "pointcloud", "point_class", "point_mask", "ee_force", "force_history",
    "gripper_pos", "gripper_quat",
)  # fmt: skip
PRIVILEGED_KEYS = (
    "arm_polyline", "armhole_center", "armhole_normal", "region", "body", "garment",
    "elastic_scale",
)  # fmt: skip
METRIC_KEYS = (
    "dressed_ratio", "max_dressed_ratio", "success", "safety_stop", "arm_force", "force",
    "force_violation", "cost", "arm_through_cloth", "arm_visible_share",
)  # fmt: skip


def observation_spec(
    num_envs: int, num_points: int, history: int, device: torch.device
) -> Composite:
    """The spec of every key of the three groups, batch ``[num_envs]``.

    Shapes per env: ``pointcloud`` and ``point_class`` ``(Np, 3)``, ``point_mask``
    ``(Np,)``, ``force_history`` ``(N, 3)``, ``arm_polyline`` ``(4, 3)``,
    ``gripper_quat`` ``(4,)``, the other vectors ``(3,)`` and every scalar ``(1,)``;
    ``region``, ``body`` and ``garment`` (an index in
    :data:`~fcvp_rl.envs.config.ALL_GARMENTS`) are long, ``success``,
    ``safety_stop`` and ``point_mask`` bool.
    """
    B, Np = num_envs, num_points

    def vec(*shape, dtype=torch.float32):
        return Unbounded(shape=(B, *shape), dtype=dtype, device=device)

    def unit(*shape):
        return Bounded(0, 1, shape=(B, *shape), dtype=torch.float32, device=device)

    specs = {k: vec(1) for k in (*POLICY_KEYS, *PRIVILEGED_KEYS, *METRIC_KEYS)}
    specs.update(
        pointcloud=vec(Np, 3),
        point_class=unit(Np, 3),
        point_mask=vec(Np, dtype=torch.bool),
        force_history=vec(history, 3),
        arm_polyline=vec(4, 3),
        gripper_quat=vec(4),
        dressed_ratio=unit(1),
        max_dressed_ratio=unit(1),
        success=vec(1, dtype=torch.bool),
        safety_stop=vec(1, dtype=torch.bool),
        **{k: vec(3) for k in ("ee_force", "gripper_pos", "armhole_center", "armhole_normal")},
        **{k: vec(1, dtype=torch.long) for k in ("region", "body", "garment")},
    )
    return Composite(specs, shape=(B,), device=device)
