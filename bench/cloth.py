"""Cloth solver benchmark: env-steps/s, peak memory, and a stability soak.

One env step is ``substeps`` XPBD substeps of ``dt = 0.1`` s. The scene is a
sleeve on a bent arm (forearm, upper arm and torso capsules) with random
gripper motion, so collisions, friction and the swept grasp are all exercised.

Usage::

    python bench/cloth.py                      # speed table (eager, compiled, C++)
    python bench/cloth.py --batch 16 --particles 600 --modes cpp
    python bench/cloth.py --stability 10000    # 10k random episodes, failure count

Targets (2 CPU cores): >= 300 aggregate env-steps/s at B=16, P~600 and >= 100
env-steps/s for a single env at P~600. Occasional multi-second stalls happen
on shared machines, so medians are reported.
"""

from __future__ import annotations

import argparse
import math
import resource
import statistics
import time

import torch
from tqdm import tqdm

from fcvp_rl.envs.cloth import ClothParams, ClothSolver
from fcvp_rl.envs.cloth.scenes import random_pin_motion, sleeve_on_bent_arm

# (n_around, n_along) of the sleeve for each particle count
SIZES = {400: (20, 20), 600: (24, 25), 1000: (25, 40)}


def make_scene(batch, particles, mode, substeps, iterations, device, kernel_threads=1):
    n_around, n_along = SIZES[particles]
    scene = sleeve_on_bent_arm(
        num_envs=batch,
        n_around=n_around,
        n_along=n_along,
        params=ClothParams(),
        device=device,
        substeps=substeps,
        iterations=iterations,
    )
    if mode != "eager":  # torch.compile'd torch, or the C++ substeps
        scene.solver = ClothSolver(
            scene.solver.model,
            substeps=substeps,
            iterations=iterations,
            compile=mode == "compiled",
            backend="cpp" if mode == "cpp" else "torch",
        )
    return scene


def peak_memory_mb(device: torch.device) -> float:
    if device.type == "cuda":
        return torch.cuda.max_memory_allocated(device) / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def speed(args, device) -> None:
    print(
        f"device={device} threads={torch.get_num_threads()} substeps={args.substeps} "
        f"iterations={args.iterations}"
    )
    print(
        f"{'B':>4} {'P':>5} {'mode':>9} {'env-steps/s':>12} {'per env':>8} "
        f"{'compile s':>9} {'peak MB':>8}"
    )
    gen = torch.Generator().manual_seed(0)
    for particles in args.particles:
        for batch in args.batch:
            for mode in args.modes:
                scene = make_scene(
                    batch, particles, mode, args.substeps, args.iterations, device, args.threads
                )
                state, solver = scene.state, scene.solver
                t0 = time.perf_counter()
                for _ in range(args.warmup):
                    pos, quat = random_pin_motion(state, gen, 0.025, 5.0)
                    state, _ = solver.step(state, pos, quat, scene.colliders)
                warm = time.perf_counter() - t0
                times = []
                for _ in range(args.steps):
                    pos, quat = random_pin_motion(state, gen, 0.025, 5.0)
                    if device.type == "cuda":
                        torch.cuda.synchronize()
                    t = time.perf_counter()
                    state, _ = solver.step(state, pos, quat, scene.colliders)
                    if device.type == "cuda":
                        torch.cuda.synchronize()
                    times.append(time.perf_counter() - t)
                med = statistics.median(times)
                print(
                    f"{batch:>4} {scene.mesh.num_particles:>5} {mode:>9} {batch / med:>12.1f} "
                    f"{1 / med:>8.1f} {warm if mode != 'eager' else 0:>9.1f} "
                    f"{peak_memory_mb(device):>8.0f}",
                    flush=True,
                )


def stability(args, device) -> None:
    """Random pin motion (5 cm, 10 deg per step) from rest; counts episodes with any
    NaN/inf, and those with a particle at ``--max-speed`` or faster."""
    batch = args.batch[0]
    scene = make_scene(
        batch,
        args.particles[0],
        args.modes[-1],
        args.substeps,
        args.iterations,
        device,
        args.threads,
    )
    gen = torch.Generator().manual_seed(args.seed)
    rounds = math.ceil(args.stability / batch)
    nonfinite = too_fast = 0
    top_speed = 0.0
    for _ in tqdm(range(rounds), desc=f"stability (B={batch})"):
        state = scene.state
        finite = torch.ones(batch, dtype=torch.bool, device=device)
        fast = torch.zeros(batch, dtype=torch.bool, device=device)
        for _ in range(args.episode_steps):
            pos, quat = random_pin_motion(state, gen, 0.05, 10.0)
            state, forces = scene.solver.step(state, pos, quat, scene.colliders)
            speed_ = state["vel"].norm(dim=-1).amax(-1)
            finite &= torch.isfinite(state["pos"]).flatten(1).all(-1) & torch.isfinite(
                forces["pin_force"]
            ).all(-1)
            fast |= speed_ >= args.max_speed
            if finite.any():
                top_speed = max(top_speed, float(speed_[finite].max()))
        nonfinite += int((~finite).sum())
        too_fast += int((fast & finite).sum())
    total = rounds * batch
    print(
        f"stability: {total} episodes x {args.episode_steps} steps, "
        f"P={scene.mesh.num_particles}: {nonfinite} with NaN/inf, {too_fast} with a particle "
        f">= {args.max_speed} m/s (cap {scene.solver.model.params_list[0].max_speed}); "
        f"top particle speed {top_speed:.2f} m/s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 8, 16, 32])
    parser.add_argument(
        "--particles", type=int, nargs="+", default=[400, 600, 1000], choices=sorted(SIZES)
    )
    parser.add_argument(
        "--modes",
        nargs="+",
        default=["eager", "compiled", "cpp"],
        choices=["eager", "compiled", "cpp"],
    )
    parser.add_argument("--substeps", type=int, default=20)
    parser.add_argument("--iterations", type=int, default=1)
    parser.add_argument("--steps", type=int, default=30, help="timed steps per config")
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads and compiled-kernel threads (1 was fastest on 2 cores)",
    )
    parser.add_argument(
        "--stability",
        type=int,
        default=0,
        metavar="EPISODES",
        help="run this many random episodes instead of the speed table",
    )
    parser.add_argument("--episode-steps", type=int, default=10)
    parser.add_argument("--max-speed", type=float, default=5.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    if args.stability:
        stability(args, device)
    else:
        speed(args, device)


if __name__ == "__main__":
    main()
