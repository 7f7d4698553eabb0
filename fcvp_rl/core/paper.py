"""The paper's own numbers, declared once: its Fig. 4 table (FleX sim B, its own force
units; its sim2sim protocol is the figure's ``paper``). The figure draws them beside
ours (:func:`fcvp_rl.reporting.report.write_figure`) and each method's ``Training`` takes its
sim-B budget from here (:func:`sim_b_trajectories`)."""

from __future__ import annotations

PAPER_SIM2SIM: dict[str, dict[str, float]] = {
    name: dict(zip(("dressed_ratio", "dressed_ratio_std", "force_violation",
                    "sim_b_trajectories"), values, strict=True))
    for name, values in {
        "fcvp": (0.74, 0.29, 2.65, 225),
        "vision_only": (0.77, 0.33, 45.45, 0),
        "force_only": (0.51, 0.28, 36.10, 225),
        "multimodal": (0.58, 0.42, 7.51, 7987),
        "force_residual": (0.77, 0.25, 24.60, 8190),
        "multimodal_safe_rl": (0.52, 0.40, 4.83, 8278),
    }.items()
}  # fmt: skip
"""The paper's Fig. 4 table by method name: dressed ratio (mean, std), average force
violation and the sim-B trajectories per region each method trained on."""


def sim_b_trajectories(method: str) -> int:
    """The sim-B trajectories per region the paper's ``method`` trained on.

    Examples:
        >>> sim_b_trajectories("multimodal_safe_rl")
        8278
    """
    return int(PAPER_SIM2SIM[method]["sim_b_trajectories"])


__all__ = ["PAPER_SIM2SIM", "sim_b_trajectories"]
