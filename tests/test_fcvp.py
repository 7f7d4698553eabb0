"""FCVPTransform: the random-shooting filter against brute force, and TorchRL's checklist.

The force models are stand-ins with a known feasible set: the predicted force is a
linear function of the action plus a per-env offset carried by the cloud (its first
point's x), the ensemble std a known function of the action.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import ProbabilisticActor, TanhNormal

import fcvp_rl
from fcvp_rl.baselines.vision_random import UniformMix
from fcvp_rl.core.rng import mix_uniform
from fcvp_rl.envs import DressingEnv
from fcvp_rl.envs.keys import PAST_ACTIONS_KEY
from fcvp_rl.transforms import RECORDED_KEYS, ExecutedAction, FCVPTransform
from fcvp_rl.transforms.fcvp import LOG_PROB_EDGE

W = torch.tensor([2.0, -1.0, 0.5, 0.0, 0.0, 1.0])  # force = offset + W . a
KEYS = ["pointcloud", "point_class", "point_mask", "force_history"]


pytestmark = pytest.mark.usefixtures("one_thread")


class LinearForce:
    """Predicted force ``offset + W . a``, std ``s * |a_0|``; records every call."""

    in_keys = KEYS

    def __init__(self, std_scale: float = 0.0, past_actions: int = 0) -> None:
        self.config = SimpleNamespace(past_actions=past_actions)
        self.std_scale = std_scale
        self.encoded: list[int] = []
        self.predicted: list[dict] = []

    def encode(self, pointcloud, point_class, point_mask, geometry=None):
        self.encoded.append(pointcloud.shape[0])
        return pointcloud[:, 0, :1]  # the per-env offset

    def predict(self, latent, force_history, actions, past_actions=None):
        self.predicted.append(dict(shape=tuple(actions.shape), past=past_actions))
        mean = latent + actions @ W
        return mean, self.std_scale * actions[..., 0].abs()


def observation(offsets, loc=0.3, scale=0.4) -> TensorDict:
    """A hand-made observation batch: one env per offset, fixed ``loc`` and ``scale``."""
    B = len(offsets)
    cloud = torch.zeros(B, 8, 3)
    cloud[:, 0, 0] = torch.tensor(offsets, dtype=torch.float32)
    loc = torch.as_tensor(loc, dtype=torch.float32).expand(B, 6)
    return TensorDict(
        pointcloud=cloud, point_class=torch.zeros(B, 8, 3),
        point_mask=torch.ones(B, 8, dtype=torch.bool), force_history=torch.zeros(B, 5, 3),
        loc=loc.clone(), scale=torch.full((B, 6), scale), batch_size=[B],
    )  # fmt: skip


def brute_force(d: TensorDict, obs: TensorDict, limit: float, kappa=None, std_scale=0.0):
    """The decision of each env by a Python loop over its drawn candidates."""
    out = []
    for b in range(obs.batch_size[0]):
        dist = TanhNormal(obs["loc"][b], obs["scale"][b], low=-1.0, high=1.0)
        offset = float(obs["pointcloud"][b, 0, 0])
        rows = []  # (flat index, force, bound, log-prob)
        for r in range(d["sampled"].shape[1]):
            if not d["sampled"][b, r]:
                continue
            for k in range(d["candidates"].shape[2]):
                a = d["candidates"][b, r, k]
                force = offset + float(a @ W)
                bound = force + (kappa or 0.0) * std_scale * abs(float(a[0]))
                rows.append(
                    (r * d["candidates"].shape[2] + k, force, bound, float(dist.log_prob(a)))
                )
        feasible = [row for row in rows if row[2] <= limit]
        pick = max(feasible, key=lambda row: row[3]) if feasible else min(rows, key=lambda x: x[2])
        out.append((pick[0], len(feasible), pick[1]))
    return out


def check_against_brute_force(d, obs, limit, **kw):
    for b, (index, num_feasible, force) in enumerate(brute_force(d, obs, limit, **kw)):
        assert int(d["index"][b]) == index
        assert int(d["num_feasible"][b]) == num_feasible
        assert bool(d["feasible"][b]) == (num_feasible > 0)
        assert float(d["predicted_force"][b]) == pytest.approx(force, abs=1e-5)
        flat = d["candidates"][b].flatten(0, 1)
        assert torch.equal(d["action"][b], flat[index])


# ------------------------------------------------------------------------- the filter


@pytest.mark.parametrize("tau", [0.0, 1.0, 3.0])
def test_executes_the_most_likely_feasible_candidate(tau):
    obs = observation([0.0, 0.5, -1.0])
    d = FCVPTransform(LinearForce(), tau=tau, num_candidates=48, seed=1).choose(obs)
    assert d["feasible"].any()
    check_against_brute_force(d, obs, tau)
    assert (d["predicted_force"][d["feasible"]] <= tau).all()


def test_falls_back_to_the_lowest_predicted_force_when_none_is_feasible():
    obs = observation([10.0, 20.0])  # force >= 10 - 3.5 everywhere: nothing is under 1
    d = FCVPTransform(LinearForce(), tau=1.0, num_candidates=32).choose(obs)
    assert not d["feasible"].any() and (d["num_feasible"] == 0).all()
    check_against_brute_force(d, obs, 1.0)
    lowest = d["candidate_force"].flatten(1).min(-1).values
    assert torch.equal(d["predicted_force"], lowest)


def test_respects_the_margin():
    obs = observation([0.0, 0.0, 0.0, 0.0])
    loose = FCVPTransform(LinearForce(), tau=1.0, num_candidates=64, seed=3).choose(obs)
    tight = FCVPTransform(LinearForce(), tau=1.0, margin=0.8, num_candidates=64, seed=3)
    d = tight.choose(obs)
    assert torch.equal(d["candidates"], loose["candidates"])  # same seed, same draws
    check_against_brute_force(d, obs, 0.2)
    assert (d["num_feasible"] < loose["num_feasible"]).all()
    assert (d["predicted_force"] <= 0.2).all()


@pytest.mark.parametrize("kappa", [None, 0.0, 2.0])
def test_the_ensemble_bound(kappa):
    obs = observation([0.0, -0.5, 0.5])
    model = LinearForce(std_scale=1.0)
    d = FCVPTransform(model, tau=0.5, kappa=kappa, num_candidates=64, seed=4).choose(obs)
    check_against_brute_force(d, obs, 0.5, kappa=kappa, std_scale=1.0)
    expected = d["candidate_force"] + (kappa or 0.0) * d["candidate_force_std"]
    assert torch.allclose(d["candidate_bound"], expected)
    chosen_std = d["candidate_force_std"].flatten(1).gather(1, d["index"][:, None]).squeeze(1)
    assert torch.equal(d["predicted_force_std"], chosen_std)


def test_resampling_rounds_run_until_a_feasible_candidate_and_batch_all_k():
    # env 0 is easy; env 1 needs W . a <= -3 (a rare corner); env 2 can never make it
    obs = observation([0.0, 3.5, 50.0], loc=1.0, scale=0.2)
    model = LinearForce()
    kw = dict(tau=0.5, num_candidates=16, uniform_prob=0.5, seed=3)
    fcvp = FCVPTransform(model, resample_rounds=12, **kw)
    d = fcvp.choose(obs)
    check_against_brute_force(d, obs, 0.5)
    sampled = d["sampled"]
    assert sampled[0].tolist() == [True] + [False] * 11  # feasible in round 0: no more rounds
    assert sampled[2].all() and not d["feasible"][2]  # infeasible: every round drawn
    assert d["feasible"][1] and 1 < int(sampled[1].sum()) < 12  # found in a later round
    first = int(sampled[1].sum()) - 1
    assert not d["candidate_feasible"][1, :first].any() and d["candidate_feasible"][1, first].any()
    assert (d["candidates"][~sampled] == 0).all()
    # one predict per round, with all K candidates of the envs still searching
    rounds = int(sampled.any(0).sum())
    assert model.encoded == [3] and len(model.predicted) == rounds
    assert [p["shape"] for p in model.predicted] == [
        (int(sampled[:, r].sum()), 16, 6) for r in range(rounds)
    ]
    # round 0 is the same draw with or without further rounds
    once = FCVPTransform(LinearForce(), **kw).choose(obs)
    assert torch.equal(once["candidates"][:, 0], d["candidates"][:, 0])
    assert not once["feasible"][1]


def test_the_mode_is_always_candidate_zero_and_log_probs_stay_finite():
    loc = torch.tensor([0.2, -0.4, 20.0, -20.0, 0.0, 1.0])  # two saturated dimensions
    obs = observation([0.0, 1.0], loc=loc)
    d = FCVPTransform(LinearForce(), tau=0.0, num_candidates=8, uniform_prob=1.0,
                      resample_rounds=3).choose(obs)  # fmt: skip
    mode = torch.tanh(loc).clamp(-1 + LOG_PROB_EDGE, 1 - LOG_PROB_EDGE)
    assert torch.equal(d["candidates"][:, 0, 0], mode.expand(2, 6))
    assert d["candidates"].abs().max() <= 1 - LOG_PROB_EDGE
    assert torch.isfinite(d["candidate_log_prob"][d["sampled"]]).all()


def test_the_mixture_of_policy_and_uniform_candidates():
    obs = observation([0.0], loc=2.0, scale=0.05)  # the policy's samples sit near tanh(2)
    near = torch.tensor(2.0).tanh()

    def policy_share(p):
        c = FCVPTransform(LinearForce(), tau=9.0, num_candidates=2000, uniform_prob=p).choose(obs)
        close = ((c["candidates"][0, 0, 1:] - near).abs() < 0.05).all(-1)
        return close.float().mean().item()

    assert policy_share(0.0) == 1.0
    assert policy_share(1.0) == 0.0
    assert policy_share(0.1) == pytest.approx(0.9, abs=0.03)


def test_candidates_and_vision_random_draw_the_collection_mixture():
    """FCVP's candidates and Vision with Random Actions' actions are ``rng.mix_uniform``'s
    draws, the mixture ``fcvp-rl collect`` executes, seed for seed."""
    obs = observation([0.0, 1.0], loc=0.3, scale=0.4)
    d = FCVPTransform(LinearForce(), tau=9.0, num_candidates=16, uniform_prob=0.3,
                      seed=5).choose(obs)  # fmt: skip
    g = torch.Generator().manual_seed(5)
    policy = torch.tanh(obs["loc"].unsqueeze(1) + obs["scale"].unsqueeze(1)
                        * torch.randn(2, 16, 6, generator=g))  # fmt: skip
    mixed, uniform = mix_uniform(policy, 0.3, g)
    assert uniform.any() and not uniform.all()
    bounded = mixed.clamp(-1 + LOG_PROB_EDGE, 1 - LOG_PROB_EDGE)
    assert torch.equal(d["candidates"][:, 0, 1:], bounded[:, 1:])  # candidate 0: the mode

    def zero(td):
        return td.set("action", torch.zeros(*td.batch_size, 6))

    zero.in_keys, zero.out_keys = [], ["action"]
    acted = UniformMix(zero, uniform_prob=0.3, seed=7)(TensorDict(batch_size=[40]))["action"]
    expected, _ = mix_uniform(torch.zeros(40, 6), 0.3, torch.Generator().manual_seed(7))
    assert torch.equal(acted, expected)


def test_an_unbatched_observation():
    obs = observation([0.0, 1.0])
    d = FCVPTransform(LinearForce(), tau=0.5, num_candidates=8).choose(obs[1])
    assert d.batch_size == () and d["action"].shape == (6,) and d["candidates"].shape == (1, 8, 6)
    assert float(d["predicted_force"]) == pytest.approx(1.0 + float(d["action"] @ W))


def test_seeded_and_repeatable():
    obs = observation([0.0, 1.0])

    def run(seed):
        fcvp = FCVPTransform(LinearForce(), tau=0.5, num_candidates=16, seed=seed)
        return [fcvp.choose(obs)["candidates"] for _ in range(2)]

    a, b, c = run(0), run(0), run(1)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    assert not torch.equal(a[0], a[1]) and not torch.equal(a[0], c[0])
    fcvp = FCVPTransform(LinearForce(), tau=0.5, num_candidates=16, seed=0)
    fcvp.choose(obs)
    fcvp.set_seed(0)
    assert torch.equal(fcvp.choose(obs)["candidates"], a[0])


def test_clear_errors():
    with pytest.raises(ValueError, match="num_candidates and resample_rounds"):
        FCVPTransform(LinearForce(), tau=1.0, num_candidates=0)
    with pytest.raises(ValueError, match="uniform_prob"):
        FCVPTransform(LinearForce(), tau=1.0, uniform_prob=1.5)
    with pytest.raises(ValueError, match="margin and kappa"):
        FCVPTransform(LinearForce(), tau=1.0, kappa=-1.0)
    model = LinearForce()
    model.in_keys = ["pointcloud", "force_history"]
    with pytest.raises(ValueError, match="cloud, its classes, its mask and the force history"):
        FCVPTransform(model, tau=1.0)
    with pytest.raises(KeyError, match=r"\['force_history'\]"):
        FCVPTransform(LinearForce(), tau=1.0).choose(observation([0.0]).exclude("force_history"))


def test_lazy_top_level_export():
    assert fcvp_rl.FCVPTransform is FCVPTransform
    assert "ForceDynamicsModel" in dir(fcvp_rl)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        fcvp_rl.nope  # noqa: B018


# ------------------------------------------------------------------------- in TorchRL


def assert_same(a: TensorDict, b: TensorDict) -> None:
    """Equal keys and values, NaN equal to NaN (the record's "no prediction")."""
    assert set(a.keys(True, True)) == set(b.keys(True, True))
    for key in a.keys(True, True):
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, equal_nan=True)


def base_env(horizon: int = 5) -> DressingEnv:
    return DressingEnv(num_envs=2, garments=("gown",), settle_steps=3, substeps=10,
                       horizon=horizon)  # fmt: skip


class FixedParams(nn.Module):
    """A hand-made actor net: the same ``loc`` and ``scale`` for every observation."""

    def __init__(self) -> None:
        super().__init__()
        self.loc = nn.Parameter(torch.tensor([0.6, 0.4, -0.2, 0.1, 0.0, 0.3]))
        self.scale = nn.Parameter(torch.full((6,), 0.5))

    def forward(self, mask):
        lead = mask.shape[:-1]
        return self.loc.expand(*lead, 6), self.scale.expand(*lead, 6)


def fixed_actor() -> ProbabilisticActor:
    net = TensorDictModule(FixedParams(), in_keys=["point_mask"], out_keys=["loc", "scale"])
    return ProbabilisticActor(net, in_keys=["loc", "scale"], distribution_class=TanhNormal,
                              distribution_kwargs={"low": -1.0, "high": 1.0},
                              return_log_prob=True)  # fmt: skip


def test_check_env_specs_on_the_real_env_and_its_policy_view():
    check_env_specs(TransformedEnv(base_env(), FCVPTransform(LinearForce(), tau=1.0)))
    view = base_env().policy_view()
    view.append_transform(FCVPTransform(LinearForce(past_actions=2), tau=1.0))
    check_env_specs(view)
    spec = view.observation_spec
    assert set(RECORDED_KEYS) | {PAST_ACTIONS_KEY} <= set(spec.keys())
    assert spec[PAST_ACTIONS_KEY].shape == (2, 2, 6)


def test_rollout_records_the_executed_action_and_keeps_the_proposal():
    model = LinearForce()
    env = TransformedEnv(base_env(), FCVPTransform(model, tau=0.0, num_candidates=32))
    with torch.no_grad():
        td = env.rollout(3, policy=fixed_actor())
    nxt = td["next"]
    executed = nxt["fcvp_action"]
    assert nxt["fcvp_filtered"].all() and nxt["fcvp_feasible"].all()
    assert (nxt["fcvp_num_feasible"] >= 1).all()
    offset = td["pointcloud"][..., 0, 0]  # the stand-in's offset: the observation it saw
    assert torch.allclose(nxt["fcvp_predicted_force"].squeeze(-1), offset + executed @ W)
    assert (nxt["fcvp_predicted_force"] <= 0).all()
    assert (nxt["fcvp_decision_time"] > 0).all() and torch.isfinite(nxt["fcvp_log_prob"]).all()
    assert not torch.equal(td["action"], executed)  # the root keeps the policy's proposal
    # the root's record is the previous step's: defaults after the reset
    assert not td["fcvp_filtered"][:, 0].any() and td["fcvp_filtered"][:, 1:].all()
    assert torch.equal(td["fcvp_action"][:, 1:], executed[:, :-1])
    assert td["fcvp_predicted_force"][:, 0].isnan().all()
    # encode once per env and step; one predict per step with all K candidates
    assert model.encoded == [2, 2, 2]
    assert [p["shape"] for p in model.predicted] == [(2, 32, 6)] * 3


def test_without_loc_and_scale_the_action_passes_through():
    env = TransformedEnv(base_env(), FCVPTransform(LinearForce(), tau=0.0))
    td = env.rollout(3)  # random actions, no policy keys
    nxt = td["next"]
    assert torch.equal(nxt["fcvp_action"], td["action"])
    assert not nxt["fcvp_filtered"].any() and not nxt["fcvp_feasible"].any()
    assert (nxt["fcvp_num_feasible"] == 0).all() and (nxt["fcvp_decision_time"] == 0).all()
    assert nxt["fcvp_predicted_force"].isnan().all()


def test_past_actions_are_fed_to_the_model_and_reset_with_the_episode():
    model = LinearForce(past_actions=2)
    env = TransformedEnv(base_env(horizon=2), FCVPTransform(model, tau=0.0, num_candidates=8))
    with torch.no_grad():
        td = env.rollout(4, policy=fixed_actor(), break_when_any_done=False)
    executed = td["next", "fcvp_action"]
    fed = torch.stack([p["past"] for p in model.predicted], 1)  # (env, step, M, 6)
    zeros = torch.zeros(2, 6)
    for t, newest in enumerate([zeros, executed[:, 0], zeros, executed[:, 2]]):
        assert torch.equal(fed[:, t, -1], newest), t  # the episode restarts at step 2
    assert torch.equal(fed[:, 1, 0], zeros) and torch.equal(td[PAST_ACTIONS_KEY], fed)


def test_inside_a_compose():
    transform = Compose(StepCounter(), FCVPTransform(LinearForce(), tau=0.0), RewardSum())
    env = TransformedEnv(base_env(), transform)
    check_env_specs(env)
    with torch.no_grad():
        td = env.rollout(3, policy=fixed_actor())
    assert td["next", "fcvp_filtered"].all() and (td["next", "fcvp_predicted_force"] <= 0).all()
    assert td["next", "step_count"][:, -1].eq(3).all() and "episode_reward" in td["next"]


@pytest.mark.parametrize("buffer", [ReplayBuffer, TensorDictReplayBuffer])
def test_in_a_replay_buffer_it_changes_nothing(buffer):
    env = TransformedEnv(base_env(), FCVPTransform(LinearForce(), tau=0.0, num_candidates=8))
    with torch.no_grad():
        data = env.rollout(3, policy=fixed_actor()).reshape(-1)
    rb = buffer(storage=LazyTensorStorage(16), batch_size=6,
                transform=FCVPTransform(LinearForce(), tau=-5.0))  # fmt: skip
    rb.extend(data)
    assert_same(rb[:].exclude("index"), data)  # extend's inverse pass re-plans nothing
    sample = rb.sample()
    assert sample["action"].shape == (6, 6) and "fcvp_action" in sample["next"]
    transform = FCVPTransform(LinearForce(), tau=-5.0)
    assert_same(transform.inv(data), data)
    assert transform(data) is data


def test_a_collector_with_the_executed_action_postproc():
    env = TransformedEnv(base_env(), FCVPTransform(LinearForce(), tau=0.0, num_candidates=16))
    actor = fixed_actor()
    collector = Collector(
        env, actor, frames_per_batch=4, total_frames=8, init_random_frames=4,
        postproc=ExecutedAction(), auto_register_policy_transforms=False,
    )  # fmt: skip
    random_batch, policy_batch = list(collector)
    collector.shutdown()
    for batch in (random_batch, policy_batch):
        assert torch.equal(batch["action"], batch["next", "fcvp_action"])
    assert not random_batch["next", "fcvp_filtered"].any()  # random frames pass through
    nxt = policy_batch["next"]
    assert nxt["fcvp_filtered"].all() and (nxt["fcvp_predicted_force"] <= 0).all()
    assert not torch.equal(policy_batch["policy_action"], policy_batch["action"])
    dist = TanhNormal(policy_batch["loc"], policy_batch["scale"], low=-1.0, high=1.0)
    log_prob = dist.log_prob(policy_batch["action"])
    assert torch.allclose(policy_batch["action_log_prob"], log_prob, atol=1e-4)
    assert torch.allclose(nxt["fcvp_log_prob"].squeeze(-1), log_prob, atol=1e-4)


def test_executed_action_needs_fcvp_data():
    with pytest.raises(KeyError, match="collected with FCVPTransform"):
        ExecutedAction()(TensorDict(action=torch.zeros(2, 6), batch_size=[2]))


def test_clone_shares_the_generator():
    """Documented pitfall: a clone draws from the same stream as its original."""
    fcvp = FCVPTransform(LinearForce(), tau=0.5, num_candidates=4)
    obs = observation([0.0])
    first = fcvp.choose(obs)["candidates"]
    twin = fcvp.clone()
    assert twin.force_model is fcvp.force_model
    assert not torch.equal(twin.choose(obs)["candidates"], first)  # the stream moved on
    assert twin._generator is fcvp._generator
    assert math.isclose(twin.tau, 0.5)


# ------------------------------------------------------------------------- NaN and batch shapes


class NanForce(LinearForce):
    """:class:`LinearForce` that predicts NaN for the even candidates (the mode, candidate
    0, among them) and for every candidate of an env whose offset is over 100; with
    ``nan_std`` the ensemble std is NaN instead, the mean finite."""

    def __init__(self, nan_std: bool = False, **kw) -> None:
        super().__init__(**kw)
        self.nan_std = nan_std

    def predict(self, latent, force_history, actions, past_actions=None):
        mean, std = super().predict(latent, force_history, actions, past_actions)
        nan = torch.zeros_like(mean, dtype=torch.bool)
        nan[:, ::2] = True
        nan |= latent > 100
        if self.nan_std:
            return mean.masked_fill(latent > 100, math.nan), std.masked_fill(nan, math.nan)
        return mean.masked_fill(nan, math.nan), std


@pytest.mark.parametrize("kappa", [None, 1.0])
def test_a_nan_prediction_is_never_feasible(kappa):
    # env 0: feasible candidates among the finite ones; env 1: none of the finite ones is
    # feasible (the lowest finite is the fallback); env 2: every prediction NaN
    obs = observation([0.0, 20.0, 500.0])
    nan_std = kappa is not None
    model = NanForce(nan_std=nan_std, std_scale=0.5)
    d = FCVPTransform(model, tau=1.0, kappa=kappa, num_candidates=32, seed=2).choose(obs)
    bound = d["candidate_bound"].flatten(1)
    nan = bound.isnan()
    assert nan[:, ::2].all() and nan[2].all() and not nan[:2, 1::2].any()
    assert not d["candidate_feasible"].flatten(1)[nan].any()
    want_feasible = ~nan & (bound <= 1.0)
    assert torch.equal(d["candidate_feasible"].flatten(1), want_feasible)
    assert d["num_feasible"].tolist() == want_feasible.sum(-1).tolist()
    assert d["feasible"].tolist() == [True, False, False]
    log_prob = d["candidate_log_prob"].flatten(1)
    # env 0: the most likely of the finite, feasible candidates, not the (NaN) mode
    best = log_prob[0].masked_fill(~want_feasible[0], -math.inf).argmax()
    assert int(d["index"][0]) == int(best) and int(d["index"][0]) % 2 == 1
    assert float(d["predicted_force"][0]) <= 1.0
    # env 1: the fallback is the lowest finite bound, not a NaN one
    lowest = bound[1].nan_to_num(nan=math.inf).argmin()
    assert int(d["index"][1]) == int(lowest) and not nan[1, int(d["index"][1])]
    assert torch.isfinite(d["predicted_force"][:2]).all()
    # env 2: nothing to trust; reported infeasible, with its NaN prediction
    assert not d["feasible"][2] and d["predicted_force"][2].isnan()


@pytest.mark.parametrize("rounds", [1, 3])
def test_a_two_dimensional_batch_decides_as_its_flattened_batch(rounds):
    offsets = [0.0, 0.5, -1.0, 2.0, 50.0, 0.2]  # env (1, 1) can never make it
    flat = observation(offsets)
    loc = torch.linspace(-0.5, 0.5, 6)[:, None] + torch.linspace(0.0, 0.3, 6)  # per env
    flat["loc"] = loc
    past = torch.arange(6 * 2 * 6, dtype=torch.float32).reshape(6, 2, 6) / 100
    flat[PAST_ACTIONS_KEY] = past
    grid = flat.reshape(2, 3)
    kw = dict(tau=0.5, num_candidates=16, resample_rounds=rounds, seed=7)
    model_flat, model_grid = LinearForce(past_actions=2), LinearForce(past_actions=2)
    d_flat = FCVPTransform(model_flat, **kw).choose(flat)
    d_grid = FCVPTransform(model_grid, **kw).choose(grid)
    assert d_grid.batch_size == (2, 3) and d_grid["candidates"].shape == (2, 3, rounds, 16, 6)
    assert_same(d_grid.reshape(6).exclude("decision_time"), d_flat.exclude("decision_time"))
    # each env of the grid was planned with its own offset, loc and past actions
    executed = d_grid["action"]
    torch.testing.assert_close(d_grid["predicted_force"],
                               grid["pointcloud"][..., 0, 0] + executed @ W)  # fmt: skip
    for a, b in zip(model_grid.predicted, model_flat.predicted, strict=True):
        assert torch.equal(a["past"], b["past"])
    torch.testing.assert_close(model_grid.predicted[0]["past"], past)
    assert not d_grid["feasible"][1, 1] and d_grid["feasible"][0].all()
    check_against_brute_force(d_flat, flat, 0.5)
