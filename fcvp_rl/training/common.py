"""What the vision policy's and the heads' trainers share: their env, on training bodies,
each collector worker with its own share of the slots (:func:`train_env_factory`), and
the validation episodes they score a policy on (:func:`validation_records`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from torchrl.envs import EnvBase

from fcvp_rl.algos.sac import worker_share
from fcvp_rl.engine.evaluate import evaluate
from fcvp_rl.engine.splits import TRAIN_BODIES
from fcvp_rl.envs import DressingEnv, Episode, make_env_from_config


def train_env_factory(env_cfg: Mapping[str, Any], num_envs: int, seed: int, horizon: int,
                      **options: Any) -> Callable[..., DressingEnv]:  # fmt: skip
    """A trainer's env factory: ``make_env(worker=0, workers=1)`` builds the env of
    ``env_cfg`` on the training bodies with ``horizon`` and ``options`` (a reward's
    fields), holding collector ``worker``'s share of ``num_envs`` slots and its seed
    (:func:`~fcvp_rl.algos.sac.worker_share`)."""

    def make_env(worker: int = 0, workers: int = 1) -> DressingEnv:
        share = worker_share(num_envs, seed, worker, workers)
        return make_env_from_config(env_cfg, horizon=horizon, body_indices=TRAIN_BODIES,
                                    **options, **share)  # fmt: skip

    return make_env


def validation_records(
    policy: Any,
    physics: Mapping[str, Any],
    episodes: Sequence[Episode],
    options: Mapping[str, Any],
    num_envs: int,
    seed: int,
    wrap_env: Callable[[DressingEnv], EnvBase] | None = None,
) -> list[dict]:
    """One record per validation episode (:func:`~fcvp_rl.engine.evaluate.evaluate`, no
    progress bar): what a trainer's score is computed from."""
    records, _ = evaluate(policy, physics, episodes, num_envs=num_envs, seed=seed,
                          env_options=dict(options), progress=False, wrap_env=wrap_env)  # fmt: skip
    return records


__all__ = ["train_env_factory", "validation_records"]
