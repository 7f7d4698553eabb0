"""The figure's plots: the trade-off (the paper's Fig. 4 left), the per-step force
density and the box plot, each on an Agg canvas (no pyplot, no display)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from fcvp_rl.core.layout import REGIONS
from fcvp_rl.reporting.figure_card import PROTOCOL_COLUMNS


def _figure(width: float, height: float):
    """A figure on the Agg canvas (no pyplot: no display, no global backend state)."""

    return Figure(figsize=(width, height), layout="constrained")



def _errors(entry: Mapping) -> tuple[float, list[list[float]]]:
    """An entry's value and its interval as matplotlib's asymmetric error bars."""
    v, ci = entry["value"], entry["ci"] or [entry["value"]] * 2
    return v, [[v - ci[0]], [ci[1] - v]]



def plot_tradeoff(path: Path, metrics: Mapping[str, Any], title: str) -> None:

    methods, paper = metrics["methods"], metrics.get("paper") or {}
    fig = _figure(12.0, 5.0)
    axes = fig.subplots(1, 2, sharey=True)
    handles = []
    for ax, protocol in zip(axes, PROTOCOL_COLUMNS, strict=True):
        xs = []
        for i, m in enumerate(methods.values()):
            colour, s = f"C{i % 10}", m["summary"]["all"][protocol]
            x, xerr = _errors(s["force_violation"])
            y, yerr = _errors(s["dressed_ratio"])
            xs.append(x)
            ax.errorbar(x, y, xerr=xerr, yerr=yerr, fmt="o", ms=7, color=colour, capsize=3)
            if protocol == "paper":
                handles.append(Line2D([], [], marker="o", color=colour, ls="", label=m["label"]))
        positive = [x for x in xs if x > 0]
        if positive and max(positive) > 20 * min(positive):  # orders of magnitude apart
            ax.set_xscale("symlog", linthresh=min(positive))
        ax.set_xlabel(f"average force violation (N), protocol {protocol}")
        ax.grid(alpha=0.3)
        if protocol == "paper" and any(n in paper for n in methods):
            top = ax.twiny()  # the paper's forces are in other units: their own axis
            for i, name in enumerate(methods):
                theirs = paper.get(name)
                if theirs:
                    top.errorbar(theirs["force_violation"], theirs["dressed_ratio"],
                                 yerr=theirs.get("dressed_ratio_std"), fmt="o", ms=8,
                                 mfc="none", color=f"C{i % 10}", alpha=0.5, capsize=3)  # fmt: skip
            top.set_xlabel("average force violation, paper's Fig. 4 (FleX, other units; hollow)")
    axes[0].set_ylabel("arm dressed ratio")
    handles.append(Line2D([], [], marker="o", color="grey", ls="", label="mean, 95% intervals"))
    if any(n in paper for n in methods):
        handles.append(
            Line2D([], [], marker="o", mfc="none", color="grey", ls="", label="paper's Fig. 4")
        )
    fig.suptitle(title, fontsize=9)
    fig.legend(handles=handles, fontsize=8, loc="outside right center")
    fig.savefig(path, dpi=150)



def plot_density(
    path: Path, labels: list[str], forces: list[np.ndarray], meta: Mapping[str, Any], title: str
) -> None:
    fig = _figure(7.5, 4.5)
    ax = fig.subplots()
    everything = np.concatenate(forces)
    bins = np.histogram_bin_edges(everything, bins=60) if everything.size else 60
    for i, (label, f) in enumerate(zip(labels, forces, strict=True)):
        if f.size:
            ax.hist(
                f, bins=bins, density=True, histtype="step", lw=1.5, color=f"C{i % 10}", label=label
            )
    for key, style, name in (("tau", "--", "tau"), ("safety_limit", ":", "safety limit")):
        if meta.get(key) is not None:
            ax.axvline(meta[key], color="k", ls=style, lw=1, label=f"{name} ({meta[key]} N)")
    ax.set_xlabel("per-step force $f_t$ (N), all executed steps")
    ax.set_ylabel("density")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=150)



def plot_box(path: Path, labels: list[str], records: list[list[dict]], title: str) -> None:
    regions = [np.array([r["region"] for r in recs]) for recs in records]
    values = [np.array([r["avg_force_violation"] for r in recs]) for recs in records]
    present = sorted(set(np.concatenate(regions).tolist()))
    groups = [(REGIONS[g], g) for g in present] + [("all regions", None)]
    M = len(labels)
    width = 0.8 / M
    fig = _figure(min(16.0, max(8.0, 2 + 0.35 * M * len(groups))), 4.8)
    ax = fig.subplots()
    for m, label in enumerate(labels):
        data = [values[m] if g is None else values[m][regions[m] == g] for _, g in groups]
        keep = [j for j, d in enumerate(data) if d.size]
        positions = [j + (m - (M - 1) / 2) * width for j in keep]
        box = ax.boxplot(
            [data[j] for j in keep],
            positions=positions,
            widths=width * 0.85,
            patch_artist=True,
            manage_ticks=False,
            flierprops={"markersize": 3},
            medianprops={"color": "k"},
        )
        for patch in box["boxes"]:
            patch.set(facecolor=f"C{m % 10}", alpha=0.6)
        ax.plot([], [], "s", color=f"C{m % 10}", alpha=0.6, label=label)  # legend entry
    ax.set_xticks(range(len(groups)), [name for name, _ in groups])
    ax.set_yscale("symlog", linthresh=0.1)  # zero to hundreds of N
    ax.set_ylabel("per-episode average force violation (N), protocol paper")
    ax.set_title(title, fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncols=min(M, 4))
    fig.savefig(path, dpi=150)


__all__ = [
    "plot_box",
    "plot_density",
    "plot_tradeoff",
]
