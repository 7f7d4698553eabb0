"""PointNet++ cost on the CPU: acting latency, update cost, memory, parameter counts.

For each width preset, in its own process (so peak RSS is the preset's own and an
out-of-memory kill is reported, not fatal):

- acting: :class:`PointNet2Seg` read at the gripper point, geometry included (an actor
  computes it once per step), at B = 1 and B = 16, ms per call and per observation;
- an update: forward + backward at batch 64 of the seg net (gripper query) and of
  :class:`PointNet2Encoder`, with the geometry computed inside and precomputed (as a
  replay buffer that stores it would give);
- peak RSS (``resource.getrusage``) and parameter counts.

The clouds are the dressing env's reset clouds (16 envs, tiled to 64), or a synthetic
sheet-and-arm cloud with ``--synthetic``. Medians over ``--repeat`` runs. A paper-preset
update slower than ``--max-seconds`` is timed once and not repeated.

    python bench/nets.py                          # cpu and paper presets, 2 threads
    python bench/nets.py --presets cpu --threads 1
"""

from __future__ import annotations

import argparse
import math
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import torch
from timing import median_ms

GRIPPER_OUT = 12  # the actor's head: TanhNormal loc and scale for a 6-D action
LATENT = 64


def env_cloud(num_envs: int = 16) -> dict[str, torch.Tensor]:
    from fcvp_rl.envs import DressingEnv

    td = DressingEnv(num_envs=num_envs, settle_steps=3).reset()
    return {k: td[k] for k in ("pointcloud", "point_class", "point_mask")}


def synthetic_cloud(num_envs: int = 16, seed: int = 0) -> dict[str, torch.Tensor]:
    """A sheet (256 points, 25% padding in half the clouds), a capsule arm (128), a gripper."""
    g = torch.Generator().manual_seed(seed)
    u, v = torch.rand(num_envs, 256, generator=g), torch.rand(num_envs, 256, generator=g)
    sheet = torch.stack([0.3 + 0.05 * torch.sin(6 * u), 0.5 * u, 0.9 + 0.4 * v], -1)
    t = torch.rand(num_envs, 128, generator=g)
    phi = 2 * math.pi * torch.rand(num_envs, 128, generator=g)
    r = 0.06 - 0.03 * t
    arm = torch.stack([0.25 + r * phi.cos(), 0.7 * t, 1.2 + r * phi.sin()], -1)
    gripper = torch.tensor([0.3, 0.55, 1.3]).expand(num_envs, 1, 3)
    mask = torch.ones(num_envs, 385, dtype=torch.bool)
    mask[::2, 192:256] = False
    labels = torch.cat([torch.zeros(256), torch.ones(128), torch.full((1,), 2.0)]).long()
    xyz = torch.cat([sheet, arm, gripper], 1) * mask[..., None]
    point_class = torch.eye(3)[labels].expand(num_envs, 385, 3) * mask[..., None]
    return {"pointcloud": xyz, "point_class": point_class, "point_mask": mask}


def params(net: torch.nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def bench_preset(preset: str, cloud_path: str, repeat: int, max_seconds: float) -> None:
    from fcvp_rl.models.nets import PointNet2Encoder, PointNet2Seg

    cloud = torch.load(cloud_path)
    xyz, cls, mask = cloud["pointcloud"], cloud["point_class"], cloud["point_mask"]
    n = xyz.shape[1]
    torch.manual_seed(0)
    seg, enc = PointNet2Seg(3, GRIPPER_OUT, preset), PointNet2Encoder(3, LATENT, preset)
    print(f"[{preset}] params: seg {params(seg):,}  encoder {params(enc):,}", flush=True)

    with torch.no_grad():
        for B in (1, 16):
            x, c, m = xyz[:B], cls[:B], mask[:B]
            q = torch.full((B, 1), n - 1)
            act = median_ms(lambda: seg(x, c, m, query=q), repeat)  # noqa: B023
            geom = median_ms(lambda: seg.geometry(x, m), repeat)  # noqa: B023
            print(
                f"[{preset}] act B={B:<2}: seg at gripper {act:.1f} ms ({act / B:.2f} ms/obs), "
                f"of which geometry {geom:.1f} ms",
                flush=True,
            )
    print(f"[{preset}] peak RSS after acting: {peak_rss_mb():.0f} MB", flush=True)

    tile = -(-64 // xyz.shape[0])
    x, c, m = (t.repeat(tile, *(1,) * (t.dim() - 1))[:64] for t in (xyz, cls, mask))
    q = torch.full((64, 1), n - 1)
    with torch.no_grad():
        geometry = seg.geometry(x, m)
    geom = median_ms(lambda: seg.geometry(x, m), repeat)
    print(f"[{preset}] geometry B=64 (seg, all levels): {geom:.1f} ms", flush=True)

    def update(net: torch.nn.Module, g: object, **kwargs: torch.Tensor) -> None:
        net.zero_grad(set_to_none=True)
        net(x, c, m, g, **kwargs).square().mean().backward()

    for name, net, kwargs in (("seg at gripper", seg, {"query": q}), ("encoder", enc, {})):
        for label, g in (("geometry inside", None), ("precomputed", geometry)):
            try:
                ms = median_ms(lambda: update(net, g, **kwargs), repeat, max_seconds)  # noqa: B023
                result = f"{ms:.1f} ms" + (" (1 run)" if ms > max_seconds * 1e3 else "")
            except (RuntimeError, MemoryError) as err:  # an allocation failure, not a bug
                result = f"failed: {str(err).splitlines()[0][:80]}"
            print(f"[{preset}] update B=64, {name}, {label}: {result}", flush=True)
    print(f"[{preset}] peak RSS: {peak_rss_mb():.0f} MB", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--presets", nargs="+", default=["cpu", "paper"])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=10)
    parser.add_argument("--max-seconds", type=float, default=20.0)
    parser.add_argument("--synthetic", action="store_true", help="no env: a synthetic cloud")
    parser.add_argument("--child", help=argparse.SUPPRESS)  # preset run in this process
    parser.add_argument("--cloud", help=argparse.SUPPRESS)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.child:
        bench_preset(args.child, args.cloud, args.repeat, args.max_seconds)
        return

    with tempfile.TemporaryDirectory() as tmp:
        cloud = synthetic_cloud() if args.synthetic else env_cloud()
        real = cloud["point_mask"].sum(-1)
        print(
            f"{'synthetic' if args.synthetic else 'env'} cloud: {tuple(cloud['pointcloud'].shape)}"
            f", {real.min()}-{real.max()} real points; torch {torch.__version__}, "
            f"{args.threads} threads",
            flush=True,
        )
        path = str(Path(tmp) / "cloud.pt")
        torch.save(cloud, path)
        for preset in args.presets:
            cmd = [sys.executable, __file__, "--child", preset, "--cloud", path]
            cmd += ["--threads", str(args.threads), "--repeat", str(args.repeat)]
            cmd += ["--max-seconds", str(args.max_seconds)]
            proc = subprocess.run(cmd)
            if proc.returncode:
                print(f"[{preset}] exited with {proc.returncode} (-9: killed, out of memory?)")


if __name__ == "__main__":
    main()
