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
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from fcvp_rl.core.layout import REGIONS
from fcvp_rl.core.stats import (
    IQM,
    METRICS,
    PROTOCOLS,
    RESAMPLES,
    cell,
    comparison_sentences,
    separated,
    summarize,
)
from fcvp_rl.reporting.prose import README_TEMPLATE, TEMPLATE, TemplateError, render_folder
from fcvp_rl.reporting.tables import (
    FORCE_COLUMNS,
    table_markdown,
    write_episodes_csv,
    write_forces_csv,
)

FILES = {
    "table": "table.md",
    "card": "card.md",
    "tradeoff": "tradeoff.png",
    "force_density": "force_density.png",
    "force_box": "force_box.png",
    "episodes": "episodes.csv",
    "forces": "forces.csv",
    "metrics": "metrics.json",
}
"""File kind -> its name in the output folder (the keys :func:`write_figure` returns)."""

PRIVILEGED = "(privileged)"
"""The mark after a privileged method's default label."""

DISCUSSION = (
    "<!-- end of the generated part: the discussion below is card.template.md "
    "rendered from this folder's data by `fcvp-rl card` -->"
)
"""The line in ``card.md`` after which the discussion starts: the folder's
:data:`~fcvp_rl.reporting.prose.TEMPLATE` rendered
(:func:`fcvp_rl.reporting.prose.render_folder`); the part above it is the card kind's
generated part (:func:`card_markdown` for a figure)."""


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


# ---------------------------------------------------------------------------- tables


def _title(meta: Mapping[str, Any], methods: Mapping[str, Mapping]) -> str:
    """``split``, physics, tau, the episodes per method and the seeds."""
    where = ", ".join(str(x) for x in (meta.get("physics"), f"`{meta['split']}` split") if x)
    counts = sorted({m["summary"]["all"]["episodes"] for m in methods.values()})
    episodes = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    seeds = meta.get("seeds") or [meta.get("seed", 0)]
    tau = f"tau = {meta['tau']} N, " if meta.get("tau") is not None else ""
    return (
        f"Methods compared in {where} ({tau}{episodes} episodes per method over "
        f"{len(seeds)} seed{'s' if len(seeds) > 1 else ''})"
    )


def _trajectories(total: int | None) -> str:
    """All regions' count and its per-region share (the paper counts per region)."""
    if total is None:
        return "?"
    return f"{total} ({total / len(REGIONS):.0f})" if total else "0"


def _columns(protocol: str) -> list[tuple[str, str, bool]]:
    columns = []
    for name in PROTOCOLS[protocol]:
        columns.append((METRICS[name].label, name, METRICS[name].percent))
        if name == "force_violation":  # its interquartile mean beside it
            columns.append((IQM.label, "force_violation_iqm", IQM.percent))
    return columns


PROTOCOL_COLUMNS: dict[str, list[tuple[str, str, bool]]] = {p: _columns(p) for p in PROTOCOLS}
"""Each protocol's comparison columns: (heading, summary metric, as a percentage), from
:data:`~fcvp_rl.core.stats.METRICS`."""

PROTOCOL_NOTES = {
    "paper": "the paper's sim2sim protocol: no safety stop, every episode runs the whole "
    "horizon T, the average force violation is 1/T sum_t max(0, f_t - tau). Steps above "
    "tau: share of steps; would stop: share of episodes whose force ever passes the safety "
    "limit; median and p95 force: per episode, then averaged.",
    "robot": "as on a person: the first step past the safety limit ends the episode "
    "(dressed ratio at that step) and its remaining steps count at the violation it had "
    "at the stop. Stop rate: share of episodes stopped.",
}


EXCESS = "infeasible_excess_n"  # FCVP's summary: the executed prediction's excess over tau
EXCESS_NOTE = (
    " Infeasible steps: share of FCVP's steps with no candidate predicted at or under tau"
    " minus the margin; their excess over tau: how far the executed candidate's predicted force"
    " lay above tau in them, per episode, then averaged (below zero: under tau, within"
    " the margin)."
)


COST_COLUMNS = (
    ("sim-B cost: summed violation (N)", "violation_sum", 1),
    ("sim-B cost: limit passes", "limit_passes", 0),
    ("sim-B cost: peak force (N)", "peak_force", 1),
)
"""The training-time cost columns: (heading, key of a method's ``training_cost``, decimals)."""
COST_NOTE = (
    " Sim-B cost: what the sim-B steps a method learned from cost the person while it"
    " learned or collected them (sim B stands in for one): the summed violation"
    " max(0, f - tau) over every step, the episodes that passed the safety limit and the"
    " peak force."
)
SEEDS_NOTE = (
    " A row of several training seeds evaluates its k-th seed's parts at the k-th"
    " evaluation seed; its intervals resample the training seeds, then the episodes within"
    " each (by region), so they cover retraining as well as evaluation; its counts and"
    " cost are the mean per training seed. Every other row's intervals cover the episodes"
    " only."
)


def comparison_table(metrics: Mapping[str, Any], protocol: str) -> str:
    """One protocol's comparison table (across regions) from ``metrics.json``'s data.

    Args:
        metrics: ``{"meta", "methods", "paper"}`` as :func:`write_figure` writes it.
        protocol: ``"paper"`` or ``"robot"``.

    Returns:
        The table's heading, its note and its rows, one per method: every mean with its
        95% interval; the paper's Fig. 4 numbers beside ours under ``paper``.
    """
    methods, paper = metrics["methods"], metrics.get("paper")
    columns = PROTOCOL_COLUMNS[protocol]
    head = ["method", *(c[0] for c in columns)]
    fcvp = any("fcvp" in m["summary"]["all"] for m in methods.values())
    excess = any(EXCESS in m["summary"]["all"].get("fcvp", {}) for m in methods.values())
    frames = any(m.get("sim_b_frames") is not None for m in methods.values())
    costs = any(m.get("training_cost") for m in methods.values())
    retrained = any(m.get("train_seeds", 1) > 1 for m in methods.values())
    if protocol == "paper":
        head.append("sim-B trajectories (per region)")
        if frames:
            head.append("sim-B frames")
        if costs:
            head += [heading for heading, _, _ in COST_COLUMNS]
        if retrained:
            head.append("training seeds")
        if fcvp:
            head.append("infeasible steps")
        if excess:
            head.append("infeasible: excess over tau (N)")
        if paper:
            head += ["paper: dressed ratio", "paper: avg force violation",
                     "paper: sim-B trajectories per region"]  # fmt: skip
    lines = [
        f"#### Protocol `{protocol}`",
        "",
        f"Mean [95% bootstrap interval] across regions; {PROTOCOL_NOTES[protocol]}"
        + (EXCESS_NOTE if protocol == "paper" and excess else "")
        + (COST_NOTE if protocol == "paper" and costs else "")
        + (SEEDS_NOTE if protocol == "paper" and retrained else "")
        + (
            " Paper columns: its Fig. 4 table (FleX sim B, its own force units)."
            if protocol == "paper" and paper
            else ""
        ),  # fmt: skip
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for name, m in methods.items():
        s = m["summary"]["all"]
        cells = [m["label"], *(cell(s[protocol][key], percent=pct) for _, key, pct in columns)]
        if protocol == "paper":
            cells.append(_trajectories(m["sim_b_trajectories"]))
            if frames:
                cells.append("-" if m.get("sim_b_frames") is None else str(m["sim_b_frames"]))
            if costs:
                cost = m.get("training_cost") or {}
                cells += ["-" if cost.get(key) is None else f"{cost[key]:.{digits}f}"
                          for _, key, digits in COST_COLUMNS]  # fmt: skip
            if retrained:
                cells.append(str(m.get("train_seeds", 1)))
            if fcvp:
                entry = s.get("fcvp", {}).get("infeasible_ratio")
                cells.append("-" if entry is None else cell(entry, percent=True))
            if excess:
                entry = s.get("fcvp", {}).get(EXCESS)
                cells.append("-" if entry is None else cell(entry))
            if paper:
                theirs = paper.get(name, {})
                ratio, violation = theirs.get("dressed_ratio"), theirs.get("force_violation")
                std = theirs.get("dressed_ratio_std")
                cells.append("-" if ratio is None else f"{ratio:.2f}" + (
                    "" if std is None else f" ± {std:.2f}"))  # fmt: skip
                cells.append("-" if violation is None else f"{violation:.2f}")
                count = theirs.get("sim_b_trajectories")
                cells.append("-" if count is None else str(count))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure_tables(metrics: Mapping[str, Any]) -> str:
    """``table.md``: both protocols' comparison tables, then the per-region table."""
    methods = metrics["methods"]
    per_region = table_markdown(
        {m["label"]: m["summary"] for m in methods.values()},
        metrics["meta"]["split"],
        metrics["meta"].get("physics", ""),
    )
    parts = [f"### {_title(metrics['meta'], methods)}", ""]
    parts += [comparison_table(metrics, p) for p in PROTOCOL_COLUMNS]
    return "\n".join(parts) + "\n" + per_region


def comparisons(metrics: Mapping[str, Any], subject: str = "fcvp") -> list[str]:
    """The card's sentences comparing ``subject`` with every other method, both
    protocols, from the intervals (:func:`~fcvp_rl.core.stats.comparison_sentences`);
    none when ``subject`` did not run."""
    methods = metrics["methods"]
    if subject not in methods:
        return []
    summaries = {n: m["summary"] for n, m in methods.items()}
    labels = {n: m["label"] for n, m in methods.items()}
    return [
        s for p in PROTOCOL_COLUMNS for s in comparison_sentences(summaries, labels, subject, p)
    ]


def card_markdown(metrics: Mapping[str, Any]) -> str:
    """The generated part of ``card.md``: what ran, both protocols' tables and the
    comparisons, every number from ``metrics`` (``metrics.json``)."""
    meta = metrics["meta"]
    seeds = meta.get("seeds") or [meta.get("seed", 0)]
    walls = meta.get("eval_wall_s", {})
    lines = [
        f"# {_title(meta, metrics['methods'])}".replace("`", ""),
        "",
        "![trade-off](tradeoff.png)",
        "",
        "## Command",
        "",
        "```bash",
        str(meta.get("command", "fcvp-rl figure")),
        "```",
        "",
        f"- **Code**: commit `{meta.get('commit')}`; {meta.get('wall_s')} s in all"
        + (
            f" (per method, every seed: {min(walls.values())}-{max(walls.values())} s)"
            if walls
            else ""
        )
        + ".",
    ]
    reused: dict[str, list[str]] = {}  # commit -> the rows kept from an evaluation there
    for row, entry in (meta.get("rows") or {}).items():
        if entry.get("reused"):
            reused.setdefault(str(entry.get("commit")), []).append(f"`{row}`")
    if reused:
        lines.append("- **Kept** (`resume=true`: same options, files, schedule and seeds as "
                     "this folder's earlier evaluation): "
                     + "; ".join(f"{', '.join(rows)} from commit `{c}`"
                                 for c, rows in reused.items()) + ".")  # fmt: skip
    lines += [
        f"- **Schedule**: the `{meta['split']}` split, size `{meta.get('size')}`, "
        f"{meta.get('episodes')} episodes per seed, seeds {seeds}, physics "
        f"`{meta.get('physics')}`; tau = {meta.get('tau')} N, safety limit "
        f"{meta.get('safety_limit')} N, horizon {meta.get('horizon')}.",
        "- **Trained parts**: "
        + ", ".join(f"`{k}`: `{v}`" for k, v in (meta.get("parts") or {}).items()),
    ]
    for row, spec in (meta.get("variants") or {}).items():
        options = ", ".join(f"{k} = {v}" for k, v in spec.items() if k != "method")
        lines.append(f"- **Variant** `{row}`: `{spec.get('method')}` with {options or 'its yaml'}.")
    privileged = [m["label"] for m in metrics["methods"].values() if m.get("privileged")]
    if privileged:
        lines.append(f"- **Privileged** ({', '.join(privileged)}): reads the simulator's state, "
                     "which a robot cannot have: sim only, an upper bound, not a deployable "
                     "method.")  # fmt: skip
    lines += [
        "",
        "## Results",
        "",
        figure_tables(metrics),
    ]
    sentences = comparisons(metrics)
    if sentences:
        lines += ["## FCVP against each method (95% intervals)", ""]
        lines += [f"- {s}" for s in sentences] + [""]
    claims = paper_claims(metrics)
    if claims:
        lines += ["## The paper's claims against this figure", "",
                  "The paper's Fig. 4 (FleX sim B, its own force units) beside this figure's "
                  "`paper` protocol, over the rows of the paper's methods; a claim holds here "
                  "only where the 95% intervals decide it.", "",
                  "| claim | the paper | this figure |", "|---|---|---|",
                  *(f"| {c} | {p} | {o} |" for c, p, o in claims), ""]  # fmt: skip
    return "\n".join(lines)


def paper_claims(metrics: Mapping[str, Any]) -> list[tuple[str, str, str]]:
    """The paper's Fig. 4 claims, each as (claim, what the paper's table shows, what this
    figure shows by its intervals), over the rows named as the paper's methods; none
    unless the paper's numbers and every one of its methods are there (the figure, not a
    study of some of them).

    Examples:
        >>> row = lambda v, lo, hi: {"label": "x", "sim_b_trajectories": 4, "summary": {"all":
        ...     {"paper": {"force_violation": {"value": v, "ci": [lo, hi]},
        ...                "dressed_ratio": {"value": 0.7, "ci": [0.6, 0.8]}}}}}
        >>> from fcvp_rl.core.paper import PAPER_SIM2SIM
        >>> paper = {k: PAPER_SIM2SIM[k] for k in ("fcvp", "vision_only")}
        >>> m = {"methods": {"fcvp": row(1, 0.5, 1.5), "vision_only": row(3, 2, 4)},
        ...      "paper": paper}
        >>> paper_claims(m)[0][2]
        'yes: every other row lies wholly above'
    """
    paper, methods = metrics.get("paper"), metrics["methods"]
    if not paper or not set(paper) <= set(methods):
        return []
    ours = list(paper)
    others = [n for n in ours if n != "fcvp"]

    def entry(name: str, key: str) -> Mapping:
        return methods[name]["summary"]["all"]["paper"][key]

    def labels(names: list[str]) -> str:
        return ", ".join(methods[n]["label"] for n in names)

    def lowest(names: list[str], key: str) -> str:
        return min(names, key=lambda n: entry(n, key)["value"])

    claims = []
    # 1. FCVP violates least
    sides = {n: separated(entry(n, "force_violation"), entry("fcvp", "force_violation"))
             for n in others}  # fmt: skip
    below = [n for n, s in sides.items() if s < 0]
    overlap = [n for n, s in sides.items() if s == 0]
    theirs = [paper[n]["force_violation"] for n in others]
    if below:
        found = f"no: {labels(below)} lie{'s' * (len(below) == 1)} wholly below FCVP"
    elif overlap:
        found = f"undecided: {labels(overlap)} overlap{'s' * (len(overlap) == 1)} FCVP"
    else:
        found = "yes: every other row lies wholly above"
    claims.append((
        "FCVP's average violation is the lowest",
        f"{'yes' if paper['fcvp']['force_violation'] < min(theirs) else 'no'}: "
        f"{paper['fcvp']['force_violation']:.2f} against {min(theirs):.2f}-{max(theirs):.2f}",
        found,
    ))  # fmt: skip
    # 2. FCVP dresses as much as Vision Only
    if "vision_only" in methods:
        side = separated(entry("fcvp", "dressed_ratio"), entry("vision_only", "dressed_ratio"))
        words = {0: "yes: the intervals overlap", -1: "no: lower, the intervals apart",
                 1: "more: higher, the intervals apart"}  # fmt: skip
        ratio = {n: paper[n]["dressed_ratio"] for n in ("fcvp", "vision_only")}
        claims.append(("FCVP dresses about as much as Vision Only",
                       f"{ratio['fcvp']:.2f} against {ratio['vision_only']:.2f}",
                       f"{words[side]} ({entry('fcvp', 'dressed_ratio')['value']:.3f} against "
                       f"{entry('vision_only', 'dressed_ratio')['value']:.3f})"))  # fmt: skip
    # 3. the safe-RL baseline is the baselines' safest
    if "multimodal_safe_rl" in others and len(others) > 1:
        rest = [n for n in others if n != "multimodal_safe_rl"]
        safe = entry("multimodal_safe_rl", "force_violation")
        apart = [n for n in rest if separated(safe, entry(n, "force_violation")) < 0]
        best = lowest(others, "force_violation")
        theirs_best = min(others, key=lambda n: paper[n]["force_violation"])
        claims.append((
            "SAC-Lagrangian violates least among the baselines",
            f"{'yes' if theirs_best == 'multimodal_safe_rl' else 'no'}: "
            f"{paper['multimodal_safe_rl']['force_violation']:.2f}",
            f"lowest point estimate: {methods[best]['label']}; SAC-Lagrangian wholly below "
            f"{labels(apart) or 'none'} of the {len(rest)} other baselines",
        ))  # fmt: skip
    # 4. the RL baselines need far more sim-B data
    heads = [n for n in others if n in ("multimodal", "force_residual", "multimodal_safe_rl")]
    if heads:
        counts = [methods[n].get("sim_b_trajectories") for n in heads]
        fcvp_count = methods["fcvp"].get("sim_b_trajectories")
        known = [c for c in counts if c is not None]
        paper_heads = [paper[n]["sim_b_trajectories"] for n in heads]
        found = "unknown" if not known or fcvp_count is None else (
            f"{min(known) / len(REGIONS):.0f}-{max(known) / len(REGIONS):.0f} per region "
            f"against FCVP's {fcvp_count / len(REGIONS):.0f}")  # fmt: skip
        frames = [methods[n].get("sim_b_frames") for n in [*heads, "fcvp"]]
        if None not in frames:
            found += f" (frames: {min(frames[:-1])}-{max(frames[:-1])} against {frames[-1]})"
        claims.append(("The RL baselines use far more sim-B trajectories than FCVP",
                       f"{min(paper_heads)}-{max(paper_heads)} per region against "
                       f"{paper['fcvp']['sim_b_trajectories']}", found))  # fmt: skip
    return claims


def write_card(out_dir: str | Path) -> Path:
    """Rewrites a figure folder's ``card.md`` from ``metrics.json``: the generated part,
    then the folder's discussion template rendered (:func:`write_generated`).

    Args:
        out_dir: a :func:`write_figure` folder.

    Returns:
        The card's path.
    """
    out = Path(out_dir)
    metrics = json.loads((out / FILES["metrics"]).read_text())
    return write_generated(out / FILES["card"], card_markdown(metrics))


def card_text(folder: str | Path, generated: str) -> str:
    """A card as :func:`write_generated` writes it: ``generated``, :data:`DISCUSSION`,
    then ``folder``'s :data:`~fcvp_rl.reporting.prose.TEMPLATE` rendered from its data (nothing
    without one)."""
    discussion = render_folder(folder)
    text = generated.rstrip("\n") + "\n\n" + DISCUSSION + "\n"
    return text + ("\n" + discussion if discussion else "")


def write_generated(path: str | Path, generated: str) -> Path:
    """Writes the card ``path`` (:func:`card_text` of its folder).

    Raises:
        fcvp_rl.reporting.prose.TemplateError: the template does not render, or the card has a
            discussion but the folder no template (it would be lost: write it as one);
            the card is left as it was.
    """
    path = Path(path)
    if not (path.parent / TEMPLATE).is_file() and path.is_file():
        old = path.read_text()
        if DISCUSSION not in old or old.split(DISCUSSION, 1)[1].strip():
            raise TemplateError(f"{path} has a discussion but {path.parent / TEMPLATE} does not "
                                "exist: write the discussion there, as a template")  # fmt: skip
    path.write_text(card_text(path.parent, generated))
    return path


README_BLOCK = ("<!-- generated by `fcvp-rl card folder={folder} readme=README.md` from "
                "{folder}/metrics.json -->", "<!-- end of the generated table -->")  # fmt: skip
"""The lines around a README's copy of a figure folder's comparison tables."""

README_PROSE = (
    "<!-- rendered by `fcvp-rl card folder={folder} readme=README.md` from "
    "{folder}/readme.template.md -->",
    "<!-- end of {folder}'s rendered prose -->",
)
"""The lines around a README paragraph rendered from a folder's
:data:`~fcvp_rl.reporting.prose.README_TEMPLATE`."""


def readme_tables(metrics: Mapping[str, Any]) -> str:
    """The README's copy of a figure's results: both protocols' comparison tables."""
    return "\n".join(comparison_table(metrics, p) for p in PROTOCOL_COLUMNS)


def _replace_block(text: str, lines: tuple[str, str], folder: Path, body: str) -> str | None:
    begin, end = (line.format(folder=folder.as_posix()) for line in lines)
    if begin not in text or end not in text.split(begin, 1)[1]:
        return None
    head, rest = text.split(begin, 1)
    return f"{head}{begin}\n\n{body.strip()}\n{end}{rest.split(end, 1)[1]}"


def write_readme_tables(readme: str | Path, folder: str | Path) -> Path:
    """Rewrites ``readme``'s blocks for ``folder``: its copy of the comparison tables
    (:data:`README_BLOCK`, from ``metrics.json``) and its rendered paragraph
    (:data:`README_PROSE`, from :data:`~fcvp_rl.reporting.prose.README_TEMPLATE`).

    Raises:
        ValueError: ``readme`` has neither block for ``folder``, or a paragraph block
            whose folder has no template.
    """
    path, folder = Path(readme), Path(folder)
    text, written = path.read_text(), False
    metrics_path = folder / FILES["metrics"]
    if metrics_path.is_file():
        tables = readme_tables(json.loads(metrics_path.read_text()))
        changed = _replace_block(text, README_BLOCK, folder, "\n" + tables)
        if changed is not None:
            text, written = changed, True
    prose = render_folder(folder, README_TEMPLATE)
    changed = _replace_block(text, README_PROSE, folder, prose or "")
    if changed is not None:
        if prose is None:
            raise ValueError(f"{path} renders {folder / README_TEMPLATE}, which does not exist")
        text, written = changed, True
    if not written:
        begin = README_PROSE[0].format(folder=folder.as_posix())
        raise ValueError(f"{path} has no block for {folder}: a table block "
                         f"({README_BLOCK[0].format(folder=folder.as_posix())!r}) or a "
                         f"paragraph block ({begin!r})")  # fmt: skip
    path.write_text(text)
    return path


# ---------------------------------------------------------------------------- plots


def _figure(width: float, height: float):
    """A figure on the Agg canvas (no pyplot: no display, no global backend state)."""

    return Figure(figsize=(width, height), layout="constrained")


def _errors(entry: Mapping) -> tuple[float, list[list[float]]]:
    """An entry's value and its interval as matplotlib's asymmetric error bars."""
    v, ci = entry["value"], entry["ci"] or [entry["value"]] * 2
    return v, [[v - ci[0]], [ci[1] - v]]


def _plot_tradeoff(path: Path, metrics: Mapping[str, Any], title: str) -> None:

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
    ax.set_yscale("symlog", linthresh=0.1)  # zero to hundreds of N
    ax.set_ylabel("per-episode average force violation (N), protocol paper")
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
    resamples: int = RESAMPLES,
) -> dict[str, Path]:
    """Writes the comparison's files (:data:`FILES`) into ``out_dir``.

    - ``table.md``: :func:`figure_tables` (both protocols, the paper's numbers beside
      ours when ``paper`` is given, then per region);
    - ``card.md``: :func:`card_markdown`, then the hand-written discussion an existing
      card in ``out_dir`` has after :data:`DISCUSSION` (kept);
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

    title = _title(metrics["meta"], methods).replace("`", "")  # markdown's quotes, not the plots'
    _plot_tradeoff(paths["tradeoff"], metrics, title)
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


__all__ = [
    "DISCUSSION",
    "FILES",
    "README_BLOCK",
    "README_PROSE",
    "MethodResult",
    "card_markdown",
    "comparison_table",
    "comparisons",
    "figure_tables",
    "load_figure",
    "method_metrics",
    "paper_claims",
    "readme_tables",
    "replot",
    "write_card",
    "write_figure",
    "card_text",
    "write_generated",
    "write_readme_tables",
]
