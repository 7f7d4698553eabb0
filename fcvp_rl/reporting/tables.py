"""An evaluation's tables and files, from its records alone (no simulator, no torch):
the per-region markdown table and the ``episodes.csv`` / ``forces.csv`` writers, which
``fcvp-rl eval`` (:func:`fcvp_rl.engine.evaluate.write_results`) and ``fcvp-rl figure``
(:mod:`fcvp_rl.reporting.report`) share."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

from fcvp_rl.core.metrics import METRICS, PROTOCOLS, cell

FORCE_COLUMNS = ("force", "arm_force", "ee_force")
"""Per-step series of an evaluation's forces (:func:`fcvp_rl.engine.evaluate.evaluate`'s second
return): the constrained force ``f_t``, the body contact force and the wrist force's
norm, N."""


REGION_COLUMNS = tuple(
    (protocol, name) for protocol, names in PROTOCOLS.items() for name in names
    if METRICS[name].per_region
)  # fmt: skip
"""The per-region table's columns: (protocol, metric) of :data:`~fcvp_rl.core.metrics.METRICS`."""


def table_markdown(summaries: Mapping[str, dict], split: str, physics: str = "") -> str:
    """A markdown table of policies' summaries, region by region, both protocols.

    Args:
        summaries: policy name -> its :func:`~fcvp_rl.core.stats.summarize` output, in
            table order.
        split: the schedule's split (``heldout``, ``train``), named in the title.
        physics: the physics set, named in the title when given.

    Returns:
        The title and the table, one row per policy and region plus each policy's
        across-region row.

    Examples:
        >>> from fcvp_rl.core.metrics import episode_metrics
        >>> from fcvp_rl.core.stats import summarize
        >>> rec = dict(episode_metrics([0.5], [0.9], [True], 0.4, 15.0, 1), region=0)
        >>> print(table_markdown({"scripted": summarize([rec], 0)}, "heldout").splitlines()[-1])
        | scripted | **all regions** | 1 | 0.900 | 0.100 | 100.0% | 0.0% | 0.900 | 0.100 | 0.0% |
    """
    if "regions" in summaries and "all" in summaries:
        raise ValueError("pass {policy_name: summarize(records)}, not one summary")
    where = f", {physics}" if physics else ""
    lines = [
        f"### Per region, `{split}` split{where}",
        "",
        "Mean [95% bootstrap interval] over episodes (and seeds); across regions the mean "
        "of the region means, its interval stratified by region. `paper`: no safety stop, "
        "violation over the whole horizon; `robot`: the safety stop ends the episode, its "
        "violation held for the remaining steps.",
        "",
        "| policy | region | episodes | "
        + " | ".join(f"{p}: {METRICS[m].label}" for p, m in REGION_COLUMNS)
        + " |",
        "|---|---|---|" + "---|" * len(REGION_COLUMNS),
    ]
    for name, summary in summaries.items():
        rows = [*summary["regions"].items(), ("**all regions**", summary["all"])]
        for region, s in rows:
            cells = [cell(s[p][m], percent=METRICS[m].percent) for p, m in REGION_COLUMNS]
            lines.append(f"| {name} | {region} | {s['episodes']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_episodes_csv(path: str | Path, records: Sequence[dict]) -> None:
    """Writes ``episodes.csv``: one row per record, the keys of all records as columns.

    ``policy`` comes first when the records carry it first; a record without a key
    leaves it empty.
    """
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in records for k in r)))
        writer.writeheader()
        writer.writerows(records)


def write_forces_csv(
    path: str | Path, records: Sequence[dict], forces: Sequence[Mapping[str, Sequence[float]]]
) -> None:
    """Writes ``forces.csv``: one row per executed step of each record's series.

    Columns: ``policy`` and ``seed`` (if the records carry them), ``episode``, ``step``
    (1-based) and the :data:`FORCE_COLUMNS`, N (6 significant digits).
    """
    tags = [k for k in ("policy", "seed") if records and k in records[0]]
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow([*tags, "episode", "step", *FORCE_COLUMNS])
        for record, series in zip(records, forces, strict=True):
            tag = [record[k] for k in tags]
            columns = [series[k] for k in FORCE_COLUMNS]
            for step, values in enumerate(zip(*columns, strict=True), start=1):
                writer.writerow([*tag, record["episode"], step, *(f"{v:.6g}" for v in values)])


__all__ = ["FORCE_COLUMNS", "table_markdown", "write_episodes_csv", "write_forces_csv"]
