"""Throughput of the full dressing env (cloth, SAPIEN colliders, sensor, task).

Prints env-steps/s for each batch size and where the time of a step goes:
the cloth solver, the point cloud sensor, reading colliders from SAPIEN, and
the rest (actions, gripper sync, task, reward, TensorDict plumbing). Resets
(settling) are timed separately. Random actions; episodes never end inside
the timed window (long horizon, no safety stop).

    python bench/env.py                                    # B in {1, 16}, C++ cloth substeps
    python bench/env.py --backend torch --batch 4 --eager  # the torch solver, uncompiled
    python bench/env.py --batch 16 --against 384d838       # and a previous commit, alternating
    python bench/env.py --batch 16 --arm-views full partial   # the partial arm view, the full
    python bench/env.py --batch 16 --motions none tremor   # a moving arm against a still one
    python bench/env.py --batch 16 --variants static motion=tremor arm_view=partial \
        motion=tremor,arm_view=partial                     # each against the first, one run
    python bench/env.py --device cuda --backend torch --batch 256 1024   # a GPU (bench/gpu.sh)
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict

import torch
from tensordict import TensorDict

from fcvp_rl.envs import DressingEnv


def timed(obj, name: str, totals: dict) -> None:
    """Wraps ``obj.name`` so its wall time accumulates in ``totals[name]``."""
    inner = getattr(obj, name)

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        out = inner(*args, **kwargs)
        totals[name] += time.perf_counter() - start
        return out

    setattr(obj, name, wrapper)


def bench(
    batch: int,
    steps: int,
    warmup: int,
    compile: bool,
    garments: list[str],
    substeps: int | None,
    workers: int,
    backend: str = "auto",
    device: str = "cpu",
    arm_view: str = "full",
    motion: str = "none",
) -> dict:
    extra = {} if substeps is None else {"substeps": substeps}
    if arm_view != "full":  # an older commit's env has no arm_view
        extra["arm_view"] = arm_view
    if motion != "none":  # nor motion
        extra["motion"] = motion
    env = DressingEnv(
        device=device,
        num_envs=batch,
        garments=garments,
        horizon=10**6,
        safety_limit=1e9,
        cloth_backend=backend,
        compile_cloth=compile,
        cloth_workers=workers,
        seed=0,
        **extra,
    )
    start = time.perf_counter()
    env.reset()
    reset_s = time.perf_counter() - start
    gen = torch.Generator().manual_seed(0)

    def act() -> TensorDict:
        action = 0.3 * (2 * torch.rand(batch, 6, generator=gen) - 1)
        return TensorDict({"action": action.to(env.device)}, batch_size=[batch])

    for _ in range(warmup):  # compiles, fills caches
        env.step(act())
    totals: dict[str, float] = defaultdict(float)
    timed(env.solver, "step", totals)
    timed(env.sensor, "garment_cloud", totals)
    timed(env.world, "colliders", totals)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(act())
    wall = time.perf_counter() - start
    parts = {
        "cloth": totals["step"],
        "sensor": totals["garment_cloud"],
        "colliders": totals["colliders"],
    }
    parts["rest"] = wall - sum(parts.values())
    return {
        "batch": batch,
        "particles": env.solver.model.num_particles,
        "steps_per_s": batch * steps / wall,
        "ms_per_step": 1e3 * wall / steps,
        "parts": {k: v / wall for k, v in parts.items()},
        "reset_s": reset_s,
        "backend": env.solver.backend,
    }


def run_at_commit(ref: str, argv: list[str]) -> str:
    """Runs this benchmark as it was at git ``ref``, on that commit's package, and
    returns its output. The commit's folders are laid out as the installed package
    (``fcvp_rl/`` with ``envs/``, ``algos/``, ... inside), first on ``PYTHONPATH``."""
    root = subprocess.run(
        ["git", "rev-parse", "--show-toplevel"], capture_output=True, text=True, check=True
    ).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        tree = os.path.join(tmp, "tree")
        archive = subprocess.run(
            ["git", "-C", root, "archive", ref], capture_output=True, check=True
        )
        os.makedirs(tree)
        subprocess.run(["tar", "-x", "-C", tree], input=archive.stdout, check=True)
        pkg = os.path.join(tmp, "pkg", "fcvp_rl")
        shutil.copytree(os.path.join(tree, "fcvp_rl"), pkg)
        for sub in ("envs", "algos", "baselines", "configs"):
            if os.path.isdir(os.path.join(tree, sub)):
                shutil.copytree(os.path.join(tree, sub), os.path.join(pkg, sub))
        env = {**os.environ, "PYTHONPATH": os.path.join(tmp, "pkg")}
        script = os.path.join(tree, "bench", "env.py")
        done = subprocess.run(
            [sys.executable, script, *argv], capture_output=True, text=True, env=env, cwd=tmp
        )
        if done.returncode:
            raise RuntimeError(f"bench/env.py at {ref} failed:\n{done.stderr[-2000:]}")
        return done.stdout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 16])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--backend", choices=["auto", "cpp", "torch"], default="auto")
    parser.add_argument("--eager", action="store_true", help="torch backend: do not compile")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument("--substeps", type=int, default=None, help="default: the env's")
    parser.add_argument("--workers", type=int, default=2, help="cloth threads")
    parser.add_argument("--device", default="cpu", help="the env's torch device, e.g. cuda")
    parser.add_argument("--against", metavar="REF", help="also run a git commit's bench")
    parser.add_argument("--rounds", type=int, default=3, help="with --against: alternations")
    parser.add_argument("--arm-views", nargs=2, metavar=("A", "B"),
                        help="instead: two arm views in alternating rounds")  # fmt: skip
    parser.add_argument("--motions", nargs=2, metavar=("A", "B"),
                        help="instead: two arm motion families in alternating rounds")  # fmt: skip
    parser.add_argument("--variants", nargs="+", metavar="K=V,...",
                        help="instead: env option sets (arm_view, motion; 'static': the "
                             "defaults) in alternating rounds, each against the first")  # fmt: skip
    parser.add_argument(
        "--garments",
        nargs="+",
        default=["gown", "cardigan_1", "cardigan_2", "cardigan_3", "cardigan_4"],
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.arm_views:
        return compare_variants(args, [f"arm_view={v}" for v in args.arm_views])
    if args.motions:
        return compare_variants(args, [f"motion={v}" for v in args.motions])
    if args.variants:
        return compare_variants(args, args.variants)
    print(
        f"torch {torch.__version__}, {args.threads} torch thread(s), {args.workers} cloth "
        f"worker(s), cloth backend {args.backend} ({'eager' if args.eager else 'compiled'} if "
        f"torch), substeps {args.substeps or 'env default'}, garments {args.garments}, "
        f"device {args.device}"
    )
    print(
        f"{'B':>3} {'P':>4} {'env-steps/s':>12} {'ms/step':>8} {'cloth':>6} {'sensor':>7} "
        f"{'collid.':>8} {'rest':>5} {'reset s':>8} {'backend':>8}"
    )
    results = {}
    for b in args.batch:
        r = results[b] = bench(
            b,
            args.steps,
            args.warmup,
            not args.eager,
            args.garments,
            args.substeps,
            args.workers,
            args.backend,
            args.device,
        )
        p = r["parts"]
        print(
            f"{r['batch']:>3} {r['particles']:>4} {r['steps_per_s']:>12.1f}"
            f" {r['ms_per_step']:>8.1f}"
            f" {p['cloth']:>6.0%} {p['sensor']:>7.0%} {p['colliders']:>8.0%} {p['rest']:>5.0%}"
            f" {r['reset_s']:>8.1f} {r['backend']:>8}"
        )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    target = 150.0
    line = f"peak RSS {peak:.0f} MB; target: >= {target:.0f} env-steps/s at B=16"
    if args.device.startswith("cuda"):
        line = f"peak CUDA memory {torch.cuda.max_memory_allocated() / 2**20:.0f} MB; " + line
    if 16 in results:
        line += f", measured {results[16]['steps_per_s'] / target:.2f}x the target"
    print(line)
    if args.against:
        compare(args, results)


VARIANT_OPTIONS = ("arm_view", "motion")
"""The env options a ``--variants`` set may name (:func:`bench`'s keywords)."""


def variant(spec: str) -> dict[str, str]:
    """``"motion=tremor,arm_view=partial"`` as :func:`bench` keywords; ``"static"``: none."""
    if spec == "static":
        return {}
    options = dict(item.split("=", 1) for item in spec.split(","))
    unknown = set(options) - set(VARIANT_OPTIONS)
    if unknown:
        raise SystemExit(f"unknown variant option(s) {sorted(unknown)}; use {VARIANT_OPTIONS}")
    return options


def compare_variants(args: argparse.Namespace, specs: list[str]) -> None:
    """Env option sets on this tree in alternating rounds (in one process, so the
    machine's drift hits all alike): medians of env-steps/s per batch and each set's
    ratio to the first."""
    options = {spec: variant(spec) for spec in specs}
    rates: dict[tuple[int, str], list[float]] = defaultdict(list)
    for _ in range(args.rounds):
        for spec in specs:
            for b in args.batch:
                r = bench(b, args.steps, args.warmup, not args.eager, args.garments,
                          args.substeps, args.workers, args.backend, args.device,
                          **options[spec])  # fmt: skip
                rates[b, spec].append(r["steps_per_s"])
    print(f"{', '.join(specs)}: {args.rounds} alternating round(s), env-steps/s:")
    for b in args.batch:
        median = {spec: statistics.median(rates[b, spec]) for spec in specs}
        cells = [f"{spec} {rate:.1f} ({rate / median[specs[0]]:.2f}x)"
                 for spec, rate in median.items()]  # fmt: skip
        print(f"B={b}: " + ", ".join(cells))


def compare(args: argparse.Namespace, results: dict) -> None:
    """Runs the bench at ``args.against`` and here in alternating rounds (this machine's
    speed drifts within minutes) and prints the medians and their ratio per batch."""
    argv = ["--batch", *map(str, args.batch), "--steps", str(args.steps)]
    argv += ["--warmup", str(args.warmup), "--backend", args.backend]
    argv += ["--threads", str(args.threads), "--workers", str(args.workers)]
    argv += ["--garments", *args.garments] + (["--eager"] if args.eager else [])
    if args.substeps is not None:
        argv += ["--substeps", str(args.substeps)]
    mine = {b: [r["steps_per_s"]] for b, r in results.items()}
    theirs: dict[int, list[float]] = {b: [] for b in results}
    for k in range(args.rounds):
        out = run_at_commit(args.against, argv)
        for b in results:
            row = re.search(rf"^\s*{b}\s+\d+\s+([\d.]+)", out, re.MULTILINE)
            theirs[b].append(float(row.group(1)))
        if k + 1 < args.rounds:
            for b in results:
                r = bench(b, args.steps, args.warmup, not args.eager, args.garments,
                          args.substeps, args.workers, args.backend, args.device)  # fmt: skip
                mine[b].append(r["steps_per_s"])
    print(f"\nagainst {args.against}, {args.rounds} alternating round(s), env-steps/s:")
    for b in results:
        here, there = statistics.median(mine[b]), statistics.median(theirs[b])
        print(f"B={b}: here {here:.1f} (runs {[round(x) for x in mine[b]]}), "
              f"{args.against} {there:.1f} (runs {[round(x) for x in theirs[b]]}): "
              f"{here / there:.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()
