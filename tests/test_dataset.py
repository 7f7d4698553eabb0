"""A damaged dataset is refused with the file and the first bad row named, and loading
never writes to it: a truncated column, a changed byte, a NaN row and a missing file, on
datasets with and without the column records of ``meta.json``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from fcvp_rl.data.dataset import (
    CHECK_ROWS,
    DatasetError,
    example_transitions,
    load_dataset,
    write_dataset,
)

ROWS = CHECK_ROWS + 40  # two checksum blocks


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    td = example_transitions(ROWS)
    td["next", "force"] = torch.rand(ROWS, 1) * 10
    return write_dataset(tmp_path / "data", [td], {"force_key": "arm_force"})


def _column(path: Path) -> Path:
    return path / "transitions" / "next" / "force.memmap"


def _snapshot(path: Path) -> dict[str, bytes]:
    return {p.relative_to(path).as_posix(): p.read_bytes() for p in path.rglob("*") if p.is_file()}


def test_meta_records_each_column_file(dataset: Path):
    files = json.loads((dataset / "meta.json").read_text())["files"]
    record = files["next/force.memmap"]
    assert record["bytes"] == ROWS * 4 and record["row_bytes"] == 4
    assert len(record["sha256"]) == math.ceil(ROWS / CHECK_ROWS)
    data, _ = load_dataset(dataset)
    assert data.batch_size[0] == ROWS


@pytest.mark.parametrize("legacy", [False, True], ids=["checked", "meta without files"])
def test_a_truncated_column_is_refused_and_left_as_it_was(dataset: Path, legacy: bool):
    if legacy:  # a dataset of before the records: its memmap metadata gives the sizes
        meta = json.loads((dataset / "meta.json").read_text())
        del meta["files"]
        (dataset / "meta.json").write_text(json.dumps(meta))
    column = _column(dataset)
    column.write_bytes(column.read_bytes()[: (ROWS // 2) * 4])
    before = _snapshot(dataset)
    with pytest.raises(DatasetError, match=rf"next/force.memmap: .*truncated from row {ROWS // 2}"):
        load_dataset(dataset)
    assert _snapshot(dataset) == before  # loading did not extend it with zeros


def test_a_changed_byte_is_found_to_its_block_of_rows(dataset: Path):
    column = _column(dataset)
    raw = bytearray(column.read_bytes())
    raw[(CHECK_ROWS + 5) * 4] ^= 0x40  # a bit of row CHECK_ROWS + 5
    column.write_bytes(bytes(raw))
    first, last = CHECK_ROWS, 2 * CHECK_ROWS - 1
    with pytest.raises(DatasetError, match=rf"force.memmap: rows {first}-{last} differ"):
        load_dataset(dataset)


def test_a_non_finite_row_is_named(tmp_path: Path):
    td = example_transitions(12)
    td["next", "force"][7] = float("nan")
    td["next", "force"][9] = float("inf")
    path = write_dataset(tmp_path / "data", [td], {"force_key": "arm_force"})
    with pytest.raises(DatasetError, match=r"next/force.memmap: row 7 is not finite \(nan\)"):
        load_dataset(path)


def test_a_missing_column_file_is_named(dataset: Path):
    _column(dataset).unlink()
    with pytest.raises(DatasetError, match=r"next/force.memmap is missing"):
        load_dataset(dataset)
