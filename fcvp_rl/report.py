"""The sim2sim comparison's artefacts from evaluation outputs (DESIGN.md, section 7).

:func:`write_figure` takes each method's :func:`fcvp_rl.evaluate.evaluate` output (a
:class:`MethodResult`) and writes one folder: the comparison table (``table.md``, the
paper's Fig. 4 right), the trade-off scatter (``tradeoff.png``, Fig. 4 left), the
per-step force density (``force_density.png``) and box plot (``force_box.png``), and
the data they are drawn from (``episodes.csv``, ``forces.csv``, ``metrics.json``).
:func:`load_figure` reads that data back and :func:`replot` redraws everything from
it, without evaluating again. :func:`comparison_rows` is the table as plain data.

Every number is :func:`~fcvp_rl.evaluate.summarize`'s across-region one: the mean of
the region means, ± the (population) std over all episodes; error bars are that std.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fcvp_rl.envs.bodies import REGIONS
from fcvp_rl.evaluate import (
    FORCE_COLUMNS,
    summarize,
    table_markdown,
    write_episodes_csv,
    write_forces_csv,
)

FILES = {
    "table": "table.md",
    "tradeoff": "tradeoff.png",
    "force_density": "force_density.png",
    "force_box": "force_box.png",
    "episodes": "episodes.csv",
    "forces": "forces.csv",
    "metrics": "metrics.json",
}
"""File kind -> its name in the output folder (the keys :func:`write_figure` returns)."""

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
"""The paper's Fig. 4 table (FleX sim B, its own force units), by method name: the
``paper`` argument of :func:`write_figure`. A name no result has is left out."""


@dataclass
class MethodResult:
    """One method's evaluation, as :func:`fcvp_rl.evaluate.evaluate` returned it.

    Attributes:
        records: one dict per episode.
        forces: per-step series of each record (:data:`~fcvp_rl.evaluate.FORCE_COLUMNS`),
            in the same order.
        sim_b_trajectories: sim-B trajectories (all regions) the method used to train
            (0 for one trained in sim A only; ``None``: unknown).
        label: the name shown in the table and the plots (default: the method's name).
    """

    records: list[dict]
    forces: list[dict[str, list[float]]]
    sim_b_trajectories: int | None
    label: str | None = None


def _checked(results: Mapping[str, MethodResult]) -> dict[str, str]:
    """Method name -> its display label, after checking every result."""
    if not results:
        raise ValueError("no methods to compare")
    labels = {name: r.label or name for name, r in results.items()}
    if len(set(labels.values())) != len(labels):
        raise ValueError(f"two methods share a label: {labels}")
    for name, r in results.items():
        if not r.records:
            raise ValueError(f"{name}: no records")
        if len(r.records) != len(r.forces):
            raise ValueError(f"{name}: {len(r.records)} records but {len(r.forces)} force series")
    return labels


def comparison_rows(
    results: Mapping[str, MethodResult],
    paper: Mapping[str, Mapping[str, float]] | None = None,
) -> list[dict]:
    """The comparison table's numbers, one row per method, in ``results``' order.

    Args:
        results: method name -> its evaluation.
        paper: method name -> the paper's ``dressed_ratio``, ``force_violation`` (and
            optionally ``dressed_ratio_std``), e.g. :data:`PAPER_SIM2SIM`.

    Returns:
        Dicts with ``method``, ``label``, ``episodes``, ``dressed_ratio_mean`` / ``_std``,
        ``force_violation_mean`` / ``_std`` (N), ``stop_rate``, ``success_rate``,
        ``sim_b_trajectories``, ``infeasible_ratio`` and ``decision_time_s`` (FCVP's;
        ``None`` for a method whose records lack them) and, with ``paper``,
        ``paper_dressed_ratio``, ``paper_dressed_ratio_std``, ``paper_force_violation``
        (``None`` where the paper has none).

    Raises:
        ValueError: for no results, a method without records, records and force series
            of different lengths, or two methods with one label.

    Examples:
        >>> recs = [dict(region=g, dressed_ratio=r, avg_force_violation=0.5, success=True,
        ...              stopped=False) for g, r in ((0, 0.9), (1, 0.5), (1, 0.7))]
        >>> row, = comparison_rows({"fcvp": MethodResult(recs, [{}] * 3, 225)})
        >>> round(row["dressed_ratio_mean"], 3), row["infeasible_ratio"]
        (0.75, None)
    """
    labels = _checked(results)
    rows = []
    for name, r in results.items():
        s = summarize(r.records)["all"]
        row = {
            "method": name,
            "label": labels[name],
            "episodes": s["episodes"],
            **{k: s[k] for k in ("dressed_ratio_mean", "dressed_ratio_std")},
            **{k: s[k] for k in ("force_violation_mean", "force_violation_std")},
            "stop_rate": s["stop_rate"],
            "success_rate": s["success_rate"],
            "sim_b_trajectories": r.sim_b_trajectories,
            "infeasible_ratio": s.get("fcvp_infeasible_ratio"),
            "decision_time_s": s.get("fcvp_decision_time_s"),
        }
        if paper is not None:
            theirs = paper.get(name, {})
            for key in ("dressed_ratio", "dressed_ratio_std", "force_violation",
                        "sim_b_trajectories"):  # fmt: skip
                row[f"paper_{key}"] = theirs.get(key)
        rows.append(row)
    return rows


def _title(meta: Mapping[str, Any], rows: list[dict]) -> str:
    """``split``, physics, tau and the episodes per method, for the table and plots."""
    where = ", ".join(str(x) for x in (meta.get("physics"), f"`{meta['split']}` split") if x)
    counts = sorted({row["episodes"] for row in rows})
    episodes = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    tau = f"tau = {meta['tau']} N, " if meta.get("tau") is not None else ""
    return f"Methods compared in {where} ({tau}{episodes} episodes per method)"


def _trajectories(total: int | None) -> str:
    """All regions' count and its per-region share (the paper counts per region)."""
    if total is None:
        return "?"
    return f"{total} ({total / len(REGIONS):.0f})" if total else "0"


def _table(rows: list[dict], meta: Mapping[str, Any], per_region: str) -> str:
    def pm(mean: float, std: float | None, digits: int = 3) -> str:
        return f"{mean:.{digits}f}" + ("" if std is None else f" ± {std:.{digits}f}")

    paper = "paper_dressed_ratio" in rows[0]
    head = [
        "method",
        "dressed ratio",
        "avg force violation (N)",
        "safety stop",
        "success",
        "sim-B trajectories (per region)",
        "infeasible steps",
    ]
    if paper:
        head += ["paper: dressed ratio", "paper: avg force violation",
                 "paper: sim-B trajectories per region"]  # fmt: skip
    lines = [
        f"### {_title(meta, rows)}",
        "",
        "Mean ± std over episodes (population std); across regions every mean and rate is "
        "the mean of the region values. Safety stop and success: share of episodes. "
        "Infeasible steps: FCVP's share of filtered steps with no candidate under tau.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    if paper:
        lines[2] += (
            " Paper columns: its Fig. 4 table (FleX sim B): its forces are in other units, "
            "on another simulator."
        )
    for row in rows:
        infeasible = row["infeasible_ratio"]
        cells = [
            row["label"],
            pm(row["dressed_ratio_mean"], row["dressed_ratio_std"]),
            pm(row["force_violation_mean"], row["force_violation_std"]),
            f"{row['stop_rate']:.1%}",
            f"{row['success_rate']:.1%}",
            _trajectories(row["sim_b_trajectories"]),
            "-" if infeasible is None else f"{infeasible:.1%}",
        ]
        if paper:
            ratio, violation = row["paper_dressed_ratio"], row["paper_force_violation"]
            cells.append("-" if ratio is None else pm(ratio, row["paper_dressed_ratio_std"], 2))
            cells.append("-" if violation is None else f"{violation:.2f}")
            theirs = row["paper_sim_b_trajectories"]
            cells.append("-" if theirs is None else str(theirs))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\n" + per_region


# ---------------------------------------------------------------------------- plots


def _figure(width: float, height: float):
    """A figure on the Agg canvas (no pyplot: no display, no global backend state)."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def _plot_tradeoff(path: Path, rows: list[dict], title: str) -> None:
    from matplotlib.lines import Line2D

    fig = _figure(7.0, 5.0)
    ax = fig.subplots()
    paper = any(row.get("paper_force_violation") is not None for row in rows)
    top = ax.twiny() if paper else None  # the paper's forces are in other units: own axis
    for i, row in enumerate(rows):
        colour = f"C{i % 10}"
        style = {"fmt": "o", "color": colour, "capsize": 3}
        x, y = row["force_violation_mean"], row["dressed_ratio_mean"]
        xerr, yerr = row["force_violation_std"], row["dressed_ratio_std"]
        ax.errorbar(x, y, xerr=xerr, yerr=yerr, ms=7, ecolor=(colour, 0.45), **style)
        ax.annotate(row["label"], (x, y), xytext=(5, 5), textcoords="offset points",
                    color=colour, fontsize=8)  # fmt: skip
        if top is not None and row.get("paper_force_violation") is not None:
            x, y = row["paper_force_violation"], row["paper_dressed_ratio"]
            yerr = row.get("paper_dressed_ratio_std")
            top.errorbar(x, y, yerr=yerr, ms=8, mfc="none", ecolor=(colour, 0.3), **style)
    ax.set_xlabel("average force violation (N), this run")
    ax.set_ylabel("arm dressed ratio")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    point = {"marker": "o", "color": "grey", "ls": ""}
    handles = [Line2D([], [], **point, label="this run: mean ± std over episodes")]
    if top is not None:
        top.set_xlabel("average force violation, paper (FleX sim B, other units)")
        handles.append(Line2D([], [], **point, mfc="none", label="paper's Fig. 4 (top axis)"))
    ax.legend(handles=handles, fontsize=8, loc="lower right")
    fig.savefig(path, dpi=150)


def _plot_density(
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


def _plot_box(path: Path, labels: list[str], records: list[list[dict]], title: str) -> None:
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
    ax.set_ylabel("per-episode average force violation (N)")
    ax.set_title(title, fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncols=min(M, 4))
    fig.savefig(path, dpi=150)


# ---------------------------------------------------------------------------- files


def write_figure(
    out_dir: str | Path,
    results: Mapping[str, MethodResult],
    meta: Mapping[str, Any],
    paper: Mapping[str, Mapping[str, float]] | None = None,
) -> dict[str, Path]:
    """Writes the comparison's files (:data:`FILES`) into ``out_dir``.

    - ``table.md``: :func:`comparison_rows` as a table (with the paper's two numbers
      when ``paper`` is given), then the per-region table
      (:func:`~fcvp_rl.evaluate.table_markdown`);
    - ``tradeoff.png``: dressed ratio against average force violation, one point per
      method with ± std error bars over episodes; the paper's points hollow, on a top
      x axis of their own (other simulator, other force units);
    - ``force_density.png``: density of the per-step force ``f_t`` over all executed
      steps, per method, with tau and the safety limit as vertical lines;
    - ``force_box.png``: per-episode average force violation, per region and over all
      regions, one box per method;
    - ``episodes.csv`` / ``forces.csv``: every method's records and per-step forces,
      ``policy`` (the method's name) first, as :func:`~fcvp_rl.evaluate.write_results`;
    - ``metrics.json``: ``{"meta", "methods": {name: {"label", "summary",
      "sim_b_trajectories"}}, "paper"}``.

    Args:
        out_dir: the folder (created if missing).
        results: method name -> its evaluation, in display order (colours follow it).
        meta: what ran: ``split`` (required), ``physics``, ``tau`` and ``safety_limit``
            (N) are named in the titles and drawn; stored as is (JSON; others by ``str``).
        paper: method name -> the paper's numbers (see :func:`comparison_rows`).

    Returns:
        File kind -> path.

    Raises:
        ValueError: as :func:`comparison_rows`.
    """
    rows = comparison_rows(results, paper)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {kind: out / name for kind, name in FILES.items()}
    labels = [row["label"] for row in rows]
    title = _title(meta, rows).replace("`", "")  # markdown's quotes, not the plots'

    records, forces = [], []
    for name, r in results.items():
        records += [
            {"policy": name, **{k: v for k, v in rec.items() if k != "policy"}} for rec in r.records
        ]
        forces += r.forces
    write_episodes_csv(paths["episodes"], records)
    write_forces_csv(paths["forces"], records, forces)
    methods = {
        name: {
            "label": label,
            "summary": summarize(r.records),
            "sim_b_trajectories": r.sim_b_trajectories,
        }
        for (name, r), label in zip(results.items(), labels, strict=True)
    }
    metrics = {"meta": dict(meta), "methods": methods, "paper": paper}
    paths["metrics"].write_text(json.dumps(metrics, indent=2, default=str) + "\n")
    per_region = table_markdown(
        {m["label"]: m["summary"] for m in methods.values()}, meta["split"], meta.get("physics", "")
    )
    paths["table"].write_text(_table(rows, meta, per_region))  # its own title, with quotes

    _plot_tradeoff(paths["tradeoff"], rows, title)
    steps = [
        np.concatenate([np.asarray(s["force"], float) for s in r.forces] or [np.zeros(0)])
        for r in results.values()
    ]
    _plot_density(paths["force_density"], labels, steps, meta, title)
    _plot_box(paths["force_box"], labels, [r.records for r in results.values()], title)
    return paths


def _value(text: str) -> Any:
    """A CSV cell back as the bool, int, float or str it was written from."""
    if text in ("True", "False"):
        return text == "True"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def load_figure(out_dir: str | Path) -> dict[str, Any]:
    """Reads :func:`write_figure`'s ``episodes.csv``, ``forces.csv`` and ``metrics.json``.

    Args:
        out_dir: the folder :func:`write_figure` wrote.

    Returns:
        ``{"results": {name: MethodResult}, "meta": meta, "paper": paper}``, the keywords
        of :func:`write_figure` (so ``write_figure(out_dir, **load_figure(out_dir))``
        redraws it: :func:`replot`). Records come back with their CSV values typed (an
        empty cell: the key left out); forces as written (6 significant digits).
    """
    out = Path(out_dir)
    metrics = json.loads((out / FILES["metrics"]).read_text())
    with open(out / FILES["episodes"], newline="") as f:
        rows = [
            {k: v if k == "policy" else _value(v) for k, v in row.items() if v != ""}
            for row in csv.DictReader(f)
        ]
    table = np.loadtxt(out / FILES["forces"], delimiter=",", skiprows=1, dtype=str, ndmin=2)
    values = table[:, 3:].astype(float)
    # one block of rows per (policy, episode), in the order the records were written
    key = np.char.add(np.char.add(table[:, 0], ","), table[:, 1])
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    blocks = np.split(values, starts[1:])
    owners = table[starts, 0]
    results = {}
    for name, m in metrics["methods"].items():
        recs = [
            {k: v for k, v in row.items() if k != "policy"} for row in rows if row["policy"] == name
        ]
        series = [
            dict(zip(FORCE_COLUMNS, b.T.tolist(), strict=True))
            for b, owner in zip(blocks, owners, strict=True)
            if owner == name
        ]
        results[name] = MethodResult(recs, series, m["sim_b_trajectories"], m["label"])
    return {"results": results, "meta": metrics["meta"], "paper": metrics["paper"]}


def replot(out_dir: str | Path) -> dict[str, Path]:
    """Rewrites every file of a :func:`write_figure` folder from its own data files.

    Args:
        out_dir: the folder.

    Returns:
        File kind -> path, as :func:`write_figure`.
    """
    return write_figure(out_dir, **load_figure(out_dir))


__all__ = [
    "FILES",
    "PAPER_SIM2SIM",
    "MethodResult",
    "comparison_rows",
    "load_figure",
    "replot",
    "write_figure",
]
