"""The figure's resume cache: a row's key (:func:`row_key`, the digest of what its
evaluation depends on) and the rows an earlier figure in the same folder evaluated
(:func:`earlier_rows`), which ``resume=true`` keeps when the key is unchanged."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from pathlib import Path
from typing import Any

from fcvp_rl.engine.collect import file_sha256
from fcvp_rl.envs import Episode
from fcvp_rl.reporting.files import FILES
from fcvp_rl.reporting.report import load_figure

log = logging.getLogger(__name__)

# Options added to a method after figures were committed: a row keys them only when set, so
# a row that leaves them at None (and so runs exactly as before they existed) keeps its key.
_LATER_OPTIONS = ("proposal_path",)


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


def earlier_rows(out: Path) -> dict[str, tuple[dict, Any, float | None]]:
    """The rows the figure already in ``out`` evaluated: row -> (its ``meta.rows`` entry,
    its result, its evaluation's seconds); ``{}`` when there is none or it does not load
    (then every row is evaluated again, and the files are rewritten whole)."""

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


__all__ = [
    "earlier_rows",
    "row_key",
]
