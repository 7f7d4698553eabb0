"""``-m`` sweeps run through hydra's launcher plugin: ``hydra/launcher=submitit_local``
here, ``submitit_slurm`` on a cluster (the same jobs, submitted to Slurm). A figure's
stages as submitit jobs (``stage_launcher``): ``tests/test_study.py`` (the history
study)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

TINY = ["env.horizon=3", "+env.substeps=10", "+env.settle_steps=3", "num_envs=2"]


def test_a_two_seed_figure_sweep_runs_as_two_local_jobs(tmp_path):
    sweep = tmp_path / "sweep"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "fcvp_rl", "figure", "-m", "seed=0,1", "size=smoke",
         "train=false", "methods=[vision_only]", "paper=false", "progress=false", *TINY,
         "hydra/launcher=submitit_local", f"hydra.sweep.dir={sweep}"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    jobs = sorted((sweep / ".submitit").glob("[0-9]*"))
    assert len(jobs) == 2  # each job its own process, as submitit runs it
    for seed in (0, 1):
        meta = json.loads((sweep / str(seed) / "metrics.json").read_text())["meta"]
        assert meta["seeds"] == [seed] and meta["episodes"] == 4
    first, second = ((sweep / str(s) / "episodes.csv").read_text() for s in (0, 1))
    assert first != second  # the seed reached each job (another point-cloud noise)
