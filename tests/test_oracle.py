"""SimulatorForceModel: the force it predicts for a candidate is the force the env then reads,
and FCVP on it picks what brute force over the candidates picks."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import TransformedEnv
from torchrl.modules import TanhNormal

from fcvp_rl.envs import DressingEnv
from fcvp_rl.models.oracle import SimulatorForceModel
from fcvp_rl.transforms import FCVPTransform

FAST = dict(settle_steps=3, substeps=10)


class Toward(TensorDictModuleBase):
    """A deterministic stand-in actor: ``loc`` pulls the gripper toward a point up the arm
    (it reads the observation, so the lookahead's mode depends on the state)."""

    in_keys, out_keys = ["gripper_pos"], ["loc", "scale", "action"]

    def forward(self, td):
        pull = 20 * (torch.tensor([0.3, 0.3, 1.25]) - td["gripper_pos"])
        loc = torch.cat([pull.clamp(-2, 2), torch.zeros_like(pull)], -1)
        td.set("loc", loc).set("scale", torch.full_like(loc, 0.5))
        return td.set("action", loc.tanh())


def make_env(num_envs: int = 2) -> DressingEnv:
    return DressingEnv(num_envs=num_envs, garments=("gown", "cardigan_1"), regions=(0, 1),
                       seed=2, tau=1.0, **FAST)  # fmt: skip


def warm(env: DressingEnv, steps: int = 3) -> TensorDict:
    td = env.reset()
    for _ in range(steps):
        td = env.step(Toward()(td))["next"]
    return Toward()(td)


def test_the_oracles_force_is_the_force_the_env_reads_next():
    env = make_env()
    fcvp = TransformedEnv(env, FCVPTransform(SimulatorForceModel(env), tau=1.0, num_candidates=8))
    td = warm(env)
    for _ in range(3):
        td = fcvp.step(Toward()(td))
        nxt = td["next"]
        assert bool(nxt["fcvp_filtered"].all())
        assert torch.equal(nxt["fcvp_predicted_force"], nxt["force"])
        td = nxt


@pytest.mark.parametrize("shadow_slots", [None, 5])  # 5: the pairs in chunks, padded
def test_fcvp_on_the_oracle_picks_what_brute_force_picks(shadow_slots):
    env = make_env()
    oracle = SimulatorForceModel(env, shadow_slots=shadow_slots)
    fcvp = FCVPTransform(oracle, tau=math.inf, num_candidates=6, uniform_prob=0.5)
    td = warm(env)
    decision = fcvp.choose(td)
    candidates = decision["candidates"][:, 0]  # (B, K, 6)
    # brute force: every candidate executed in the real env, from the saved state
    saved, brute = env.get_state(), []
    for k in range(6):
        env.set_state(saved)
        brute.append(env.step(td.clone().set("action", candidates[:, k]))["next", "force"][:, 0])
    brute = torch.stack(brute, -1)
    assert torch.equal(decision["candidate_force"][:, 0], brute)
    # a threshold some candidates pass: the most likely of those under the policy
    env.set_state(saved)
    fcvp.tau = float(brute.median())
    fcvp.set_seed(fcvp.seed)
    decision = fcvp.choose(td)
    assert torch.equal(decision["candidates"][:, 0], candidates)
    log_prob = TanhNormal(td["loc"].unsqueeze(1), td["scale"].unsqueeze(1), low=-1.0, high=1.0)
    log_prob = log_prob.log_prob(candidates)
    feasible = brute <= fcvp.tau
    pick = torch.where(feasible.any(-1), log_prob.masked_fill(~feasible, -math.inf).argmax(-1),
                       brute.argmin(-1))  # fmt: skip
    assert feasible.any() and not feasible.all()
    assert torch.equal(decision["index"], pick)


def test_the_lookahead_is_the_largest_force_of_the_candidate_and_the_modes_after_it():
    env = make_env()
    oracle = SimulatorForceModel(env, lookahead=3, actor=Toward())
    td = warm(env)
    latent = oracle.encode(td["pointcloud"], td["point_class"], td["point_mask"])
    candidates = 2 * torch.rand(2, 4, 6, generator=torch.Generator().manual_seed(0)) - 1
    predicted, _ = oracle.predict(latent[[1, 0]], td["force_history"][[1, 0]], candidates)
    saved = env.get_state()
    for k in range(4):
        env.set_state(saved)
        out = env.step(td.clone().set("action", candidates[[1, 0], k]))["next"]
        forces = [out["force"][:, 0]]
        for _ in range(2):
            out = env.step(Toward()(out))["next"]
            forces.append(out["force"][:, 0])
        assert torch.equal(predicted[[1, 0], k], torch.stack(forces).amax(0))


def test_the_oracle_checks_its_use():
    env = make_env(1)
    with pytest.raises(ValueError, match="pass the actor"):
        SimulatorForceModel(env, lookahead=2)
    with pytest.raises(TypeError, match="DressingEnv underneath"):
        SimulatorForceModel(object())
    oracle = SimulatorForceModel(env.policy_view())  # reads the env under the view
    assert oracle.env is env
    with pytest.raises(RuntimeError, match="before encode"):
        oracle.predict(torch.zeros(1, 1), torch.zeros(1, 5, 3), torch.zeros(1, 2, 6))
    td = env.reset()
    with pytest.raises(ValueError, match="1 slots in order"):
        oracle.encode(*(td[k].expand(2, *td[k].shape[1:]) for k in oracle.in_keys[:3]))


def test_the_fcvp_oracle_method_looks_ahead_with_the_policys_mode(tmp_path):
    from fcvp_rl.baselines import make_method
    from fcvp_rl.core.checkpoint import save_checkpoint
    from fcvp_rl.models.policies import PolicyConfig, make_actor, policy_config_dict

    torch.manual_seed(0)
    path = tmp_path / "policy.pt"
    save_checkpoint(path, kind="policy", config={"policy": policy_config_dict(PolicyConfig())},
                    state={"actor": make_actor().state_dict()})  # fmt: skip
    method = make_method("fcvp_oracle", policy_path=str(path), lookahead=2, num_candidates=3)
    assert method.training.privileged
    env = method.wrap_env(make_env().policy_view(keep=("force",)))
    assert env.transform.force_model.config.lookahead == 2
    with torch.no_grad():
        td = env.rollout(2, policy=method.make_policy(env))
    # the largest of two steps' forces, the first of which the env then reads
    assert bool((td["next", "fcvp_predicted_force"] >= td["next", "force"]).all())
