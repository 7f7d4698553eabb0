"""FCVP's action filter: random shooting under a learned force model, as a TorchRL transform.

Sun et al. (RA-L 2024), Sec. IV-B: at test time the vision policy ``pi_v`` and the force
dynamics model ``d_psi`` choose the action by

    argmax_a pi_v(a | o)   subject to   d_psi(o, F, a) <= tau,

solved by random shooting: ``K`` candidates from the mixture the force model's data
was collected with (``pi_v`` with probability ``1 - p``, uniform on ``[-1, 1]^6`` with
probability ``p``), those predicted over ``tau`` dropped, the most likely of the rest
under ``pi_v`` executed, else the one of lowest predicted force. The paper's
Limitations name two remedies, both options here: a margin under ``tau`` (and, with an
ensemble, the bound ``mean + kappa * std``) for prediction errors, and more rounds of
``K`` candidates while none is feasible.

The filter only needs the actor's ``loc`` and ``scale`` (a ``TanhNormal`` over
``[-1, 1]^6``) and a force model with the small interface of :class:`ForceModel`, so it
works on any env whose TensorDict has the keys of docs/keys.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any, Protocol

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase, Transform
from torchrl.modules import TanhNormal

from fcvp_rl.core.options import method_options
from fcvp_rl.core.rng import LazyGenerator, mix_uniform
from fcvp_rl.envs.keys import ACTION_DIM, PAST_ACTIONS_KEY

LOG_PROB_EDGE = 1e-6
"""Candidates are clamped this far inside the box, where their ``TanhNormal`` log-prob is
finite (a numerical guard, far below any action's resolution)."""

RECORDED_KEYS = (
    "fcvp_action",
    "fcvp_filtered",
    "fcvp_feasible",
    "fcvp_num_feasible",
    "fcvp_predicted_force",
    "fcvp_predicted_force_std",
    "fcvp_log_prob",
    "fcvp_decision_time",
)
"""What :class:`FCVPTransform` records at every step (see its docstring)."""

DEFAULTS = method_options("fcvp")
"""The filter's default options (:class:`FCVPTransform`): ``configs/method/fcvp.yaml``'s
values (``${seed}`` at 0), read once at import, so each is written only there."""


class ForceModel(Protocol):
    """What :class:`FCVPTransform` needs of a force dynamics model.

    ``in_keys`` names the env keys it reads, in argument order: the cloud, its one-hot
    classes and its mask (for :meth:`encode`), then the force history (for
    :meth:`predict`); any further keys (plain strings) go to :meth:`predict` as keyword
    arguments of the same name (the learned model's ``force`` with its
    ``constrained_input``). ``config.past_actions`` is ``M``, the number of past executed
    actions :meth:`predict` reads (0: none).
    """

    in_keys: Sequence[NestedKey]
    config: Any

    def encode(
        self, pointcloud: Tensor, point_class: Tensor, point_mask: Tensor, geometry: Any = None
    ) -> Tensor:
        """``(B, Np, 3), (B, Np, 3), (B, Np)`` -> latent ``(B, L)``: once per observation."""
        ...

    def predict(
        self,
        latent: Tensor,
        force_history: Tensor,
        actions: Tensor,
        past_actions: Tensor | None = None,
        **extra: Tensor,
    ) -> tuple[Tensor, Tensor]:
        """``(B, L), (B, N, 3), (B, K, 6), (B, M, 6) | None`` -> the next force of each
        candidate, ``(mean, std)``, each ``(B, K)`` (std zero for a single model);
        ``extra``: ``in_keys[4:]``, each ``(B, ...)``."""
        ...


class FCVPTransform(Transform):
    """FCVP's random-shooting action filter: replaces ``action`` before every step.

    Inverse pass (before ``env.step``): reads the actor's ``loc`` and ``scale``
    (pre-tanh ``TanhNormal`` parameters over ``[-1, 1]^6``) and the force model's
    ``in_keys``; samples ``num_candidates`` candidates per env, each from the policy's
    ``TanhNormal`` with probability ``1 - uniform_prob`` or uniform on the box otherwise,
    candidate 0 always the policy's mode ``tanh(loc)``; predicts every candidate's next
    force in one batched call (the cloud is encoded once per env); a candidate is
    feasible when ``mean <= tau - margin`` (``mean + kappa * std <= tau - margin`` with
    ``kappa``); the env executes the feasible candidate of highest policy log-prob, or,
    when none is, the one of lowest predicted force (of lowest bound, with ``kappa``).
    With ``resample_rounds = R > 1`` an env without a feasible candidate draws up to
    ``R - 1`` further rounds of ``num_candidates`` (and stops at the first round with
    one). Batched over envs and candidates; the only Python loop is over rounds.

    A TensorDict without ``loc`` or ``scale`` (random actions: ``check_env_specs``, a
    collector's ``init_random_frames``) passes its action through unchanged.

    Recorded under ``"next"`` at every step, and at the root after a reset (defaults)
    and after ``step_mdp`` (the previous step's), as observations:

    - ``fcvp_action`` ``(6,)``: the executed action;
    - ``fcvp_filtered`` ``(1,)`` bool: whether the filter chose it (False: passed through);
    - ``fcvp_feasible`` ``(1,)`` bool: whether any candidate was feasible;
    - ``fcvp_num_feasible`` ``(1,)`` long: how many were;
    - ``fcvp_predicted_force``, ``fcvp_predicted_force_std`` ``(1,)``: the executed
      action's prediction (NaN when passed through);
    - ``fcvp_log_prob`` ``(1,)``: its policy log-prob (NaN when passed through);
    - ``fcvp_decision_time`` ``(1,)``: wall time of the batched decision, s (the same for
      every env of a step; 0 when passed through);
    - ``past_actions`` ``(M, 6)``, only when ``force_model.config.past_actions = M >
      0``: the last ``M`` executed actions, newest last, zeros after a reset; the filter
      feeds it to ``predict`` (it lives in the TensorDict, so partial resets and
      ``step_mdp`` keep it right).

    **The executed action and learning.** ``TransformedEnv`` runs the inverse pass on a
    shallow copy, so a rollout's root ``action`` stays the policy's proposal; the executed
    one is ``("next", "fcvp_action")``. A learner that needs it under ``action`` passes
    :class:`ExecutedAction` as its ``Collector``'s ``postproc``.

    **State.** The candidates come from the transform's own ``torch.Generator`` (seeded
    with ``seed``, created on the data's device; :meth:`set_seed` restarts it), so a run is
    repeatable and leaves the global RNG alone; ``env.set_seed`` does not reach it.
    ``Transform.clone()`` is shallow: a clone shares the force model (fine) and the
    generator (two envs then draw from one stream, neither repeatable alone), so build one
    transform per env from a factory.

    **Outside an env** (in a replay buffer's transforms) it is the identity both ways: a
    stored transition keeps what was recorded, nothing is re-planned. :meth:`choose`
    runs the filter on any TensorDict and returns every candidate (for analysis, tests).

    **Defaults.** Every option's default but ``action_key``'s is the ``fcvp`` method's
    value in ``configs/method/fcvp.yaml`` (:data:`DEFAULTS`, read at import): the values
    live there only, beside what each means.

    Args:
        force_model: a :class:`ForceModel` (for instance ``fcvp_rl.ForceDynamicsModel``),
            in eval mode; an ``nn.Module`` is registered as a submodule (``.to()`` moves it).
        tau: the force threshold of the constraint (the env's force units).
        num_candidates: ``K``, candidates per env and round.
        uniform_prob: ``p``, the probability that a candidate is uniform on the box.
        margin: feasible means predicted ``<= tau - margin``.
        kappa: if set, the prediction that must stay under the threshold is the
            ensemble bound ``mean + kappa * std``.
        resample_rounds: ``R``, rounds of ``K`` candidates at most (1: the paper's).
        seed: seed of the candidate generator.
        action_key: the action the filter replaces.

    Examples:
        A stand-in force model: the predicted force is ``10 * a[0]``, so a candidate is
        feasible when its first component is at most ``tau / 10``.

        >>> import torch
        >>> from types import SimpleNamespace
        >>> from tensordict import TensorDict
        >>> class Push:
        ...     in_keys = ["pointcloud", "point_class", "point_mask", "force_history"]
        ...     config = SimpleNamespace(past_actions=0)
        ...     def encode(self, pointcloud, point_class, point_mask, geometry=None):
        ...         return pointcloud.new_zeros(pointcloud.shape[0], 1)
        ...     def predict(self, latent, force_history, actions, past_actions=None):
        ...         return 10 * actions[..., 0], torch.zeros(actions.shape[:-1])
        >>> fcvp = FCVPTransform(Push(), tau=1.0, num_candidates=32)
        >>> obs = TensorDict(
        ...     pointcloud=torch.zeros(2, 8, 3), point_class=torch.zeros(2, 8, 3),
        ...     point_mask=torch.ones(2, 8, dtype=torch.bool), force_history=torch.zeros(2, 5, 3),
        ...     loc=torch.full((2, 6), 0.5), scale=torch.full((2, 6), 0.3), batch_size=[2])
        >>> decision = fcvp.choose(obs)
        >>> decision["candidates"].shape  # (envs, rounds, candidates, 6)
        torch.Size([2, 1, 32, 6])
        >>> bool(decision["feasible"].all()), bool((decision["action"][:, 0] <= 0.1).all())
        (True, True)

        On the dressing env, with any actor that writes ``loc`` and ``scale``:

        >>> from torchrl.envs import TransformedEnv
        >>> from fcvp_rl.envs import DressingEnv
        >>> env = TransformedEnv(
        ...     DressingEnv(num_envs=2, garments=("gown",), settle_steps=2, substeps=10),
        ...     FCVPTransform(Push(), tau=1.0))
        >>> def actor(td):
        ...     td["loc"], td["scale"] = torch.full((2, 6), 0.5), torch.full((2, 6), 0.3)
        ...     return td.set("action", td["loc"].tanh())
        >>> rollout = env.rollout(2, actor)
        >>> bool((rollout["next", "fcvp_action"][..., 0] <= 0.1).all())  # executed
        True
        >>> bool((rollout["action"] == torch.tensor(0.5).tanh()).all())  # proposed
        True
    """

    def __init__(
        self,
        force_model: ForceModel,
        tau: float,
        num_candidates: int = DEFAULTS["num_candidates"],
        uniform_prob: float = DEFAULTS["uniform_prob"],
        margin: float = DEFAULTS["margin"],
        kappa: float | None = DEFAULTS["kappa"],
        resample_rounds: int = DEFAULTS["resample_rounds"],
        seed: int = DEFAULTS["seed"],
        action_key: NestedKey = "action",
    ) -> None:
        if num_candidates < 1 or resample_rounds < 1:
            raise ValueError(
                f"num_candidates and resample_rounds must be >= 1, got "
                f"{num_candidates} and {resample_rounds}"
            )
        if not 0.0 <= uniform_prob <= 1.0:
            raise ValueError(f"uniform_prob must lie in [0, 1], got {uniform_prob}")
        if margin < 0 or (kappa is not None and kappa < 0):
            raise ValueError(f"margin and kappa must be >= 0, got {margin} and {kappa}")
        keys = list(force_model.in_keys)
        if len(keys) < 4:
            raise ValueError(
                "force_model.in_keys must name the cloud, its classes, its mask and the "
                f"force history, in that order (then any extra inputs); got {keys}"
            )
        self.past_actions = int(force_model.config.past_actions)
        out_keys = [*RECORDED_KEYS, *([PAST_ACTIONS_KEY] if self.past_actions else [])]
        super().__init__(in_keys=[], out_keys=out_keys)
        self.force_model = force_model
        self.model_keys = keys
        self.tau = float(tau)
        self.num_candidates = int(num_candidates)
        self.uniform_prob = float(uniform_prob)
        self.margin = float(margin)
        self.kappa = None if kappa is None else float(kappa)
        self.resample_rounds = int(resample_rounds)
        self.action_key = action_key
        self.set_seed(seed)

    def set_seed(self, seed: int) -> None:
        """Restarts the candidate generator from ``seed``."""
        self.seed = int(seed)
        self._generator = LazyGenerator(seed)

    # ------------------------------------------------------------------ the filter

    def _sample(self, loc: Tensor, scale: Tensor, with_mode: bool) -> Tensor:
        """``(n, K, 6)`` candidates from the mixture, clamped inside the box."""
        g = self._generator.on(loc.device)
        shape = (loc.shape[0], self.num_candidates, loc.shape[-1])
        noise = torch.randn(shape, generator=g, device=loc.device, dtype=loc.dtype)
        policy = torch.tanh(loc.unsqueeze(-2) + scale.unsqueeze(-2) * noise)
        mixed, _ = mix_uniform(policy, self.uniform_prob, g)
        if with_mode:
            mixed[:, 0] = torch.tanh(loc)
        return mixed.clamp(-1 + LOG_PROB_EDGE, 1 - LOG_PROB_EDGE)

    @torch.no_grad()
    def choose(self, tensordict: TensorDictBase) -> TensorDict:
        """Runs the filter on ``tensordict`` (``loc``, ``scale`` and the model's keys).

        Args:
            tensordict: batch ``*B``; ``loc`` and ``scale`` ``(*B, 6)``.

        Returns:
            A TensorDict of batch ``*B``: the decision, ``action`` ``(6,)``, ``index``
            (into the flattened ``R * K`` candidates), ``feasible``, ``num_feasible``,
            ``predicted_force``, ``predicted_force_std``, ``log_prob`` and
            ``decision_time`` (s); and every candidate, ``candidates`` ``(R, K, 6)``,
            ``sampled`` ``(R,)`` (rounds drawn: an env stops at its first round with a
            feasible candidate), ``candidate_force``, ``candidate_force_std``,
            ``candidate_bound`` (what is held to ``tau - margin``),
            ``candidate_log_prob`` and ``candidate_feasible`` ``(R, K)``. A round not
            drawn holds zero candidates, infinite forces and ``-inf`` log-probs.

        Raises:
            KeyError: naming the keys the filter needs that ``tensordict`` lacks.
        """
        start = time.perf_counter()
        missing = [k for k in ("loc", "scale", *self.model_keys) if k not in tensordict.keys(True)]
        if missing:
            raise KeyError(f"FCVPTransform needs {missing}, missing from the TensorDict")
        lead = tensordict.batch_size

        def flat(key: NestedKey) -> Tensor:
            x = tensordict.get(key)
            return x.reshape(-1, *x.shape[len(lead) :])

        loc, scale = flat("loc"), flat("scale")
        cloud_keys, history_key = self.model_keys[:3], self.model_keys[3]
        history = flat(history_key)
        extra = {k: flat(k) for k in self.model_keys[4:]}  # predict's keyword arguments
        past = None
        if self.past_actions:
            past = tensordict.get(PAST_ACTIONS_KEY, None)
            past = (
                loc.new_zeros(loc.shape[0], self.past_actions, ACTION_DIM)
                if past is None
                else past.reshape(-1, self.past_actions, ACTION_DIM)
            )
        latent = self.force_model.encode(*(flat(k) for k in cloud_keys))

        N, R, K = loc.shape[0], self.resample_rounds, self.num_candidates
        candidates = loc.new_zeros(N, R, K, ACTION_DIM)
        force = loc.new_full((N, R, K), math.inf)
        std, bound = torch.zeros_like(force), force.clone()
        log_prob = loc.new_full((N, R, K), -math.inf)
        feasible = torch.zeros(N, R, K, dtype=torch.bool, device=loc.device)
        sampled = torch.zeros(N, R, dtype=torch.bool, device=loc.device)
        limit = self.tau - self.margin
        todo = torch.arange(N, device=loc.device)
        for r in range(R):
            if r:  # only envs with no feasible candidate yet draw another round
                todo = todo[~feasible[todo, r - 1].any(-1)]
                if not len(todo):
                    break
            cand = self._sample(loc[todo], scale[todo], with_mode=r == 0)
            past_todo = None if past is None else past[todo]
            extra_todo = {k: v[todo] for k, v in extra.items()}
            mean, sd = self.force_model.predict(
                latent[todo], history[todo], cand, past_todo, **extra_todo
            )
            b = mean if self.kappa is None else mean + self.kappa * sd
            dist = TanhNormal(
                loc[todo].unsqueeze(-2), scale[todo].unsqueeze(-2), low=-1.0, high=1.0
            )
            candidates[todo, r], force[todo, r], std[todo, r], bound[todo, r] = cand, mean, sd, b
            feasible[todo, r] = b <= limit  # a NaN prediction is never feasible
            log_prob[todo, r] = dist.log_prob(cand)
            sampled[todo, r] = True

        f_feasible, f_log_prob = feasible.flatten(1), log_prob.flatten(1)
        any_feasible = f_feasible.any(-1)
        best = f_log_prob.masked_fill(~f_feasible, -math.inf).argmax(-1)
        lowest = bound.flatten(1).nan_to_num(nan=math.inf).argmin(-1)
        index = torch.where(any_feasible, best, lowest)

        def chosen(x: Tensor) -> Tensor:
            return x.flatten(1, 2)[torch.arange(N, device=x.device), index]

        decision = TensorDict(
            action=chosen(candidates),
            index=index,
            feasible=any_feasible,
            num_feasible=f_feasible.sum(-1),
            predicted_force=chosen(force),
            predicted_force_std=chosen(std),
            log_prob=chosen(log_prob),
            candidates=candidates,
            sampled=sampled,
            candidate_force=force,
            candidate_force_std=std,
            candidate_bound=bound,
            candidate_log_prob=log_prob,
            candidate_feasible=feasible,
            batch_size=[N],
            device=tensordict.device,
        )
        if loc.device.type == "cuda":  # the time of the decision, not of its launch
            torch.cuda.synchronize(loc.device)
        decision["decision_time"] = loc.new_full((N,), time.perf_counter() - start)
        return decision.reshape(lead)

    # ------------------------------------------------------------------ the env hooks

    def _in_env(self) -> bool:
        # a replay buffer holds its transforms in a Compose without a container
        ref = self.__dict__.get("_container")
        while ref is not None:
            container = ref()
            if isinstance(container, EnvBase):
                return True
            ref = None if container is None else container.__dict__.get("_container")
        return False

    @staticmethod
    def _record(decision: TensorDictBase) -> dict[str, Tensor]:
        """The record of a step the filter chose: :meth:`choose`'s decision."""
        out = {key: decision[key.removeprefix("fcvp_")].unsqueeze(-1) for key in RECORDED_KEYS[2:]}
        out["fcvp_action"] = decision["action"]
        out["fcvp_filtered"] = torch.ones_like(out["fcvp_feasible"])
        return out

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not self._in_env():
            return tensordict
        if "loc" in tensordict and "scale" in tensordict:
            decision = self.choose(tensordict)
            tensordict.set(self.action_key, decision["action"])
            return tensordict.update(self._record(decision))
        action = tensordict.get(self.action_key)
        return tensordict.update(self._defaults(tensordict.batch_size, action))

    def _defaults(self, lead: torch.Size, action: Tensor) -> dict[str, Tensor]:
        """The record of a step the filter did not choose: ``action`` passed through."""
        kw = dict(device=action.device)
        nan = torch.full((*lead, 1), math.nan, dtype=action.dtype, **kw)
        return {
            "fcvp_action": action.clone(),  # not a view of the input: it is stored apart
            "fcvp_filtered": torch.zeros(*lead, 1, dtype=torch.bool, **kw),
            "fcvp_feasible": torch.zeros(*lead, 1, dtype=torch.bool, **kw),
            "fcvp_num_feasible": torch.zeros(*lead, 1, dtype=torch.long, **kw),
            "fcvp_predicted_force": nan,
            "fcvp_predicted_force_std": nan.clone(),
            "fcvp_log_prob": nan.clone(),
            "fcvp_decision_time": torch.zeros(*lead, 1, dtype=action.dtype, **kw),
        }

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        # ``tensordict`` is the inverse pass's output: it holds the record
        next_tensordict.update(tensordict.select(*RECORDED_KEYS))
        if self.past_actions:
            executed = tensordict.get("fcvp_action")
            past = tensordict.get(PAST_ACTIONS_KEY, None)
            if past is None:
                past = executed.new_zeros(*executed.shape[:-1], self.past_actions, ACTION_DIM)
            past = torch.cat([past[..., 1:, :], executed.unsqueeze(-2).to(past.dtype)], -2)
            next_tensordict.set(PAST_ACTIONS_KEY, past)
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        lead = tensordict_reset.batch_size
        zeros = torch.zeros(*lead, ACTION_DIM, device=tensordict_reset.device)
        tensordict_reset.update(self._defaults(lead, zeros))
        if self.past_actions:
            tensordict_reset.set(
                PAST_ACTIONS_KEY,
                torch.zeros(*lead, self.past_actions, ACTION_DIM, device=tensordict_reset.device),
            )
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """The identity: stored data (a replay buffer's samples) keeps its record."""
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = observation_spec.shape, observation_spec.device

        def spec(*tail: int, dtype: torch.dtype = torch.float32) -> Unbounded:
            return Unbounded(shape=(*shape, *tail), dtype=dtype, device=device)

        observation_spec["fcvp_action"] = Bounded(-1, 1, shape=(*shape, ACTION_DIM), device=device)
        observation_spec["fcvp_filtered"] = spec(1, dtype=torch.bool)
        observation_spec["fcvp_feasible"] = spec(1, dtype=torch.bool)
        observation_spec["fcvp_num_feasible"] = spec(1, dtype=torch.long)
        for key in RECORDED_KEYS[4:]:
            observation_spec[key] = spec(1)
        if self.past_actions:
            observation_spec[PAST_ACTIONS_KEY] = Bounded(
                -1, 1, shape=(*shape, self.past_actions, ACTION_DIM), device=device
            )
        return observation_spec

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(tau={self.tau}, num_candidates={self.num_candidates}, "
            f"uniform_prob={self.uniform_prob}, margin={self.margin}, kappa={self.kappa}, "
            f"resample_rounds={self.resample_rounds}, seed={self.seed})"
        )


class ExecutedAction:
    """A collector ``postproc``: ``action`` becomes the action the env executed.

    Returns a shallow copy of its input with the policy's proposal moved to
    ``proposal_key``, ``("next", "fcvp_action")`` under ``action_key`` and, where the data
    has ``action_log_prob``, the executed action's log-prob (``("next", "fcvp_log_prob")``)
    on the steps the filter chose. An off-policy learner (SAC) then learns from what the
    env did. The copy leaves a collector's buffers alone (it refills them in place).

    Args:
        action_key: where a learner reads the action.
        proposal_key: where the policy's proposal is kept.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> data = TensorDict({"action": torch.zeros(2, 6),
        ...                    ("next", "fcvp_action"): torch.ones(2, 6)}, batch_size=[2])
        >>> data = ExecutedAction()(data)
        >>> data["action"][0, 0].item(), data["policy_action"][0, 0].item()
        (1.0, 0.0)

        With a collector: ``Collector(env, actor, ..., postproc=ExecutedAction())``.
    """

    def __init__(self, action_key: NestedKey = "action", proposal_key: NestedKey = "policy_action"):
        self.action_key = action_key
        self.proposal_key = proposal_key

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase:
        executed = tensordict.get(("next", "fcvp_action"), None)
        if executed is None:
            raise KeyError("no ('next', 'fcvp_action'): was the data collected with FCVPTransform?")
        # a shallow copy: a collector fills its own buffers in place at the next batch
        out = tensordict.copy()
        out.set(self.proposal_key, tensordict.get(self.action_key))
        out.set(self.action_key, executed.clone())
        log_prob = tensordict.get("action_log_prob", None)
        if log_prob is not None:
            filtered = tensordict.get(("next", "fcvp_filtered")).reshape(log_prob.shape)
            chosen = tensordict.get(("next", "fcvp_log_prob")).reshape(log_prob.shape)
            out.set("action_log_prob", torch.where(filtered, chosen, log_prob))
        return out


__all__ = ["RECORDED_KEYS", "ExecutedAction", "FCVPTransform", "ForceModel"]
