"""Point cloud networks in pure torch: PointNet++ set abstraction and feature propagation.

:class:`PointNet2Seg` (per-point outputs, or only at query points such as the gripper)
is the vision actor's backbone; :class:`PointNet2Encoder` (one latent per cloud) the
critics' and the force model's. Both take the env's ``pointcloud``, ``point_class`` and
``point_mask`` and an optional precomputed :meth:`~PointNet2Encoder.geometry`.
"""

from fcvp_rl.models.nets.pointnet2 import (
    PRESETS,
    FeaturePropagation,
    GlobalSetAbstraction,
    PointNet2Encoder,
    PointNet2Seg,
    PointNetConfig,
    SALevel,
    SetAbstraction,
    ball_query,
    compact,
    farthest_point_sample,
    gather,
    knn,
)

__all__ = [
    "PRESETS",
    "FeaturePropagation",
    "GlobalSetAbstraction",
    "PointNet2Encoder",
    "PointNet2Seg",
    "PointNetConfig",
    "SALevel",
    "SetAbstraction",
    "ball_query",
    "compact",
    "farthest_point_sample",
    "gather",
    "knn",
]
