"""Atomic checkpoints that load with ``weights_only=True`` and fail with a clear message.

A checkpoint is one ``torch.save`` file holding a dict: ``kind`` (what wrote it, e.g.
``"policy"``, ``"sac"``, ``"dagger"``), ``version``, ``config`` (plain JSON-like data
describing how to rebuild the modules), ``state`` (tensors and state dicts) and
``meta`` (step, commit, wall time, ...). Writing goes to a temporary file that is
renamed into place, so a run killed mid-write leaves the previous checkpoint intact.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

import torch

VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: unreadable, of another kind, or mismatched."""


def save_checkpoint(
    path: str | Path,
    kind: str,
    config: dict[str, Any],
    state: dict[str, Any],
    meta: dict[str, Any] | None = None,
) -> Path:
    """Writes a checkpoint atomically (a temporary file renamed into place).

    Args:
        path: where to write; parent folders are created.
        kind: what the checkpoint holds, checked by :func:`load_checkpoint`.
        config: plain data (numbers, strings, lists, dicts) to rebuild the modules from.
        state: state dicts and tensors.
        meta: step counters, commit, wall time and the like.

    Returns:
        The path written.

    Examples:
        >>> import tempfile
        >>> d = tempfile.mkdtemp()
        >>> p = save_checkpoint(f"{d}/a.pt", "demo", {"width": 8}, {"w": torch.ones(2)})
        >>> load_checkpoint(p, "demo")["config"]
        {'width': 8}
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "kind": kind,
        "version": VERSION,
        "config": config,
        "state": state,
        "meta": meta or {},
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(
    path: str | Path, kind: str | tuple[str, ...], map_location: str = "cpu"
) -> dict[str, Any]:
    """Reads a checkpoint written by :func:`save_checkpoint` (``weights_only=True``).

    Args:
        path: the file.
        kind: the kind (or kinds) the caller can use.
        map_location: where tensors go.

    Raises:
        CheckpointError: the file is missing, unreadable (truncated, not a checkpoint),
            of another kind or of a newer version.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as err:  # noqa: BLE001 - any failure to read means a bad file
        raise CheckpointError(f"cannot read checkpoint {path}: {err}") from err
    kinds = (kind,) if isinstance(kind, str) else kind
    if not isinstance(payload, dict) or "kind" not in payload:
        raise CheckpointError(f"{path} is not an fcvp-rl checkpoint")
    if payload["kind"] not in kinds:
        raise CheckpointError(f"{path} holds a {payload['kind']!r} checkpoint, need {kinds}")
    if payload.get("version", 0) > VERSION:
        raise CheckpointError(f"{path} has version {payload['version']}, this reads {VERSION}")
    return payload


def load_state(module: torch.nn.Module, state: dict[str, Any], path: str | Path) -> None:
    """``module.load_state_dict(state)``, with a mismatch reported as a CheckpointError."""
    try:
        module.load_state_dict(state)
    except RuntimeError as err:
        raise CheckpointError(f"checkpoint {path} does not fit this module: {err}") from err


def git_commit() -> str:
    """The current commit of the source tree, ``"unknown"`` outside a git checkout."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
            timeout=10,
        )
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 else "unknown"
