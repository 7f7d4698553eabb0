"""``fcvp-rl train``: every training config runs on a tiny budget, resumes, publishes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from fcvp_rl.checkpoint import load_checkpoint
from fcvp_rl.policies import load_policy

TINY = ["scale=smoke", "num_envs=2", "+env.substeps=10", "+env.settle_steps=3", "progress=false"]


def _train(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fcvp_rl", "train", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)  # fmt: skip


@pytest.mark.parametrize("method", ["vision_only"])
def test_train_runs_resumes_and_publishes(tmp_path: Path, method: str) -> None:
    run = tmp_path / "run"
    done = _train(f"method={method}", *TINY, f"hydra.run.dir={run}", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert load_checkpoint(run / "dagger" / "last.pt", "dagger")["meta"]["iteration"] == 2
    load_policy(run / "policy.pt")
    assert load_checkpoint(run / "sac" / "last.pt", "sac")["meta"]["frames"] == 20
    card = json.loads((run / "train.json").read_text())
    assert card["method"] == method and card["wall_s"] > 0
    assert card["result"]["policy_from"] in (str(run / "dagger" / "best.pt"),
                                             str(run / "sac" / "best.pt"))  # fmt: skip
    more = "scale.vision_only.dagger.iterations=3"
    done = _train(f"method={method}", *TINY, more, "resume=true", f"publish={tmp_path / 'pub'}",
                  f"hydra.run.dir={run}", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    meta = load_checkpoint(run / "dagger" / "last.pt", "dagger")["meta"]
    assert meta["iteration"] == 3 and meta["transitions"] == 3 * 5 * 2
    assert (tmp_path / "pub" / "policy.pt").is_file()
    assert list((tmp_path / "pub" / "logs").rglob("*.csv"))


def test_a_bad_config_key_and_an_unknown_method_are_clear_errors(tmp_path: Path) -> None:
    done = _train(*TINY, "scale.vision_only.dagger.iteratons=3", cwd=tmp_path)
    assert done.returncode != 0 and "iteratons" in done.stderr
    done = _train(*TINY, "method=nope", cwd=tmp_path)
    assert done.returncode != 0 and "nope" in done.stderr


@pytest.mark.parametrize("scale", ["smoke", "cpu", "paper"])
def test_every_scale_maps_onto_the_trainers_configs(scale: str) -> None:
    """Each budget block of every scale builds its dataclass (a misspelt key would fail
    only hours into a cpu or paper run otherwise)."""
    from omegaconf import OmegaConf

    from fcvp_rl.algos.dagger import DAggerConfig
    from fcvp_rl.algos.force_model import ForceTrainConfig
    from fcvp_rl.algos.sac import SACConfig
    from fcvp_rl.envs.config import as_dataclass
    from fcvp_rl.train import TRAINERS

    cfg = OmegaConf.to_container(
        OmegaConf.load(Path(__file__).parents[1] / "configs" / "scale" / f"{scale}.yaml")
    )
    assert set(TRAINERS) <= set(cfg) | {"name"}
    vision = cfg["vision_only"]
    as_dataclass(DAggerConfig, vision["dagger"], "dagger")
    sac = {k: v for k, v in vision["sac"].items() if k != "frozen_encoder"}
    if sac.get("total_frames", 0):
        as_dataclass(SACConfig, sac, "sac")
    as_dataclass(ForceTrainConfig, cfg["force_model"], "force_model")
