"""The figure's resume cache: a row's key (:func:`row_key`, the digest of what its
evaluation depends on) and the rows an earlier figure in the same folder evaluated
(:func:`earlier_rows`), which ``resume=true`` keeps when the key is unchanged. Each row is
also kept on its own as soon as it is evaluated (:func:`save_row`, in
:data:`PARTIAL`, until the figure's files are written), so a run stopped between rows
resumes after the last one it finished."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import shutil
from pathlib import Path
from typing import Any

from fcvp_rl.engine.collect import file_sha256
from fcvp_rl.envs import Episode
from fcvp_rl.reporting.files import FILES
from fcvp_rl.reporting.report import MethodResult, load_figure

log = logging.getLogger(__name__)

# Options added to a method after figures were committed: a row keys them only when set, so
# a row that leaves them at None (and so runs exactly as before they existed) keeps its key.
_LATER_OPTIONS = ("proposal_path",)

PARTIAL = "rows.partial"
"""The folder of a figure's run where each evaluated row waits, one JSON file per row,
until the figure's files hold it."""


def _fingerprint(value: Any) -> Any:
    """``value`` with every path of an existing file replaced by its contents' digest and
    every function by its name (its address changes from run to run)."""
    if callable(value):
        return f"{getattr(value, '__module__', '')}.{getattr(value, '__qualname__', value)}"
    if isinstance(value, dict):
        return {k: _fingerprint(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_fingerprint(v) for v in value]
    if isinstance(value, str | Path) and Path(value).is_file():
        return "sha256:" + file_sha256(value)
    if isinstance(value, Episode) and value.motion_seed == 0:
        # a still arm's episode keys as it did before episodes had a motion seed, so the
        # rows of earlier figures stay reusable (their episodes ran exactly so)
        fields = dataclasses.asdict(value)
        del fields["motion_seed"]
        return "Episode(" + ", ".join(f"{k}={v!r}" for k, v in fields.items()) + ")"
    return value


def row_key(method: Any, env: dict[str, Any], episodes: list, seeds: list[int],
            num_envs: int) -> str:  # fmt: skip
    """The digest of what a row's evaluation depends on (``resume=true`` keeps a row whose
    key is unchanged): the built method's options, a file among them by its contents (a
    checkpoint moved keeps its key, one retrained changes it), the env's config, the row's
    schedule, the seeds and the env slots (a batch of another size steps the cloth in
    other float order). ``method`` may be a list, one per training seed.

    Examples:
        >>> from fcvp_rl.baselines import make_method
        >>> a = row_key(make_method({"name": "vision_random"}), {}, [], [0], 4)
        >>> a == row_key(make_method({"name": "vision_random"}), {}, [], [1], 4)
        False
    """

    def options_of(m: Any) -> dict[str, Any]:
        options = {f.name: getattr(m, f.name) for f in dataclasses.fields(m)}
        return {k: v for k, v in options.items() if not (k in _LATER_OPTIONS and v is None)}

    several = isinstance(method, list)  # one method per training seed
    options = [options_of(m) for m in method] if several else options_of(method)
    kind = type(method[0] if several else method).__name__
    payload = {"method": kind, "options": options, "env": env,
               "episodes": episodes, "seeds": seeds, "num_envs": num_envs}  # fmt: skip
    text = json.dumps(_fingerprint(payload), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _figure_rows(out: Path) -> dict[str, tuple[dict, Any, float | None]]:
    """The rows of the figure files in ``out``: row -> (entry, result, seconds)."""

    if not (out / FILES["metrics"]).is_file():
        return {}
    try:
        earlier = load_figure(out)
    except (OSError, ValueError, KeyError) as err:
        log.warning("resume: the figure in %s does not load (%s): evaluating every row",
                    out, err)  # fmt: skip
        return {}
    rows = earlier["meta"].get("rows") or {}
    walls = earlier["meta"].get("eval_wall_s") or {}
    return {name: (rows[name], result, walls.get(name))
            for name, result in earlier["results"].items() if name in rows}  # fmt: skip


def _plain(value: Any) -> Any:
    """A numpy or torch scalar as the Python number JSON writes."""
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def save_row(out: Path, name: str, entry: dict, result: MethodResult, seconds: float) -> Path:
    """Keeps one evaluated row (its ``meta.rows`` entry, its result, its seconds) in
    ``out/PARTIAL/<name>.json``, written atomically, for :func:`earlier_rows`."""
    folder = out / PARTIAL
    folder.mkdir(parents=True, exist_ok=True)
    payload = {"entry": entry, "seconds": seconds, "result": dataclasses.asdict(result)}
    path, tmp = folder / f"{name}.json", folder / f"{name}.json.tmp"
    tmp.write_text(json.dumps(payload, default=_plain))
    os.replace(tmp, path)
    return path


def clear_rows(out: Path) -> None:
    """Drops the rows :func:`save_row` kept, once the figure's files hold them."""
    shutil.rmtree(out / PARTIAL, ignore_errors=True)


def earlier_rows(out: Path) -> dict[str, tuple[dict, Any, float | None]]:
    """The rows the figure already in ``out`` evaluated: row -> (its ``meta.rows`` entry,
    its result, its evaluation's seconds), from the figure's files and, newer, the rows
    a stopped run kept (:func:`save_row`); ``{}`` when there are none. A figure that
    does not load is evaluated again, and rewritten whole; a kept row that does not
    load, again."""
    rows = _figure_rows(out)
    for path in sorted((out / PARTIAL).glob("*.json")):
        try:
            payload = json.loads(path.read_text())
            rows[path.stem] = (payload["entry"], MethodResult(**payload["result"]),
                               payload["seconds"])  # fmt: skip
        except (OSError, ValueError, KeyError, TypeError) as err:
            log.warning("resume: the kept row %s does not load (%s): evaluating it again",
                        path, err)  # fmt: skip
    return rows


__all__ = [
    "PARTIAL",
    "clear_rows",
    "earlier_rows",
    "row_key",
    "save_row",
]
