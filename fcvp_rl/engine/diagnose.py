"""Counterfactual diagnostics of a force model: its predictions against the simulator's.

At states sampled from the vision policy's rollouts (its mode, on a fixed schedule),
``K`` candidates are drawn as :class:`~fcvp_rl.transforms.FCVPTransform` draws them,
scored by the force model and executed by the oracle
(:class:`~fcvp_rl.models.oracle.SimulatorForceModel`, the true next force). What decides
FCVP's choice is how the model ranks and thresholds candidates of one state, not its
L1 over a dataset, so per state: the Spearman rank correlation between predicted and
true force; pooled: precision and recall of "feasible" (``<= tau``) against the truth;
the regret of FCVP's choice on the model (its true force and its policy log-prob)
against FCVP's choice on the truth; and L1. Two predictors that read no candidate are
the baselines: persistence (the current force) and the mean (the true forces' mean
over all rows); a constant ranks nothing, so its correlation is undefined (NaN).

The rollouts have no safety stop (the paper's protocol), so a slot caught in a snag goes
on far past the safety limit (hundreds of N); those states swamp L1 and the mean, and a
robot would have stopped before them. Every number is reported twice: over all states,
and over the states before the slot's force first passed the safety limit (those of the
robot protocol, whose episode ends there).

``fcvp-rl diagnose force_model=<ckpt>`` (:mod:`fcvp_rl.apps.diagnose`) writes ``metrics.json``, a
generated ``card.md`` and two plots (predicted against true force, the histogram of
the per-state correlations).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import torch
from scipy.stats import spearmanr
from tensordict import TensorDictBase
from torch import Tensor
from torchrl.envs.utils import ExplorationType, set_exploration_type

from fcvp_rl.engine.rollout import step_slots
from fcvp_rl.envs import DressingEnv
from fcvp_rl.models.oracle import SimulatorForceModel
from fcvp_rl.transforms import FCVPTransform
from fcvp_rl.transforms.fcvp import ForceModel

PREDICTORS = ("model", "persistence", "mean")
"""What :func:`scores` compares: the force model and its two baselines."""


def sample_states(
    env: DressingEnv,
    actor,
    force_model: ForceModel,
    every: int = 10,
    num_candidates: int = 16,
    uniform_prob: float = 0.1,
    seed: int = 0,
    horizon: int | None = None,
) -> dict[str, Tensor]:
    """Runs ``actor``'s mode on ``env``; every ``every`` steps, scores ``K`` candidates.

    Args:
        env: the env on its schedule (one round: every slot from a reset).
        actor: writes ``loc`` and ``scale`` (the vision actor).
        force_model: the model under test (:class:`~fcvp_rl.transforms.fcvp.ForceModel`).
        every: steps between two sampled states of a slot (the first at step 0).
        num_candidates: ``K``.
        uniform_prob: ``p`` of the candidate mixture, as FCVP's.
        seed: seed of the candidates.
        horizon: steps at most; ``None``: the env's.

    Returns:
        Rows, one per (sampled step, active slot): ``predicted``, ``true``,
        ``log_prob`` ``(S, K)``, ``current`` ``(S,)`` (the force at the state) and
        ``passed`` ``(S,)`` bool (the slot's force passed the safety limit at this state
        or before).
    """
    oracle = SimulatorForceModel(env)
    scorer = FCVPTransform(force_model, tau=math.inf, num_candidates=num_candidates,
                           uniform_prob=uniform_prob, seed=seed)  # fmt: skip
    keys = ("predicted", "true", "log_prob", "current", "passed")
    rows: dict[str, list[Tensor]] = {k: [] for k in keys}
    limit = float(oracle.env.task_config.safety_limit)
    step, passed = 0, None

    def act(td: TensorDictBase) -> TensorDictBase:
        nonlocal step, passed
        over = td["force"].reshape(-1) > limit
        passed = over if passed is None else passed | over
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            td = actor(td)
        td["action"] = td["loc"].tanh()
        if step % every == 0:
            decision = scorer.choose(td)
            candidates = decision["candidates"][:, 0]
            latent = oracle.encode(*(td[k] for k in oracle.in_keys[:3]))
            true, _ = oracle.predict(latent, td["force_history"], candidates)
            keep = ~td["done"].reshape(-1)  # a slot whose episode ended holds still
            rows["predicted"].append(decision["candidate_force"][:, 0][keep])
            rows["true"].append(true[keep])
            rows["log_prob"].append(decision["candidate_log_prob"][:, 0][keep])
            rows["current"].append(td["force"].reshape(-1)[keep])
            rows["passed"].append(passed[keep])
        step += 1
        return td

    for _ in step_slots(env, act, env.task_config.horizon if horizon is None else horizon):
        pass
    out = {k: torch.cat(v).cpu() for k, v in rows.items()}
    return {k: v if v.dtype == torch.bool else v.double() for k, v in out.items()}


def fcvp_choice(bound: Tensor, log_prob: Tensor, limit: float) -> Tensor:
    """FCVP's pick per row ``(S,)``: the feasible (``bound <= limit``) candidate of highest
    log-prob, else the one of lowest bound (as :class:`FCVPTransform` picks)."""
    feasible = bound <= limit
    best = log_prob.masked_fill(~feasible, -math.inf).argmax(-1)
    return torch.where(feasible.any(-1), best, bound.argmin(-1))


def scores(rows: Mapping[str, Tensor], tau: float) -> dict[str, dict[str, float]]:
    """The diagnostics of :func:`sample_states`' rows, per predictor of :data:`PREDICTORS`.

    Args:
        rows: ``predicted``, ``true``, ``log_prob`` ``(S, K)`` and ``current`` ``(S,)``.
        tau: the feasibility threshold.

    Returns:
        Per predictor: ``spearman_median``, ``spearman_mean`` (over states with a defined
        correlation), ``spearman_defined`` (their share), ``precision``, ``recall``
        (feasible at ``tau``, pooled; NaN when nothing is predicted or truly feasible),
        ``l1``, ``regret_force`` (mean true force of its pick minus the oracle's pick's),
        ``regret_log_prob`` (mean log-prob of the oracle's pick minus its pick's),
        ``picked_infeasible`` (share of states whose pick is truly over ``tau`` where the
        oracle's is not) and ``states``.

    Examples:
        >>> import torch
        >>> true = torch.tensor([[1.0, 2.0, 3.0], [3.0, 1.0, 2.0]], dtype=torch.float64)
        >>> rows = dict(predicted=true.clone(), true=true, log_prob=torch.zeros(2, 3,
        ...             dtype=torch.float64), current=torch.tensor([2.0, 2.0]))
        >>> s = scores(rows, tau=2.5)
        >>> s["model"]["spearman_median"], s["model"]["precision"], s["model"]["regret_force"]
        (1.0, 1.0, 0.0)
        >>> import math; math.isnan(s["persistence"]["spearman_median"])
        True
    """
    true, log_prob = rows["true"], rows["log_prob"]
    S = true.shape[0]
    predictions = {
        "model": rows["predicted"],
        "persistence": rows["current"].unsqueeze(-1).expand_as(true),
        "mean": torch.full_like(true, float(true.mean())),
    }
    oracle_pick = fcvp_choice(true, log_prob, tau)
    at = torch.arange(S)
    out = {}
    for name, pred in predictions.items():
        rho = np.array([_spearman(p, t) for p, t in zip(pred.numpy(), true.numpy(), strict=True)])
        defined = rho[~np.isnan(rho)]
        pred_ok, true_ok = pred <= tau, true <= tau
        both = float((pred_ok & true_ok).sum())
        pick = fcvp_choice(pred, log_prob, tau)
        over = (true[at, pick] > tau) & (true[at, oracle_pick] <= tau)
        out[name] = {
            "spearman_median": float(np.median(defined)) if len(defined) else math.nan,
            "spearman_mean": float(defined.mean()) if len(defined) else math.nan,
            "spearman_defined": len(defined) / S,
            "precision": both / float(pred_ok.sum()) if pred_ok.any() else math.nan,
            "recall": both / float(true_ok.sum()) if true_ok.any() else math.nan,
            "l1": float((pred - true).abs().mean()),
            "regret_force": float((true[at, pick] - true[at, oracle_pick]).mean()),
            "regret_log_prob": float((log_prob[at, oracle_pick] - log_prob[at, pick]).mean()),
            "picked_infeasible": float(over.double().mean()),
            "states": S,
        }
    return out


def _spearman(pred: np.ndarray, true: np.ndarray) -> float:
    """Spearman's rho of one state's candidates; NaN when either side is constant."""
    if np.ptp(pred) == 0 or np.ptp(true) == 0:
        return math.nan
    return float(spearmanr(pred, true).statistic)






def write_plots(out: Path, rows: Mapping[str, Tensor], tau: float | None = None) -> list[Path]:
    """``predicted_vs_true.png`` and ``spearman_hist.png`` in ``out``: the states before
    the safety limit and those after it (``passed``) apart, on a symlog scale."""

    matplotlib.use("Agg")

    pred, true = rows["predicted"].numpy(), rows["true"].numpy()
    passed = rows["passed"].numpy() if "passed" in rows else np.zeros(len(true), dtype=bool)
    groups = [(~passed, "before the safety limit"), (passed, "after it")]
    paths = [out / "predicted_vs_true.png", out / "spearman_hist.png"]
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    for mask, label in groups:
        if mask.any():
            ax.scatter(true[mask].ravel(), pred[mask].ravel(), s=3, alpha=0.3, label=label)
    top = float(max(true.max(), pred.max(), 1e-6))
    ax.plot([0, top], [0, top], "k--", lw=0.8)
    if tau is not None:
        ax.axvline(tau, color="grey", lw=0.8, ls=":")
        ax.axhline(tau, color="grey", lw=0.8, ls=":")
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlim(left=0)  # forces are >= 0: no empty negative half
    ax.set_ylim(bottom=0)
    ax.set(xlabel="true next force (N)", ylabel="predicted (N)", title="every candidate")
    ax.legend(loc="upper left", fontsize=8, markerscale=3)
    fig.tight_layout()
    fig.savefig(paths[0], dpi=120)
    plt.close(fig)
    rho = np.array([_spearman(p, t) for p, t in zip(pred, true, strict=True)])
    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    data = [rho[mask & ~np.isnan(rho)] for mask, _ in groups]
    ax.hist(data, bins=20, range=(-1, 1), stacked=True, label=[g[1] for g in groups])
    ax.set(xlabel="Spearman rho, predicted against true", ylabel="states")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(paths[1], dpi=120)
    plt.close(fig)
    return paths




__all__ = ["PREDICTORS", "fcvp_choice", "sample_states", "scores", "write_plots"]
