"""``fcvp-rl curves``: a head's learning curves read from its trainer's logs."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from fcvp_rl.reporting.curves import read_curves, write_curves


def _log(folder: Path, kind: str, name: str, rows: dict[int, float]) -> None:
    path = folder / "finetune" / "logs" / "scalars" / kind / f"{name}.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{step},{value}\n" for step, value in rows.items()))


def _run(folder: Path, violation: list[float], constrained: bool) -> Path:
    steps = [800, 1600]
    for metric, values in (("force_violation", violation), ("dressed_ratio", [0.5, 0.6]),
                           ("success", [0.0, 0.25])):  # fmt: skip
        for name, shift in ((metric, 0.0), (f"{metric}_low", -0.1), (f"{metric}_high", 0.1)):
            _log(folder, "eval", name, {s: v + shift for s, v in zip(steps, values, strict=True)})
    _log(folder, "train", "episodes", {400: 20, 800: 30, 1200: 41, 1600: 52})
    if constrained:
        _log(folder, "train", "lagrange", {400: 1.0, 1200: 3.0})  # none logged at 1600
    return folder


def test_curves_read_each_validation_with_its_interval_episodes_and_multiplier(tmp_path):
    rows = read_curves(_run(tmp_path / "s0", [0.4, 0.2], constrained=True))
    assert [r["frames"] for r in rows] == [800, 1600]
    assert [r["episodes"] for r in rows] == [30, 52]
    assert [r["lagrange"] for r in rows] == [1.0, 3.0]  # the last one at or before it
    assert rows[1]["force_violation"] == 0.2
    assert rows[1]["force_violation_low"] == pytest.approx(0.1)
    unconstrained = read_curves(_run(tmp_path / "s1", [0.4, 0.2], constrained=False))
    assert {r["lagrange"] for r in unconstrained} == {None}


def test_curves_write_a_png_and_the_numbers_drawn_per_seed(tmp_path):
    runs = [_run(tmp_path / f"s{k}", [0.4 - 0.1 * k, 0.2], constrained=True) for k in (0, 1)]
    paths = write_curves(runs, tmp_path / "out")
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(paths["csv"], newline="") as f:
        rows = list(csv.DictReader(f))
    drawn = [(r["seed"], r["run"], r["frames"]) for r in rows]
    assert drawn == [(k, f"s{k}", f) for k in ("0", "1") for f in ("800", "1600")]
    assert float(rows[2]["force_violation"]) == pytest.approx(0.3)


def test_curves_of_a_folder_without_logs_or_runs_are_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no finetune logs"):
        read_curves(tmp_path)
    with pytest.raises(ValueError, match="no runs"):
        write_curves([], tmp_path / "out")
