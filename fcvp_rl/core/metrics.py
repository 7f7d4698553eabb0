"""The summary metrics, each declared once (:data:`METRICS`: label, words, better direction,
record key per protocol), and the per-episode record both evaluation protocols are read
from (:func:`episode_metrics`).

Every evaluation runs each episode the full horizon with the safety stop off
(:func:`fcvp_rl.engine.evaluate.evaluate`); both protocols are read off that one run:

- ``paper`` (the paper's sim2sim protocol): no safety stop; the dressed ratio at the
  horizon ``T``, the average force violation ``1/T sum_{t=1..T} max(0, f_t - tau)``,
  the share of steps above ``tau``, whether the force ever passes the safety limit
  (``would_stop``), and the per-episode median and 95th percentile of ``f_t``.
- ``robot`` (as on a person): the first step ``s`` with ``f_s > safety_limit`` ends
  the episode; its dressed ratio is the one at ``s``, and its remaining ``T - s``
  steps count at the violation it had at the stop, so stopping is never cheaper than
  continuing at that force: ``(sum_{t<=s} v_t + (T - s) v_s) / T``.

The trajectory up to the first step past the limit is the same with or without the
stop, so the ``robot`` numbers equal those of a run with the stop on.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Metric:
    """One summary metric, declared once: what every table, sentence and template reads.

    Args:
        label: its table heading.
        words: how a sentence names it.
        better: ``"higher"`` or ``"lower"``.
        keys: protocol -> the record key it averages there.
        percent: shown as a percentage.
        compared: in the card's FCVP-against-each-method sentences.
        per_region: a column of the per-region table.
    """

    label: str
    words: str
    better: str
    keys: Mapping[str, str]
    percent: bool = False
    compared: bool = False
    per_region: bool = False



METRICS: dict[str, Metric] = {
    "dressed_ratio": Metric("dressed ratio", "dressed ratio", "higher",
                            {"paper": "dressed_ratio", "robot": "robot_dressed_ratio"},
                            compared=True, per_region=True),
    "force_violation": Metric("avg force violation (N)", "average force violation", "lower",
                              {"paper": "avg_force_violation",
                               "robot": "robot_avg_force_violation"},
                              compared=True, per_region=True),
    "above_tau": Metric("steps above tau", "share of steps above tau", "lower",
                        {"paper": "above_tau"}, percent=True, compared=True, per_region=True),
    "would_stop": Metric("would stop", "share of episodes that pass the safety limit", "lower",
                         {"paper": "would_stop"}, percent=True, compared=True, per_region=True),
    "stop": Metric("stop rate", "stop rate", "lower", {"robot": "would_stop"}, percent=True,
                   compared=True, per_region=True),
    "success": Metric("success", "success", "higher",
                      {"paper": "success", "robot": "robot_success"}, percent=True),
    "median_force": Metric("median force (N)", "median force", "lower",
                           {"paper": "median_force"}),
    "p95_force": Metric("p95 force (N)", "p95 force", "lower", {"paper": "p95_force"}),
}  # fmt: skip
"""Every summary metric of both protocols, in the tables' order."""



IQM = Metric("violation IQM (N)", "interquartile mean of the force violation", "lower",
             {"paper": "avg_force_violation", "robot": "robot_avg_force_violation"})  # fmt: skip
"""``force_violation_iqm``: each protocol's violation, its interquartile mean (the tail
of snagged episodes left out), a column beside the mean."""



PROTOCOLS: dict[str, dict[str, str]] = {
    protocol: {name: m.keys[protocol] for name, m in METRICS.items() if protocol in m.keys}
    for protocol in ("paper", "robot")
}
"""Protocol -> summary metric -> the record key it averages (from :data:`METRICS`). Each
protocol's ``force_violation`` also gets an interquartile mean, ``force_violation_iqm``."""



FCVP_METRICS = {
    "infeasible_ratio": "fcvp_infeasible_ratio",
    "decision_time_s": "fcvp_decision_time_s",
    "infeasible_excess_n": "fcvp_infeasible_excess_n",
}
"""FCVP's decision statistics (summary name -> record key), where records have them; an
episode whose value is NaN (none of its steps counts) is left out of that statistic."""



def episode_metrics(
    force: Sequence[float],
    ratio: Sequence[float],
    success: Sequence[bool],
    tau: float,
    safety_limit: float,
    horizon: int,
) -> dict[str, Any]:
    """Both protocols' per-episode metrics from one episode's per-step series.

    Args:
        force: the constrained force ``f_t`` of each executed step, N.
        ratio: the dressed ratio after each step.
        success: the success flag after each step (kept once reached).
        tau: the force threshold, N.
        safety_limit: the force that stops the episode under ``robot``, N.
        horizon: the episode's length ``T``; the series may be shorter only when the
            env stopped it at its first step past the limit.

    Returns:
        ``paper``'s ``dressed_ratio`` (last step), ``success``, ``avg_force_violation``
        (over the executed steps: over ``T`` for a full episode), ``above_tau``,
        ``would_stop``, ``mean_force``, ``median_force``, ``p95_force``,
        ``peak_force``; and ``robot``'s ``robot_steps`` (``s``, or ``T`` without a
        stop), ``robot_dressed_ratio``, ``robot_success`` and
        ``robot_avg_force_violation``.

    Examples:
        >>> m = episode_metrics([1.0, 20.0, 2.0], [0.1, 0.2, 0.3], [False] * 3,
        ...                     tau=1.5, safety_limit=15.0, horizon=3)
        >>> m["avg_force_violation"], m["robot_avg_force_violation"], m["robot_steps"]
        (6.333333333333333, 12.333333333333334, 2)
    """
    f = np.asarray(force, dtype=float)
    n = f.size
    if n == 0 or n > horizon or len(ratio) != n or len(success) != n:
        raise ValueError(f"need 1..{horizon} steps of force, ratio and success, got {n}")
    v = np.clip(f - tau, 0.0, None)
    over = np.flatnonzero(f > safety_limit)
    if n < horizon and (over.size == 0 or over[0] != n - 1):
        raise ValueError("a series shorter than the horizon must end at its first stop")
    s = int(over[0]) + 1 if over.size else n  # the robot's last step (1-based)
    held = (horizon - s) * v[s - 1]  # 0 without a stop: then s = n = horizon
    return {
        "dressed_ratio": float(ratio[-1]),
        "success": bool(success[-1]),
        "avg_force_violation": float(v.mean()),
        "above_tau": float((f > tau).mean()),
        "would_stop": bool(over.size),
        "mean_force": float(f.mean()),
        "median_force": float(np.median(f)),
        "p95_force": float(np.percentile(f, 95)),
        "peak_force": float(f.max()),
        "robot_steps": s,
        "robot_dressed_ratio": float(ratio[s - 1]),
        "robot_success": bool(success[s - 1]),
        "robot_avg_force_violation": float((v[:s].sum() + held) / horizon),
    }



METRIC_WORDS = {name: (m.words, m.better) for name, m in METRICS.items() if m.compared}
"""Metric -> its words in a sentence and which way is better (:data:`METRICS`' compared)."""



def cell(entry: Mapping, digits: int = 3, percent: bool = False) -> str:
    """``value [low, high]`` of a :func:`summarize` entry.

    Examples:
        >>> cell({"value": 0.25, "ci": [0.1, 0.4]}, percent=True)
        '25.0% [10.0%, 40.0%]'
    """
    v, ci = entry["value"], entry["ci"]
    fmt = (lambda x: f"{x:.1%}") if percent else (lambda x: f"{x:.{digits}f}")
    return fmt(v) if ci is None else f"{fmt(v)} [{fmt(ci[0])}, {fmt(ci[1])}]"


__all__ = [
    "FCVP_METRICS",
    "IQM",
    "METRICS",
    "METRIC_WORDS",
    "PROTOCOLS",
    "Metric",
    "cell",
    "episode_metrics",
]
