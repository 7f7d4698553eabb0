"""The comparison's artefacts (``fcvp_rl.report``) from synthetic evaluation outputs."""

from __future__ import annotations

import csv
import json
import struct

import numpy as np
import pytest

from fcvp_rl.evaluate import FORCE_COLUMNS, summarize
from fcvp_rl.report import (
    FILES,
    MethodResult,
    comparison_rows,
    load_figure,
    replot,
    write_figure,
)

META = {"split": "heldout", "physics": "sim_b", "tau": 5.5, "safety_limit": 15.0}
PAPER = {"fcvp": {"dressed_ratio": 0.74, "dressed_ratio_std": 0.29, "force_violation": 2.65,
                  "sim_b_trajectories": 225},
         "vision_only": {"dressed_ratio": 0.77, "force_violation": 45.45}}  # fmt: skip


def per_region(total: int) -> str:
    """The table's trajectory cell: the total over the 4 regions and its share of each."""
    return f"{total} ({total / 4:.0f})" if total else "0"


def _method(ratios, violations, fcvp: bool = False, seed: int = 0) -> MethodResult:
    """Records and forces: ``ratios[g]`` / ``violations[g]`` are region g's episodes."""
    rng = np.random.default_rng(seed)
    records, forces = [], []
    for region, (rs, vs) in enumerate(zip(ratios, violations, strict=True)):
        for r, v in zip(rs, vs, strict=True):
            steps = int(rng.integers(5, 20))
            force = rng.uniform(0, 12, steps)
            record = dict(episode=len(records), region=region, region_name="x", body=36,
                          garment="gown", elastic_scale=1.0, dressed_ratio=r,
                          max_dressed_ratio=r, success=r > 0.8, stopped=v > 0.9, steps=steps,
                          avg_force_violation=v, mean_force=float(force.mean()),
                          peak_force=float(force.max()))  # fmt: skip
            if fcvp:
                record |= dict(fcvp_infeasible_ratio=0.125, fcvp_decision_time_s=0.02)
            records.append(record)
            forces.append({k: (force * (1 + i)).tolist() for i, k in enumerate(FORCE_COLUMNS)})
    return MethodResult(records, forces, 225 if fcvp else 0)


def _results() -> dict[str, MethodResult]:
    fcvp = _method([[0.5, 0.6, 0.7], [0.6, 0.7, 0.8], [0.7, 0.8, 0.9], [0.8, 0.9, 1.0]],
                   [[0.0, 0.1, 0.2]] * 4, fcvp=True)  # fmt: skip
    fcvp.label = "FCVP (ours)"
    # region 0 has 2 episodes: the mean of region means (0.8) is not the pooled mean (0.85)
    vision = _method([[0.9, 0.9], [0.8] * 3, [0.7] * 3, [0.6] * 3],
                     [[0.0, 0.4], [1.0] * 3, [1.0] * 3, [1.0] * 3], seed=1)  # fmt: skip
    random = _method([[0.2, 0.3, 0.4]] * 4, [[2.0, 3.0, 4.0]] * 4, seed=2)
    return {"fcvp": fcvp, "vision_only": vision, "random": random}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("figure")
    results = _results()
    return out, results, write_figure(out, results, META, PAPER)


def _table_rows(path) -> dict[str, list[str]]:
    """The comparison table's cells by method label (the lines before the per-region one)."""
    head = path.read_text().split("### Evaluation")[0]
    rows = [line.strip("|").split(" | ") for line in head.splitlines() if line.startswith("| ")]
    return {cells[0].strip(): [c.strip() for c in cells] for cells in rows}


def test_every_file_is_written_and_the_pngs_are_pngs(written):
    out, _, paths = written
    assert set(paths) == set(FILES) and all(p.parent == out for p in paths.values())
    for kind, path in paths.items():
        assert path.is_file() and path.stat().st_size > 0, kind
        if path.suffix == ".png":
            data = path.read_bytes()
            assert data[:8] == b"\x89PNG\r\n\x1a\n", kind
            width, height = struct.unpack(">II", data[16:24])  # the IHDR chunk
            assert width >= 600 and height >= 400 and path.stat().st_size > 10_000, kind


def test_table_has_each_methods_across_region_numbers(written):
    _, results, paths = written
    text = paths["table"].read_text()
    title = text.splitlines()[0]
    assert "`heldout`" in title and "sim_b" in title and "5.5 N" in title
    assert "11-12 episodes per method" in title
    cells = _table_rows(paths["table"])
    assert cells["method"][:3] == ["method", "dressed ratio", "avg force violation (N)"]
    for name, result in results.items():
        s = summarize(result.records)["all"]
        row = cells[result.label or name]
        assert row[1] == f"{s['dressed_ratio_mean']:.3f} ± {s['dressed_ratio_std']:.3f}"
        assert row[2] == f"{s['force_violation_mean']:.3f} ± {s['force_violation_std']:.3f}"
        assert row[3:6] == [f"{s['stop_rate']:.1%}", f"{s['success_rate']:.1%}",
                            per_region(result.sim_b_trajectories)]  # fmt: skip
    # by hand: vision_only's violation is the mean of its region means, (0.2 + 3 * 1) / 4
    assert cells["vision_only"][2].startswith("0.800 ± ")
    assert cells["vision_only"][3] == "75.0%"  # 3 of 4 regions stop every episode
    assert cells["FCVP (ours)"][1].startswith("0.750 ± ")
    # the infeasible-step ratio only for the method whose records have it
    assert cells["FCVP (ours)"][6] == "12.5%"
    assert cells["vision_only"][6] == cells["random"][6] == "-"
    # the per-region table below, by label
    assert "| FCVP (ours) | **all regions** | 12 |" in text
    assert "| vision_only | forward | 2 |" in text


def test_paper_columns_only_when_paper_is_given(written, tmp_path):
    _, results, paths = written
    cells = _table_rows(paths["table"])
    assert cells["method"][-3:] == ["paper: dressed ratio", "paper: avg force violation",
                                    "paper: sim-B trajectories per region"]  # fmt: skip
    assert cells["FCVP (ours)"][-3:] == ["0.74 ± 0.29", "2.65", "225"]
    assert cells["vision_only"][-3:] == ["0.77", "45.45", "-"]
    assert cells["random"][-3:] == ["-", "-", "-"]
    plain = write_figure(tmp_path, results, {"split": "train"})
    cells = _table_rows(plain["table"])
    assert len(cells["method"]) == 7 and "paper" not in plain["table"].read_text()
    assert "tau" not in plain["table"].read_text().splitlines()[0]


def test_csvs_have_every_episode_and_step_with_the_policy_first(written):
    _, results, paths = written
    with open(paths["episodes"]) as f:
        rows = list(csv.DictReader(f))
    assert next(iter(rows[0])) == "policy"
    assert [r["policy"] for r in rows] == [n for n, r in results.items() for _ in r.records]
    assert [r["fcvp_infeasible_ratio"] for r in rows].count("") == 23  # 11 + 12 non-FCVP
    with open(paths["forces"]) as f:
        steps = list(csv.DictReader(f))
    assert len(steps) == sum(r["steps"] for m in results.values() for r in m.records)
    assert list(steps[0]) == ["policy", "episode", "step", *FORCE_COLUMNS]


def test_metrics_round_trip_and_replot_rewrites_the_same_folder(written, tmp_path):
    out, results, paths = written
    metrics = json.loads(paths["metrics"].read_text())
    assert metrics["meta"] == META and metrics["paper"] == PAPER
    assert list(metrics["methods"]) == list(results)
    for name, result in results.items():
        m = metrics["methods"][name]
        assert m["summary"] == summarize(result.records)
        assert m["sim_b_trajectories"] == result.sim_b_trajectories
    loaded = load_figure(out)
    assert loaded["meta"] == META and loaded["paper"] == PAPER
    for name, result in results.items():
        back = loaded["results"][name]
        assert back.records == result.records and back.label == (result.label or name)
        for a, b in zip(back.forces, result.forces, strict=True):
            np.testing.assert_allclose(a["force"], b["force"], rtol=1e-5)
    copy = tmp_path / "copy"
    copy.mkdir()
    for kind in ("episodes", "forces", "metrics"):
        (copy / FILES[kind]).write_bytes(paths[kind].read_bytes())
    again = replot(copy)
    assert again["table"].read_text() == paths["table"].read_text()
    assert json.loads(again["metrics"].read_text()) == metrics
    assert again["tradeoff"].stat().st_size > 10_000


def test_comparison_rows_are_the_tables_numbers():
    results = _results()
    rows = comparison_rows(results)
    assert [r["method"] for r in rows] == list(results)
    assert rows[1]["force_violation_mean"] == pytest.approx(0.8)
    assert rows[0]["infeasible_ratio"] == 0.125 and rows[2]["infeasible_ratio"] is None
    assert "paper_dressed_ratio" not in rows[0]
    with_paper = comparison_rows(results, PAPER)
    assert with_paper[1]["paper_force_violation"] == 45.45
    assert with_paper[2]["paper_dressed_ratio"] is None


def test_bad_input_raises(tmp_path):
    results = _results()
    results["random"].forces.pop()
    with pytest.raises(ValueError, match="random: 12 records but 11 force series"):
        write_figure(tmp_path, results, META)
    with pytest.raises(ValueError, match="no methods"):
        comparison_rows({})
    twin = _results()
    twin["random"].label = "vision_only"
    with pytest.raises(ValueError, match="share a label"):
        comparison_rows(twin)
    assert not (tmp_path / FILES["table"]).exists()
