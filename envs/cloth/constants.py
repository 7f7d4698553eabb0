"""Numerical constants that the torch substeps and the C++ substeps share.

They live here once: :mod:`.cpp_backend` hands :data:`CPP_DEFINES` to the C++ compiler
as ``-D`` defines (part of the build's cache key), and ``csrc/substeps.cpp``
refuses to build without them. Float constants reach the C++ as ``float``
literals, the value torch uses when it casts a Python scalar against a float32
tensor.
"""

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

CPP_DEFINES: dict[str, str] = {
    "FCVP_EPS": f"{EPS!r}f",
    "FCVP_AXIS_EPS": f"{AXIS_EPS!r}f",
    "FCVP_PARALLEL_EPS": f"{PARALLEL_EPS!r}f",
    "FCVP_TOUCH_DIST": f"{TOUCH_DIST!r}f",
    "FCVP_SIDE_PASSES": str(SIDE_PASSES),
}
"""What ``csrc/substeps.cpp`` is compiled with."""
