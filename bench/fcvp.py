"""FCVP's decision time per step against the number of candidates K, at B = 1 and 16 envs.

The force model is a stand-in of realistic cost, the paper's ``d_psi``: a
:class:`~fcvp_rl.models.nets.PointNet2Encoder` (``cpu`` or ``paper`` preset) encodes the cloud
once per env, then an MLP over ``[latent, force history, action]`` (hidden 256, 256)
predicts the next force of every candidate. ``--split`` also times the same MLP with its
first layer split: the latent-and-history part computed once per env, only the action part
per candidate (the same function, cheaper in K). ``--checkpoint`` times a trained model
(``force_model.pt``; its ``lookahead`` changes only its targets, not its cost) in place of
the stand-ins.

For each (preset, MLP, B, K) it times :meth:`FCVPTransform.choose` on the dressing env's
reset clouds (median over ``--repeat`` calls after two warm-ups) and the encoder alone (the
part that does not grow with K). Targets (FCVP's decision: docs/architecture.md): at the cpu
preset and B = 1, K = 256 within 20 ms per step, and K = 1024 within 2x K = 64.

    python bench/fcvp.py                         # cpu and paper presets, 1 thread
    python bench/fcvp.py --threads 2 --split --presets cpu
    python bench/fcvp.py --checkpoint results/force_model_h3_cpu/force_model.pt --candidates 64 256
"""

from __future__ import annotations

import argparse
from types import SimpleNamespace

import torch
from timing import median_ms
from torch import nn

from fcvp_rl.envs import DressingEnv
from fcvp_rl.models.force_model import load_force_model
from fcvp_rl.models.nets import PointNet2Encoder
from fcvp_rl.transforms import FCVPTransform

LATENT, HIDDEN, HISTORY = 256, (256, 256), 5


class StandInForceModel(nn.Module):
    """PointNet++ latent, then an MLP over ``[latent, force history, action]``.

    Args:
        preset: the encoder's width preset.
        split: compute the first layer's latent-and-history part once per env.
    """

    in_keys = ["pointcloud", "point_class", "point_mask", "force_history"]
    config = SimpleNamespace(past_actions=0)

    def __init__(self, preset: str, split: bool = False) -> None:
        super().__init__()
        self.encoder = PointNet2Encoder(3, LATENT, preset=preset)
        widths = (LATENT + 3 * HISTORY + 6, *HIDDEN)
        pairs = zip(widths[:-1], widths[1:], strict=True)
        layers = [m for a, b in pairs for m in (nn.Linear(a, b), nn.ReLU())]
        self.mlp = nn.Sequential(*layers, nn.Linear(widths[-1], 1))
        self.split = split

    def encode(self, pointcloud, point_class, point_mask, geometry=None):
        return self.encoder(pointcloud, point_class, point_mask, geometry=geometry)

    def predict(self, latent, force_history, actions, past_actions=None):
        context = torch.cat([latent, force_history.flatten(1)], -1)  # (B, C)
        if self.split:
            first, rest = self.mlp[0], self.mlp[1:]
            C = context.shape[-1]
            hidden = (context @ first.weight[:, :C].T + first.bias).unsqueeze(1)
            hidden = hidden + actions @ first.weight[:, C:].T  # (B, K, H): K rows of 6 inputs
            force = rest(hidden)
        else:
            per_candidate = context.unsqueeze(1).expand(-1, actions.shape[1], -1)
            force = self.mlp(torch.cat([per_candidate, actions], -1))
        force = force.squeeze(-1)
        return force, torch.zeros_like(force)


def observations(num_envs: int) -> dict[str, torch.Tensor]:
    td = DressingEnv(num_envs=num_envs, settle_steps=3, seed=0).reset()
    g = torch.Generator().manual_seed(0)
    td["loc"] = 0.5 * torch.randn(num_envs, 6, generator=g)
    td["scale"] = torch.full((num_envs, 6), 0.3)
    return td


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["cpu", "paper"])
    parser.add_argument("--envs", nargs="+", type=int, default=[1, 16])
    parser.add_argument("--candidates", nargs="+", type=int, default=[16, 64, 256, 1024])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--split", action="store_true", help="also time the split first layer")
    parser.add_argument("--checkpoint", help="a trained force_model.pt to time instead")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    all_obs = observations(max(args.envs))
    print(f"torch {torch.__version__}, {args.threads} thread(s), median of {args.repeat}")
    if args.checkpoint:  # the trained model's own first layer is split (ForceDynamicsModel)
        model = load_force_model(args.checkpoint)
        print(f"{args.checkpoint}: preset {model.config.preset}, "
              f"lookahead H = {model.config.lookahead}")  # fmt: skip
        models = [(model.config.preset, True, model)]
    else:
        models = [(preset, split, StandInForceModel(preset, split).eval())
                  for preset in args.presets
                  for split in ((False, True) if args.split else (False,))]  # fmt: skip
    print("| preset | MLP | B | K | decision ms | encode ms | per env ms | vs K=64 |")
    print("|---|---|---|---|---|---|---|---|")
    results = {}
    for preset, split, model in models:
        for B in args.envs:
            obs = all_obs[:B].clone()
            with torch.no_grad():
                clouds = [obs[k] for k in model.in_keys[:3]]
                encode = median_ms(lambda m=model, c=clouds: m.encode(*c), args.repeat)
            for K in args.candidates:
                fcvp = FCVPTransform(model, tau=1.0, num_candidates=K)
                ms = median_ms(lambda fcvp=fcvp, obs=obs: fcvp.choose(obs), args.repeat)
                results[preset, split, B, K] = ms
                base = results.get((preset, split, B, 64))
                ratio = f"{ms / base:.2f}x" if base else "-"
                print(f"| {preset} | {'split' if split else 'concat'} | {B} | {K} | {ms:.1f} "
                      f"| {encode:.1f} | {ms / B:.2f} | {ratio} |")  # fmt: skip
    if args.checkpoint:
        for (_, _, B, K), ms in results.items():
            print(f"paper's budget, 65 ms per step: B = {B}, K = {K}: {ms / B:.1f} ms per env "
                  f"({'met' if ms / B <= 65 else 'missed'})")  # fmt: skip
    if ("cpu", False, 1, 256) in results and ("cpu", False, 1, 1024) in results:
        k256, k64 = results["cpu", False, 1, 256], results.get(("cpu", False, 1, 64))
        print(f"\ntarget cpu B=1 K=256 <= 20 ms: {k256:.1f} ms "
              f"({'met' if k256 <= 20 else 'missed'})")  # fmt: skip
        if k64:
            ratio = results["cpu", False, 1, 1024] / k64
            print(f"target cpu B=1 K=1024 <= 2x K=64: {ratio:.2f}x "
                  f"({'met' if ratio <= 2 else 'missed'})")  # fmt: skip


if __name__ == "__main__":
    main()
