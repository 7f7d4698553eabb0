"""SAC updates/s: one ``sac_update`` (actor, both critics, temperature, target nets).

The modules come from a factory, ``factory(batch_size) -> (actor, qvalue, batch[, cost
critic[, shared encoder]])``, so any actor and critic can be measured. By default:
SAC-paper-sized stand-in MLPs, the vision actor (cpu preset) end to end on the env's
clouds with the latent critic (geometry computed in the update, as before the buffer
stored it, and stored), with the pointwise critic, and with the critics as heads on a
shared encoder (:class:`~fcvp_rl.algos.sac.SharedEncoderSACLoss`, geometry stored), the
frozen-encoder heads on stored features, the sim-B baselines' heads (SAC and
SAC-Lagrangian) and DAgger's maximum-likelihood update of the vision actor. The
end-to-end variants run in alternating rounds (``--rounds``), so their ratios come
from one run.

Usage::

    python bench/sac.py                                  # every factory, batch 64, 2 threads
    python bench/sac.py --factory mypkg.mod:modules      # your (actor, qvalue, batch[, cost])
    python bench/sac.py --factory "multimodal head" --batch 256
    python bench/sac.py --threads 1
    python bench/sac.py --end-to-end --rounds 3          # only the end-to-end variants
"""

from __future__ import annotations

import argparse
import importlib
import math
import statistics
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
from fcvp_rl.envs.keys import ACTION_DIM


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


def env_batch(batch_size: int) -> TensorDict:
    """Transitions with the dressing env's reset clouds (16 envs, tiled to the batch)."""
    from fcvp_rl.envs import POLICY_KEYS, DressingEnv

    td = DressingEnv(num_envs=16, settle_steps=3).reset().select(*POLICY_KEYS)
    obs = torch.cat([td] * math.ceil(batch_size / 16))[:batch_size]
    return TensorDict(
        {
            **obs.to_dict(),
            "action": torch.rand(batch_size, ACTION_DIM) * 2 - 1,
            "teacher_action": torch.rand(batch_size, ACTION_DIM) * 2 - 1,
            "next": {
                **obs.to_dict(),
                "reward": torch.randn(batch_size, 1),
                "done": torch.zeros(batch_size, 1, dtype=torch.bool),
                "terminated": torch.zeros(batch_size, 1, dtype=torch.bool),
            },
        },
        batch_size=[batch_size],
    )


def vision(batch_size: int, critic: str = "latent", geometry: bool = False) -> tuple:
    """The vision actor (cpu preset) and a PointNet++ critic, end to end; with
    ``geometry`` the batch holds the clouds' geometry and both read it."""
    from fcvp_rl.models.policies import (
        PolicyConfig,
        cloud_geometry,
        make_actor,
        make_critic,
        with_geometry,
    )

    config = PolicyConfig(critic=critic)
    actor, batch = make_actor(config), env_batch(batch_size)
    if not geometry:
        return actor, make_critic(config), batch
    with torch.no_grad():
        cloud_geometry(actor)(batch)
        cloud_geometry(actor)(batch["next"])
    return with_geometry(actor), make_critic(config, geometry=True), batch


def vision_pointwise(batch_size: int) -> tuple:
    """The prior work's critic: the action repeated on every point."""
    return vision(batch_size, "pointwise")


def vision_shared(batch_size: int) -> tuple:
    """The actor's PointNet++ shared by the actor and the twin critics (their heads),
    trained by the critics' loss; geometry stored."""
    from fcvp_rl.models.policies import cloud_geometry, frozen_heads, make_actor

    actor, batch = make_actor(), env_batch(batch_size)
    with torch.no_grad():
        cloud_geometry(actor)(batch)
        cloud_geometry(actor)(batch["next"])
    encoder, head, critic = frozen_heads(actor, shared=True, geometry=True)
    return head, critic, batch, None, encoder


def vision_frozen(batch_size: int) -> tuple:
    """Frozen-encoder mode: the actor's output layer and a critic on the stored feature."""
    from fcvp_rl.models.policies import frozen_heads, make_actor

    encoder, head, critic = frozen_heads(make_actor())
    batch = env_batch(batch_size)
    with torch.no_grad():
        batch = encoder(batch)
        batch["next"] = encoder(batch["next"])
    return head, critic, batch.exclude("pointcloud", "point_class", "point_mask")


def head(batch_size: int, kind: str = "multimodal", constrained: bool = False) -> tuple:
    """A sim-B baseline's head (``fcvp_rl.models.heads``) on stored vision features and force
    history; with ``constrained``, SAC-Lagrangian's cost critic too."""
    from fcvp_rl.models.heads import HeadConfig, make_head_actor, make_head_critic
    from fcvp_rl.models.policies import make_actor, vision_net

    net = vision_net(make_actor())
    config = HeadConfig(kind=kind, feature_dim=net.net.feature_dim)
    B = batch_size

    def obs() -> dict:
        keys = {"actor_feature": torch.randn(B, config.feature_dim),
                "force_history": 5 * torch.rand(B, config.history, 3)}  # fmt: skip
        return keys | ({"vision_action": torch.rand(B, 6) * 2 - 1} if kind == "residual" else {})

    flags = {k: torch.zeros(B, 1, dtype=torch.bool) for k in ("done", "terminated")}
    batch = TensorDict({**obs(), "action": torch.rand(B, ACTION_DIM) * 2 - 1,
                        "next": {**obs(), **flags, "reward": torch.randn(B, 1),
                                 "cost": torch.rand(B, 1)}}, batch_size=[B])  # fmt: skip
    actor = make_head_actor(config, net if kind == "multimodal" else None)
    cost = make_head_critic(config, "state_action_cost_value") if constrained else None
    return actor, make_head_critic(config), batch, cost


def dagger_updates_per_second(batch_size: int, n: int) -> float:
    """DAgger's maximum-likelihood updates per second on the vision actor."""
    from fcvp_rl.algos.teacher import teacher_nll
    from fcvp_rl.models.policies import make_actor

    actor, batch = make_actor(), env_batch(batch_size)
    optim = torch.optim.Adam(actor.parameters(), lr=3e-4)

    def update() -> None:
        loss = teacher_nll(actor, batch)
        optim.zero_grad()
        loss.backward()
        optim.step()

    update()
    start = time.perf_counter()
    for _ in range(n):
        update()
    return n / (time.perf_counter() - start)


END_TO_END = {
    "vision, latent critic": vision,
    "vision, latent critic, geometry stored": lambda batch_size: vision(batch_size, geometry=True),
    "vision, shared encoder, geometry stored": vision_shared,
}
FACTORIES = {
    "stand-in MLPs": stand_in_modules,
    **END_TO_END,
    "vision, pointwise critic": vision_pointwise,
    "vision, frozen encoder": vision_frozen,
    "multimodal head": head,
    "residual head": lambda batch_size: head(batch_size, "residual"),
    "safe RL head (SAC-Lagrangian)": lambda batch_size: head(batch_size, constrained=True),
}


def load_factory(spec: str) -> Callable[[int], tuple]:
    """A name of :data:`FACTORIES`, or ``"package.module:function"`` -> the function."""
    if spec in FACTORIES:
        return FACTORIES[spec]
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


def measure(name: str, factory: Callable[[int], tuple], args: argparse.Namespace) -> float:
    """Builds ``factory``'s modules, prints and returns its updates/s."""
    actor, qvalue, batch, *extra = factory(args.batch)  # then: a cost critic, a shared encoder
    cost, shared = (extra + [None, None])[:2]
    spec = Bounded(-1.0, 1.0, shape=(ACTION_DIM,))
    loss = make_loss(SACConfig(), actor, qvalue, spec, cost, shared)
    rate = updates_per_second(loss, make_optimizers(SACConfig(), loss), batch, args.updates)
    params = sum(p.numel() for p in loss.parameters())
    print(f"SAC {name}: {rate:.1f} updates/s ({1e3 / rate:.0f} ms) at batch {args.batch}, "
          f"{args.threads} threads, {params / 1e3:.0f}k loss parameters", flush=True)  # fmt: skip
    return rate


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--factory", default=None,
                        help="a factory's name, or module:function returning (actor, qvalue, "
                             "batch[, cost critic[, shared encoder]])")  # fmt: skip
    parser.add_argument("--end-to-end", action="store_true", help="only the end-to-end variants")
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--updates", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=1, help="alternations of the end-to-end")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)

    torch.set_num_threads(args.threads)
    if args.factory:
        measure(args.factory, load_factory(args.factory), args)
        return
    rates: dict[str, list[float]] = {name: [] for name in END_TO_END}
    for _ in range(args.rounds):
        for name, factory in END_TO_END.items():
            rates[name].append(measure(name, factory, args))
    today = statistics.median(rates["vision, latent critic"])
    for name, runs in rates.items():
        print(
            f"end to end, {name}: median {statistics.median(runs):.2f} updates/s, "
            f"{statistics.median(runs) / today:.2f}x the latent critic computing its geometry"
        )
    if args.end_to_end:
        return
    for name, factory in FACTORIES.items():
        if name not in END_TO_END:
            measure(name, factory, args)
    rate = dagger_updates_per_second(args.batch, args.updates)
    print(f"DAgger vision actor: {rate:.1f} updates/s ({1e3 / rate:.0f} ms) at batch "
          f"{args.batch}")  # fmt: skip


if __name__ == "__main__":
    main()
