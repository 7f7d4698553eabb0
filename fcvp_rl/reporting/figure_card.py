"""The figure's comparison tables and generated card from its ``metrics.json``: both
protocols' tables with 95% intervals, the cost and seeds notes, the sentences that
compare FCVP with every other row (:func:`comparisons`) and the paper's claims beside
this figure's (:func:`paper_claims`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fcvp_rl.core.layout import REGIONS
from fcvp_rl.core.metrics import IQM, METRICS, PROTOCOLS, cell
from fcvp_rl.core.stats import comparison_sentences, separated
from fcvp_rl.reporting.tables import (
    table_markdown,
)

PRIVILEGED = "(privileged)"
"""The mark after a privileged method's default label."""



def figure_title(meta: Mapping[str, Any], methods: Mapping[str, Mapping]) -> str:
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



def metric_columns(protocol: str) -> list[tuple[str, str, bool]]:
    columns = []
    for name in PROTOCOLS[protocol]:
        columns.append((METRICS[name].label, name, METRICS[name].percent))
        if name == "force_violation":  # its interquartile mean beside it
            columns.append((IQM.label, "force_violation_iqm", IQM.percent))
    return columns



PROTOCOL_COLUMNS: dict[str, list[tuple[str, str, bool]]] = {p: metric_columns(p) for p in PROTOCOLS}
"""Each protocol's comparison columns: (heading, summary metric, as a percentage), from
:data:`~fcvp_rl.core.metrics.METRICS`."""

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
    parts = [f"### {figure_title(metrics['meta'], methods)}", ""]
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
        f"# {figure_title(meta, metrics['methods'])}".replace("`", ""),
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


__all__ = [
    "COST_COLUMNS",
    "PRIVILEGED",
    "PROTOCOL_COLUMNS",
    "card_markdown",
    "comparison_table",
    "comparisons",
    "figure_tables",
    "figure_title",
    "metric_columns",
    "paper_claims",
]
