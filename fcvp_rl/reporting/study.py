"""The paper's studies as figure presets: ``fcvp-rl figure +study=<name>``.

A study is a config of the ``study`` group (``configs/study/<name>.yaml``, merged into
``configs/figure.yaml``): what it evaluates (``methods`` and ``variants``, rows of the
figure, on the figure's protocol: both protocols, intervals, seeds), and under
``study:`` what it plots: ``curves``, each an option that the rows vary (``x``, one
value per row of ``rows``, or ``sim_b_trajectories``: each row's own sim-B training
trajectories per region, read off ``metrics.json``), and ``metrics``, summary entries of
``metrics.json`` (``paper.force_violation``, ``fcvp.infeasible_ratio``, ...) drawn
against it. :func:`write_study` writes ``study.md`` (every curve's points with their 95%
intervals) and ``study.png`` (one panel per curve and metric; with ``overlay: true``
one panel per metric, every curve on it: methods on one axis) from the figure's
``metrics.json``, beside the figure's own files.

Examples:
    >>> metrics = {"methods": {"a": {"summary": {"all": {"paper": {
    ...     "dressed_ratio": {"value": 0.8, "ci": [0.7, 0.9]}}}}}}}
    >>> study = {"name": "toy", "curves": {"K": {"x": [16], "rows": ["a"]}},
    ...          "metrics": ["paper.dressed_ratio"]}
    >>> print(study_markdown(metrics, study).splitlines()[-1])
    | K | 16 | a | 0.8000 [0.7000, 0.9000] |
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt

from fcvp_rl.core.layout import REGIONS
from fcvp_rl.core.metrics import cell

TRAJECTORIES = "sim_b_trajectories"  # a curve's x: each row's sim-B trajectories per region


def point(metrics: Mapping[str, Any], row: str, metric: str) -> Mapping[str, Any]:
    """The ``{"value", "ci"}`` summary of ``metric`` (``<group>.<name>``) for ``row``,
    across regions.

    Raises:
        ValueError: a row or metric that ``metrics`` does not have.
    """
    if row not in metrics["methods"]:
        raise ValueError(f"study row {row!r} is no row of the figure: {sorted(metrics['methods'])}")
    group, _, name = metric.partition(".")
    summary = metrics["methods"][row]["summary"]["all"]
    if name not in summary.get(group, {}):
        raise ValueError(f"row {row!r} has no {metric!r} (groups: {sorted(summary)})")
    return summary[group][name]


def xs(metrics: Mapping[str, Any], spec: Mapping[str, Any]) -> list:
    """A curve's x values: its own, or (``x: sim_b_trajectories``) each row's sim-B
    training trajectories per region as the figure recorded them.

    Raises:
        ValueError: a row whose trajectories the figure does not know.
    """
    if spec["x"] != TRAJECTORIES:
        return list(spec["x"])
    out = []
    for row in spec["rows"]:
        total = metrics["methods"][row].get(TRAJECTORIES)
        if total is None:
            raise ValueError(f"study row {row!r}: the figure recorded no sim-B trajectories")
        out.append(total / len(REGIONS))
    return out


def check_study(study: Mapping[str, Any], rows: list[str]) -> None:
    """Raises ``ValueError`` for a curve whose ``x`` and ``rows`` differ in length or that
    names a row the figure does not run (before any work)."""
    for curve, spec in study["curves"].items():
        if spec["x"] != TRAJECTORIES and len(spec["x"]) != len(spec["rows"]):
            raise ValueError(f"study curve {curve!r}: {len(spec['x'])} x values for"
                             f" {len(spec['rows'])} rows")  # fmt: skip
        missing = sorted(set(spec["rows"]) - set(rows))
        if missing:
            raise ValueError(f"study curve {curve!r} names rows {missing} the figure lacks")


def study_markdown(metrics: Mapping[str, Any], study: Mapping[str, Any]) -> str:
    """Every curve's points: ``| curve | x | row | metric [95% interval] ... |``."""
    names = list(study["metrics"])
    lines = [f"# Study `{study['name']}`", "",
             "Mean [95% bootstrap interval] across regions, per row of the figure.", "",
             f"| curve | x | row | {' | '.join(names)} |",
             "|---|---|---|" + "---|" * len(names)]  # fmt: skip
    for curve, spec in study["curves"].items():
        for x, row in zip(xs(metrics, spec), spec["rows"], strict=True):
            cells = [cell(point(metrics, row, metric), digits=4) for metric in names]
            lines.append(f"| {curve} | {x} | {row} | {' | '.join(cells)} |")
    return "\n".join(lines)


_MARKERS = ("o", "s", "^", "D")
_LINES = ("-", "--", ":", "-.")


def curve_style(k: int) -> dict[str, Any]:
    """The ``k``-th curve's colour, marker and line: past the ten colours of the default
    cycle a curve takes the next marker and line, so no two curves of a panel look alike."""
    turn = k // 10 % len(_MARKERS)
    return {"color": f"C{k % 10}", "marker": _MARKERS[turn], "linestyle": _LINES[turn]}


def plot_study(metrics: Mapping[str, Any], study: Mapping[str, Any], path: Path) -> None:
    """One panel per curve (rows of panels) and metric (columns), with interval bars;
    with ``study["overlay"]``, one row of panels, every curve on each (a legend)."""

    matplotlib.use("Agg")

    curves, names = list(study["curves"].items()), list(study["metrics"])
    panels = [curves] if study.get("overlay") else [[c] for c in curves]
    fig, axes = plt.subplots(len(panels), len(names), squeeze=False,
                             figsize=(3.2 * len(names), 2.8 * len(panels)))  # fmt: skip
    for i, group in enumerate(panels):
        for j, metric in enumerate(names):
            ax, every_x, every_y = axes[i][j], [], []
            for k, (curve, spec) in enumerate(group):
                x = xs(metrics, spec)
                points = [point(metrics, row, metric) for row in spec["rows"]]
                values = [p["value"] for p in points]
                low = [v - p["ci"][0] for v, p in zip(values, points, strict=True)]
                high = [p["ci"][1] - v for v, p in zip(values, points, strict=True)]
                ax.errorbar(x, values, yerr=[low, high], capsize=3, label=curve, **curve_style(k))
                every_x += x
                every_y += [p["ci"][0] for p in points] + values
            numeric = all(isinstance(x, int | float) for x in every_x)  # else categories
            if numeric and min(every_x) > 0 and max(every_x) / min(every_x) >= 16:
                ax.set_xscale("log", base=2)
            if min(every_y) > 0 and max(every_y) / min(every_y) >= 100:  # FCVP's 0.5 N by 100 N
                ax.set_yscale("log")
            in_data = all(spec["x"] == TRAJECTORIES for _, spec in group)
            ax.set_xlabel("sim-B trajectories per region" if in_data else group[0][0])
            ax.set_ylabel(metric)
    fig.suptitle(f"study {study['name']}")
    bottom = 0.0  # the share of the figure's height under the panels
    if study.get("overlay") and len(curves) > 1:  # one legend under the panels, off the data
        handles, labels = axes[0][0].get_legend_handles_labels()
        columns = 4
        legend_height = 0.3 * -(-len(labels) // columns)  # inches: 0.3 per legend row
        fig.set_figheight(fig.get_figheight() + legend_height)
        fig.legend(handles, labels, loc="lower center", ncol=columns, fontsize="small")
        bottom = legend_height / fig.get_figheight()
    fig.tight_layout(rect=(0, bottom, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_study(folder: str | Path, study: Mapping[str, Any]) -> dict[str, Path]:
    """``study.md`` and ``study.png`` from the figure's ``metrics.json`` in ``folder``."""
    folder = Path(folder)
    metrics = json.loads((folder / "metrics.json").read_text())
    paths = {"study": folder / "study.md", "study_plot": folder / "study.png"}
    paths["study"].write_text(study_markdown(metrics, study) + "\n")
    plot_study(metrics, study, paths["study_plot"])
    return paths


__all__ = ["check_study", "plot_study", "point", "study_markdown", "write_study", "xs"]
