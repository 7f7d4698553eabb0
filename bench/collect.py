"""Collection frames/s for the sim-B heads: one process against TorchRL's multi-process
collectors, in alternating rounds of one run (machines differ; compare the ratios).

The env is the sim-B RL heads' training env (:func:`fcvp_rl.baselines.sim_b_heads`): sim B,
training bodies, the policy view with ``pi_v``'s frozen encoder inside the env
(:class:`~fcvp_rl.transforms.vision.VisionFeatures`), and the policy is the multimodal
head that starts as ``pi_v``. Modes:

- ``single``: ``Collector`` over one env of ``B`` slots, the cloth stepped by
  ``cloth_workers=2`` threads (today's trainers);
- ``multisync``: ``MultiSyncCollector`` over ``W`` worker processes of ``B / W`` slots,
  one cloth thread and one torch thread each;
- ``multiasync``: ``MultiAsyncCollector`` over the same workers.

In the multi-process collectors each worker holds its own copy of the policy (and of
the frozen encoder inside its env): a trainer must call
``collector.update_policy_weights_()`` after its updates, or the workers act with stale
weights. The first batch of each round (process start, settling) is not timed.

    python bench/collect.py                       # B=16, 2 workers, 3 rounds
    python bench/collect.py --modes single multisync --rounds 2 --batches 4
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time

import torch

from fcvp_rl.baselines.sim_b_heads import vision_transforms
from fcvp_rl.engine import splits
from fcvp_rl.envs import load_env_config, make_env_from_config
from fcvp_rl.models.heads import HeadConfig, make_head_actor
from fcvp_rl.models.policies import load_policy, vision_net

POLICY = "results/vision_only_cpu/policy.pt"


def make_env(num_envs: int, cloth_workers: int, seed: int, threads: int | None = None):
    """The heads' sim-B training env with ``pi_v``'s features computed inside it."""
    if threads is not None:  # a worker process: its own torch threads
        torch.set_num_threads(threads)
    env = make_env_from_config(load_env_config("sim_b"), num_envs=num_envs, horizon=150,
                               body_indices=splits.TRAIN_BODIES, seed=seed,
                               cloth_workers=cloth_workers)  # fmt: skip
    view = env.policy_view()
    view.append_transform(vision_transforms(load_policy(POLICY)))
    return view


def make_policy():
    """The multimodal head over ``pi_v``'s feature (it starts as ``pi_v``)."""
    net = vision_net(load_policy(POLICY))
    config = HeadConfig(kind="multimodal", feature_dim=net.net.feature_dim,
                        init_scale=net.config.init_scale,
                        min_scale=net.config.min_scale)  # fmt: skip
    return make_head_actor(config, net)


def collector(mode: str, batch: int, workers: int, frames_per_batch: int, total: int):
    from torchrl.collectors import Collector, MultiAsyncCollector, MultiSyncCollector

    policy = make_policy()
    common = {
        "frames_per_batch": frames_per_batch,
        "total_frames": total,
        "auto_register_policy_transforms": False,
    }  # as train_sac: leave the env as is
    if mode == "single":
        return Collector(make_env(batch, 2, 0), policy, **common)
    envs = [functools.partial(make_env, batch // workers, 1, i, 1) for i in range(workers)]
    kind = MultiSyncCollector if mode == "multisync" else MultiAsyncCollector
    return kind(envs, policy, **common)


def frames_per_second(mode: str, args) -> float:
    """Frames/s over ``args.batches`` batches after one untimed batch (process start,
    settling); the collector's own end (its last ``next``, shutdown) is not timed."""
    per_batch = args.steps * args.batch
    source = collector(mode, args.batch, args.workers, per_batch, per_batch * (args.batches + 2))
    frames, start = 0, None
    try:
        for i, data in enumerate(source):
            if start is None:
                start = time.perf_counter()
                continue
            frames += data.numel()
            if i == args.batches:
                return frames / (time.perf_counter() - start)
    finally:
        source.shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", nargs="+", default=["single", "multisync", "multiasync"])
    parser.add_argument("--batch", type=int, default=16, help="env slots in all")
    parser.add_argument("--workers", type=int, default=2, help="processes of batch/workers")
    parser.add_argument("--steps", type=int, default=25, help="env steps per collected batch")
    parser.add_argument("--batches", type=int, default=3, help="timed batches per round")
    parser.add_argument("--rounds", type=int, default=3, help="alternations of the modes")
    args = parser.parse_args()
    torch.set_num_threads(2)
    runs: dict[str, list[float]] = {m: [] for m in args.modes}
    for round_ in range(args.rounds):
        for mode in args.modes:
            runs[mode].append(frames_per_second(mode, args))
            print(f"round {round_}: {mode} {runs[mode][-1]:.1f} frames/s", flush=True)
    base = statistics.median(runs[args.modes[0]])
    print(f"\nB={args.batch}, {args.workers} workers, median of {args.rounds} rounds:")
    for mode, values in runs.items():
        median = statistics.median(values)
        print(f"  {mode:<10} {median:7.1f} frames/s  {median / base:.2f}x {args.modes[0]}"
              f"  (runs {[round(v) for v in values]})")  # fmt: skip


if __name__ == "__main__":
    main()
