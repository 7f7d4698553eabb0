"""``fcvp-rl figure``: the comparison pipeline writes every artefact, from a trained
pipeline (smoke scale, tiny budgets) or from the committed checkpoints."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fcvp_rl.baselines import list_methods
from fcvp_rl.report import FILES

REPO = Path(__file__).resolve().parents[1]
TINY = ["env.horizon=4", "+env.settle_steps=3", "num_envs=4", "progress=false"]


def fcvp_rl_figure(*args: str, cwd) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "fcvp_rl", "figure", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=900)  # fmt: skip


def check_artefacts(run: Path, methods: list[str]) -> dict:
    for name in [*FILES.values(), "config.yaml"]:
        assert (run / name).is_file() and (run / name).stat().st_size > 0, name
    for png in ("tradeoff.png", "force_density.png", "force_box.png"):
        assert (run / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    metrics = json.loads((run / "metrics.json").read_text())
    assert list(metrics["methods"]) == methods
    table = (run / "table.md").read_text()
    for name in methods:
        assert f"| {name} |" in table
    return metrics


def test_figure_smoke_trains_every_part_and_writes_every_artefact(tmp_path):
    run = tmp_path / "run"
    stages = '["env.horizon=4","+env.settle_steps=3"]'
    proc = fcvp_rl_figure("scale=smoke", f"stage_overrides={stages}", *TINY,
                          f"hydra.run.dir={run}", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    defaults = ["fcvp", "vision_only", "vision_random", "force_only", "multimodal",
                "force_residual", "multimodal_safe_rl"]  # fmt: skip
    assert sorted(defaults) == list_methods()  # the figure's default list: every method
    metrics = check_artefacts(run, defaults)
    meta = metrics["meta"]
    assert meta["train"] and meta["split"] == "heldout" and meta["physics"] == "sim_b"
    assert len(meta["stages"]) == 6  # vision policy, data, force model, three RL heads
    for part in ("vision_policy", "force_model", "multimodal", "force_residual"):
        assert Path(meta["parts"][part]).is_file() and str(run) in meta["parts"][part]
    trajectories = {k: m["sim_b_trajectories"] for k, m in metrics["methods"].items()}
    assert trajectories["vision_only"] == 0 and trajectories["fcvp"] == 8  # collect size=smoke
    assert trajectories["multimodal"] > 0 and trajectories["force_only"] == trajectories["fcvp"]
    # resume=true on the same folder: every stage is done, so only the evaluation runs
    proc = fcvp_rl_figure("scale=smoke", f"stage_overrides={stages}", *TINY, "resume=true",
                          "methods=[fcvp,multimodal]", f"hydra.run.dir={run}",
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    again = check_artefacts(run, ["fcvp", "multimodal"])["meta"]
    assert again["stages"] == []
    for part in ("vision_policy", "force_model", "multimodal"):
        assert again["parts"][part] == meta["parts"][part]


def test_figure_from_committed_checkpoints_evaluates_only(tmp_path):
    run = tmp_path / "run"
    proc = fcvp_rl_figure("scale=smoke", "train=false", "methods=[fcvp,vision_only,force_only]",
                          "paper=false", *TINY, f"hydra.run.dir={run}", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = check_artefacts(run, ["fcvp", "vision_only", "force_only"])
    parts = metrics["meta"]["parts"]
    assert parts["vision_policy"] == str(REPO / "results/vision_only_cpu/policy.pt")
    assert metrics["meta"]["stages"] == [] and metrics["paper"] is None
    assert metrics["methods"]["fcvp"]["sim_b_trajectories"] == 180


@pytest.mark.parametrize(
    "overrides, message",
    [
        (("methods=[fcvp,fcpv]",), "unknown method 'fcpv'"),
        (("+method_options.fcvp.kapa=1",), "unknown key(s) ['kapa'] for method 'fcvp'"),
        (("+method_options.force_only.seed=1", "methods=[fcvp]"), "does not list"),
    ],
)
def test_figure_rejects_bad_methods_before_any_work(tmp_path, overrides, message):
    proc = fcvp_rl_figure("scale=smoke", *overrides, *TINY, f"hydra.run.dir={tmp_path}/run",
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode != 0 and message in proc.stderr
    assert not (tmp_path / "run" / "train").exists()
