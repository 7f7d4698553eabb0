"""``fcvp-rl calibrate-tau``: tau is the percentile of per-step force in the trajectories
without a safety stop, on training bodies."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import torch

from fcvp_rl.data.dataset import DatasetError, example_transitions, write_dataset
from fcvp_rl.engine.calibrate import calibrate_tau


def _data(tmp_path, body: int = 3):
    # 3 trajectories of 100 steps: forces 0..9.9 N, 10..19.9 N (passes the limit), 0..9.9 N
    td = example_transitions(T=300)
    td["episode"][:, 0] = torch.arange(300) // 100
    td["body"][:, 0] = body
    force = (torch.arange(300) % 100).float() / 10 + 10 * (td["episode"][:, 0] == 1)
    td["next", "force"][:, 0] = force
    td["next", "safety_stop"][:, 0] = force > 15
    return write_dataset(tmp_path / "d", [td], {"force_key": "arm_force", "policy": "scripted"})


def test_tau_is_the_percentile_of_the_trajectories_without_a_stop(tmp_path):
    result = calibrate_tau(_data(tmp_path), percentile=90)
    assert (result["trajectories"], result["without_stop"], result["steps"]) == (3, 2, 200)
    # 0.0 .. 9.9 N twice: the stopped trajectory's 10-19.9 N are left out
    expected = torch.quantile((torch.arange(200) % 100).double() / 10, 0.9).item()
    assert result["tau"] == pytest.approx(expected, abs=1e-4)
    assert result["percentiles"]["p50"] == pytest.approx(4.95, abs=1e-4)
    assert result["policy"] == "scripted"


def test_held_out_bodies_and_bad_folders_are_refused(tmp_path):
    with pytest.raises(DatasetError, match="held-out bodies"):
        calibrate_tau(_data(tmp_path, body=40))
    with pytest.raises(DatasetError, match="no dataset"):
        calibrate_tau(tmp_path / "nothing")


def test_cli_writes_tau_json(tmp_path):
    data = _data(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "fcvp_rl", "calibrate-tau", f"data={data}",
                           f"hydra.run.dir={tmp_path}/run"], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "tau = p90 = " in proc.stdout
    result = json.loads((tmp_path / "run" / "tau.json").read_text())
    assert result["command"].startswith("fcvp-rl calibrate-tau data=")
    assert result["without_stop"] == 2
