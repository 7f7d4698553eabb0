"""fcvp_rl.engine.diagnose: a force model's ranking and thresholding of candidates against the
oracle's; the oracle scored as a model is perfect, a constant ranks nothing."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import torch
from omegaconf import OmegaConf

from fcvp_rl.apps.diagnose import run
from fcvp_rl.engine.diagnose import sample_states, scores
from fcvp_rl.envs import DressingEnv
from fcvp_rl.models.oracle import SimulatorForceModel

FAST = dict(settle_steps=3, substeps=10)
CONFIG = Path(__file__).resolve().parents[1] / "configs" / "diagnose.yaml"


class Constant:
    """A stand-in force model: the same force for every candidate."""

    in_keys = ["pointcloud", "point_class", "point_mask", "force_history"]
    config = SimpleNamespace(past_actions=0)

    def encode(self, pointcloud, point_class, point_mask, geometry=None):
        return pointcloud.new_zeros(pointcloud.shape[0], 1)

    def predict(self, latent, force_history, actions, past_actions=None):
        mean = torch.full(actions.shape[:-1], 1.0)
        return mean, torch.zeros_like(mean)


def toward(td):
    """A deterministic stand-in actor: up the arm."""
    pull = 20 * (torch.tensor([0.3, 0.3, 1.25]) - td["gripper_pos"])
    loc = torch.cat([pull.clamp(-2, 2), torch.zeros_like(pull)], -1)
    return td.set("loc", loc).set("scale", torch.full_like(loc, 0.5))


def small_env(**options) -> DressingEnv:
    return DressingEnv(num_envs=2, garments=("gown",), regions=(0,), horizon=4, seed=1,
                       **FAST, **options)  # fmt: skip


def test_the_oracle_scored_as_a_model_is_perfect_and_a_constant_ranks_nothing():
    env = small_env()
    rows = sample_states(env, toward, SimulatorForceModel(env), every=2, num_candidates=6)
    assert rows["true"].shape == (4, 6) and rows["current"].shape == (4,)  # steps 0, 2
    assert rows["passed"].dtype == torch.bool and not rows["passed"].any()  # far below 15 N
    assert torch.equal(rows["predicted"], rows["true"])
    tau = float(rows["true"].median())
    perfect = scores(rows, tau)["model"]
    assert perfect["l1"] == 0 and perfect["regret_force"] == 0 and perfect["regret_log_prob"] == 0
    assert perfect["precision"] == perfect["recall"] == 1.0 and perfect["spearman_median"] == 1.0
    flat = scores(sample_states(small_env(), toward, Constant(), every=2, num_candidates=6), tau)
    assert math.isnan(flat["model"]["spearman_median"]) and flat["model"]["spearman_defined"] == 0
    # every candidate predicted feasible: the pick is the most likely, the oracle's no likelier
    assert flat["model"]["regret_log_prob"] <= 0 and flat["persistence"]["states"] == 4


def test_a_state_after_the_safety_limit_is_marked_passed():
    limit = 1e-6  # every touch of the arm passes it
    env = small_env(tau=0.0, safety_limit=limit, stop_at_limit=False)  # no stop: 2 states a slot
    rows = sample_states(env, toward, Constant(), every=2, num_candidates=2)
    passed, over = rows["passed"].reshape(2, 2), (rows["current"] > limit).reshape(2, 2)
    assert torch.equal(passed, over.cummax(0).values) and passed.any()  # stays passed


def test_run_writes_the_card_metrics_and_plots(tmp_path, monkeypatch):
    from fcvp_rl.core.checkpoint import save_checkpoint
    from fcvp_rl.models.policies import PolicyConfig, make_actor, policy_config_dict

    torch.manual_seed(0)
    policy = tmp_path / "policy.pt"
    save_checkpoint(policy, kind="policy", config={"policy": policy_config_dict(PolicyConfig())},
                    state={"actor": make_actor().state_dict()})  # fmt: skip
    monkeypatch.setattr("fcvp_rl.apps.diagnose.load_force_model", lambda path, device: Constant())
    cfg = OmegaConf.merge(
        OmegaConf.load(CONFIG),
        {"env": {"physics": {"name": "sim_b"}, "tau": 2.0, "horizon": 4, **FAST},
         "force_model": "stand-in.pt", "policy": str(policy), "garments": ["gown"],
         "regions": [0], "num_envs": 2, "every": 3, "num_candidates": 4},
    )  # fmt: skip
    del cfg["defaults"]
    result = run(cfg, out=tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["meta"]["states"] == result["meta"]["states"] > 0
    assert set(saved["scores"]) == {"model", "persistence", "mean"}
    assert saved["scores_before_limit"] == saved["scores"]  # nothing near 15 N here
    assert saved["meta"]["states_before_limit"] == saved["meta"]["states"]
    card = (tmp_path / "card.md").read_text()
    assert "| persistence |" in card and "tau = 2.0 N" in card
    assert f"`fcvp-rl diagnose` at commit {saved['meta']['git_commit']}" in card
    for png in ("predicted_vs_true.png", "spearman_hist.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"


def test_the_config_needs_a_force_model():
    assert OmegaConf.is_missing(OmegaConf.load(CONFIG), "force_model")
