"""The evaluation protocol's body splits and episode schedules (see docs/evaluation.md).

Per arm-pose region the 54 procedural bodies split into 45 **training** bodies, 0-35
and 45-53 (policy training, data collection, tuning), and 9 **held-out** bodies 36-44
(reported numbers). The paper collects one trajectory per body mesh and garment, 45 x 5
= 225 per region; bodies 45-53 were added (each body has its own generator, so the
first 45 did not change) to give that many training bodies without touching the
held-out ones. A schedule is a fixed list of :class:`~fcvp_rl.envs.config.Episode`
entries, region-major, then body, then garment: the same list for every method and
seed, so methods are compared episode by episode. Named sizes:

- ``paper``: every body of the split x every garment x every region (held out:
  9 x 5 x 4 = 180 episodes; train: 45 x 5 x 4 = 900).
- ``cpu``: three bodies per region (held out: 36, 40, 44, its first, middle and last;
  train: 0, 18, 35) x every garment x every region (60 episodes).
- ``smoke``: one episode per region, the split's first body (36 or 0), the garment
  cycling with the region (gown, cardigan_1, cardigan_2, cardigan_3): 4 episodes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from fcvp_rl.core.layout import BODIES_PER_REGION, REGIONS
from fcvp_rl.envs.config import ALL_GARMENTS, Episode

HELDOUT_BODIES: tuple[int, ...] = tuple(range(36, 45))
"""Body indices 36-44 of every region: the evaluation bodies no method trains on."""

TRAIN_BODIES: tuple[int, ...] = tuple(
    i for i in range(BODIES_PER_REGION) if i not in HELDOUT_BODIES
)
"""Body indices 0-35 and 45-53 of every region (45): training, data collection, tuning."""

SPLITS: dict[str, tuple[int, ...]] = {"train": TRAIN_BODIES, "heldout": HELDOUT_BODIES}
"""Split name -> its body indices (the same in every region)."""

CPU_BODIES: dict[str, tuple[int, ...]] = {"train": (0, 18, 35), "heldout": (36, 40, 44)}
"""The ``cpu`` size's bodies: first, middle and last of bodies 0-35 (training) and of
the held-out split."""

SIZES: tuple[str, ...] = ("smoke", "cpu", "paper")
"""The named schedule sizes, smallest first."""


def split_bodies(split: str) -> tuple[int, ...]:
    """The body indices of a split.

    Args:
        split: ``"train"`` or ``"heldout"``.

    Returns:
        The split's body indices, ascending.

    Raises:
        ValueError: for another name.

    Examples:
        >>> split_bodies("heldout")
        (36, 37, 38, 39, 40, 41, 42, 43, 44)
    """
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; known: {sorted(SPLITS)}")
    return SPLITS[split]


def schedule(
    split: str,
    size: str,
    regions: Sequence[int] = (0, 1, 2, 3),
    garments: Sequence[str] = ALL_GARMENTS,
    elastic_scales: Sequence[float] = (1.0,),
) -> list[Episode]:
    """The fixed episode schedule of a split and size.

    Args:
        split: ``"heldout"`` (bodies 36-44, for reported numbers) or ``"train"``
            (bodies 0-35 and 45-53, for tuning and data collection).
        size: ``"smoke"``, ``"cpu"`` or ``"paper"`` (see the module docstring).
        regions: arm-pose regions, indices into :data:`~fcvp_rl.envs.bodies.REGIONS`.
        garments: garment names of :data:`~fcvp_rl.envs.config.ALL_GARMENTS`.
        elastic_scales: spring scales; every other entry is repeated for each (the
            elastic-garment study), innermost.

    Returns:
        The episodes, region-major, then body, garment and elastic scale.

    Raises:
        ValueError: for an unknown split, size, region or garment, or a repeated or
            empty list.

    Examples:
        >>> [(e.region, e.body, e.garment) for e in schedule("heldout", "smoke")]
        [(0, 36, 'gown'), (1, 36, 'cardigan_1'), (2, 36, 'cardigan_2'), (3, 36, 'cardigan_3')]
        >>> len(schedule("heldout", "cpu")), len(schedule("heldout", "paper"))
        (60, 180)
    """
    bodies = split_bodies(split)
    regions, garments = tuple(int(r) for r in regions), tuple(garments)
    scales = tuple(float(s) for s in elastic_scales)
    for name, values in (("regions", regions), ("garments", garments), ("scales", scales)):
        if not values or len(set(values)) != len(values):
            raise ValueError(f"{name} must be a non-empty list without repeats, got {values}")
    if any(r not in range(len(REGIONS)) for r in regions):
        raise ValueError(f"regions must lie in 0..{len(REGIONS) - 1}, got {regions}")
    unknown = sorted(set(garments) - set(ALL_GARMENTS))
    if unknown:
        raise ValueError(f"unknown garment(s) {unknown}; known: {list(ALL_GARMENTS)}")
    if size == "smoke":
        return [
            Episode(r, bodies[0], garments[i % len(garments)], s)
            for i, r in enumerate(regions)
            for s in scales
        ]
    if size == "cpu":
        bodies = CPU_BODIES[split]
    elif size != "paper":
        raise ValueError(f"unknown schedule size {size!r}; known: {list(SIZES)}")
    return [Episode(r, b, g, s) for r in regions for b in bodies for g in garments for s in scales]


def cycle_scales(episodes: Sequence[Episode], scales: Sequence[float]) -> list[Episode]:
    """The episodes with one spring scale each, ``scales`` in turn (the elastic-garment
    study: every scale of a family without multiplying the schedule by its size).

    Examples:
        >>> [e.elastic_scale for e in cycle_scales(schedule("heldout", "smoke"), [0.5, 1.5])]
        [0.5, 1.5, 0.5, 1.5]
    """
    scales = [float(s) for s in scales]
    if not scales or min(scales) <= 0:
        raise ValueError(f"elastic scales must be a non-empty list of positive values: {scales}")
    return [dataclasses.replace(e, elastic_scale=scales[i % len(scales)])
            for i, e in enumerate(episodes)]  # fmt: skip


__all__ = [
    "CPU_BODIES",
    "HELDOUT_BODIES",
    "SIZES",
    "SPLITS",
    "TRAIN_BODIES",
    "cycle_scales",
    "schedule",
    "split_bodies",
]
