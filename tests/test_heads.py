"""The sim-B RL baselines' parts: heads over the frozen vision feature, the env transforms
they act behind, and the SAC options their fine-tuning uses."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from fcvp_rl.algos.sac import SACConfig, make_loss, make_optimizers, sac_update
from fcvp_rl.baselines.sim_b_heads import vision_transforms
from fcvp_rl.core.checkpoint import CheckpointError, save_checkpoint
from fcvp_rl.envs import DressingEnv
from fcvp_rl.models.heads import (
    HeadConfig,
    load_head_actor,
    make_head_actor,
    make_head_critic,
)
from fcvp_rl.models.policies import make_actor, vision_net
from fcvp_rl.transforms.vision import EXECUTED_KEY, ResidualAction

FAST = dict(settle_steps=3, substeps=10, garments=("gown",))


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def vision():
    torch.manual_seed(0)
    return make_actor().eval()


def head_config(vision, kind: str, **more) -> HeadConfig:
    net = vision_net(vision)
    scales = dict(init_scale=net.config.init_scale, min_scale=net.config.min_scale)
    return HeadConfig(kind=kind, feature_dim=net.net.feature_dim, **(scales | more))


def features_env(vision, residual_scale=None, num_envs=2):
    env = DressingEnv(num_envs=num_envs, horizon=4, **FAST)
    return TransformedEnv(env, vision_transforms(vision, residual_scale))


def test_the_env_with_vision_features_passes_check_env_specs(vision):
    env = features_env(vision, residual_scale=0.5)
    check_env_specs(env)
    td = env.reset()
    with torch.no_grad():
        direct = vision(td.select("pointcloud", "point_class", "point_mask"))
    assert torch.allclose(td["vision_action"], direct["loc"].tanh(), atol=1e-5)


def test_a_multimodal_head_starts_as_the_vision_policy(vision):
    env = features_env(vision)
    td = env.reset()
    td["force_history"] = 10 * torch.randn_like(td["force_history"])  # force cannot matter yet
    head = make_head_actor(head_config(vision, "multimodal"), vision_net(vision))
    with torch.no_grad():
        out = head(td.clone())
        direct = vision(td.select("pointcloud", "point_class", "point_mask"))
    assert torch.allclose(out["loc"], direct["loc"], atol=1e-5)
    assert torch.allclose(out["scale"], direct["scale"], atol=1e-5)


def test_the_residual_is_added_to_the_vision_action_and_clipped(vision):
    env = features_env(vision, residual_scale=0.5)
    td = env.reset()
    td["action"] = torch.tensor([[1.0, -1.0, 0.5, 0.0, 1.0, -0.2]] * 2)
    out = env.step(td)
    expected = (td["vision_action"] + 0.5 * td["action"]).clamp(-1, 1)
    assert torch.allclose(out["next", EXECUTED_KEY], expected)
    assert torch.equal(out["action"], td["action"])  # SAC learns the residual
    # clipping, exactly: a base at the edge plus a positive residual stays at the edge
    t = ResidualAction(scale=0.5)
    edge = TensorDict(action=torch.ones(1, 6), vision_action=torch.full((1, 6), 0.9),
                      batch_size=[1])  # fmt: skip
    assert torch.equal(t.inv(edge)["action"], torch.ones(1, 6))
    with pytest.raises(ValueError, match="positive"):
        ResidualAction(scale=0.0)


def test_a_residual_head_starts_at_zero(vision):
    head = make_head_actor(head_config(vision, "residual", init_scale=0.1))
    td = features_env(vision, residual_scale=0.5).reset()
    with torch.no_grad():
        out = head(td)
    assert torch.equal(out["loc"], torch.zeros_like(out["loc"]))
    assert torch.allclose(out["scale"], torch.full_like(out["scale"], 0.1), atol=1e-5)


def test_head_checkpoints_round_trip_and_bad_ones_are_clear(vision, tmp_path):
    config = head_config(vision, "multimodal")
    head = make_head_actor(config, vision_net(vision))
    with torch.no_grad():
        head.module[0].module.mlp[-1].bias.fill_(0.3)  # off its initial values
    path = tmp_path / "policy.pt"
    save_checkpoint(path, "sac", {"policy": {"head": config.to_dict()}},
                    {"actor": head.state_dict()}, {"episodes": 7})  # fmt: skip
    loaded = load_head_actor(path)
    td = features_env(vision).reset()
    with torch.no_grad():
        assert torch.allclose(loaded(td.clone())["loc"], head(td.clone())["loc"])
    vision_ckpt = tmp_path / "vision.pt"
    save_checkpoint(vision_ckpt, "sac", {"policy": {}}, {"actor": {}})
    with pytest.raises(CheckpointError, match="no head config"):
        load_head_actor(vision_ckpt)
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError):
        load_head_actor(path)
    with pytest.raises(ValueError, match="kind"):
        HeadConfig(kind="linear", feature_dim=4)


def test_critic_warmup_moves_the_critics_only(vision):
    config = head_config(vision, "multimodal")
    actor = make_head_actor(config, vision_net(vision))
    loss = make_loss(SACConfig(target_entropy=-6.0), actor, make_head_critic(config))
    optimizers = make_optimizers(SACConfig(), loss)
    B, F = 32, config.feature_dim
    obs = dict(actor_feature=torch.randn(B, F), force_history=torch.randn(B, 5, 3))
    batch = TensorDict(
        {**obs, "action": torch.rand(B, 6) * 2 - 1,
         "next": {**obs, "reward": torch.randn(B, 1), "done": torch.zeros(B, 1, dtype=torch.bool),
                  "terminated": torch.zeros(B, 1, dtype=torch.bool)}},
        batch_size=[B],
    )  # fmt: skip
    actor_before = [p.clone() for p in loss.actor_network_params.values(True, True)]
    critic_before = [p.clone() for p in loss.qvalue_network_params.values(True, True)]
    alpha_before = loss.log_alpha.clone()
    sac_update(loss, optimizers, batch, train_actor=False)
    assert all(
        torch.equal(a, b)
        for a, b in zip(actor_before, loss.actor_network_params.values(True, True), strict=True)
    )
    assert torch.equal(alpha_before, loss.log_alpha)
    assert any(
        not torch.equal(a, b)
        for a, b in zip(critic_before, loss.qvalue_network_params.values(True, True), strict=True)
    )
    sac_update(loss, optimizers, batch, train_actor=True)
    assert any(
        not torch.equal(a, b)
        for a, b in zip(actor_before, loss.actor_network_params.values(True, True), strict=True)
    )
