"""The vision actor and its critics: what they read, where the action comes from,
checkpoints they load from."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from fcvp_rl.core.checkpoint import CheckpointError, save_checkpoint
from fcvp_rl.envs import METRIC_KEYS, POLICY_KEYS, PRIVILEGED_KEYS, DressingEnv
from fcvp_rl.models.policies import (
    PolicyConfig,
    check_policy_inputs,
    cloud_geometry,
    frozen_heads,
    gripper_centred,
    load_policy,
    make_actor,
    make_critic,
    policy_config_dict,
    read_keys,
    with_geometry,
)

FAST = {"settle_steps": 3, "substeps": 10}


@pytest.fixture(scope="module")
def obs():
    env = DressingEnv(num_envs=3, garments=("gown", "cardigan_1"), seed=0, **FAST)
    return env.reset()


def test_the_actor_reads_only_the_policy_group_and_acts_in_the_box(obs):
    actor = make_actor()
    assert read_keys(actor) <= set(POLICY_KEYS)
    check_policy_inputs(actor)
    out = actor(obs.select(*POLICY_KEYS))
    assert out["action"].shape == (3, 6) and out["action"].abs().max() <= 1
    assert out["scale"].min() > 0 and torch.isfinite(out["action_log_prob"]).all()


def test_the_action_is_read_at_the_gripper_point(obs):
    actor = make_actor()
    net = actor.module[0].module
    td = obs.select(*POLICY_KEYS)
    loc = actor.module[0](td.clone())["loc"]
    xyz, index = gripper_centred(td["pointcloud"], td["point_class"], td["point_mask"])
    full = net.net(xyz, td["point_class"], td["point_mask"])  # every point's output
    rows = torch.arange(3)
    torch.testing.assert_close(loc, full[rows, index[:, 0], :6], atol=1e-5, rtol=1e-5)
    # the gripper point at another row of the cloud: the same action
    perm = torch.randperm(td["pointcloud"].shape[1])
    moved = td.clone()
    for key in ("pointcloud", "point_class", "point_mask"):
        moved[key] = td[key][:, perm]
    torch.testing.assert_close(actor.module[0](moved)["loc"], loc, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("kind", ["latent", "pointwise"])
def test_sim_b_critics_read_no_privileged_or_metric_key(obs, kind):
    critic = make_critic(PolicyConfig(critic=kind))
    assert not read_keys(critic) & (set(PRIVILEGED_KEYS) | set(METRIC_KEYS))
    check_policy_inputs(critic)
    td = obs.select(*POLICY_KEYS).set("action", torch.zeros(3, 6))
    assert critic(td)["state_action_value"].shape == (3, 1)


def test_the_privileged_critic_is_refused_where_only_the_policy_group_may_be_read(obs):
    critic = make_critic(PolicyConfig(critic="privileged"))
    assert critic(obs.clone().set("action", torch.zeros(3, 6)))["state_action_value"].shape == (
        3,
        1,
    )
    with pytest.raises(ValueError, match="outside the policy group"):
        check_policy_inputs(critic)


def test_load_policy_round_trip_and_mismatch(tmp_path, obs):
    config = PolicyConfig()
    actor = make_actor(config)
    path = save_checkpoint(tmp_path / "p.pt", "dagger", {"policy": policy_config_dict(config)},
                           {"actor": actor.state_dict()})  # fmt: skip
    loaded = load_policy(path)
    td = TensorDict(obs.select(*POLICY_KEYS).to_dict(), batch_size=[3])
    torch.testing.assert_close(loaded.module[0](td.clone())["loc"], actor.module[0](td)["loc"])
    other = make_actor(PolicyConfig(preset="cpu"))
    state = {k: v[..., :1] if v.dim() else v for k, v in other.state_dict().items()}
    bad = save_checkpoint(tmp_path / "bad.pt", "dagger", {"policy": policy_config_dict(config)},
                          {"actor": state})  # fmt: skip
    with pytest.raises(CheckpointError, match="does not fit"):
        load_policy(bad)
    with pytest.raises(ValueError, match="unknown policy key"):
        PolicyConfig.from_dict({"presets": "cpu"})


def test_frozen_heads_share_the_actors_output_layer(obs):
    actor = make_actor()
    encoder, head, critic = frozen_heads(actor)
    assert not list(encoder.parameters())  # freezing it freezes nothing of the head
    td = encoder(obs.select(*POLICY_KEYS).clone())
    assert td["actor_feature"].shape == (3, actor.module[0].module.net.feature_dim)
    full = actor.module[0](obs.select(*POLICY_KEYS).clone())
    torch.testing.assert_close(head.module[0](td.clone())["loc"], full["loc"])
    with torch.no_grad():
        head.module[0].module.linear.bias.add_(0.5)  # training the head trains the actor
    moved = actor.module[0](obs.select(*POLICY_KEYS).clone())["loc"]
    torch.testing.assert_close(moved, full["loc"] + 0.5)
    assert set(critic.in_keys) == {"actor_feature", "action"}
    assert critic(td.set("action", torch.zeros(3, 6)))["state_action_value"].shape == (3, 1)


@pytest.mark.parametrize("critic", ["latent", "pointwise"])
def test_stored_geometry_changes_no_output(obs, critic):
    """A replay buffer's stored geometry (int16) gives the actor, the critics and the
    shared encoder exactly the outputs they compute without it, and shares the weights."""
    config = PolicyConfig(critic=critic)
    actor = make_actor(config)
    td = cloud_geometry(actor)(obs.select(*POLICY_KEYS).clone())
    assert td["geometry", "sa0", "neighbours"].dtype == torch.int16
    assert td["geometry"].batch_size == td.batch_size
    plain = td.exclude("geometry")
    same = {"rtol": 0, "atol": 0}
    fast, slow = with_geometry(actor).module[0](td.clone()), actor.module[0](plain.clone())
    torch.testing.assert_close(fast["loc"], slow["loc"], **same)
    assert set(with_geometry(actor).parameters()) == set(actor.parameters())
    q, q_plain = make_critic(config, geometry=True), make_critic(config)
    q_plain.load_state_dict(q.state_dict())
    td["action"] = plain["action"] = torch.rand(3, 6) * 2 - 1
    value = "state_action_value"
    torch.testing.assert_close(q(td.clone())[value], q_plain(plain.clone())[value], **same)
    shared, _, _ = frozen_heads(actor, shared=True, geometry=True)
    frozen, _, _ = frozen_heads(actor)
    feature = "actor_feature"
    torch.testing.assert_close(shared(td.clone())[feature], frozen(plain.clone())[feature], **same)


def test_a_shared_encoder_holds_the_actor_below_its_output_layer():
    actor = make_actor()
    shared, head, _ = frozen_heads(actor, shared=True)
    trunk, out = set(shared.parameters()), set(head.parameters())
    assert trunk and out and not trunk & out  # the output layer is the actor head's alone
    assert trunk | out == set(actor.parameters())
