"""Prose rendered from data: a card's discussion (and a README paragraph) as a template
whose every measured number and comparison word is a placeholder filled in from the
folder's files.

A template is markdown with placeholders ``{{ ... }}`` (the syntax: ``docs/templates.md``).
:func:`render` fills them in; :func:`check_literals` refuses a template (or a
hand-written discussion) that carries a measured number or a comparison word outside a
placeholder, naming its line. Numbers quoted from the paper, and config values, stay
literal inside backticks.

The data of a folder: every ``*.json`` in it by its stem (``metrics``, ``train``, ...),
its sub-folders' (``force_model/train``), the comparison rows of a figure's
``metrics.json`` (``methods``) and the scalar logs of a training run
(``logs/<stage>/logs/scalars/<kind>/<name>.csv``). A placeholder can read another folder
with a leading ``@<folder>`` (relative to the repository root).

Examples:
    >>> data = FolderData.from_metrics({"methods": {
    ...     "a": {"label": "A", "summary": {"all": {"paper": {"force_violation":
    ...         {"value": 0.5, "ci": [0.4, 0.6]}}}}},
    ...     "b": {"label": "B", "summary": {"all": {"paper": {"force_violation":
    ...         {"value": 2.0, "ci": [1.5, 2.5]}}}}}}})
    >>> render("A's violation ({{ a.paper.force_violation }} N) is {{ compare a b "
    ...        "paper.force_violation }}; {{ lowest paper.force_violation }} is lowest.", data)
    "A's violation (0.500 [0.400, 0.600] N) is lower, the intervals apart; A is lowest."
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from fcvp_rl.core.metrics import METRICS
from fcvp_rl.core.stats import separated
from fcvp_rl.reporting.folder_data import FolderData, TemplateError, dotted_value

TEMPLATE = "card.template.md"
"""A folder's card discussion template; its rendering follows the card's generated part."""

README_TEMPLATE = "readme.template.md"
"""A folder's README paragraph template, rendered into the README's block for the folder."""

PLACEHOLDER = re.compile(r"\{\{(.*?)\}\}", re.S)
CODE = re.compile(r"`[^`\n]*`")
LITERAL = re.compile(
    r"(?<![\w.])\d+\.\d+(?![\w.])%?"  # a decimal
    r"|(?<![\w.])\d+%"  # a percentage
    r"|(?<![\w.-])\d+\s*-\s*\d+(?![\w.])"  # a range of integers
)
"""Numbers prose may not carry outside a placeholder (or backticks): decimals,
percentages and integer ranges."""

WORDS: dict[str, tuple[re.Pattern, tuple[str, ...]]] = {
    "interval": (
        re.compile(r"\b(?:apart|separated|distinguishable|indistinguishable)\b", re.I),
        ("above", "below", "count_above", "count_below", "verdict"),
    ),
    "overlap": (re.compile(r"\boverlap\w*", re.I), ("overlapping", "count_overlapping", "verdict")),
    "extreme": (re.compile(r"\b(?:lowest|highest)\b", re.I), ("lowest", "highest")),
}
"""Comparison words: each may stand outside a placeholder only in a sentence that has a
placeholder of the set functions that decide it (``the rows {{ below ... }} lie apart``,
``{{ lowest ... }} is lowest``); elsewhere a computed word (``compare``, ``apart``)
replaces it."""

SENTENCE_END = re.compile(r"[.;!?](?=\s)|\n\s*\n|\n(?=\s*[-*] )")

PERCENT_METRICS = frozenset(
    {*(name for name, m in METRICS.items() if m.percent), "infeasible_ratio", "stopped_share"}
)
"""Summary metrics shown as percentages (as the figure's tables show them): the protocols'
(:data:`~fcvp_rl.core.metrics.METRICS`), FCVP's infeasible steps and a study's stopped share."""













def metric_format(metric: str) -> Callable[[float], str]:
    """How a summary metric's numbers read: a percentage or three decimals."""
    name = metric.rpartition(".")[2]
    return (lambda x: f"{x:.1%}") if name in PERCENT_METRICS else (lambda x: f"{x:.3f}")


def _cell(entry: Mapping, fmt: Callable[[float], str]) -> str:
    ci = entry.get("ci")
    return (
        fmt(entry["value"]) if ci is None else f"{fmt(entry['value'])} [{fmt(ci[0])}, {fmt(ci[1])}]"
    )


def _join(labels: Sequence[str]) -> str:
    labels = list(labels)
    if not labels:
        return "none"
    return labels[0] if len(labels) == 1 else ", ".join(labels[:-1]) + " and " + labels[-1]






ARITHMETIC = {"div": lambda x, n: x / n, "mul": lambda x, n: x * n}
"""Filters a placeholder may apply before its format: ``| div 4``, ``| mul 1000``."""


def _filters(spec: str | None) -> tuple[Callable[[Any], Any], str | None]:
    """``spec``'s arithmetic (``div N``, ``mul N``, in order) and its format spec."""
    ops, fmt = [], None
    for part in (p.strip() for p in (spec or "").split("|")):
        word, _, number = part.partition(" ")
        if word in ARITHMETIC:
            try:
                ops.append((ARITHMETIC[word], float(number)))
            except ValueError:
                raise TemplateError(f"{part!r}: {word} takes a number") from None
        elif part:
            fmt = part

    def apply(x: Any) -> Any:
        for op, n in ops:
            x = op(x, n)
        return x

    return apply, fmt


def _scalar(value: Any, spec: str | None) -> str:
    apply, spec = _filters(spec)
    try:
        value = apply(value)
    except TypeError as err:
        raise TemplateError(f"cannot apply {spec!r} to {value!r}: {err}") from err
    if spec:
        try:
            return format(value, spec)
        except (TypeError, ValueError) as err:
            raise TemplateError(f"cannot format {value!r} with {spec!r}: {err}") from err
    if isinstance(value, float):
        return f"{value:.3f}"
    if isinstance(value, list):
        return ", ".join(str(v) for v in value)
    return str(value)


def _rows(data: FolderData, names: Sequence[str], exclude: str | None = None) -> list[str]:
    chosen = list(names) or list(data.rows)
    for n in chosen:
        data.row(n)
    return [n for n in chosen if n != exclude]


def _value_of(data: FolderData, row: str, metric: str) -> float:
    return data.entry(row, metric)["value"]


def _log_value(data: FolderData, spec: str) -> Any:
    spec, _, at = spec.partition("@")
    series = data.log(spec)
    if not series:
        raise TemplateError(f"log:{spec}: empty")
    if at in ("", "last"):
        return series[max(series)]
    if at == "first":
        return series[min(series)]
    if at in ("max", "min"):
        return (max if at == "max" else min)(series.values())
    if at in ("argmax", "argmin"):
        return (max if at == "argmax" else min)(series, key=series.get)
    if at == "frames":
        return max(series)
    if at.startswith("<="):  # the last value logged at or before these frames
        frames = [f for f in series if f <= int(at[2:])]
        if not frames:
            raise TemplateError(f"log:{spec}@{at}: nothing logged by then")
        return series[max(frames)]
    if not at.isdigit() or int(at) not in series:
        raise TemplateError(f"log:{spec}@{at}: logged at {sorted(series)}")
    return series[int(at)]


def _compare(data: FolderData, a: str, b: str, metric: str) -> int:
    return separated(data.entry(a, metric), data.entry(b, metric))


FUNCTIONS: dict[str, str] = {
    "compare": "A B METRIC: 'lower, the intervals apart' | 'higher, the intervals apart' "
    "| 'overlapping'",
    "apart": "A B METRIC: 'apart' | 'overlapping'",
    "lower": "A B METRIC: 'lower' | 'higher' | 'equal', by the point estimates",
    "lowest": "METRIC [ROW ...]: the label of the row lowest on the metric (all rows)",
    "highest": "METRIC [ROW ...]: the label of the row highest on the metric",
    "below": "A METRIC [ROW ...]: the labels of the rows whose interval lies wholly below A's",
    "above": "A METRIC [ROW ...]: the labels of the rows whose interval lies wholly above A's",
    "overlapping": "A METRIC [ROW ...]: the labels of the rows whose interval overlaps A's",
    "count_below": "A METRIC [ROW ...]: how many rows lie wholly below A's interval",
    "count_above": "A METRIC [ROW ...]: how many rows lie wholly above A's interval",
    "count_overlapping": "A METRIC [ROW ...]: how many rows overlap A's interval",
    "verdict": "A METRIC [ROW ...]: whose interval lies wholly below whose: 'X's interval "
    "lies wholly below A's' (any such X first) | 'A's interval lies wholly below every other "
    "row's' | 'no row's interval lies wholly below A's, and X overlaps it'",
    "range": "METRIC ROW [ROW ...]: 'min-max' of the rows' values",
    "count": "ROW [ROW ...] | all: how many rows",
    "vs": "X Y: 'lower' | 'higher' | 'equal', two values (a JSON path, a log, a row's "
    "ROW.PROTOCOL.METRIC) without intervals",
    "ratio": "X Y: X / Y of two such values (its format after |, default .2f)",
    "include": "FILE: a file of the folder that a command generated (an eval's table.md), verbatim",
}
"""The placeholder functions (a word first, then its arguments), with what they give."""


def _json_value(data: FolderData, expression: str) -> Any:
    """The value at ``FILE:dotted.path`` of the folder's JSON files."""
    stem, _, dotted = expression.partition(":")
    if stem not in data.files:
        raise TemplateError(f"{expression}: no {stem}.json here; files: {sorted(data.files)}")
    return dotted_value(data.files[stem], dotted, expression)


def _number(data: FolderData, expression: str) -> float:
    """The number of a value expression: ``log:...``, ``FILE:path`` or a row's
    ``ROW.PROTOCOL.METRIC[@REGION]`` (its value)."""
    if expression.startswith("log:"):
        value = _log_value(data, expression[4:])
    elif ":" in expression:
        value = _json_value(data, expression)
    else:
        ref, _, region = expression.partition("@")
        row, _, metric = ref.partition(".")
        value = data.entry(row, metric, region or None)["value"]
    if not isinstance(value, int | float):
        raise TemplateError(f"{expression}: {value!r} is not a number")
    return float(value)


def _call(data: FolderData, name: str, args: list[str], spec: str | None = None) -> str:
    def need(n: int) -> None:
        if len(args) < n:
            raise TemplateError(f"{name} takes {FUNCTIONS[name]}; got {args}")

    if name in ("compare", "apart", "lower"):
        need(3)
        a, b, metric = args[:3]
        if name == "lower":
            va, vb = _value_of(data, a, metric), _value_of(data, b, metric)
            return "lower" if va < vb else "higher" if va > vb else "equal"
        side = _compare(data, a, b, metric)
        if name == "apart":
            return "overlapping" if side == 0 else "apart"
        return (
            "overlapping"
            if side == 0
            else f"{'lower' if side < 0 else 'higher'}, the intervals apart"
        )
    if name in ("lowest", "highest"):
        need(1)
        rows = _rows(data, args[1:])
        pick = (min if name == "lowest" else max)(rows, key=lambda r: _value_of(data, r, args[0]))
        return data.row(pick)["label"]
    if name in ("below", "above", "overlapping", "count_below", "count_above",
                "count_overlapping"):  # fmt: skip
        need(2)
        a, metric = args[:2]
        want = {"below": 1, "above": -1, "overlapping": 0}[name.removeprefix("count_")]
        hits = [r for r in _rows(data, args[2:], exclude=a) if _compare(data, a, r, metric) == want]
        if name.startswith("count_"):
            return str(len(hits))
        return _join([data.row(r)["label"] for r in hits])
    if name == "verdict":
        need(2)
        a, metric = args[:2]
        sides = {r: _compare(data, a, r, metric) for r in _rows(data, args[2:], exclude=a)}
        label = data.row(a)["label"]
        below = [data.row(r)["label"] for r, side in sides.items() if side == 1]
        if below:  # a row better than A on a lower-is-better metric: said first
            plural = len(below) > 1
            return (f"{_join(below)}'s interval{'s' * plural} {'lie' if plural else 'lies'} "
                    f"wholly below {label}'s")  # fmt: skip
        overlap = [data.row(r)["label"] for r, side in sides.items() if side == 0]
        if not overlap:
            return f"{label}'s interval lies wholly below every other row's"
        verb = "overlaps" if len(overlap) == 1 else "overlap"
        return f"no row's interval lies wholly below {label}'s, and {_join(overlap)} {verb} it"
    if name == "range":
        need(2)
        values = [_value_of(data, r, args[0]) for r in _rows(data, args[1:])]
        fmt = metric_format(args[0])
        return f"{fmt(min(values))}-{fmt(max(values))}"
    if name in ("vs", "ratio"):
        need(2)
        x, y = _number(data, args[0]), _number(data, args[1])
        if name == "ratio":
            return _scalar(x / y, spec or ".2f")
        return "lower" if x < y else "higher" if x > y else "equal"
    if name == "include":
        need(1)
        path = (data.folder or Path(".")) / args[0]
        if not path.is_file() or data.folder is None or ".." in Path(args[0]).parts:
            raise TemplateError(f"include {args[0]}: no such file in the folder")
        return path.read_text().strip()
    if name == "count":
        return str(len(_rows(data, [] if args == ["all"] else args)))
    raise TemplateError(f"unknown function {name!r}; known: {sorted(FUNCTIONS)}")


def placeholder(expression: str, data: FolderData) -> str:
    """The text of one placeholder's ``expression`` (what is between ``{{`` and ``}}``)."""
    text, _, spec = expression.partition("|")
    words = text.split()
    spec = spec.strip() or None
    if not words:
        raise TemplateError("an empty placeholder")
    if words[0].startswith("@"):
        data, words = data.other(words[0][1:]), words[1:]
        if not words:
            raise TemplateError(f"{expression!r}: nothing after the folder")
    head = words[0]
    if head in FUNCTIONS:
        return _call(data, head, words[1:], spec)
    if len(words) > 1:
        raise TemplateError(
            f"{expression!r}: unknown function {head!r}; known: {sorted(FUNCTIONS)}"
        )
    if head.startswith("log:"):
        return _scalar(_log_value(data, head[4:]), spec)
    if ":" in head:
        return _scalar(_json_value(data, head), spec)
    return _row_reference(data, head, spec)


def _row_reference(data: FolderData, head: str, spec: str | None) -> str:
    """``ROW.label``, ``ROW.<key>`` or ``ROW.PROTOCOL.METRIC[@REGION][.value|.low|.high]``."""
    ref, _, region = head.partition("@")
    parts = ref.split(".")
    row = data.row(parts[0])
    if len(parts) == 2 and not region:
        return _scalar(dotted_value(row, parts[1], head), spec)
    part = None
    if len(parts) == 4 and parts[3] in ("value", "low", "high"):
        part, parts = parts[3], parts[:3]
    if region:
        region, _, tail = region.partition(".")
        if tail:
            part = tail
    if len(parts) != 3:
        raise TemplateError(f"{head!r}: a row reference is ROW.PROTOCOL.METRIC[@REGION]"
                            "[.value|.low|.high], ROW.label or ROW.<key>")  # fmt: skip
    metric = f"{parts[1]}.{parts[2]}"
    entry = data.entry(parts[0], metric, region or None)
    apply, spec = _filters(spec)
    base = (lambda x: format(x, spec)) if spec else metric_format(metric)

    def fmt(x: float) -> str:
        return base(apply(x))

    if part is None:
        return _cell(entry, fmt)
    if part == "value":
        return fmt(entry["value"])
    if entry.get("ci") is None:
        raise TemplateError(f"{head}: no interval")
    return fmt(entry["ci"][0 if part == "low" else 1])


def check_literals(text: str, where: str = "template") -> None:
    """Refuses prose with a measured number outside a placeholder (or backticks), or a
    comparison word (:data:`WORDS`) in a sentence without a placeholder that decides it.

    Raises:
        TemplateError: naming the first offending line and what it carries.
    """
    for number, line in enumerate(text.splitlines(), 1):
        bad = LITERAL.search(CODE.sub("", PLACEHOLDER.sub("", line)))
        if bad:
            raise TemplateError(f"{where}:{number}: {bad.group(0)!r} is literal; write it as a "
                                f"placeholder (docs/templates.md), or quote a config value or "
                                f"the paper's number in backticks: {line.strip()}")  # fmt: skip
    # placeholders and code masked to equal-length filler, so offsets stay the text's
    masked = PLACEHOLDER.sub(lambda m: re.sub(r"[^\n]", "#", m.group(0)), text)
    masked = CODE.sub(lambda m: "#" * len(m.group(0)), masked)
    ends = [0, *(m.end() for m in SENTENCE_END.finditer(masked)), len(text)]
    for start, end in zip(ends, ends[1:], strict=False):
        functions = {m.group(1).split()[-1] for m in re.finditer(
            r"\{\{\s*((?:@\S+\s+)?\w+)", text[start:end])}  # fmt: skip
        for pattern, deciding in WORDS.values():
            word = pattern.search(masked, start, end)
            if word and not functions & set(deciding):
                line = text[: word.start()].count("\n") + 1
                raise TemplateError(
                    f"{where}:{line}: {word.group(0)!r} is literal: compute it "
                    f"({{{{ compare ... }}}}, {{{{ apart ... }}}}), or write it in a sentence "
                    f"with a {' / '.join(deciding)} placeholder (docs/templates.md)"
                )


def render(template: str, data: FolderData, where: str = "template") -> str:
    """``template`` with every placeholder filled in from ``data``, after
    :func:`check_literals`.

    Raises:
        TemplateError: a literal outside a placeholder, or a placeholder that does not
            resolve (naming its line).
    """
    check_literals(template, where)

    def fill(match: re.Match) -> str:
        try:
            return placeholder(match.group(1), data)
        except TemplateError as err:
            line = template[: match.start()].count("\n") + 1
            raise TemplateError(f"{where}:{line}: {{{{{match.group(1)}}}}}: {err}") from None

    return PLACEHOLDER.sub(fill, template)


def render_folder(folder: str | Path, name: str = TEMPLATE) -> str | None:
    """The rendering of ``folder``'s template ``name``; ``None`` when it has none."""
    path = Path(folder) / name
    if not path.is_file():
        return None
    return render(path.read_text(), FolderData.load(folder), where=str(path))


__all__ = [
    "FUNCTIONS",
    "README_TEMPLATE",
    "TEMPLATE",
    "check_literals",
    "metric_format",
    "placeholder",
    "render",
    "render_folder",
]
