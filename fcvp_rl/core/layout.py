"""The dressing task's population, as plain data: the arm-pose regions and the bodies
of each. The env's bodies (:mod:`fcvp_rl.envs.bodies`) are drawn for these, and the
reporting modules read them from here, without importing the simulator."""

from __future__ import annotations

REGIONS: tuple[str, ...] = ("forward", "bent", "abducted", "lowered")
"""The arm-pose regions, in order: a body is addressed as ``(region index, body index)``."""

BODIES_PER_REGION = 54
"""Body shapes per region: 0-35 and 45-53 train, 36-44 are held out (:mod:`fcvp_rl.engine.splits`);
each is drawn from its own generator, so adding bodies left the first 45 as they were."""

__all__ = ["BODIES_PER_REGION", "REGIONS"]
