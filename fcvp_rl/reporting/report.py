"""The sim2sim comparison's artefacts from evaluation outputs.

:func:`write_figure` takes each method's :func:`fcvp_rl.engine.evaluate.evaluate` output (a
:class:`MethodResult`, one or several seeds) and writes one folder: the comparison
tables (``table.md``, the paper's Fig. 4 right, under both evaluation protocols of
:mod:`fcvp_rl.core.stats`), the generated card (``card.md``), the trade-off plot
(``tradeoff.png``, Fig. 4 left), the per-step force density (``force_density.png``)
and box plot (``force_box.png``), and the data they come from (``episodes.csv``,
``forces.csv``, ``metrics.json``). :func:`load_figure` reads that data back and
:func:`replot` redraws everything from it without evaluating again;
:func:`write_card` regenerates a card's generated part from ``metrics.json``, keeping
its hand-written discussion.

Every number is :func:`~fcvp_rl.core.stats.summarize`'s: a mean over episodes (and seeds)
with its 95% bootstrap interval, stratified by region; across regions the mean of the
region means.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fcvp_rl.core.stats import RESAMPLES, summarize
from fcvp_rl.reporting.figure_card import (
    PRIVILEGED,
    card_markdown,
    figure_tables,
    figure_title,
)
from fcvp_rl.reporting.files import FILES, write_generated
from fcvp_rl.reporting.plots import plot_box, plot_density, plot_tradeoff
from fcvp_rl.reporting.tables import (
    FORCE_COLUMNS,
    write_episodes_csv,
    write_forces_csv,
)


@dataclass
class MethodResult:
    """One method's evaluation, as :func:`fcvp_rl.engine.evaluate.evaluate` returned it.

    Attributes:
        records: one dict per episode (and seed).
        forces: per-step series of each record (:data:`~fcvp_rl.reporting.tables.FORCE_COLUMNS`),
            in the same order.
        sim_b_trajectories: sim-B trajectories (all regions) the method used to train
            (0 for one trained in sim A only; ``None``: unknown).
        label: the name shown in the table and the plots (default: the method's name,
            with ``(privileged)`` after it for a privileged one).
        privileged: the method reads simulator state a robot cannot have (an oracle: an
            upper bound, sim only; ``Training.privileged``).
        sim_b_frames: the sim-B env steps those trajectories hold, counted alike for every
            method (a collection's steps, a head's frames to its checkpoint); ``None``:
            unknown.
        training_cost: what those steps cost the person (sim B stands in for one):
            ``violation_sum`` (N), ``limit_passes``, ``peak_force`` (N)
            (:data:`~fcvp_rl.algos.sac.TRAINING_COST`); ``None``: unknown.
        train_seeds: the training seeds its parts were trained with (records of several
            carry :data:`~fcvp_rl.core.stats.TRAIN_SEED`, and the counts and the cost are
            their mean per seed).
    """

    records: list[dict]
    forces: list[dict[str, list[float]]]
    sim_b_trajectories: int | None
    label: str | None = None
    privileged: bool = False
    sim_b_frames: int | None = None
    training_cost: dict[str, float] | None = None
    train_seeds: int = 1


def _checked(results: Mapping[str, MethodResult]) -> dict[str, str]:
    """Method name -> its display label, after checking every result."""
    if not results:
        raise ValueError("no methods to compare")
    labels = {name: r.label or (f"{name} {PRIVILEGED}" if r.privileged else name)
              for name, r in results.items()}  # fmt: skip
    if len(set(labels.values())) != len(labels):
        raise ValueError(f"two methods share a label: {labels}")
    for name, r in results.items():
        if not r.records:
            raise ValueError(f"{name}: no records")
        if len(r.records) != len(r.forces):
            raise ValueError(f"{name}: {len(r.records)} records but {len(r.forces)} force series")
    return labels


def method_metrics(
    results: Mapping[str, MethodResult], resamples: int = RESAMPLES
) -> dict[str, dict[str, Any]]:
    """``metrics.json``'s ``methods``: name -> ``label``, ``summary``
    (:func:`~fcvp_rl.core.stats.summarize`), ``sim_b_trajectories`` and ``privileged``, in
    ``results``' order.

    Raises:
        ValueError: for no results, a method without records, records and force series
            of different lengths, or two methods with one label.
    """
    labels = _checked(results)
    return {
        name: {
            "label": labels[name],
            "summary": summarize(r.records, resamples),
            "sim_b_trajectories": r.sim_b_trajectories,
            "sim_b_frames": r.sim_b_frames,
            "training_cost": r.training_cost,
            "train_seeds": r.train_seeds,
            "privileged": r.privileged,
        }
        for name, r in results.items()
    }



























def write_card(out_dir: str | Path) -> Path:
    """Rewrites a figure folder's ``card.md`` from ``metrics.json``: the generated part,
    then the folder's discussion template rendered
    (:func:`~fcvp_rl.reporting.files.write_generated`).

    Args:
        out_dir: a :func:`write_figure` folder.

    Returns:
        The card's path.
    """
    out = Path(out_dir)
    metrics = json.loads((out / FILES["metrics"]).read_text())
    return write_generated(out / FILES["card"], card_markdown(metrics))





























def write_figure(
    out_dir: str | Path,
    results: Mapping[str, MethodResult],
    meta: Mapping[str, Any],
    paper: Mapping[str, Mapping[str, float]] | None = None,
    resamples: int = RESAMPLES,
) -> dict[str, Path]:
    """Writes the comparison's files (:data:`~fcvp_rl.reporting.files.FILES`) into ``out_dir``.

    - ``table.md``: :func:`figure_tables` (both protocols, the paper's numbers beside
      ours when ``paper`` is given, then per region);
    - ``card.md``: :func:`~fcvp_rl.reporting.figure_card.card_markdown`, then the
      hand-written discussion an existing card in ``out_dir`` has after
      :data:`~fcvp_rl.reporting.files.DISCUSSION` (kept);
    - ``tradeoff.png``: dressed ratio against average force violation, per protocol,
      one point per method with its 95% intervals (a symlog x axis when methods span
      orders of magnitude); the paper's points hollow, on a top axis of their own;
    - ``force_density.png``: density of the per-step force ``f_t`` over all steps,
      per method, with tau and the safety limit as vertical lines;
    - ``force_box.png``: per-episode average force violation (``paper``), per region
      and over all regions, one box per method;
    - ``episodes.csv`` / ``forces.csv``: every method's records and per-step forces,
      ``policy`` (the method's name) first;
    - ``metrics.json``: ``{"meta", "methods": {name: {"label", "summary",
      "sim_b_trajectories"}}, "paper"}``: everything the tables and the card show.

    Args:
        out_dir: the folder (created if missing).
        results: method name -> its evaluation, in display order (colours follow it).
        meta: what ran: ``split`` (required), ``physics``, ``tau``, ``safety_limit``,
            ``seeds``, ``command``, ``commit``, ... are named in the titles and the card;
            stored as is (JSON; others by ``str``).
        paper: method name -> the paper's ``dressed_ratio``, ``force_violation``
            (optionally ``dressed_ratio_std``, ``sim_b_trajectories``), e.g.
            :data:`fcvp_rl.core.paper.PAPER_SIM2SIM`.
        resamples: bootstrap resamples per interval.

    Returns:
        File kind -> path.

    Raises:
        ValueError: for no results, a method without records, records and force series
            of different lengths, or two methods with one label.
    """
    methods = method_metrics(results, resamples)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {kind: out / name for kind, name in FILES.items()}
    labels = [m["label"] for m in methods.values()]

    records, forces = [], []
    for name, r in results.items():
        records += [
            {"policy": name, **{k: v for k, v in rec.items() if k != "policy"}} for rec in r.records
        ]
        forces += r.forces
    write_episodes_csv(paths["episodes"], records)
    write_forces_csv(paths["forces"], records, forces)
    used = {k: v for k, v in (paper or {}).items() if k in methods} if paper else None
    metrics = json.loads(json.dumps({"meta": dict(meta), "methods": methods, "paper": used},
                                    default=str))  # fmt: skip
    paths["metrics"].write_text(json.dumps(metrics, indent=2) + "\n")
    paths["table"].write_text(figure_tables(metrics))
    write_card(out)

    # markdown's quotes, not the plots'
    title = figure_title(metrics["meta"], methods).replace("`", "")
    plot_tradeoff(paths["tradeoff"], metrics, title)
    steps = [
        np.concatenate([np.asarray(s["force"], float) for s in r.forces] or [np.zeros(0)])
        for r in results.values()
    ]
    plot_density(paths["force_density"], labels, steps, meta, title)
    plot_box(paths["force_box"], labels, [r.records for r in results.values()], title)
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
    with open(out / FILES["forces"], newline="") as f:
        header = next(csv.reader(f))
    table = np.loadtxt(out / FILES["forces"], delimiter=",", skiprows=1, dtype=str, ndmin=2)
    first = header.index(FORCE_COLUMNS[0])
    values = table[:, first:].astype(float)
    # one block of rows per (policy, seed, episode), in the order the records were written
    tags = table[:, : header.index("step")]
    key = np.array([",".join(row) for row in tags])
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
        results[name] = MethodResult(recs, series, m["sim_b_trajectories"], m["label"],
                                     m.get("privileged", False), m.get("sim_b_frames"),
                                     m.get("training_cost"), m.get("train_seeds", 1))  # fmt: skip
    return {"results": results, "meta": metrics["meta"], "paper": metrics["paper"]}


def replot(out_dir: str | Path, resamples: int = RESAMPLES) -> dict[str, Path]:
    """Rewrites every file of a :func:`write_figure` folder from its own data files
    (the card's discussion kept).

    Args:
        out_dir: the folder.
        resamples: bootstrap resamples per interval.

    Returns:
        File kind -> path, as :func:`write_figure`.
    """
    return write_figure(out_dir, **load_figure(out_dir), resamples=resamples)


__all__ = ["MethodResult", "load_figure", "method_metrics", "replot", "write_card", "write_figure"]
