"""SACLagrangianLoss: the multiplier's direction, the cost critic, gradient isolation,
the actor's cost penalty, keys and the target-net updater."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate

from fcvp_rl.algos.sac_lagrangian import SACLagrangianLoss, discounted_cost_limit

N_OBS, N_ACT, BATCH = 3, 2, 64
SPEC = Bounded(-torch.ones(N_ACT), torch.ones(N_ACT), (N_ACT,))
LOSS_KEYS = ("loss_actor", "loss_qvalue", "loss_alpha", "loss_cost_qvalue", "loss_lagrange")


pytestmark = pytest.mark.usefixtures("one_thread")


def make_actor() -> ProbabilisticActor:
    net = torch.nn.Sequential(
        MLP(in_features=N_OBS, out_features=2 * N_ACT, num_cells=[32]), NormalParamExtractor()
    )
    return ProbabilisticActor(
        TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=SPEC,
        distribution_class=TanhNormal,
        return_log_prob=True,
    )


def make_critic(out_key: str, depth: int = 1) -> TensorDictModule:
    """An MLP on (observation, action); ``depth=0`` is a single linear layer."""
    net = MLP(in_features=N_OBS + N_ACT, out_features=1, num_cells=32, depth=depth)
    return TensorDictModule(net, in_keys=["observation", "action"], out_keys=[out_key])


def make_loss(
    seed: int = 0, cost_depth: int = 1, gamma: float = 0.9, **kwargs
) -> tuple[SACLagrangianLoss, SoftUpdate]:
    torch.manual_seed(seed)
    kwargs.setdefault("cost_limit", 1.0)
    loss = SACLagrangianLoss(
        make_actor(),
        ValueOperator(
            MLP(in_features=N_OBS + N_ACT, out_features=1, num_cells=[32]),
            in_keys=["observation", "action"],
        ),
        make_critic("state_action_cost_value", depth=cost_depth),
        **kwargs,
    )
    loss.make_value_estimator(gamma=gamma)
    return loss, SoftUpdate(loss, tau=0.25)


def make_batch(
    cost: float | torch.Tensor = 1.0,
    terminated: bool | torch.Tensor = False,
    seed: int = 1,
    cost_key: str = "cost",
) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    terminated = torch.as_tensor(terminated).expand(BATCH, 1).clone()
    return TensorDict(
        {
            "observation": torch.randn(BATCH, N_OBS, generator=g),
            "action": torch.rand(BATCH, N_ACT, generator=g) * 2 - 1,
            ("next", "observation"): torch.randn(BATCH, N_OBS, generator=g),
            ("next", "reward"): torch.randn(BATCH, 1, generator=g),
            ("next", cost_key): torch.as_tensor(cost, dtype=torch.float32).expand(BATCH, 1).clone(),
            ("next", "done"): terminated.clone(),
            ("next", "terminated"): terminated,
        },
        [BATCH],
    )


def set_linear(params, weight: torch.Tensor, bias: torch.Tensor) -> None:
    """Writes a depth-0 critic's (stacked) linear weight ``[N, 1, in]`` and bias ``[N, 1]``."""
    for key, p in params.items(True, True):
        src = weight if key[-1] == "weight" else bias
        p.data.copy_(src.expand_as(p))


def action_weight(*coefs: float) -> torch.Tensor:
    """A linear critic weight that reads only the action (after the observation)."""
    w = torch.zeros(1, 1, N_OBS + N_ACT)
    w[0, 0, N_OBS:] = torch.tensor(coefs)
    return w


def test_discounted_cost_limit():
    assert discounted_cost_limit(1.0, 0.75) == 4.0
    assert discounted_cost_limit(0.0, 0.99) == 0.0
    assert discounted_cost_limit(0.05, 0.99) == pytest.approx(5.0)
    for gamma in (1.0, -0.1):
        with pytest.raises(ValueError, match="gamma"):
            discounted_cost_limit(1.0, gamma)


def test_constructor_checks():
    with pytest.raises(TypeError, match="value_network"):
        make_loss(value_network=make_critic("state_value"))
    with pytest.raises(ValueError, match="lagrange_init"):
        make_loss(lagrange_init=0.0)
    with pytest.raises(ValueError, match="lagrange_max"):
        make_loss(lagrange_init=2.0, lagrange_max=1.0)
    with pytest.raises(ValueError, match="cost_aggregation"):
        make_loss(cost_aggregation="min")


def test_forward_outputs_and_parameters():
    loss, _ = make_loss(lagrange_init=2.0)
    out = loss(make_batch())
    diagnostics = ("alpha", "entropy", "lagrange", "cost_value")
    assert set(out.keys()) == set(loss.out_keys) == {*LOSS_KEYS, *diagnostics}
    for key, value in out.items():
        assert value.shape == () and torch.isfinite(value), key
        assert value.requires_grad == (key in LOSS_KEYS), key
    assert out["lagrange"].item() == pytest.approx(2.0)
    # two cost nets, with their own target copies, in the places a trainer looks
    for p in loss.cost_network_params.values(True, True):
        assert p.shape[0] == 2 and p.requires_grad
    assert isinstance(loss.log_lagrange, torch.nn.Parameter)
    assert loss.log_lagrange.item() == pytest.approx(math.log(2.0))
    state = loss.state_dict()
    assert "log_lagrange" in state and "cost_limit" in state
    assert any(k.startswith("target_cost_network_params") for k in state)
    other, _ = make_loss(seed=5)
    other.load_state_dict(state)
    assert other.log_lagrange.item() == pytest.approx(math.log(2.0))
    # the cost limit is a schedulable buffer
    loss.cost_limit = 3.0
    assert isinstance(loss.cost_limit, torch.Tensor) and loss.cost_limit.item() == 3.0


def test_cost_target_and_diagnostics_exact():
    """Constant cost nets make every term computable by hand: the TD(0) target with the
    estimator's gamma, the max over the target copies, terminated masking, the mean at the
    actor's action, the multiplier loss, and the per-step discount of steps_to_next_obs."""
    loss, _ = make_loss(cost_depth=0, gamma=0.9, lagrange_init=2.0, cost_limit=0.25)
    set_linear(loss.cost_network_params, torch.zeros(1, 1, 5), torch.tensor([[0.5], [1.5]]))
    set_linear(loss.target_cost_network_params, torch.zeros(1, 1, 5), torch.tensor([[1.0], [3.0]]))
    terminated = torch.arange(BATCH).remainder(2).bool().unsqueeze(-1)
    batch = make_batch(cost=0.7, terminated=terminated)
    out = loss(batch)

    target = 0.7 + 0.9 * (~terminated).float().squeeze(-1) * 3.0  # max of the targets: 3
    expected = ((0.5 - target) ** 2 + (1.5 - target) ** 2).mean()
    torch.testing.assert_close(out["loss_cost_qvalue"], expected)
    assert out["cost_value"].item() == pytest.approx(1.0)  # mean of 0.5 and 1.5
    assert out["loss_lagrange"].item() == pytest.approx(-2.0 * (1.0 - 0.25))

    batch.set("steps_to_next_obs", torch.full((BATCH, 1), 2))
    target = 0.7 + 0.9**2 * (~terminated).float().squeeze(-1) * 3.0
    expected = ((0.5 - target) ** 2 + (1.5 - target) ** 2).mean()
    torch.testing.assert_close(loss(batch)["loss_cost_qvalue"], expected)

    pessimist, _ = make_loss(cost_depth=0, cost_aggregation="max", lagrange_init=2.0)
    set_linear(pessimist.cost_network_params, torch.zeros(1, 1, 5), torch.tensor([[0.5], [1.5]]))
    assert pessimist(make_batch())["cost_value"].item() == pytest.approx(1.5)


def test_multiplier_rises_over_the_limit_and_falls_under():
    def train(cost: float, cost_limit: float, steps: int = 60) -> tuple[float, float]:
        loss, _ = make_loss(cost_limit=cost_limit, lagrange_init=1.0)
        batch = make_batch(cost=cost, terminated=True)
        opt_cost = torch.optim.Adam(loss.cost_network_params.values(True, True), lr=5e-2)
        opt_lag = torch.optim.Adam([loss.log_lagrange], lr=5e-2)
        start = loss(batch)["lagrange"].item()
        for _ in range(steps):
            out = loss(batch)
            opt_cost.zero_grad()
            opt_lag.zero_grad()
            (out["loss_cost_qvalue"] + out["loss_lagrange"]).backward()
            opt_cost.step()
            opt_lag.step()
        end = loss(batch)
        assert end["cost_value"].item() == pytest.approx(cost, abs=0.3)
        return start, end["lagrange"].item()

    start, end = train(cost=5.0, cost_limit=1.0)
    assert end > 2.0 * start
    start, end = train(cost=0.0, cost_limit=1.0)
    assert end < 0.5 * start


def test_lagrange_max_clamps():
    loss, _ = make_loss(lagrange_init=1.0, lagrange_max=2.0)
    loss.log_lagrange.data.fill_(5.0)
    out = loss(make_batch())
    assert out["lagrange"].item() == pytest.approx(2.0)
    assert loss.log_lagrange.item() == pytest.approx(math.log(2.0))


def test_cost_critic_learns_a_terminal_cost():
    loss, _ = make_loss()
    batch = make_batch(cost=2.0, terminated=True)
    opt = torch.optim.Adam(loss.cost_network_params.values(True, True), lr=3e-2)
    first = None
    for _ in range(150):
        value = loss.cost_qvalue_loss(batch)[0]
        first = value.item() if first is None else first
        opt.zero_grad()
        value.backward()
        opt.step()
    assert loss.cost_qvalue_loss(batch)[0].item() < 0.01 * first
    pred = loss._vmap_cost_networkN0(
        batch.select("observation", "action"), loss.cost_network_params
    )["state_action_cost_value"]
    assert pred.shape == (2, BATCH, 1)
    torch.testing.assert_close(pred, torch.full_like(pred, 2.0), atol=0.15, rtol=0)


def test_gradient_isolation():
    """One backward of the summed losses: each loss reaches only its own parameters."""
    loss, _ = make_loss(lagrange_init=3.0)
    groups = {
        "actor": list(loss.actor_network_params.values(True, True)),
        "critic": list(loss.qvalue_network_params.values(True, True)),
        "alpha": [loss.log_alpha],
        "cost_critic": list(loss.cost_network_params.values(True, True)),
        "lagrange": [loss.log_lagrange],
    }
    expected = {
        "loss_actor": {"actor"},
        "loss_qvalue": {"critic"},
        "loss_alpha": {"alpha"},
        "loss_cost_qvalue": {"cost_critic"},
        "loss_lagrange": {"lagrange"},
    }
    out = loss(make_batch(cost=1.0))
    flat = [p for ps in groups.values() for p in ps]
    own = {}
    for key, want in expected.items():
        grads = torch.autograd.grad(out[key], flat, retain_graph=True, allow_unused=True)
        reached, i = set(), 0
        for name, ps in groups.items():
            gs = grads[i : i + len(ps)]
            i += len(ps)
            if any(g is not None and g.abs().sum() > 0 for g in gs):
                reached.add(name)
            if name in want:
                own[name] = gs
        assert reached == want, (key, reached)
    sum(out[k] for k in LOSS_KEYS).backward()
    for name, ps in groups.items():
        for p, g in zip(ps, own[name], strict=True):
            torch.testing.assert_close(p.grad, g)


def test_actor_loss_is_sacs_plus_the_penalty():
    """With Qc constant, the actor loss is SACLoss's (same Q params, same sample) plus
    lambda * Qc, divided by 1 + lambda when normalised."""
    batch = make_batch()
    for normalize in (False, True):
        loss, _ = make_loss(cost_depth=0, lagrange_init=3.0, normalize_actor_loss=normalize)
        set_linear(loss.cost_network_params, torch.zeros(1, 1, 5), torch.full((1, 1), 2.0))
        sac = SACLoss(loss.actor_network, make_critic("state_action_value"), num_qvalue_nets=2)
        sac.qvalue_network_params.data.copy_(loss.qvalue_network_params.data)
        sac.actor_network_params.data.copy_(loss.actor_network_params.data)
        torch.manual_seed(3)
        ours = loss.actor_loss(batch)[0]
        torch.manual_seed(3)
        theirs = sac.actor_loss(batch)[0]
        want = (theirs + 3.0 * 2.0) / (4.0 if normalize else 1.0)
        torch.testing.assert_close(ours, want)


def test_large_multiplier_steers_actions_to_lower_cost():
    """Qc = action[..., 0], reward Q = 0: the actor trained on its loss alone moves
    action[..., 0] down when lambda is large, and not when lambda is ~0."""
    batch = make_batch()

    def mean_first_action(lagrange: float) -> tuple[float, float]:
        loss, _ = make_loss(cost_depth=0, lagrange_init=lagrange, fixed_alpha=True, alpha_init=0.05)
        set_linear(loss.cost_network_params, action_weight(1.0, 0.0), torch.zeros(1, 1))
        for p in loss.qvalue_network_params.values(True, True):
            p.data.zero_()

        def first() -> float:
            with (
                torch.no_grad(),
                set_exploration_type(ExplorationType.DETERMINISTIC),
                loss.actor_network_params.to_module(loss.actor_network),
            ):
                return loss.actor_network(batch.select("observation"))["action"][:, 0].mean().item()

        before = first()
        opt = torch.optim.Adam(loss.actor_network_params.values(True, True), lr=1e-2)
        for _ in range(120):
            value = loss.actor_loss(batch)[0]
            opt.zero_grad()
            value.backward()
            opt.step()
        return before, first()

    before, steered = mean_first_action(10.0)
    before_free, free = mean_first_action(1e-6)
    assert before == pytest.approx(before_free)  # same seed, same start
    assert steered < before - 0.4 and steered < -0.5
    assert steered < free - 0.4


def test_set_keys_cost_and_missing_cost():
    loss, _ = make_loss(cost_depth=0)
    set_linear(loss.cost_network_params, torch.zeros(1, 1, 5), torch.zeros(2, 1))
    set_linear(loss.target_cost_network_params, torch.zeros(1, 1, 5), torch.zeros(2, 1))
    with pytest.raises(KeyError, match="'next', 'cost'"):
        loss(make_batch(cost_key="my_cost"))

    loss.set_keys(cost="my_cost")
    assert ("next", "my_cost") in loss.in_keys and ("next", "cost") not in loss.in_keys
    batch = make_batch(cost=1.0, terminated=True, cost_key="my_cost")
    batch.set(("next", "cost"), torch.full((BATCH, 1), 10.0))  # the old key is ignored
    assert loss(batch)["loss_cost_qvalue"].item() == pytest.approx(2 * 1.0**2)
    with pytest.raises(KeyError, match="my_cost"):
        loss(make_batch(cost_key="cost"))


def moved(new, old) -> bool:
    pairs = zip(new.values(True, True), old.values(True, True), strict=True)
    return any((n - o).abs().sum() > 0 for n, o in pairs)


def test_soft_update_moves_the_cost_targets():
    loss, updater = make_loss()
    assert {"target_cost_network_params", "target_qvalue_network_params"} <= set(
        updater._target_names
    )
    source = loss.cost_network_params
    target = loss.target_cost_network_params
    torch.testing.assert_close(target.data, source.data)
    with torch.no_grad():
        for p in source.values(True, True):
            p.add_(1.0)
    before = target.data.clone()
    q_before = loss.target_qvalue_network_params.data.clone()
    with torch.no_grad():
        for p in loss.qvalue_network_params.values(True, True):
            p.add_(1.0)
    updater.step()
    torch.testing.assert_close(target.data, 0.75 * before + 0.25 * source.data)
    assert moved(target.data, before) and moved(loss.target_qvalue_network_params.data, q_before)


def test_reduction_none_keeps_the_batch():
    loss, _ = make_loss(reduction="none", scalar_output_mode="exclude")
    out = loss(make_batch())
    assert set(out.keys()) == set(LOSS_KEYS)
    for key in LOSS_KEYS:
        assert out[key].shape == (BATCH,), key


# ------------------------------------------------------------------ make_loss's cost limit


@pytest.mark.parametrize(
    ("per_step", "gamma", "discounted"), [(0.02, 0.99, 2.0), (0.05, 0.9, 0.5), (1.0, 0.75, 4.0)]
)
def test_make_loss_states_the_per_step_cost_limit_as_a_discounted_one(per_step, gamma, discounted):
    """``SACConfig.cost_limit`` is a per-step budget ``d``; the multiplier compares the cost
    critic's discounted cost-to-go with ``d / (1 - gamma)`` (the sum of ``d`` over an
    infinite horizon discounted by ``gamma``), with the config's gamma. A slip by the
    horizon (``d`` passed as is, or ``d * 100``) fails here."""
    from fcvp_rl.algos.sac import SACConfig
    from fcvp_rl.algos.sac import make_loss as make_sac_loss

    torch.manual_seed(0)
    cfg = SACConfig(cost_limit=per_step, gamma=gamma, lagrange_init=2.0)
    loss = make_sac_loss(cfg, make_actor(), make_critic("state_action_value"), SPEC,
                         cost_critic=make_critic("state_action_cost_value", depth=0))  # fmt: skip
    assert isinstance(loss, SACLagrangianLoss)
    assert loss.cost_limit.item() == pytest.approx(discounted, rel=1e-6)
    assert loss.value_estimator.gamma == pytest.approx(gamma)  # the same discount
    # what the multiplier's loss actually holds Qc to: a constant Qc of 1.5
    set_linear(loss.cost_network_params, torch.zeros(1, 1, 5), torch.full((1, 1), 1.5))
    out = loss(make_batch())
    assert out["lagrange"].item() == pytest.approx(2.0)
    assert out["loss_lagrange"].item() == pytest.approx(-2.0 * (1.5 - discounted), rel=1e-5)


def test_make_loss_without_a_cost_critic_is_plain_sac():
    from fcvp_rl.algos.sac import SACConfig
    from fcvp_rl.algos.sac import make_loss as make_sac_loss

    loss = make_sac_loss(SACConfig(cost_limit=0.02), make_actor(),
                         make_critic("state_action_value"), SPEC)  # fmt: skip
    assert type(loss) is SACLoss and not hasattr(loss, "log_lagrange")


# ------------------------------------------------------------------ separate_losses=True


def test_separate_losses_builds_and_trains_every_part():
    loss, _ = make_loss(separate_losses=True, lagrange_init=2.0)
    out = loss(make_batch(cost=1.0))
    assert set(out.keys()) == {*LOSS_KEYS, "alpha", "entropy", "lagrange", "cost_value"}
    assert all(torch.isfinite(out[k]) for k in LOSS_KEYS)
    sum(out[k] for k in LOSS_KEYS).backward()
    groups = {
        "actor": list(loss.actor_network_params.values(True, True)),
        "critic": list(loss.qvalue_network_params.values(True, True)),
        "cost_critic": list(loss.cost_network_params.values(True, True)),
        "alpha": [loss.log_alpha],
        "lagrange": [loss.log_lagrange],
    }
    for name, params in groups.items():
        assert all(p.requires_grad for p in params), name  # nothing shared: all trainable
        assert all(p.grad is not None for p in params), name
        assert sum(p.grad.abs().sum() for p in params) > 0, name


class _SharedCost(torch.nn.Module):
    """A cost critic on ``embed(observation)`` and the action; ``embed`` is the actor's."""

    def __init__(self, embed: torch.nn.Module) -> None:
        super().__init__()
        self.embed = embed
        self.head = torch.nn.Linear(N_OBS + N_ACT, 1)

    def forward(self, observation, action):
        return self.head(torch.cat([self.embed(observation), action], -1))


def test_separate_losses_leaves_parameters_shared_with_the_actor_to_the_actor():
    """As documented: with ``separate_losses=True`` the cost loss does not train a layer
    the cost net shares with the actor; the cost net reads the actor's current values."""
    torch.manual_seed(0)
    embed = torch.nn.Linear(N_OBS, N_OBS)
    net = torch.nn.Sequential(
        embed,
        MLP(in_features=N_OBS, out_features=2 * N_ACT, num_cells=[32]),
        NormalParamExtractor(),
    )
    actor = ProbabilisticActor(
        TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"], spec=SPEC, distribution_class=TanhNormal, return_log_prob=True,
    )  # fmt: skip
    cost = TensorDictModule(_SharedCost(embed), in_keys=["observation", "action"],
                            out_keys=["state_action_cost_value"])  # fmt: skip
    qvalue = ValueOperator(
        MLP(in_features=N_OBS + N_ACT, out_features=1, num_cells=[32]),
        in_keys=["observation", "action"],
    )
    loss = SACLagrangianLoss(actor, qvalue, cost, cost_limit=1.0, separate_losses=True)
    loss.make_value_estimator(gamma=0.9)
    params = dict(loss.cost_network_params.items(True, True))
    shared = {k: v for k, v in params.items() if "embed" in k}
    own = {k: v for k, v in params.items() if "head" in k}
    assert len(shared) == 2 and len(own) == 2
    assert not any(v.requires_grad for v in shared.values())
    assert all(v.requires_grad for v in own.values())

    out = loss(make_batch(cost=1.0))
    actor_params = list(loss.actor_network_params.values(True, True))
    grads = torch.autograd.grad(out["loss_cost_qvalue"], actor_params, allow_unused=True,
                                retain_graph=True)  # fmt: skip
    assert all(g is None or g.abs().sum() == 0 for g in grads)  # the cost loss: not the actor's
    sum(out[k] for k in LOSS_KEYS).backward()
    assert embed.weight.grad is not None and embed.weight.grad.abs().sum() > 0  # actor loss
    assert all(v.grad is not None and v.grad.abs().sum() > 0 for v in own.values())
    assert loss.log_lagrange.grad is not None and loss.log_lagrange.grad != 0
    with torch.no_grad():  # an actor step moves the cost net's copy of the shared layer too
        embed.weight.add_(1.0)
    torch.testing.assert_close(shared[("module", "embed", "weight")][0], embed.weight.detach())


def test_the_pid_multiplier_rises_over_the_limit_falls_under_and_is_bounded():
    """Stooke et al.'s PID Lagrangian: no log-multiplier to learn; the integral winds up
    while the estimate is over the limit and down (never below 0) under it; the
    proportional term reacts at once; ``lagrange_max`` bounds it."""

    def run(cost: float, **kwargs) -> list[float]:
        loss, _ = make_loss(cost_limit=1.0, lagrange_init=1.0, **kwargs)
        assert not hasattr(loss, "log_lagrange")
        batch = make_batch(cost=cost, terminated=True)
        opt = torch.optim.Adam(loss.cost_network_params.values(True, True), lr=5e-2)
        values = []
        for _ in range(60):
            out = loss(batch)
            assert out["loss_lagrange"].item() == 0.0
            opt.zero_grad()
            out["loss_cost_qvalue"].backward()
            opt.step()
            values.append(out["lagrange"].item())
        return values

    over = run(5.0, pid=(0.5, 0.1, 0.1))
    assert over[-1] > over[20] > 2.0 * over[0]  # the integral winds up while over the limit
    under = run(0.0, pid=(0.5, 0.1, 0.1))
    assert under[-1] == 0.0 and min(under) >= 0.0
    bounded = run(5.0, pid=(0.5, 0.1, 0.1), lagrange_max=1.5)
    assert max(bounded) == pytest.approx(1.5)
    with pytest.raises(ValueError, match="three gains"):
        make_loss(pid=(1.0, -1.0, 0.0))


def test_sacconfig_selects_the_multiplier_and_its_optimisers():
    from fcvp_rl.algos.sac import SACConfig, make_optimizers
    from fcvp_rl.algos.sac import make_loss as make_sac_loss

    actor, qvalue = make_actor(), make_critic("state_action_value")
    for multiplier, learned in (("gradient", True), ("pid", False)):
        cfg = SACConfig(cost_limit=0.02, multiplier=multiplier, pid_kp=1.0, pid_ki=0.1,
                        lagrange_max=10.0)  # fmt: skip
        loss = make_sac_loss(cfg, actor, qvalue, cost_critic=make_critic("state_action_cost_value"))
        assert ("lagrange" in make_optimizers(cfg, loss)) == learned
        assert "cost_critic" in make_optimizers(cfg, loss) and loss.lagrange_max == 10.0
    with pytest.raises(ValueError, match="multiplier"):
        SACConfig(multiplier="pdi")
