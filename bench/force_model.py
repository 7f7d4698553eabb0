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
"""

from __future__ import annotations

import argparse
from functools import partial

import torch
from timing import median_ms

from fcvp_rl.envs import DressingEnv
from fcvp_rl.models.force_model import ForceDynamicsModel, ForceModelConfig

KS = (16, 64, 256, 1024)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["cpu", "paper"])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    obs = DressingEnv(num_envs=16, physics="sim_b", settle_steps=3).reset()
    print(f"threads {args.threads}, clouds of {obs['pointcloud'].shape[1]} points, "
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


if __name__ == "__main__":
    main()
