"""How far a head's executed action strays from the vision policy's, step by step.

A sim-B head acts behind the frozen vision policy ``pi_v``: ``multimodal`` and
``multimodal_safe_rl`` replace its action, ``force_residual`` executes
``clip(a_v + residual_scale * delta, -1, 1)`` and so can never stray more than its reach
``residual_scale`` per component. Per step, this measures the gap
``max_i |a_i - a_v,i|`` between the executed action and ``pi_v``'s mode action at the same
state, over the steps before the episode's force first passes the safety limit (the
states a trainer sees: its episodes end there): the mean, and the shares of steps above
the given thresholds. Where a head that avoids a snag strays past the residual's reach in
most steps, the residual cannot act as that head does.

``python -m fcvp_rl.apps.reach`` runs it on a figure's rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase

from fcvp_rl.core.layout import REGIONS
from fcvp_rl.core.options import method_options
from fcvp_rl.engine.evaluate import evaluate
from fcvp_rl.models.policies import VISION_ACTION_KEY
from fcvp_rl.transforms.vision import EXECUTED_KEY

_REACH = method_options("force_residual")["residual_scale"]
THRESHOLDS = (_REACH, 2 * _REACH)
"""Gaps whose shares are reported: force_residual's reach (``residual_scale`` of
``configs/method/force_residual.yaml``), and twice it."""


def _gap(td: TensorDictBase) -> torch.Tensor:
    """Per env slot, ``max_i |a_i - a_v,i|`` of the step's executed action."""
    executed = td["next"].get(EXECUTED_KEY, td["action"])  # a residual's sum, else the action
    return (executed - td[VISION_ACTION_KEY]).abs().amax(-1)


def action_gaps(
    method: Any,
    physics: str | dict,
    episodes: Sequence,
    env_options: dict,
    num_envs: int = 16,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Runs ``method`` (a head behind ``pi_v``) once on every episode of a schedule by
    :func:`fcvp_rl.engine.evaluate.evaluate` (the paper protocol: no safety stop), so with a
    figure's ``num_envs`` and seed the episodes are that figure's.

    Returns:
        Per episode, in schedule order: ``gap`` ``(n,)``, ``max_i |a_i - a_v,i|`` of each
        executed action before the force first passed the safety limit (the step that
        passed it included), and ``stopped``: it passed it.
    """
    options = {**env_options, "stop_at_limit": False}
    records, series = evaluate(method, physics, episodes, num_envs, seed, options,
                               progress=False, series={"action_gap": _gap})  # fmt: skip
    # the robot protocol's steps: up to the first past the safety limit (fcvp_rl.core.stats)
    return [{"gap": torch.tensor(steps["action_gap"][: record["robot_steps"]]),
             "stopped": record["would_stop"]}
            for record, steps in zip(records, series, strict=True)]  # fmt: skip


def summarize(gaps: Sequence[dict], thresholds: Sequence[float] = THRESHOLDS) -> dict:
    """The mean gap and the share of steps above each threshold, before the stop, over
    the episodes of ``gaps``."""
    gap = torch.cat([g["gap"] for g in gaps])
    return {
        "episodes": len(gaps),
        "stopped": sum(g["stopped"] for g in gaps),
        "steps": int(gap.numel()),
        "mean_gap": float(gap.mean()),
        "share_above": {str(t): float((gap > t).float().mean()) for t in thresholds},
    }


def by_region(gaps: Sequence[dict], episodes: Sequence) -> dict[str, dict]:
    """:func:`summarize` per region of the schedule, then over all of it (``"all"``)."""
    regions = dict.fromkeys(e.region for e in episodes)
    out = {REGIONS[r]: summarize([g for g, e in zip(gaps, episodes, strict=True) if e.region == r])
           for r in regions}  # fmt: skip
    return out | {"all": summarize(gaps)}





