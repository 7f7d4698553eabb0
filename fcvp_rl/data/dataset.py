"""Transition datasets for the force dynamics model: a schema, atomic writes, loading.

A dataset is a folder::

    <path>/meta.json       what was collected, how, and the counts (see fcvp_rl.engine.collect)
    <path>/transitions/    a TensorDict memmap (TensorDict.memmap_), batch [T]

written by :func:`write_dataset` into a temporary sibling folder that is renamed into
place, so a folder that exists is complete. Each of the ``T`` rows is one executed step
``t -> t+1`` with the keys of :data:`SCHEMA` (``Np`` points, ``N`` force-history rows):

- the policy group at ``t`` (:mod:`fcvp_rl.envs.keys`): ``pointcloud (Np, 3)``,
  ``point_class (Np, 3)`` (one-hot garment / arm / gripper), ``point_mask (Np,)`` bool,
  ``ee_force (3,)`` (wrist force, N, tared at reset), ``force_history (N, 3)`` (the last
  ``N`` ``ee_force`` readings, newest last), ``gripper_pos (3,)``, ``gripper_quat (4,)``;
- ``action (6,)``: the executed action ``a_t`` in ``[-1, 1]``; ``uniform (1,)`` bool:
  it was the uniform random one (probability ``p``); ``past_actions (5, 6)``:
  ``a_{t-5} .. a_{t-1}``, newest last, zeros before the trajectory's first step;
- metrics at ``t``: ``force (1,)`` (the constrained force ``f_t``, N) and
  ``arm_force (1,)`` (the force on the body, N);
- ids (long ``(1,)``): ``episode`` (the trajectory's index), ``step`` (``t``, from 0),
  ``region``, ``body`` (the person), ``garment`` (an index in
  :data:`~fcvp_rl.envs.config.ALL_GARMENTS`); ``elastic_scale (1,)`` float;
- ``next``: ``force (1,)`` (``f_{t+1}``, the force model's target), ``arm_force (1,)``,
  ``ee_force (3,)``, ``done (1,)`` (the trajectory ended after this step) and
  ``safety_stop (1,)`` (... by the safety stop), bool.

Floats are float32, ids int64.

Rows are ordered by trajectory, then step. ``meta.json`` needs at least ``force_key``
(which force ``force`` is: ``arm_force`` or ``ee_force``, its norm) and ``history``
(``N``); :func:`write_dataset` adds ``schema_version``, ``trajectories``, ``steps``,
the key list and ``files``: each column file's byte size, bytes per row and sha256 per
block of :data:`CHECK_ROWS` rows. :func:`load_dataset` checks them before it opens a
file (a short file opened as a memmap would be extended with zeros, on disk), then
every float column for NaN and infinity, and names the file and the first bad row;
loading never writes to the folder. A dataset is never edited in place: write an
edited copy (its checksums would refuse the edit). A real robot's logs in this schema
(``body`` the participant, the metric ``force`` whatever the constrained reading is
there) train, and are checked, the same way.

Examples:
    >>> import tempfile
    >>> td = example_transitions(4)
    >>> path = write_dataset(f"{tempfile.mkdtemp()}/data", [td], {"force_key": "arm_force"})
    >>> data, meta = load_dataset(path)
    >>> data.batch_size, meta["steps"], meta["trajectories"], data["next", "force"].shape
    (torch.Size([4]), 4, 2, torch.Size([4, 1]))
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from fcvp_rl.envs.keys import ACTION_DIM, PAST_ACTIONS_KEY

SCHEMA_VERSION = 1

MAX_PAST_ACTIONS = 5
"""Past actions a collected dataset stores per transition: enough for every ablation."""

_F, _B, _L = torch.float32, torch.bool, torch.long
SCHEMA: dict[str | tuple[str, str], tuple[tuple[int | str, ...], torch.dtype]] = {
    "pointcloud": (("Np", 3), _F),
    "point_class": (("Np", 3), _F),
    "point_mask": (("Np",), _B),
    "ee_force": ((3,), _F),
    "force_history": (("N", 3), _F),
    "gripper_pos": ((3,), _F),
    "gripper_quat": ((4,), _F),
    "action": ((ACTION_DIM,), _F),
    "uniform": ((1,), _B),
    PAST_ACTIONS_KEY: ((MAX_PAST_ACTIONS, ACTION_DIM), _F),
    "force": ((1,), _F),
    "arm_force": ((1,), _F),
    "episode": ((1,), _L),
    "step": ((1,), _L),
    "region": ((1,), _L),
    "body": ((1,), _L),
    "garment": ((1,), _L),
    "elastic_scale": ((1,), _F),
    ("next", "force"): ((1,), _F),
    ("next", "arm_force"): ((1,), _F),
    ("next", "ee_force"): ((3,), _F),
    ("next", "done"): ((1,), _B),
    ("next", "safety_stop"): ((1,), _B),
}
"""Key -> (per-row shape, dtype); ``"Np"`` and ``"N"`` are the same in every row."""

REQUIRED_META = ("force_key", "history")


class DatasetError(ValueError):
    """A dataset folder that cannot be used: missing, incomplete or off-schema."""


def _name(key: str | tuple[str, ...]) -> str:
    return key if isinstance(key, str) else "/".join(key)


def check_transitions(td: TensorDictBase) -> dict[str, int]:
    """Checks that ``td`` (batch ``[T]``) holds every :data:`SCHEMA` key, shape and dtype.

    Args:
        td: transitions.

    Returns:
        The sizes of the free dims, ``{"Np": ..., "N": ...}``.

    Raises:
        DatasetError: listing every missing or mismatched key.
    """
    if td.batch_dims != 1:
        raise DatasetError(f"transitions need one batch dim [T], got {list(td.batch_size)}")
    sizes: dict[str, int] = {}
    problems = []
    for key, (shape, dtype) in SCHEMA.items():
        if key not in td.keys(include_nested=True):
            problems.append(f"{_name(key)}: missing")
            continue
        value = td.get(key)
        got = tuple(value.shape[1:])
        ok = len(got) == len(shape) and value.dtype == dtype
        for dim, want in zip(got, shape, strict=False):
            # a free dim ("Np", "N") takes its size from the first key that has it
            ok = ok and (
                sizes.setdefault(want, dim) == dim if isinstance(want, str) else dim == want
            )
        if not ok:
            want_shape = tuple(
                f"{w}={sizes.get(w, '?')}" if isinstance(w, str) else w for w in shape
            )
            problems.append(f"{_name(key)}: {got} {value.dtype}, need {want_shape} {dtype}")
    if problems:
        raise DatasetError("transitions do not fit the schema: " + "; ".join(problems))
    return sizes


def write_dataset(
    path: str | Path, parts: Sequence[TensorDictBase], meta: Mapping[str, Any]
) -> Path:
    """Writes transitions (one or more parts, concatenated in order) and ``meta.json``.

    The parts are copied one at a time into a memmap, so they may be larger than memory
    together (memmaps themselves, e.g. the chunks of a collection). Everything is
    written into a temporary sibling folder, renamed to ``path`` at the end.

    Args:
        path: the dataset folder; it must not exist yet.
        parts: TensorDicts of batch ``[T_i]`` in the :data:`SCHEMA`.
        meta: JSON-serialisable metadata with at least :data:`REQUIRED_META`
            (``history`` may be left out: it is read off ``force_history``); counts and
            the schema are added.

    Returns:
        ``path``.

    Raises:
        DatasetError: off-schema parts, parts of different clouds or histories, missing
            metadata, or an existing ``path``.
    """
    path = Path(path)
    if path.exists():
        raise DatasetError(f"{path} exists already; datasets are never overwritten")
    if not parts:
        raise DatasetError("no transitions to write")
    sizes = [check_transitions(p) for p in parts]
    if any(s != sizes[0] for s in sizes):
        raise DatasetError(f"parts differ in cloud size or history: {sizes}")
    meta = {"history": sizes[0]["N"], **meta}
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise DatasetError(f"meta needs {missing}")
    if meta["history"] != sizes[0]["N"]:
        raise DatasetError(f"meta history {meta['history']} but force_history has {sizes[0]['N']}")
    total = sum(p.batch_size[0] for p in parts)
    episodes = torch.cat([p["episode"].reshape(-1) for p in parts])
    tmp = path.with_name(f".{path.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    template = parts[0][:1].select(*SCHEMA).expand(total)
    dest = template.memmap_like(prefix=tmp / "transitions")
    start = 0
    for part in parts:
        stop = start + part.batch_size[0]
        dest[start:stop] = part.select(*SCHEMA)
        start = stop
    full = {
        "schema_version": SCHEMA_VERSION,
        **meta,
        "trajectories": int(episodes.unique().numel()),
        "steps": int(total),
        "keys": {_name(k): f"{tuple(s)} {str(d)[6:]}" for k, (s, d) in SCHEMA.items()},  # float32
        "sizes": sizes[0],
    }
    full["files"] = column_files(tmp / "transitions", total)
    (tmp / "meta.json").write_text(json.dumps(full, indent=2) + "\n")
    os.rename(tmp, path)
    return path


CHECK_ROWS = 4096
"""Rows per checksum block of a column file: a changed byte is found to within this."""


def _blocks(path: Path, row_bytes: int) -> list[str]:
    """The sha256 of each block of :data:`CHECK_ROWS` rows of a column file."""
    digests, size = [], CHECK_ROWS * row_bytes
    with open(path, "rb") as f:
        while block := f.read(size):
            digests.append(hashlib.sha256(block).hexdigest())
    return digests


def column_files(transitions: Path, rows: int) -> dict[str, dict[str, Any]]:
    """``meta.json``'s ``files``: each column file of a memmap folder (by its path under
    ``transitions/``) with its byte size, bytes per row and block checksums
    (:data:`CHECK_ROWS` rows each)."""
    files = {}
    for path in sorted(transitions.rglob("*.memmap")):
        size = path.stat().st_size
        row_bytes = size // rows if rows else 0
        files[path.relative_to(transitions).as_posix()] = {
            "bytes": size, "row_bytes": row_bytes, "block_rows": CHECK_ROWS,
            "sha256": _blocks(path, row_bytes) if row_bytes else [],
        }  # fmt: skip
    return files


def verify_files(path: Path, meta: Mapping[str, Any]) -> None:
    """Checks a dataset's column files against ``meta.json``'s ``files`` before any is
    opened (a short file opened as a memmap is extended with zeros, on disk): each file
    there, of its size, with its block checksums. A dataset of before these records
    (or a robot log without them) is checked for the sizes its own memmap metadata
    implies.

    Raises:
        DatasetError: naming the file and the first row that is missing or changed.
    """
    transitions = path / "transitions"
    files = meta.get("files")
    if files is None:
        files = _implied_sizes(transitions)
    for name, record in files.items():
        file = transitions / name
        if not file.is_file():
            raise DatasetError(f"{file} is missing (meta.json lists it): the dataset is incomplete")
        size, row_bytes = file.stat().st_size, record.get("row_bytes") or 1
        if size != record["bytes"]:
            raise DatasetError(f"{file}: {size} bytes, meta.json says {record['bytes']}: "
                               f"{'truncated' if size < record['bytes'] else 'longer'} from "
                               f"row {min(size, record['bytes']) // row_bytes}")  # fmt: skip
        wanted = record.get("sha256") or []
        got = _blocks(file, row_bytes) if wanted else []
        for block, (digest, want) in enumerate(zip(got, wanted, strict=False)):
            if digest != want:
                first = block * record["block_rows"]
                raise DatasetError(f"{file}: rows {first}-{first + record['block_rows'] - 1} "
                                   "differ from meta.json's checksum (the file was changed "
                                   "after it was written)")  # fmt: skip


def _implied_sizes(transitions: Path) -> dict[str, dict[str, Any]]:
    """Column file -> its expected size, from tensordict's ``meta.json`` of each folder."""
    files: dict[str, dict[str, Any]] = {}
    for meta_path in transitions.rglob("meta.json"):
        for key, entry in json.loads(meta_path.read_text()).items():
            if not isinstance(entry, dict) or "dtype" not in entry:
                continue
            dtype = getattr(torch, entry["dtype"].removeprefix("torch."))
            count = math.prod(entry["shape"])
            rel = (meta_path.parent / f"{key}.memmap").relative_to(transitions).as_posix()
            rows = entry["shape"][0] if entry["shape"] else 1
            item = torch.empty((), dtype=dtype).element_size()
            files[rel] = {"bytes": count * item, "row_bytes": count * item // max(rows, 1)}
    return files


def check_finite(data: TensorDictBase, path: Path, chunk: int = CHECK_ROWS) -> None:
    """Refuses a float column with a NaN or an infinity (read in chunks of rows).

    Raises:
        DatasetError: naming the column's file and its first non-finite row.
    """
    for key, value in data.items(include_nested=True, leaves_only=True):
        if not value.is_floating_point():
            continue
        for start in range(0, value.shape[0], chunk):
            rows = value[start : start + chunk].reshape(min(chunk, value.shape[0] - start), -1)
            bad = (~torch.isfinite(rows)).any(-1).nonzero()
            if bad.numel():
                first = rows[int(bad[0])]
                value = first[~torch.isfinite(first)][0].item()
                name = "/".join(key) if isinstance(key, tuple) else key
                raise DatasetError(f"{path / 'transitions' / name}.memmap: row "
                                   f"{start + int(bad[0])} is not finite ({value})")  # fmt: skip


def load_dataset(path: str | Path) -> tuple[TensorDict, dict[str, Any]]:
    """Opens a dataset folder written by :func:`write_dataset` (memory-mapped, not read).

    Args:
        path: the dataset folder.

    Returns:
        ``(transitions, meta)``: a memmap TensorDict of batch ``[T]`` (indexing it reads
        those rows) and ``meta.json``.

    Loading never writes to the folder. The column files are checked against
    ``meta.json`` first (:func:`verify_files`: sizes, block checksums), then every float
    column for non-finite values (:func:`check_finite`).

    Raises:
        DatasetError: a missing folder, an interrupted collection, a newer schema,
            off-schema transitions, or a missing, truncated, changed or non-finite
            column file (naming the file and its first bad row).
    """
    path = Path(path)
    if not (path / "meta.json").is_file() or not (path / "transitions").is_dir():
        partial = path.with_name(path.name + ".partial")
        hint = (
            f" (an interrupted collection is at {partial}: resume it)" if partial.exists() else ""
        )
        raise DatasetError(f"no dataset at {path}: need meta.json and transitions/{hint}")
    meta = json.loads((path / "meta.json").read_text())
    if meta.get("schema_version", 0) > SCHEMA_VERSION:
        raise DatasetError(f"{path} has schema version {meta['schema_version']}, "
                           f"this reads {SCHEMA_VERSION}")  # fmt: skip
    verify_files(path, meta)  # before opening: a short memmap would be extended on disk
    try:
        data = TensorDict.load_memmap(path / "transitions", mode="r")
    except Exception as err:  # noqa: BLE001 - any failure to open means a bad folder
        raise DatasetError(f"cannot open {path / 'transitions'}: {err}") from err
    check_transitions(data)
    check_finite(data, path)
    return data, meta


def row_history(data: TensorDictBase, history: int) -> torch.Tensor:
    """Every row's ``force_history`` of length ``history``, rebuilt from ``ee_force``.

    The env's history at step ``t`` holds the readings ``ee_force`` of steps
    ``t - N + 1 .. t`` of the trajectory that come after its reset (zeros before the
    first step, as at step 0), so a dataset collected with one ``N`` gives any other: the
    last rows of its own for a shorter one, the earlier rows' readings for a longer one.

    Args:
        data: transitions ordered by trajectory, then step (``ee_force``, ``episode``,
            ``step``).
        history: ``N >= 1``.

    Returns:
        ``(T, N, 3)`` float, newest last.

    Examples:
        >>> td = example_transitions(4)
        >>> td["ee_force"][:, 0] = torch.tensor([9.0, 1.0, 9.0, 3.0])
        >>> td["step"][:, 0] = torch.tensor([0, 1, 0, 1])
        >>> row_history(td, 2)[:, :, 0]
        tensor([[0., 0.],
                [0., 1.],
                [0., 0.],
                [0., 3.]])
    """
    if history < 1:
        raise ValueError(f"history must be >= 1, got {history}")
    ee = data["ee_force"]
    episode, step = data["episode"].reshape(-1), data["step"].reshape(-1)
    out = torch.zeros(ee.shape[0], history, 3, dtype=ee.dtype)
    for k in range(history):  # column N-1-k holds the reading k steps back
        back = ee.new_zeros(ee.shape) if k else ee.clone()
        if k:
            same = (episode[k:] == episode[:-k]) & (step[k:] == step[:-k] + k)
            back[k:] = torch.where(same.unsqueeze(-1), ee[:-k], 0.0)
        back[step - k < 1] = 0.0  # before the first step: the reset's zeros
        out[:, history - 1 - k] = back
    return out


def example_transitions(T: int = 4, num_points: int = 8, history: int = 5) -> TensorDict:
    """Zero-filled transitions in the :data:`SCHEMA`, two trajectories, for examples and
    tests: each cloud is garment points and a gripper point (the last)."""
    free = {"Np": num_points, "N": history}
    td = TensorDict(batch_size=[T])
    for key, (shape, dtype) in SCHEMA.items():
        td.set(key, torch.zeros(T, *(free.get(s, s) for s in shape), dtype=dtype))
    td["point_mask"][:] = True
    td["point_class"][:, :, 0] = 1
    td["point_class"][:, -1] = torch.tensor([0.0, 0.0, 1.0])
    td["episode"][:, 0] = torch.arange(T) * 2 // T
    return td


__all__ = [
    "SCHEMA",
    "SCHEMA_VERSION",
    "DatasetError",
    "check_transitions",
    "example_transitions",
    "load_dataset",
    "row_history",
    "write_dataset",
]
