"""Numerical constants of the cloth substeps and colliders."""

from __future__ import annotations

EPS = 1e-9
"""Added to denominators (lengths, squared axis lengths), the clamp of a distance."""
AXIS_EPS = 1e-7
"""A point closer than this to a capsule's axis leaves it along a fixed normal."""
PARALLEL_EPS = 1e-12
"""Below this, two segments or a segment and a triangle's plane count as parallel."""
TOUCH_DIST = 1e-5
"""A grasped particle this close to a collider, moving into it, is in contact at once."""
SIDE_PASSES = 3
"""Passes of the keep-sides rule that undo crossing faces' corners (then a freeze)."""
FACE_CANDIDATES = 64
"""Faces per env the torch keep-sides rule tests; the C++ tests every face that may cross."""
