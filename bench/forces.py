"""Per-step force percentiles of the dressing env, the scale ``tau`` is chosen on.

Runs ``--steps`` steps of ``--batch`` envs (garments and regions cycled over the
slots) under the scripted controller and under uniformly random actions, and
prints the median, 90th and 99th percentile and the peak of ``arm_force`` and
``|ee_force|`` over every env and step (episodes reset as they end).

    python bench/forces.py
    python bench/forces.py --physics sim_b --steps 100
"""

from __future__ import annotations

import argparse

import torch
from tensordict import TensorDict

from fcvp_rl.envs import DressingEnv, ScriptedController


def collect(env: DressingEnv, policy, steps: int) -> dict[str, torch.Tensor]:
    """``arm_force`` and ``|ee_force|`` of every env at every step."""
    td = env.reset()
    arm, ee = [], []
    for _ in range(steps):
        td = env.step(policy(td))
        nxt = td["next"]
        arm.append(nxt["arm_force"].flatten())
        ee.append(nxt["ee_force"].norm(dim=-1).flatten())
        done = nxt["done"]
        if done.any():
            nxt["_reset"] = done
            td = env.reset(nxt)
        else:
            td = nxt
    return {"arm_force": torch.cat(arm), "|ee_force|": torch.cat(ee)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--physics", default="sim_a")
    parser.add_argument("--garments", nargs="+", default=["gown", "cardigan_1"])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    env = DressingEnv(
        num_envs=args.batch,
        physics=args.physics,
        garments=args.garments,
        regions=(0, 1, 2, 3),
        seed=args.seed,
    )
    gen = torch.Generator().manual_seed(args.seed)

    def uniform(td: TensorDict) -> TensorDict:
        td["action"] = 2 * torch.rand(args.batch, 6, generator=gen) - 1
        return td

    tau = env.task_config.tau
    print(f"{args.physics}, {args.batch} envs x {args.steps} steps, tau = {tau} N")
    print(f"{'policy':>9} {'force':>11} {'median':>7} {'p90':>7} {'p99':>7} {'peak':>7}")
    for name, policy in (("scripted", ScriptedController.for_env(env)), ("random", uniform)):
        for key, values in collect(env, policy, args.steps).items():
            q = torch.quantile(values, torch.tensor([0.5, 0.9, 0.99]))
            print(
                f"{name:>9} {key:>11} {q[0]:>7.2f} {q[1]:>7.2f} {q[2]:>7.2f} {values.max():>7.2f}"
            )


if __name__ == "__main__":
    main()
