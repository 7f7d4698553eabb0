"""SAC updates/s: one ``sac_update`` (actor, both critics, temperature, target nets).

The modules come from a factory, ``factory(batch_size) -> (actor, qvalue, batch)``, so
any actor and critic can be measured: the PointNet++ nets on raw point-cloud batches,
or their heads on stored latents (frozen-encoder mode). The default factory is a
stand-in, SAC-paper-sized MLPs (2 x 256) on a 64-d observation.

Usage::

    python bench/sac.py                                     # the stand-in MLPs, batch 64
    python bench/sac.py --factory fcvp_rl.nets.pointnet:sac_modules --batch 64 --updates 20
    python bench/sac.py --threads 1
"""

from __future__ import annotations

import argparse
import importlib
import time
from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate

from fcvp_rl.algos.sac import SACConfig, make_loss, make_optimizers, sac_update

ACTION_DIM = 6


def updates_per_second(
    loss_module: SACLoss,
    optimizers: dict[str, torch.optim.Optimizer],
    batch: TensorDictBase,
    n: int,
    warmup: int = 3,
) -> float:
    """SAC updates per second on one batch, after ``warmup`` untimed updates.

    Args:
        loss_module: from :func:`fcvp_rl.algos.sac.make_loss`.
        optimizers: from :func:`fcvp_rl.algos.sac.make_optimizers`.
        batch: transitions as the replay buffer returns them.
        n: timed updates.
        warmup: untimed updates first (allocator, lazy buffers).

    Returns:
        ``n`` over the wall time of the ``n`` updates.
    """
    target_updater = SoftUpdate(loss_module, tau=SACConfig.target_update)
    for i in range(warmup):
        sac_update(loss_module, optimizers, batch, target_updater, update=i)
    start = time.perf_counter()
    for i in range(n):
        sac_update(loss_module, optimizers, batch, target_updater, update=warmup + i)
    return n / (time.perf_counter() - start)


def stand_in_modules(batch_size: int, obs_dim: int = 64, width: int = 256) -> tuple:
    """MLP actor and critic on an ``observation`` vector, and a random batch for them."""
    actor_net = nn.Sequential(
        MLP(in_features=obs_dim, out_features=2 * ACTION_DIM, num_cells=[width, width]),
        NormalParamExtractor(),
    )
    actor = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=Bounded(-1.0, 1.0, shape=(ACTION_DIM,)),
        distribution_class=TanhNormal,
        return_log_prob=True,
    )

    class Critic(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.mlp = MLP(in_features=obs_dim + ACTION_DIM, out_features=1,
                           num_cells=[width, width])  # fmt: skip

        def forward(self, observation, action):
            return self.mlp(torch.cat([observation, action], -1))

    qvalue = ValueOperator(Critic(), in_keys=["observation", "action"])
    B = batch_size
    batch = TensorDict(
        {
            "observation": torch.randn(B, obs_dim),
            "action": torch.rand(B, ACTION_DIM) * 2 - 1,
            "next": {
                "observation": torch.randn(B, obs_dim),
                "reward": torch.randn(B, 1),
                "done": torch.zeros(B, 1, dtype=torch.bool),
                "terminated": torch.zeros(B, 1, dtype=torch.bool),
            },
        },
        batch_size=[B],
    )
    return actor, qvalue, batch


def load_factory(spec: str) -> Callable[[int], tuple]:
    """``"package.module:function"`` -> the function."""
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--factory", default=None,
                        help="module:function returning (actor, qvalue, batch)")  # fmt: skip
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--updates", type=int, default=100)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)

    torch.set_num_threads(args.threads)
    factory = load_factory(args.factory) if args.factory else stand_in_modules
    actor, qvalue, batch = factory(args.batch)
    loss = make_loss(SACConfig(), actor, qvalue)
    rate = updates_per_second(loss, make_optimizers(SACConfig(), loss), batch, args.updates)
    params = sum(p.numel() for p in loss.parameters())
    print(f"{args.factory or 'stand-in MLPs'}: {rate:.1f} updates/s "
          f"({1e3 / rate:.1f} ms) at batch {args.batch}, {args.threads} threads, "
          f"{params / 1e3:.0f}k loss parameters")  # fmt: skip


if __name__ == "__main__":
    main()
