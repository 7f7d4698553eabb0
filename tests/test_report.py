"""The comparison's artefacts (``fcvp_rl.reporting.report``) from synthetic evaluation outputs."""

from __future__ import annotations

import csv
import json
import math
import struct

import numpy as np
import pytest

from fcvp_rl.core.metrics import cell, episode_metrics
from fcvp_rl.core.paper import PAPER_SIM2SIM
from fcvp_rl.core.stats import summarize
from fcvp_rl.reporting.figure_card import COST_COLUMNS, paper_claims
from fcvp_rl.reporting.files import DISCUSSION, FILES
from fcvp_rl.reporting.folder_data import TemplateError
from fcvp_rl.reporting.prose import TEMPLATE
from fcvp_rl.reporting.report import (
    MethodResult,
    load_figure,
    method_metrics,
    replot,
    write_card,
    write_figure,
)
from fcvp_rl.reporting.tables import FORCE_COLUMNS

META = {"split": "heldout", "physics": "sim_b", "tau": 5.5, "safety_limit": 15.0,
        "seeds": [0, 1], "command": "fcvp-rl figure seeds=[0,1]", "commit": "abc1234"}  # fmt: skip
PAPER = {"fcvp": {"dressed_ratio": 0.74, "dressed_ratio_std": 0.29, "force_violation": 2.65,
                  "sim_b_trajectories": 225},
         "vision_only": {"dressed_ratio": 0.77, "force_violation": 45.45}}  # fmt: skip
HORIZON = 12


def per_region(total: int) -> str:
    """The table's trajectory cell: the total over the 4 regions and its share of each."""
    return f"{total} ({total / 4:.0f})" if total else "0"


def _method(ratios, peaks, fcvp: bool = False, seed: int = 0) -> MethodResult:
    """Records and forces: ``ratios[g]`` / ``peaks[g]`` are region g's episodes (a force
    series of ``HORIZON`` steps around 3 N with one step at the peak), for 2 seeds."""
    rng = np.random.default_rng(seed)
    records, forces = [], []
    for s in (0, 1):
        for region, (rs, ps) in enumerate(zip(ratios, peaks, strict=True)):
            for r, p in zip(rs, ps, strict=True):
                force = rng.uniform(2, 4, HORIZON)
                force[HORIZON // 2] = p
                ratio = np.linspace(0, r, HORIZON)
                m = episode_metrics(force.tolist(), ratio.tolist(), (ratio > 0.8).tolist(),
                                    5.5, 15.0, HORIZON)  # fmt: skip
                record = dict(episode=len(records) % 12, seed=s, region=region, stopped=False,
                              steps=HORIZON, **m)  # fmt: skip
                if fcvp:
                    record |= dict(fcvp_infeasible_ratio=0.125, fcvp_decision_time_s=0.02)
                records.append(record)
                forces.append({k: (force * (1 + i)).tolist() for i, k in enumerate(FORCE_COLUMNS)})
    return MethodResult(records, forces, 225 if fcvp else 0, sim_b_frames=15694 if fcvp else 0)


def _results() -> dict[str, MethodResult]:
    fcvp = _method([[0.5, 0.6, 0.7], [0.6, 0.7, 0.8], [0.7, 0.8, 0.9], [0.8, 0.9, 1.0]],
                   [[5.0, 6.0, 7.0]] * 4, fcvp=True)  # fmt: skip
    fcvp.label = "FCVP (ours)"
    # region 0 has 2 episodes: the mean of region means is not the pooled mean
    vision = _method([[0.9, 0.9], [0.8] * 3, [0.7] * 3, [0.6] * 3],
                     [[5.0, 40.0], [60.0] * 3, [70.0] * 3, [80.0] * 3], seed=1)  # fmt: skip
    random = _method([[0.2, 0.3, 0.4]] * 4, [[20.0, 30.0, 40.0]] * 4, seed=2)
    return {"fcvp": fcvp, "vision_only": vision, "random": random}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("figure")
    results = _results()
    return out, results, write_figure(out, results, META, PAPER, resamples=200)


def _table_rows(path, protocol: str) -> dict[str, list[str]]:
    """One protocol's comparison table's cells by method label."""
    text = path.read_text().split(f"#### Protocol `{protocol}`")[1].split("###")[0]
    rows = [line.strip("|").split(" | ") for line in text.splitlines() if line.startswith("| ")]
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


def test_tables_have_both_protocols_with_intervals(written):
    _, results, paths = written
    text = paths["table"].read_text()
    title = text.splitlines()[0]
    assert "`heldout`" in title and "sim_b" in title and "5.5 N" in title
    assert "22-24 episodes per method over 2 seeds" in title
    metrics = json.loads(paths["metrics"].read_text())
    for protocol, first in (("paper", "would stop"), ("robot", "stop rate")):
        cells = _table_rows(paths["table"], protocol)
        assert cells["method"][:3] == ["method", "dressed ratio", "avg force violation (N)"]
        assert first in cells["method"]
        for name, result in results.items():
            s = metrics["methods"][name]["summary"]["all"][protocol]
            row = cells[result.label or name]
            assert row[1] == cell(s["dressed_ratio"]) and row[2] == cell(s["force_violation"])
            assert row[3] == cell(s["force_violation_iqm"])
            assert " [" in row[1]  # an interval
    paper = _table_rows(paths["table"], "paper")
    # by hand: vision_only's dressed ratio is the mean of its region means
    assert paper["vision_only"][1].startswith(f"{(0.9 + 0.8 + 0.7 + 0.6) / 4:.3f} [")
    assert paper["vision_only"][5] == "87.5% [75.0%, 100.0%]"  # would stop: 7 of 8 per seed
    robot = _table_rows(paths["table"], "robot")
    assert robot["FCVP (ours)"][4].startswith("0.0%")  # never past 15 N: never stopped
    # the paper's numbers and FCVP's infeasible steps, only where there are some
    assert paper["FCVP (ours)"][-4:] == ["12.5% [12.5%, 12.5%]", "0.74 ± 0.29", "2.65", "225"]
    assert paper["vision_only"][-4:] == ["-", "0.77", "45.45", "-"]
    assert paper["random"][-5:] == [per_region(0), "-", "-", "-", "-"]
    # the per-region table below, by label
    assert "| FCVP (ours) | **all regions** | 24 |" in text
    assert "| vision_only | forward | 4 |" in text


def test_paper_columns_only_when_paper_is_given(written, tmp_path):
    _, results, _ = written
    plain = write_figure(tmp_path, results, {"split": "train"}, resamples=0)
    assert "paper:" not in plain["table"].read_text().split("### Per region")[0]
    assert "tau" not in plain["table"].read_text().splitlines()[0]


def test_csvs_have_every_episode_and_step_with_the_policy_first(written):
    _, results, paths = written
    with open(paths["episodes"]) as f:
        rows = list(csv.DictReader(f))
    assert next(iter(rows[0])) == "policy"
    assert [r["policy"] for r in rows] == [n for n, r in results.items() for _ in r.records]
    assert [r["fcvp_infeasible_ratio"] for r in rows].count("") == 46  # 22 + 24 non-FCVP
    with open(paths["forces"]) as f:
        steps = list(csv.DictReader(f))
    assert len(steps) == HORIZON * len(rows)
    assert list(steps[0]) == ["policy", "seed", "episode", "step", *FORCE_COLUMNS]


def test_metrics_round_trip_and_replot_rewrites_the_same_folder(written, tmp_path):
    out, results, paths = written
    metrics = json.loads(paths["metrics"].read_text())
    assert metrics["meta"] == META and metrics["paper"] == PAPER
    assert list(metrics["methods"]) == list(results)
    for name, result in results.items():
        m = metrics["methods"][name]
        assert m["summary"] == summarize(result.records, resamples=200)
        assert m["sim_b_trajectories"] == result.sim_b_trajectories
        assert m["sim_b_frames"] == result.sim_b_frames
    assert "| sim-B frames |" in paths["table"].read_text()
    assert _table_rows(paths["table"], "paper")["FCVP (ours)"][10] == "15694"
    loaded = load_figure(out)
    assert loaded["meta"] == META and loaded["paper"] == PAPER
    for name, result in results.items():
        back = loaded["results"][name]
        assert back.records == result.records and back.label == (result.label or name)
        assert back.sim_b_frames == result.sim_b_frames
        for a, b in zip(back.forces, result.forces, strict=True):
            np.testing.assert_allclose(a["force"], b["force"], rtol=1e-5)
    copy = tmp_path / "copy"
    copy.mkdir()
    for kind in ("episodes", "forces", "metrics"):
        (copy / FILES[kind]).write_bytes(paths[kind].read_bytes())
    again = replot(copy, resamples=200)
    assert again["table"].read_text() == paths["table"].read_text()
    assert json.loads(again["metrics"].read_text()) == metrics
    assert again["tradeoff"].stat().st_size > 10_000


def test_card_is_generated_from_metrics_and_renders_its_discussion(written, tmp_path):
    _, results, paths = written
    card = paths["card"].read_text()
    assert card.startswith("# Methods compared in sim_b")
    assert "fcvp-rl figure seeds=[0,1]" in card and "`abc1234`" in card
    assert paths["table"].read_text() in card
    # FCVP against each method, from the intervals: far lower violation than vision_only
    assert ("FCVP (ours)'s average force violation (paper) " in card
            and "lower than vision_only's" in card)  # fmt: skip
    assert card.rstrip().endswith(DISCUSSION)
    copy = tmp_path / "card"
    copy.mkdir()
    (copy / FILES["metrics"]).write_bytes(paths["metrics"].read_bytes())
    (copy / FILES["card"]).write_text("stale numbers 0.123\n" + DISCUSSION + "\nBy hand.\n")
    # a discussion with no template would be lost: refused, the card left as it was
    with pytest.raises(TemplateError, match="write the discussion there"):
        write_card(copy)
    assert "By hand." in (copy / FILES["card"]).read_text()
    (copy / TEMPLATE).write_text(
        "FCVP: {{ fcvp.paper.force_violation }} N, "
        "{{ compare fcvp vision_only paper.force_violation }}.\n"
    )
    text = write_card(copy).read_text()
    assert "0.123" not in text and text.split(DISCUSSION)[0] == card.split(DISCUSSION)[0]
    assert text.endswith("N, lower, the intervals apart.\n")
    (copy / TEMPLATE).write_text("FCVP's violation is 0.123 N.\n")  # a literal: refused
    with pytest.raises(TemplateError, match=r"card.template.md:1: '0.123' is literal"):
        write_card(copy)


def test_bad_input_raises(tmp_path):
    results = _results()
    results["random"].forces.pop()
    with pytest.raises(ValueError, match="random: 24 records but 23 force series"):
        write_figure(tmp_path, results, META)
    with pytest.raises(ValueError, match="no methods"):
        method_metrics({})
    twin = _results()
    twin["random"].label = "vision_only"
    with pytest.raises(ValueError, match="share a label"):
        method_metrics(twin)
    assert not (tmp_path / FILES["table"]).exists()


def test_the_infeasible_excess_column_only_where_fcvp_recorded_it(written, tmp_path):
    _, results, paths = written
    assert "excess over tau" not in paths["table"].read_text()  # no record has it
    for i, record in enumerate(results["fcvp"].records):  # one episode had no such step
        record["fcvp_infeasible_excess_n"] = math.nan if i == 0 else 0.5 * (i % 3)
    out = write_figure(tmp_path, results, {"split": "heldout"}, resamples=0)
    paper = _table_rows(out["table"], "paper")
    column = paper["method"].index("infeasible: excess over tau (N)")
    summary = json.loads(out["metrics"].read_text())["methods"]["fcvp"]["summary"]["all"]
    assert paper["FCVP (ours)"][column] == cell(summary["fcvp"]["infeasible_excess_n"])
    assert np.isfinite(summary["fcvp"]["infeasible_excess_n"]["value"])  # the NaN left out
    assert paper["vision_only"][column] == "-"


def test_training_cost_and_training_seeds_are_columns_that_round_trip(tmp_path):
    results = _results()
    results["fcvp"].training_cost = {"violation_sum": 1234.56, "limit_passes": 7,
                                     "peak_force": 21.04}  # fmt: skip
    results["vision_only"].training_cost = {"violation_sum": 0.0, "limit_passes": 0,
                                            "peak_force": 0.0}  # fmt: skip
    results["fcvp"].train_seeds = 3
    paths = write_figure(tmp_path, results, META, None, resamples=0)
    cells = _table_rows(paths["table"], "paper")
    head = cells["method"]
    columns = [head.index(h) for h, _, _ in COST_COLUMNS]
    assert [cells["FCVP (ours)"][c] for c in columns] == ["1234.6", "7", "21.0"]
    assert [cells["vision_only"][c] for c in columns] == ["0.0", "0", "0.0"]
    assert [cells["random"][c] for c in columns] == ["-", "-", "-"]  # unknown
    seeds = head.index("training seeds")
    assert (cells["FCVP (ours)"][seeds], cells["random"][seeds]) == ("3", "1")
    text = paths["table"].read_text()
    assert "Sim-B cost:" in text and "cover retraining" in text
    back = load_figure(tmp_path)["results"]
    assert back["fcvp"].training_cost == results["fcvp"].training_cost
    assert back["fcvp"].train_seeds == 3 and back["random"].train_seeds == 1


def test_the_paper_claims_table_says_no_where_a_baseline_lies_below_fcvp():
    def row(label, violation, ratio=0.7, count=0):
        entry = {"force_violation": {"value": violation, "ci": [violation - 0.1, violation + 0.1]},
                 "dressed_ratio": {"value": ratio, "ci": [ratio - 0.05, ratio + 0.05]}}  # fmt: skip
        return {"label": label, "sim_b_trajectories": count, "sim_b_frames": count * 100,
                "summary": {"all": {"paper": entry}}}  # fmt: skip

    methods = {"fcvp": row("FCVP", 0.5, count=180), "vision_only": row("VO", 1.0, ratio=0.9),
               "force_only": row("FO", 0.55), "multimodal": row("MM", 1.0, count=400),
               "force_residual": row("FR", 1.0, count=400),
               "multimodal_safe_rl": row("SL", 0.1, count=800)}  # fmt: skip
    claims = {c: (p, o) for c, p, o in paper_claims({"methods": methods, "paper": PAPER_SIM2SIM})}
    lowest = claims["FCVP's average violation is the lowest"]
    assert lowest == ("yes: 2.65 against 4.83-45.45", "no: SL lies wholly below FCVP")
    assert claims["FCVP dresses about as much as Vision Only"][1].startswith("no: lower")
    assert claims["SAC-Lagrangian violates least among the baselines"][1] == (
        "lowest point estimate: SL; SAC-Lagrangian wholly below VO, FO, MM, FR of the 4 "
        "other baselines"
    )
    data = claims["The RL baselines use far more sim-B trajectories than FCVP"][1]
    assert data == "100-200 per region against FCVP's 45 (frames: 40000-80000 against 18000)"
    del methods["force_only"]  # a study of some of the paper's methods: no claims table
    assert paper_claims({"methods": methods, "paper": PAPER_SIM2SIM}) == []
