"""``fcvp-rl curves``: a head's learning curves over its training seeds.

Each seed's validations (training bodies, the paper protocol; the trainer's
``eval/<metric>`` logs with their 95% intervals, ``eval/<metric>_low`` and ``_high``)
against the sim-B frames and the sim-B episodes begun by then (``train/episodes``), and
the Lagrange multiplier of a SAC-Lagrangian head (``train/lagrange``). Writes
``curves.png`` (one line and band per seed; a row against frames, a row against
episodes) and ``curves.csv`` (the numbers drawn) into ``out``.

Examples::

    fcvp-rl curves runs=[/work/runs/multimodal_safe_rl_s0,/work/runs/multimodal_safe_rl_s1] \\
        out=results/heads_cpu/multimodal_safe_rl
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt

CURVES = (
    ("force_violation", "avg force violation (N)"),
    ("dressed_ratio", "dressed ratio"),
    ("success", "success"),
)
"""The validation metrics drawn, with their axis labels (each with its interval)."""
MULTIPLIER = ("lagrange", "Lagrange multiplier")
"""The SAC-Lagrangian multiplier's training log and label (no interval: one value)."""


def log_folder(run: str | Path, stage: str) -> Path:
    """A stage's scalar logs: a training run's ``<run>/<stage>/logs/scalars``, or a
    published one's ``<run>/logs/<stage>/logs/scalars``.

    Raises:
        FileNotFoundError: neither exists.
    """
    run = Path(run)
    for folder in (run / stage / "logs" / "scalars", run / "logs" / stage / "logs" / "scalars"):
        if folder.is_dir():
            return folder
    raise FileNotFoundError(f"{run} has no {stage} logs ({stage}/logs/scalars or "
                            f"logs/{stage}/logs/scalars)")  # fmt: skip


def _scalars(path: Path) -> dict[int, float]:
    if not path.is_file():
        return {}
    with open(path, newline="") as f:
        return {int(float(step)): float(value) for step, value in csv.reader(f)}


def read_curves(run: str | Path, stage: str = "finetune") -> list[dict[str, Any]]:
    """One row per validation of ``run``'s ``stage``: ``frames``, ``episodes`` (begun by
    then; ``None`` in a log of before they were logged), each metric of :data:`CURVES`
    with ``_low`` and ``_high`` (``None`` where not logged), and ``lagrange`` (the last
    multiplier logged at or before it; ``None`` for an unconstrained head).

    Raises:
        FileNotFoundError: no logs, or no validation in them.
    """
    folder = log_folder(run, stage)
    names = [n for metric, _ in CURVES for n in (metric, f"{metric}_low", f"{metric}_high")]
    evals = {name: _scalars(folder / "eval" / f"{name}.csv") for name in names}
    episodes = _scalars(folder / "train" / "episodes.csv")
    multiplier = _scalars(folder / "train" / f"{MULTIPLIER[0]}.csv")
    steps = sorted(evals[CURVES[0][0]])
    if not steps:
        raise FileNotFoundError(f"{folder} holds no validation ({CURVES[0][0]}.csv)")

    def at_or_before(series: dict[int, float], step: int) -> float | None:
        earlier = [s for s in series if s <= step]
        return series[max(earlier)] if earlier else None

    rows = []
    for step in steps:
        row: dict[str, Any] = {"frames": step, "episodes": at_or_before(episodes, step)}
        row.update({name: series.get(step) for name, series in evals.items()})
        row[MULTIPLIER[0]] = at_or_before(multiplier, step)
        rows.append(row)
    return rows


def write_curves(runs: Sequence[str | Path], out: str | Path, stage: str = "finetune",
                 title: str | None = None) -> dict[str, Path]:  # fmt: skip
    """Writes ``curves.png`` and ``curves.csv`` for ``runs`` (one folder per training
    seed, in order: seed ``k`` is ``runs[k]``) into ``out``; returns their paths.

    Raises:
        ValueError: no runs.
        FileNotFoundError: a run without validations.
    """

    matplotlib.use("Agg")

    if not runs:
        raise ValueError("no runs: pass runs=[<run folder of each training seed>]")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    curves = [read_curves(run, stage) for run in runs]
    constrained = any(r[MULTIPLIER[0]] is not None for c in curves for r in c)
    panels = [*CURVES, MULTIPLIER] if constrained else list(CURVES)
    fig, axes = plt.subplots(2, len(panels), figsize=(4.2 * len(panels), 7), squeeze=False)
    for seed, rows in enumerate(curves):
        for row_axes, x_key in zip(axes, ("frames", "episodes"), strict=True):
            points = [r for r in rows if r[x_key] is not None]
            xs = [r[x_key] for r in points]
            for ax, (metric, label) in zip(row_axes, panels, strict=True):
                ys = [r[metric] for r in points]
                (line,) = ax.plot(xs, ys, marker="o", ms=3, label=f"seed {seed}")
                lows = [r.get(f"{metric}_low") for r in points]
                highs = [r.get(f"{metric}_high") for r in points]
                if lows and None not in lows and None not in highs:
                    ax.fill_between(xs, lows, highs, color=line.get_color(), alpha=0.2)
                ax.set_xlabel(f"sim-B {x_key}")
                ax.set_ylabel(label)
                ax.grid(alpha=0.3)
    axes[0][0].legend()
    fig.suptitle(title or f"{out.name}: validation on training bodies (95% intervals)")
    fig.tight_layout()
    paths = {"png": out / "curves.png", "csv": out / "curves.csv"}
    fig.savefig(paths["png"], dpi=120)
    plt.close(fig)
    columns = ["seed", "run", *curves[0][0]]
    with open(paths["csv"], "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for seed, (run, rows) in enumerate(zip(runs, curves, strict=True)):
            for row in rows:
                writer.writerow({"seed": seed, "run": Path(run).name, **row})
    return paths




__all__ = ["CURVES", "MULTIPLIER", "log_folder", "read_curves", "write_curves"]
