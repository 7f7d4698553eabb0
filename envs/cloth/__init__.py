"""Batched XPBD cloth: meshes, colliders, the solver and its forces, in torch (any
device) and, for the CPU, the same substeps in C++ (:mod:`.cpp_backend`).

Free of dressing-specific code: garments, bodies and scenes build on it in
:mod:`fcvp_rl.envs`.
"""

from .colliders import (
    Colliders,
    box_sdf,
    box_time_of_impact,
    capsule_sdf,
    capsule_time_of_impact,
    segment_capsule_sdf,
    segment_crosses_triangle,
    segment_triangle_hit,
)
from .mesh import ClothMesh, grid_mesh, tube_mesh
from .model import ClothModel, ClothParams
from .rotations import axis_angle_to_quat, quat_mul, quat_to_matrix, slerp
from .solver import ClothSolver

__all__ = [
    "ClothMesh",
    "ClothModel",
    "ClothParams",
    "ClothSolver",
    "Colliders",
    "axis_angle_to_quat",
    "box_sdf",
    "box_time_of_impact",
    "capsule_sdf",
    "capsule_time_of_impact",
    "grid_mesh",
    "quat_mul",
    "quat_to_matrix",
    "segment_capsule_sdf",
    "segment_crosses_triangle",
    "segment_triangle_hit",
    "slerp",
    "tube_mesh",
]
