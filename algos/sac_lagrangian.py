"""SAC-Lagrangian: TorchRL's SAC with a cost critic and a learned Lagrange multiplier.

The constrained problem is ``max_pi J_r(pi)  s.t.  J_c(pi) <= d``, with ``J_c`` the
expected discounted cost-to-go and ``d`` the ``cost_limit``. Its Lagrangian
``L(pi, lambda) = J_r(pi) - lambda * (J_c(pi) - d)`` is optimised by gradient steps on
both sides at once: the actor descends ``SAC actor loss + lambda * Qc(s, a~pi)`` and
the multiplier ascends ``lambda * (J_c - d)``, so it rises while the policy's estimated
cost exceeds the limit and decays while it is under.

:class:`SACLagrangianLoss` is a subclass of :class:`torchrl.objectives.SACLoss` (v2: twin
Q nets, no value net), so everything SACLoss does is kept: the reward TD target and
``loss_qvalue``, the learned temperature ``log_alpha``, target Q nets for
:class:`~torchrl.objectives.SoftUpdate`, ``make_value_estimator(gamma=...)`` and
``set_keys``. It adds

* a cost critic: ``num_cost_nets`` copies (default 2) of ``cost_network``, regressed
  (MSE, ``loss_cost_qvalue``) on the TD(0) target
  ``c_t + gamma * (1 - terminated) * max_k Qc_target_k(s', a'~pi)``, without an entropy
  term, with target copies that the same ``SoftUpdate`` moves;
* the cost penalty of the actor, ``lambda.detach() * Qc(s, a~pi)`` at the actor's
  reparameterised sample, through detached cost-net parameters;
* the multiplier, log-parameterised: ``lambda = exp(log_lagrange)``, trained on
  ``loss_lagrange = -lambda * (Qc(s, a~pi).detach() - cost_limit)`` (batch mean).

By default this is the plain log-parameterised Lagrangian (gradient descent-ascent on
``log_lagrange``). With ``pid=(kp, ki, kd)`` the multiplier follows the PID Lagrangian
of Stooke et al. (2020), as FSRL and OmniSafe use it, updated from the same estimate at
every forward pass: ``I = max(0, I + ki * (J - d))``, ``lambda = max(0, kp * P + I +
kd * max(0, J_s - J_s'))``, where ``P`` is an exponential moving average of ``J - d``
and ``J_s``, ``J_s'`` are this and the previous pass's moving average of ``J``
(``pid_ema`` their smoothing). The proportional and derivative terms react to the
violation and its growth before the integral has wound up, which damps the plain
Lagrangian's overshoot (a multiplier that grows for as long as the cost stays high,
then holds the policy long after it has come down).

Why the multiplier reads ``Qc(s, a~pi)`` rather than episode costs: the replay buffer's
episodes were collected by older policies, whereas ``Qc`` at the current policy's action
estimates the discounted cost-to-go of the policy being optimised, from the buffer's
states. It is the same quantity the actor's penalty term differentiates, so the actor
and the multiplier play on one Lagrangian, and it updates every gradient step, without
waiting for fresh episodes. Its units are a discounted sum of per-step costs:
``cost_limit`` is stated in the same units, and :func:`discounted_cost_limit` converts a
per-step budget.

Design choices (see :class:`SACLagrangianLoss` for the arguments):

* the TD target takes the **max** over the target cost nets, the pessimistic mirror of
  SAC's min over its target Q nets: it errs towards overestimating the cost;
* the actor's penalty and the multiplier's estimate use the **mean** over the cost nets
  by default (``cost_aggregation="max"`` is available): the target is already
  pessimistic, so a second max would compound the bias into both the penalty and the
  multiplier;
* the actor loss is not normalised by ``1 + lambda`` by default
  (``normalize_actor_loss=False``): its reward part is then SAC's actor loss exactly,
  at any ``lambda``, and the penalty is added on top. Normalising bounds the loss's
  scale (and so the actor's effective step) as the multiplier grows.

One backward pass of the sum of all ``loss_*`` entries gives each part only its own
gradient: the actor loss sees detached Q and cost parameters and a detached ``lambda``;
the Q and cost losses use the batch's actions and targets computed under
``torch.no_grad()``; ``loss_lagrange`` reads a detached cost estimate, so it reaches only
``log_lagrange``; ``loss_alpha`` only ``log_alpha``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule, dispatch
from tensordict.utils import NestedKey, unravel_key
from torch import Tensor
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SACLoss
from torchrl.objectives.sac import compute_rsample_log_prob
from torchrl.objectives.utils import _cache_values, _vmap_func, distance_loss

__all__ = ["SACLagrangianLoss", "discounted_cost_limit"]

_AGGREGATIONS = ("mean", "max")


def discounted_cost_limit(per_step_limit: float, gamma: float) -> float:
    """The discounted cost-to-go of a constant per-step cost: ``per_step_limit / (1 - gamma)``.

    :class:`SACLagrangianLoss` compares its ``cost_limit`` with ``Qc``, a discounted sum
    of per-step costs; this states a per-step budget in those units. Use the ``gamma``
    of the loss's value estimator (``make_value_estimator(gamma=...)``).

    Args:
        per_step_limit: the allowed average cost per step.
        gamma: the discount factor, in ``[0, 1)``.

    Returns:
        The equivalent limit on the discounted cost-to-go.

    Raises:
        ValueError: ``gamma`` is not in ``[0, 1)``.

    Examples:
        >>> discounted_cost_limit(1.0, 0.75)
        4.0
        >>> round(discounted_cost_limit(0.05, 0.99), 6)
        5.0
    """
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {gamma}")
    return float(per_step_limit) / (1.0 - float(gamma))


class SACLagrangianLoss(SACLoss):
    """SAC (v2) with a twin cost critic and a learned, log-parameterised Lagrange multiplier.

    See the module docstring for the objective and the design choices. The cost of a
    transition is read from ``("next", cost)`` (``set_keys(cost=...)`` renames it), like
    the reward.

    Parameters for a trainer's optimisers: ``actor_network_params``,
    ``qvalue_network_params``, ``log_alpha`` (as SACLoss), ``cost_network_params`` and
    ``log_lagrange``. ``SoftUpdate(loss, tau=...)`` updates the target Q and the target
    cost nets.

    Args:
        actor_network: the stochastic actor (e.g. a ``ProbabilisticActor`` over a
            ``TanhNormal``).
        qvalue_network: the reward critic ``Q(s, a)``, writing ``"state_action_value"``;
            copied ``num_qvalue_nets`` times, as in SACLoss.
        cost_network: the cost critic ``Qc(s, a)``: a ``TensorDictModule`` reading
            observations and the action, writing ``tensor_keys.cost_value``
            (``"state_action_cost_value"`` by default; a network with a single, other out
            key sets ``cost_value`` to it). A single module is copied ``num_cost_nets``
            times (freshly resampled, as SACLoss does for Q nets); a list of modules is
            stacked.

    Keyword Args:
        cost_limit: the bound ``d`` on the estimated discounted cost-to-go
            ``mean Qc(s, a~pi)``; see :func:`discounted_cost_limit`. A buffer: it can
            be reassigned during training (``loss.cost_limit = 5.0``).
        num_cost_nets: number of cost critics. Defaults to ``2``.
        lagrange_init: initial multiplier, ``> 0``. Defaults to ``1.0``.
        lagrange_max: upper clamp on the multiplier (applied to ``log_lagrange`` in
            place, as SACLoss clamps ``log_alpha``, or to the PID multiplier); ``None``
            (default) for none.
        pid: ``(kp, ki, kd)``: the PID Lagrangian instead of the learned one (module
            docstring); the integral starts at ``lagrange_init``. There is then no
            ``log_lagrange`` to optimise and ``loss_lagrange`` is zero. ``None``
            (default): the log-parameterised multiplier.
        pid_ema: the PID terms' moving-average factor in ``[0, 1)``. Defaults to ``0.95``.
        normalize_actor_loss: divide the actor loss by ``1 + lambda``, which keeps its
            scale bounded as the multiplier grows. Defaults to ``False``, where the
            reward part is SACLoss's actor loss exactly.
        cost_aggregation: how the cost nets are combined at the actor's action, for the
            penalty and the multiplier's estimate: ``"mean"`` (default) or ``"max"``.
            The TD target always takes the max over the target cost nets.
        cost_loss_function: distance of the cost regression. Defaults to ``"l2"`` (MSE).
        **kwargs: passed to :class:`~torchrl.objectives.SACLoss` (``num_qvalue_nets``,
            ``loss_function``, ``alpha_init``, ``fixed_alpha``, ``target_entropy``,
            ``action_spec``, ``delay_qvalue``, ``separate_losses``, ``reduction``, ...).
            ``value_network`` (SAC v1) is not supported. With ``separate_losses=True``,
            parameters the cost net shares with the actor are trained by the actor loss
            only, as SACLoss does for the Q nets.

    The cost target discounts with the ``gamma`` of the loss's value estimator (set by
    ``make_value_estimator(gamma=...)``; TorchRL's default is 0.99), and honours
    ``steps_to_next_obs`` as TD(0) does, so the reward and cost horizons agree. It is a
    one-step target whatever the reward's estimator, and it runs the actor on every next
    state (``skip_done_states`` applies to the reward target only; terminated
    transitions do not bootstrap either way).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import NormalParamExtractor, TensorDictModule
        >>> from torchrl.data import Bounded
        >>> from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
        >>> from torchrl.objectives import SoftUpdate
        >>> _ = torch.manual_seed(0)
        >>> n_obs, n_act, batch = 3, 2, 8
        >>> spec = Bounded(-torch.ones(n_act), torch.ones(n_act), (n_act,))
        >>> actor = ProbabilisticActor(
        ...     TensorDictModule(
        ...         torch.nn.Sequential(
        ...             MLP(in_features=n_obs, out_features=2 * n_act, num_cells=[16]),
        ...             NormalParamExtractor(),
        ...         ),
        ...         in_keys=["observation"],
        ...         out_keys=["loc", "scale"],
        ...     ),
        ...     in_keys=["loc", "scale"],
        ...     spec=spec,
        ...     distribution_class=TanhNormal,
        ...     return_log_prob=True,
        ... )
        >>> qvalue = ValueOperator(
        ...     MLP(in_features=n_obs + n_act, out_features=1, num_cells=[16]),
        ...     in_keys=["observation", "action"],
        ... )
        >>> cost = TensorDictModule(
        ...     MLP(in_features=n_obs + n_act, out_features=1, num_cells=[16]),
        ...     in_keys=["observation", "action"],
        ...     out_keys=["state_action_cost_value"],
        ... )
        >>> loss = SACLagrangianLoss(
        ...     actor, qvalue, cost, cost_limit=discounted_cost_limit(0.1, 0.9)
        ... )
        >>> loss.make_value_estimator(gamma=0.9)
        >>> updater = SoftUpdate(loss, tau=0.005)
        >>> data = TensorDict(
        ...     {
        ...         "observation": torch.randn(batch, n_obs),
        ...         "action": spec.rand((batch,)),
        ...         ("next", "observation"): torch.randn(batch, n_obs),
        ...         ("next", "reward"): torch.randn(batch, 1),
        ...         ("next", "cost"): torch.rand(batch, 1),
        ...         ("next", "done"): torch.zeros(batch, 1, dtype=torch.bool),
        ...         ("next", "terminated"): torch.zeros(batch, 1, dtype=torch.bool),
        ...     },
        ...     [batch],
        ... )
        >>> out = loss(data)
        >>> sorted(out.keys())  # doctest: +NORMALIZE_WHITESPACE
        ['alpha', 'cost_value', 'entropy', 'lagrange', 'loss_actor', 'loss_alpha',
         'loss_cost_qvalue', 'loss_lagrange', 'loss_qvalue']
        >>> sum(v for k, v in out.items() if k.startswith("loss_")).backward()
        >>> loss.log_lagrange.grad is not None
        True
        >>> updater.step()
    """

    @dataclass
    class _AcceptedKeys(SACLoss._AcceptedKeys):
        """SACLoss's configurable keys, plus the cost's.

        Attributes:
            cost: the per-step cost, read from ``("next", cost)``. Defaults to ``"cost"``.
            cost_value: the cost critic's output. Defaults to ``"state_action_cost_value"``.
        """

        cost: NestedKey = "cost"
        cost_value: NestedKey = "state_action_cost_value"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    _schedulable_buffers = frozenset({"cost_limit"})

    cost_network: TensorDictModule
    cost_network_params: TensorDictParams
    target_cost_network_params: TensorDictParams

    def __init__(
        self,
        actor_network: ProbabilisticTensorDictSequential,
        qvalue_network: TensorDictModule | list[TensorDictModule],
        cost_network: TensorDictModule | list[TensorDictModule],
        *,
        cost_limit: float,
        num_cost_nets: int = 2,
        lagrange_init: float = 1.0,
        lagrange_max: float | None = None,
        pid: tuple[float, float, float] | None = None,
        pid_ema: float = 0.95,
        normalize_actor_loss: bool = False,
        cost_aggregation: str = "mean",
        cost_loss_function: str = "l2",
        **kwargs,
    ) -> None:
        if "value_network" in kwargs:
            raise TypeError("SACLagrangianLoss is SAC v2: it takes no value_network.")
        if not math.isfinite(cost_limit):
            raise ValueError(f"cost_limit must be finite, got {cost_limit}")
        if num_cost_nets < 1:
            raise ValueError(f"num_cost_nets must be >= 1, got {num_cost_nets}")
        if not lagrange_init > 0:
            raise ValueError(f"lagrange_init must be > 0, got {lagrange_init}")
        if lagrange_max is not None and not lagrange_max >= lagrange_init:
            raise ValueError(
                f"lagrange_max ({lagrange_max}) must be >= lagrange_init ({lagrange_init})"
            )
        if pid is not None and (len(pid) != 3 or min(pid) < 0):
            raise ValueError(f"pid must be three gains (kp, ki, kd) >= 0, got {pid}")
        if not 0 <= pid_ema < 1:
            raise ValueError(f"pid_ema must be in [0, 1), got {pid_ema}")
        if cost_aggregation not in _AGGREGATIONS:
            raise ValueError(
                f"cost_aggregation must be one of {_AGGREGATIONS}, got {cost_aggregation!r}"
            )
        super().__init__(actor_network, qvalue_network, None, **kwargs)

        self.num_cost_nets = num_cost_nets
        self.normalize_actor_loss = normalize_actor_loss
        self.cost_aggregation = cost_aggregation
        self.cost_loss_function = cost_loss_function
        compare_against = (
            list(actor_network.parameters()) if kwargs.get("separate_losses", False) else None
        )
        self.convert_to_functional(
            cost_network,
            "cost_network",
            expand_dim=num_cost_nets,
            create_target_params=True,
            compare_against=compare_against,
        )
        out_keys = list(self.cost_network.out_keys)
        if self.tensor_keys.cost_value not in out_keys and len(out_keys) == 1:
            self.tensor_keys.cost_value = out_keys[0]

        device = self.log_alpha.device
        self.register_buffer("cost_limit", torch.tensor(float(cost_limit), device=device))
        self.pid = None if pid is None else tuple(float(k) for k in pid)
        self.pid_ema = float(pid_ema)
        self.lagrange_max = lagrange_max
        if self.pid is None:
            self.register_parameter(
                "log_lagrange",
                torch.nn.Parameter(torch.tensor(math.log(lagrange_init), device=device)),
            )
        else:  # the PID state: integral, smoothed violation and cost, and the multiplier
            zero = torch.zeros((), device=device)
            self.register_buffer("pid_integral", torch.tensor(float(lagrange_init), device=device))
            self.register_buffer("pid_violation", zero.clone())
            self.register_buffer("pid_cost", torch.full((), math.nan, device=device))
            self.register_buffer("pid_lagrange", torch.tensor(float(lagrange_init), device=device))
        if lagrange_max is not None:
            self.register_buffer(
                "max_log_lagrange", torch.tensor(math.log(lagrange_max), device=device)
            )
        else:
            self.max_log_lagrange = None

        # SACLoss built its vmapped callers (and chose the vmap randomness) before the
        # cost network existed: redo both so that they see it.
        self._vmap_randomness = None
        self._make_vmap()
        self._set_in_keys()

    # ------------------------------------------------------------------ plumbing

    def _make_vmap(self) -> None:
        super()._make_vmap()
        if "cost_network" in self.__dict__:
            self._vmap_cost_networkN0 = _vmap_func(
                self.cost_network,
                (None, 0),
                randomness=self.vmap_randomness,
                pseudo_vmap=self.deactivate_vmap,
            )

    def _set_in_keys(self) -> None:
        super()._set_in_keys()
        if "cost_network" in self.__dict__:
            keys = [
                *self._in_keys,
                unravel_key(("next", self.tensor_keys.cost)),
                *self.cost_network.in_keys,
            ]
            self._in_keys = list(dict.fromkeys(keys))

    @property
    def out_keys(self) -> list[str]:
        if self._out_keys is None:
            self._out_keys = [
                "loss_actor",
                "loss_qvalue",
                "loss_alpha",
                "loss_cost_qvalue",
                "loss_lagrange",
                "alpha",
                "entropy",
                "lagrange",
                "cost_value",
            ]
        return self._out_keys

    @out_keys.setter
    def out_keys(self, values) -> None:
        self._out_keys = values

    @property
    @_cache_values
    def _cached_detached_cost_params(self):
        return self.cost_network_params.detach()

    @property
    def _lagrange(self) -> Tensor:
        """The multiplier, detached (after clamping ``log_lagrange`` to ``lagrange_max``)."""
        if self.pid is not None:
            return self.pid_lagrange.clone()
        if self.max_log_lagrange is not None:
            self.log_lagrange.data.clamp_(max=self.max_log_lagrange)
        with torch.no_grad():
            return self.log_lagrange.exp()

    def _cost_discount(self, tensordict: TensorDictBase, like: Tensor) -> Tensor:
        """The value estimator's gamma (``gamma ** steps_to_next_obs`` where given)."""
        estimator = self.value_estimator
        gamma = getattr(estimator, "gamma", None)
        if gamma is None:
            raise AttributeError(
                f"{type(self).__name__} discounts the cost with its value estimator's "
                f"gamma, but {type(estimator).__name__} has none."
            )
        gamma = torch.as_tensor(gamma, device=like.device, dtype=like.dtype)
        steps_key = getattr(estimator.tensor_keys, "steps_to_next_obs", "steps_to_next_obs")
        steps = tensordict.get(steps_key, None)
        if steps is not None:
            gamma = gamma ** steps.reshape(like.shape).to(like.dtype)
        return gamma

    def _get_cost(self, tensordict: TensorDictBase, like: Tensor) -> Tensor:
        """``tensordict[("next", cost)]`` shaped as ``like`` (a ``[*batch, 1]`` value)."""
        key = unravel_key(("next", self.tensor_keys.cost))
        cost = tensordict.get(key, None)
        if cost is None:
            raise KeyError(
                f"{type(self).__name__}: the batch has no cost entry {key!r}. Write the "
                "per-step cost there, or name its key with loss.set_keys(cost=...)."
            )
        if cost.shape != like.shape:
            if cost.numel() != like.numel():
                raise RuntimeError(
                    f"the cost {key!r} has shape {tuple(cost.shape)}, expected {tuple(like.shape)}"
                )
            cost = cost.reshape(like.shape)
        return cost

    def _aggregate(self, values: Tensor) -> Tensor:
        """Combines the cost nets' values (dim 0) as ``cost_aggregation`` says."""
        if self.cost_aggregation == "max":
            return values.max(0)[0]
        return values.mean(0)

    # ------------------------------------------------------------------ losses

    @torch.no_grad()
    def _compute_cost_target(self, tensordict: TensorDictBase) -> Tensor:
        """TD(0) cost target ``c + gamma * (1 - terminated) * max_k Qc_target_k(s', a')``."""
        next_td = tensordict.get("next").copy()
        with (
            set_exploration_type(ExplorationType.RANDOM),
            self.actor_network_params.to_module(self.actor_network, preserve_module_state=False),
        ):
            next_dist = self.actor_network.get_dist(next_td)
            next_action, _ = compute_rsample_log_prob(next_dist)
        next_td.set(self.tensor_keys.action, next_action)
        next_td = self._vmap_cost_networkN0(
            next_td.select(*self.cost_network.in_keys, strict=False),
            self.target_cost_network_params,
        )
        next_cost_value = next_td.get(self.tensor_keys.cost_value).max(0)[0]
        cost = self._get_cost(tensordict, next_cost_value)
        terminated = tensordict.get(("next", self.tensor_keys.terminated), None)
        if terminated is None:  # as TD(0): done stands in for a missing terminated
            terminated = tensordict.get(("next", self.tensor_keys.done))
        terminated = terminated.reshape(next_cost_value.shape)
        not_terminated = (~terminated.bool()).to(next_cost_value.dtype)
        gamma = self._cost_discount(tensordict, next_cost_value)
        return (cost + gamma * not_terminated * next_cost_value).squeeze(-1)

    def cost_qvalue_loss(self, tensordict: TensorDictBase) -> tuple[Tensor, dict[str, Tensor]]:
        """Sum over the cost nets of their squared TD(0) errors on the batch's actions.

        Args:
            tensordict: the batch.

        Returns:
            The reduced loss and ``{"td_error": max_k |Qc_k - target|}`` (detached).
        """
        weights = self._maybe_get_priority_weight(tensordict)
        target = self._compute_cost_target(tensordict)
        td_pred = self._vmap_cost_networkN0(
            tensordict.select(*self.cost_network.in_keys, strict=False),
            self.cost_network_params,
        )
        pred = td_pred.get(self.tensor_keys.cost_value).squeeze(-1)
        loss = distance_loss(
            pred, target.expand_as(pred), loss_function=self.cost_loss_function
        ).sum(0)
        loss = self._reduce_loss(loss, tensordict=tensordict, weights=weights)
        return loss, {"td_error": (pred - target).detach().abs().max(0)[0]}

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[Tensor, dict[str, Tensor]]:
        """SACLoss's actor loss plus ``lambda * Qc(s, a~pi)`` at the same sample.

        Args:
            tensordict: the batch.

        Returns:
            The reduced loss and ``{"log_prob", "cost_value"}``: the sample's log-prob and
            the aggregated ``Qc(s, a~pi)`` per sample, both detached.
        """
        weights = self._maybe_get_priority_weight(tensordict)
        # SACLoss.actor_loss, with the sample kept for the cost term
        with (
            set_exploration_type(ExplorationType.RANDOM),
            self.actor_network_params.to_module(self.actor_network, preserve_module_state=False),
        ):
            dist = self.actor_network.get_dist(tensordict)
            a_reparm, log_prob = compute_rsample_log_prob(dist)

        td_q = tensordict.select(*self.qvalue_network.in_keys, strict=False)
        td_q.set(self.tensor_keys.action, a_reparm)
        td_q = self._vmap_qnetworkN0(td_q, self._cached_detached_qvalue_params)
        min_q_logprob = td_q.get(self.tensor_keys.state_action_value).min(0)[0].squeeze(-1)
        if log_prob.shape != min_q_logprob.shape:
            raise RuntimeError(f"Losses shape mismatch: {log_prob.shape} and {min_q_logprob.shape}")
        loss_actor = self._alpha * log_prob - min_q_logprob

        # the cost penalty: gradient to the actor only (detached params and multiplier)
        td_c = tensordict.select(*self.cost_network.in_keys, strict=False)
        td_c.set(self.tensor_keys.action, a_reparm)
        td_c = self._vmap_cost_networkN0(td_c, self._cached_detached_cost_params)
        cost_value = self._aggregate(td_c.get(self.tensor_keys.cost_value)).squeeze(-1)
        if cost_value.shape != loss_actor.shape:
            raise RuntimeError(f"Losses shape mismatch: {cost_value.shape} and {loss_actor.shape}")
        lagrange = self._lagrange
        loss_actor = loss_actor + lagrange * cost_value
        if self.normalize_actor_loss:
            loss_actor = loss_actor / (1.0 + lagrange)
        loss_actor = self._reduce_loss(loss_actor, tensordict=tensordict, weights=weights)
        return loss_actor, {"log_prob": log_prob.detach(), "cost_value": cost_value.detach()}

    def _lagrange_loss(self, cost_value: Tensor, tensordict: TensorDictBase) -> Tensor:
        """``-lambda * (Qc(s, a~pi) - cost_limit)``, reduced over the batch (a mean by default).

        No priority weights: the constraint is on the policy's cost from the buffer's
        states, not on the TD-error-weighted ones.
        """
        if self.pid is not None:
            self._pid_update(cost_value.detach().mean())
            return torch.zeros((), device=cost_value.device)
        if self.max_log_lagrange is not None:
            self.log_lagrange.data.clamp_(max=self.max_log_lagrange)
        loss = -self.log_lagrange.exp() * (cost_value.detach() - self.cost_limit)
        return self._reduce_loss(loss, tensordict=tensordict)

    @torch.no_grad()
    def _pid_update(self, cost: Tensor) -> None:
        """One PID step of the multiplier from this batch's estimate ``J`` (module
        docstring); the first pass has no derivative."""
        kp, ki, kd = self.pid
        a = self.pid_ema
        violation = cost - self.cost_limit
        self.pid_integral.copy_((self.pid_integral + ki * violation).clamp(min=0))
        self.pid_violation.mul_(a).add_((1 - a) * violation)
        if self.pid_cost.isnan():  # the first pass: nothing to smooth with, no rise
            smoothed, rise = cost, 0.0
        else:
            smoothed = a * self.pid_cost + (1 - a) * cost
            rise = (smoothed - self.pid_cost).clamp(min=0)
        self.pid_cost.copy_(smoothed)
        lagrange = (kp * self.pid_violation + self.pid_integral + kd * rise).clamp(min=0)
        if self.lagrange_max is not None:
            lagrange = lagrange.clamp(max=self.lagrange_max)
        self.pid_lagrange.copy_(lagrange)

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """The SAC losses, ``loss_cost_qvalue``, ``loss_lagrange`` and diagnostics.

        Args:
            tensordict: a batch of transitions with ``("next", cost)`` besides SACLoss's
                entries.

        Returns:
            A TensorDict with ``loss_actor``, ``loss_qvalue``, ``loss_alpha``,
            ``loss_cost_qvalue``, ``loss_lagrange`` and the detached ``alpha``,
            ``entropy``, ``lagrange`` and ``cost_value`` (the batch mean of
            ``Qc(s, a~pi)``, the multiplier's estimate). The reward TD error is written
            to ``tensordict[priority]``, as SACLoss does.
        """
        loss_qvalue, value_metadata = self.qvalue_v2_loss(tensordict)
        loss_cost_qvalue, _ = self.cost_qvalue_loss(tensordict)
        loss_actor, metadata_actor = self.actor_loss(tensordict)
        weights = self._maybe_get_priority_weight(tensordict)
        loss_alpha = self._reduce_loss(
            self._alpha_loss(log_prob=metadata_actor["log_prob"]),
            tensordict=tensordict,
            weights=weights,
        )
        cost_value = metadata_actor["cost_value"]
        loss_lagrange = self._lagrange_loss(cost_value, tensordict)
        tensordict.set(self.tensor_keys.priority, value_metadata["td_error"])
        shapes = {loss.shape for loss in (loss_actor, loss_qvalue, loss_cost_qvalue)}
        if len(shapes) != 1:
            raise RuntimeError(f"Losses shape mismatch: {shapes}")
        entropy = -metadata_actor["log_prob"]
        out = {
            "loss_actor": loss_actor,
            "loss_qvalue": loss_qvalue,
            "loss_alpha": loss_alpha,
            "loss_cost_qvalue": loss_cost_qvalue,
            "loss_lagrange": loss_lagrange,
        }
        scalars = {
            "alpha": self._alpha,
            "entropy": entropy.detach().mean(),
            "lagrange": self._lagrange,
            "cost_value": cost_value.mean(),
        }
        if self.reduction == "none":
            td_out = TensorDict(out, batch_size=tensordict.batch_size)
            if self.scalar_output_mode == "non_tensor":
                for key, value in scalars.items():
                    td_out.set_non_tensor(key, value)
        else:
            td_out = TensorDict({**out, **scalars}, batch_size=[])
        self._clear_weakrefs(
            tensordict,
            td_out,
            "actor_network_params",
            "qvalue_network_params",
            "cost_network_params",
            "target_actor_network_params",
            "target_qvalue_network_params",
            "target_cost_network_params",
        )
        return td_out
