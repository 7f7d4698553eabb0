"""Checkpoints: atomic writes, weights-only reads, clear errors for bad files."""

from __future__ import annotations

import pytest
import torch

from fcvp_rl.core.checkpoint import CheckpointError, load_checkpoint, load_state, save_checkpoint


def test_round_trip_and_atomic_replace(tmp_path):
    net = torch.nn.Linear(3, 2)
    path = save_checkpoint(tmp_path / "run" / "last.pt", "policy", {"hidden": 3},
                           {"net": net.state_dict()}, {"step": 7})  # fmt: skip
    payload = load_checkpoint(path, "policy")
    assert payload["meta"]["step"] == 7 and payload["config"] == {"hidden": 3}
    other = torch.nn.Linear(3, 2)
    load_state(other, payload["state"]["net"], path)
    assert torch.equal(other.weight, net.weight)
    assert not list(path.parent.glob("*.tmp"))


def test_bad_checkpoints_are_clear_errors(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "missing.pt", "policy")
    good = save_checkpoint(tmp_path / "good.pt", "policy", {}, {"w": torch.ones(3)})
    broken = tmp_path / "broken.pt"
    broken.write_bytes(good.read_bytes()[:50])
    with pytest.raises(CheckpointError, match="cannot read"):
        load_checkpoint(broken, "policy")
    with pytest.raises(CheckpointError, match="'policy' checkpoint, need"):
        load_checkpoint(good, ("sac", "dagger"))
    torch.save({"w": torch.ones(1)}, tmp_path / "plain.pt")
    with pytest.raises(CheckpointError, match="not an fcvp-rl checkpoint"):
        load_checkpoint(tmp_path / "plain.pt", "policy")
    with pytest.raises(CheckpointError, match="does not fit"):
        load_state(torch.nn.Linear(4, 2), torch.nn.Linear(3, 2).state_dict(), good)
