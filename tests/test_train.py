"""``fcvp-rl train``: every training config runs on a tiny budget, resumes, publishes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from fcvp_rl.core.checkpoint import load_checkpoint
from fcvp_rl.models.policies import load_policy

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
    more = "method.budgets.smoke.dagger.iterations=3"
    done = _train(f"method={method}", *TINY, more, "resume=true", f"publish={tmp_path / 'pub'}",
                  f"hydra.run.dir={run}", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    meta = load_checkpoint(run / "dagger" / "last.pt", "dagger")["meta"]
    assert meta["iteration"] == 3 and meta["transitions"] == 3 * 5 * 2
    assert (tmp_path / "pub" / "policy.pt").is_file()
    assert list((tmp_path / "pub" / "logs").rglob("*.csv"))


def test_a_bad_config_key_and_an_unknown_method_are_clear_errors(tmp_path: Path) -> None:
    done = _train(*TINY, "+method.budgets.smoke.dagger.iteratons=3", cwd=tmp_path)
    assert done.returncode != 0 and "iteratons" in done.stderr
    done = _train(*TINY, "method=nope", cwd=tmp_path)
    assert done.returncode != 0 and "nope" in done.stderr


@pytest.mark.parametrize("method", ["fcvp", "force_only", "vision_random"])
def test_a_method_without_a_trainer_names_the_parts_to_train(tmp_path: Path, method) -> None:
    done = _train(*TINY, f"method={method}", cwd=tmp_path)
    assert done.returncode != 0 and "trains nothing of its own" in done.stderr
    assert "train-force-model" in done.stderr


def test_the_force_model_is_a_part_not_a_method(tmp_path: Path) -> None:
    """``force_model`` is no method: neither ``train`` nor ``eval`` composes it."""
    for command in ("train", "eval"):
        args = [sys.executable, "-m", "fcvp_rl", command, "method=force_model"]
        done = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=120)
        assert done.returncode != 0 and "force_model" in done.stderr


@pytest.mark.parametrize("scale", ["smoke", "cpu", "paper"])
def test_every_budget_maps_onto_its_trainers_configs(scale: str) -> None:
    """Each trained method's budget at every scale, and the force model's, builds its
    dataclasses (a misspelt key would fail only hours into a cpu or paper run otherwise)."""
    from omegaconf import OmegaConf

    from fcvp_rl.algos.dagger import DAggerConfig
    from fcvp_rl.algos.force_regression import ForceTrainConfig
    from fcvp_rl.algos.sac import SACConfig
    from fcvp_rl.baselines import get_method, list_methods
    from fcvp_rl.training.schemas import structured
    from fcvp_rl.training.vision import SAC_NETWORK_OPTIONS

    configs = Path(__file__).parents[1] / "configs"
    for name in list_methods():
        budgets = OmegaConf.load(configs / "method" / f"{name}.yaml").get("budgets")
        assert (budgets is not None) == get_method(name).has_trainer(), name
        if budgets is not None:
            assert scale in budgets, (name, scale)
    vision = OmegaConf.to_container(
        OmegaConf.load(configs / "method" / "vision_only.yaml").budgets[scale]
    )
    structured(DAggerConfig, vision["dagger"], "dagger")
    sac = {k: v for k, v in vision["sac"].items() if k not in SAC_NETWORK_OPTIONS}
    if sac.get("total_frames", 0):
        structured(SACConfig, sac, "sac")
    force = OmegaConf.to_container(OmegaConf.load(configs / "force_model.yaml").budgets[scale])
    structured(ForceTrainConfig, force, "force_model")


@pytest.mark.parametrize("mode", ["shared_encoder", "end_to_end"])
def test_vision_sac_fine_tuning_stores_the_geometry_and_trains_the_actor(
    tmp_path: Path, mode: str
) -> None:
    """The vision trainer's SAC stage end to end (``budgets.<scale>.sac``): the buffer
    holds the clouds and their geometry (no feature: the shared encoder computes it in
    each update), and the actor's PointNet++ below its output layer learns."""
    from types import SimpleNamespace

    from fcvp_rl.core.checkpoint import save_checkpoint
    from fcvp_rl.envs import DressingEnv
    from fcvp_rl.models.policies import PolicyConfig, make_actor, policy_config_dict
    from fcvp_rl.training.vision import fine_tune

    torch.manual_seed(0)
    policy, actor = PolicyConfig(), make_actor()
    start = save_checkpoint(tmp_path / "start.pt", "policy", {"policy": policy_config_dict(policy)},
                            {"actor": actor.state_dict()})  # fmt: skip
    sac = {"total_frames": 20, "frames_per_batch": 10, "init_random_frames": 10,
           "batch_size": 8, "updates_per_batch": 2, "buffer_size": 100, "eval_every": 0,
           "checkpoint_every": 0, "logger": ""}  # fmt: skip
    sac["shared_encoder"] = mode == "shared_encoder"

    def make_env():
        env = DressingEnv(num_envs=2, garments=("gown",), settle_steps=3, substeps=10, horizon=10)
        return env.policy_view()

    cfg = SimpleNamespace(seed=0, resume=False, progress=False)
    result = fine_tune(cfg, sac, policy, start, make_env, None, None, tmp_path)
    assert result["updates"] == 4  # two batches, both past the random frames
    ckpt = load_checkpoint(tmp_path / "sac" / "last.pt", "sac")
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
    buffer.loads(tmp_path / "sac" / ckpt["state"]["buffer"])
    stored = set(buffer[:].keys())  # noqa: SIM118 (a TensorDict)
    assert {"pointcloud", "geometry"} <= stored and "actor_feature" not in stored
    assert buffer[:]["next", "geometry", "sa0", "neighbours"].dtype == torch.int16
    trained = ckpt["state"]["actor"]
    key = next(k for k in trained if ".net.sa.0." in k)
    assert not torch.equal(trained[key], actor.state_dict()[key])  # the trunk moved


def test_a_head_adapts_to_a_new_domain_from_its_trained_weights(tmp_path: Path) -> None:
    """``env=sim_c method.checkpoint_path=<a sim-B head>``: fine-tuning by RL in the new
    domain starts from the head (no sim-A stage); without the head, sim C is refused."""
    pi_v = Path(__file__).resolve().parents[1] / "results/vision_only_cpu/policy.pt"
    common = ["method=multimodal_safe_rl", f"method.policy_path={pi_v}", *TINY]
    done = _train(*common, "env=sim_b", f"hydra.run.dir={tmp_path / 'b'}", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    head = tmp_path / "b" / "policy.pt"
    done = _train(*common, "env=sim_c", f"method.checkpoint_path={head}",
                  f"hydra.run.dir={tmp_path / 'c'}", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    card = json.loads((tmp_path / "c" / "train.json").read_text())["result"]
    assert "pretrain" not in card and card["finetune"]["frames"] == 20
    adapted = load_checkpoint(tmp_path / "c" / "policy.pt", "sac")
    assert adapted["config"]["policy"]["init_from"] == str(head)
    done = _train(*common, "env=sim_c", f"hydra.run.dir={tmp_path / 'x'}", cwd=tmp_path)
    assert done.returncode != 0 and "method.checkpoint_path=<head>" in done.stderr
