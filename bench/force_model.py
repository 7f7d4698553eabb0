"""Force dynamics model latency on the CPU: what one FCVP decision costs.

For each encoder preset (``cpu``, ``paper``), under ``torch.no_grad`` in eval mode:

- ``encode``: the gripper-centred PointNet++ latent, geometry included (an action
  filter encodes each observation once), at B = 1 and B = 16;
- ``predict``: ``K`` candidate actions per observation in one batched head call that
  shares the latent, K in {16, 64, 256, 1024}, at B = 1 and B = 16;

with the default heads (256-256, one member) and a 5-member ensemble. The clouds are
the dressing env's reset clouds (16 envs, sim B). Medians over ``--repeat`` runs, ms.

    python bench/force_model.py                    # both presets, 2 threads
    python bench/force_model.py --presets cpu --threads 1
    python bench/force_model.py --training         # training throughput: rows/s per update
    python bench/force_model.py --training --presets cpu --threads 1 2 --batches 32 64

``--training`` times one training update (a minibatch of rows: encode, predict the
executed action, MSE, backward, clipped Adam step, as ``fcvp-rl train-force-model`` runs
it) at each of ``--batches`` (64 and 256) and ``--threads`` in turn, with the encoder's
sampling and grouping geometry computed in each update or cached once per row
(``cache_geometry``), and prints rows/s and the hours the cpu budget's epochs of the
paper-regime dataset (900 trajectories of 150 steps) would take.
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

import torch
from omegaconf import OmegaConf
from timing import median_ms

from fcvp_rl.algos.force_regression import _members, row_geometry
from fcvp_rl.envs import DressingEnv
from fcvp_rl.models.force_model import ForceDynamicsModel, ForceModelConfig

KS = (16, 64, 256, 1024)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["cpu", "paper"])
    parser.add_argument("--threads", type=int, nargs="+", default=[2],
                        help="torch threads; with --training several, alternating")  # fmt: skip
    parser.add_argument("--repeat", type=int, default=10)
    parser.add_argument("--training", action="store_true", help="time training updates instead")
    parser.add_argument("--batches", type=int, nargs="+", default=[64, 256],
                        help="with --training: minibatch sizes")  # fmt: skip
    args = parser.parse_args()
    torch.set_num_threads(args.threads[0])
    obs = DressingEnv(num_envs=16, physics="sim_b", settle_steps=3).reset()
    if args.training:
        return training(obs, args)
    print(f"threads {args.threads[0]}, clouds of {obs['pointcloud'].shape[1]} points, "
          f"median of {args.repeat}, ms")  # fmt: skip
    print("| preset | heads | what | B=1 | B=16 |")
    print("|---|---|---|---|---|")
    for preset in args.presets:
        for ensemble in (1, 5):
            model = ForceDynamicsModel(ForceModelConfig(preset=preset, ensemble=ensemble)).eval()
            rows = {}
            with torch.no_grad():
                for B in (1, 16):
                    cloud = [obs[k][:B] for k in ("pointcloud", "point_class", "point_mask")]
                    history = obs["force_history"][:B]
                    if ensemble == 1:
                        encode = partial(model.encode, *cloud)
                        rows.setdefault("encode", {})[B] = median_ms(encode, args.repeat)
                    latent = model.encode(*cloud)
                    for K in KS:
                        actions = torch.rand(B, K, 6) * 2 - 1
                        predict = partial(model.predict, latent, history, actions)
                        rows.setdefault(f"predict K={K}", {})[B] = median_ms(predict, args.repeat)
            for what, ms in rows.items():
                print(f"| {preset} | {ensemble} | {what} | {ms[1]:.2f} | {ms[16]:.2f} |")


PAPER_ROWS = 900 * 150
"""Rows of the paper-regime dataset: 225 trajectories per region, full horizon."""


def _update(model, optim, rows, target, geometry, batch: int, gen: torch.Generator) -> None:
    """One training update on a random minibatch, as the trainer runs it."""
    idx = torch.randint(0, rows.batch_size[0], (batch,), generator=gen)
    pred = _members(model, rows[idx], None if geometry is None else geometry[idx])
    loss = (pred - target[idx]).square().mean()
    optim.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
    optim.step()


def training(obs, args) -> None:
    """Rows/s of one training update, per batch size, with and without cached geometry."""
    yaml = Path(__file__).resolve().parents[1] / "configs" / "force_model.yaml"
    epochs = int(OmegaConf.load(yaml).budgets.cpu.epochs)  # the cpu budget's passes
    T = 512  # rows: the 16 reset clouds, each with random actions and forces
    pick = torch.arange(T) % obs.batch_size[0]
    rows = obs.select("pointcloud", "point_class", "point_mask", "force_history")[pick].clone()
    rows["action"] = torch.rand(T, 6) * 2 - 1
    rows["force"] = torch.rand(T, 1) * 8
    target = torch.rand(T) * 8
    print(f"clouds of {obs['pointcloud'].shape[1]} points, median of {args.repeat}, one "
          "update")  # fmt: skip
    print(f"| preset | threads | batch | geometry | ms per update | rows/s | {epochs} epochs "
          f"of {PAPER_ROWS // 1000}k rows (h) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for preset in args.presets:
        model = ForceDynamicsModel(ForceModelConfig(preset=preset)).train()
        optim = torch.optim.Adam(model.parameters(), lr=3e-4)
        geometry = row_geometry(model, rows, 128)
        gen = torch.Generator().manual_seed(0)
        for batch in args.batches:
            for cached in (False, True):
                for threads in args.threads:
                    torch.set_num_threads(threads)
                    update = partial(_update, model, optim, rows, target,
                                     geometry if cached else None, batch, gen)  # fmt: skip
                    ms = median_ms(update, args.repeat)
                    rate = batch / ms * 1e3
                    where = "cached" if cached else "per update"
                    hours = epochs * PAPER_ROWS / rate / 3600
                    print(f"| {preset} | {threads} | {batch} | {where} | {ms:.1f} | {rate:.0f} "
                          f"| {hours:.1f} |")  # fmt: skip


if __name__ == "__main__":
    main()
