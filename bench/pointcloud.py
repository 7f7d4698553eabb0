"""Point cloud sensor benchmark: milliseconds per ``garment_cloud`` call.

The scene is the default camera looking at a right arm of 5 capsules (torso, shoulders,
upper arm, forearm, hand) in a sleeve of ~700 particles and ~1350 triangles, jittered
per env, so capsule occlusion, self-occlusion and subsampling are all exercised.

Usage::

    python bench/pointcloud.py                  # B in {1, 16}, 1 then 2 threads
    python bench/pointcloud.py --batch 64 --threads 2 --device cuda

Target (2 CPU cores): < 10 ms per call at B=16 with one thread. Shared machines stall
now and then, so the fastest call and the median are both reported.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from fcvp_rl.envs.cloth import tube_mesh
from fcvp_rl.envs.pointcloud import PointCloudSensor


def arm_capsules(batch: int, device: torch.device):
    """Torso, shoulders, upper arm, forearm, hand of a person at the origin facing +y."""
    a = torch.tensor(
        [[0.0, 0.0, 1.0], [-0.2, 0.0, 1.4], [0.2, 0.0, 1.4], [0.25, 0.28, 1.2], [0.25, 0.55, 1.15]]
    )
    b = torch.tensor(
        [
            [0.0, 0.0, 1.35],
            [0.2, 0.0, 1.4],
            [0.25, 0.28, 1.2],
            [0.25, 0.55, 1.15],
            [0.25, 0.65, 1.13],
        ]
    )
    radius = torch.tensor([0.15, 0.06, 0.05, 0.04, 0.035])
    active = torch.ones(5, dtype=torch.bool)
    return tuple(t.expand(batch, *t.shape).contiguous().to(device) for t in (a, b, radius, active))


def sleeve(batch: int, device: torch.device, seed: int = 0):
    """A sleeve of radius 7 cm from the wrist up the forearm, jittered per env."""
    mesh = tube_mesh(0.07, 0.5, 26, 27)
    wrist = torch.tensor([0.25, 0.6, 1.14])
    axis = torch.tensor([0.0, -0.32, 0.06])
    axis = axis / axis.norm()
    side = torch.linalg.cross(axis, torch.tensor([0.0, 0.0, 1.0]))
    side = side / side.norm()
    up = torch.linalg.cross(side, axis)
    rot = torch.stack([axis, side, up], 1)  # tube x -> along the arm
    verts = wrist + mesh.vertices.float() @ rot.T
    g = torch.Generator().manual_seed(seed)
    pos = verts + 0.005 * torch.randn(batch, *verts.shape, generator=g)
    tris = mesh.triangles.expand(batch, -1, -1).contiguous()
    tri_mask = torch.ones(tris.shape[:2], dtype=torch.bool)
    return pos.to(device), tris.to(device), tri_mask.to(device)


def time_call(sensor, args, calls: int, device: torch.device) -> tuple[float, float]:
    """Fastest and median milliseconds per call."""
    g = torch.Generator(device=device).manual_seed(0)
    for _ in range(5):
        sensor.garment_cloud(*args, generator=g)
    times = []
    for _ in range(calls):
        if device.type == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        sensor.garment_cloud(*args, generator=g)
        if device.type == "cuda":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - t0)
    return 1e3 * min(times), 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 16])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--num-points", type=int, default=256)
    parser.add_argument("--calls", type=int, default=50)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    device = torch.device(args.device)
    sensor = PointCloudSensor(num_points=args.num_points, device=device)
    print(f"torch {torch.__version__}, device {device}, num_points {args.num_points}")
    print(
        f"{'threads':>7} {'B':>4} {'P':>5} {'T':>5} {'points/env':>10} {'min ms':>8} {'med ms':>8}"
    )
    for threads in args.threads:
        torch.set_num_threads(threads)
        for batch in args.batch:
            pos, tris, tri_mask = sleeve(batch, device)
            call = (pos, tris, tri_mask, arm_capsules(batch, device))
            fastest, median = time_call(sensor, call, args.calls, device)
            _, mask = sensor.garment_cloud(*call)
            seen = mask.sum(1).float().mean().item()
            print(
                f"{threads:>7} {batch:>4} {pos.shape[1]:>5} {tris.shape[1]:>5} "
                f"{seen:>10.1f} {fastest:>8.2f} {median:>8.2f}"
            )


if __name__ == "__main__":
    main()
