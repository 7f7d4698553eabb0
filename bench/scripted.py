"""The scripted privileged controller over bodies, regions and garments, and the
force gap between sim A and sim B on the same trajectories.

Part 1 runs one episode per (region, body, garment) in sim A and prints, per
region and garment, how many bodies reach ``dressed_ratio >= 0.8``, the mean
final ratio and peak force, in how many episodes the arm ends poking through the
cloth (``arm_through_cloth > 0``) and how many end at the safety stop. Part 2
replays the sim-A actions open-loop in sim B (same bodies, same garment) and
prints both sims' force readings.

    python bench/scripted.py                           # 10 bodies per region
    python bench/scripted.py --bodies 45 --batch 16    # every body
"""

from __future__ import annotations

import argparse
import time

import torch
from tensordict import TensorDict

from fcvp_rl.envs import DressingEnv, ScriptedController
from fcvp_rl.envs.bodies import REGIONS


def run_episodes(env: DressingEnv, controller, count: int) -> list[dict]:
    """Runs ``count`` episodes over the env's body schedule, batched; one record each.

    Envs that finish after the schedule's ``count`` bodies have started keep
    stepping (the batch has a fixed shape) but are no longer recorded.
    """
    B = env.num_envs

    def fresh(i: int) -> dict:
        return {"episode": env.episodes[i], "actions": [], "arm": [], "ee": []}

    td = env.reset()
    current = [fresh(i) for i in range(B)]
    started, active = B, [True] * B
    records: list[dict] = []
    while len(records) < count:
        td = env.step(controller(td))
        nxt = td["next"]
        for i in range(B):
            if active[i]:
                rec = current[i]
                rec["actions"].append(td["action"][i].clone())
                rec["arm"].append(float(nxt["arm_force"][i]))
                rec["ee"].append(float(nxt["ee_force"][i].norm()))
                rec["ratio"] = float(nxt["dressed_ratio"][i])
                rec["pierced"] = float(nxt["arm_through_cloth"][i]) > 0
                rec["stopped"] = bool(nxt["safety_stop"][i])
        finished = nxt["done"].squeeze(-1)
        if not finished.any():
            td = nxt
            continue
        nxt["_reset"] = finished.unsqueeze(-1)
        td = env.reset(nxt)
        for i in torch.nonzero(finished).flatten().tolist():
            if not active[i]:
                continue
            records.append(current[i])
            if started < count:
                current[i] = fresh(i)
                started += 1
            else:
                active[i] = False
    return records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bodies", type=int, default=10, help="bodies per region")
    parser.add_argument("--regions", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--garments", nargs="+", default=["gown", "cardigan_1"])
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--max-steps", type=int, default=60)
    parser.add_argument("--replay", type=int, default=4, help="bodies per region replayed in B")
    parser.add_argument("--backend", choices=["auto", "cpp", "torch"], default="auto")
    parser.add_argument("--compile", action="store_true", help="torch backend: compile")
    parser.add_argument("--substeps", type=int, default=None, help="default: the env's")
    parser.add_argument("--iterations", type=int, default=None, help="default: the env's")
    args = parser.parse_args()
    extra = {
        k: getattr(args, k) for k in ("substeps", "iterations") if getattr(args, k) is not None
    }
    extra.update(cloth_backend=args.backend, compile_cloth=args.compile)
    torch.set_num_threads(1)
    start = time.perf_counter()
    print(
        f"{'region':>10} {'garment':>11} {'>=0.8':>7} {'ratio':>6} {'peak arm N':>10}"
        f" {'peak ee N':>9} {'steps':>6} {'pierced':>8} {'stopped':>8}"
    )
    replays = []
    for garment in args.garments:
        for region in args.regions:
            bodies = [(region, i, garment) for i in range(args.bodies)]
            env = DressingEnv(
                num_envs=min(args.batch, len(bodies)),
                episodes=bodies,
                horizon=args.max_steps,
                end_on_success=True,
                **extra,
            )
            records = run_episodes(env, ScriptedController.for_env(env), len(bodies))
            ok = sum(r["ratio"] >= 0.8 for r in records)
            ratio = sum(r["ratio"] for r in records) / len(records)
            arm = sum(max(r["arm"]) for r in records) / len(records)
            ee = sum(max(r["ee"]) for r in records) / len(records)
            length = sum(len(r["arm"]) for r in records) / len(records)
            pierced = sum(r["pierced"] for r in records)
            stopped = sum(r["stopped"] for r in records)
            print(
                f"{REGIONS[region]:>10} {garment:>11} {ok:>3}/{len(records):<3} {ratio:>6.2f}"
                f" {arm:>10.2f} {ee:>9.2f} {length:>6.1f} {pierced:>4}/{len(records):<3}"
                f" {stopped:>4}/{len(records):<3}",
                flush=True,
            )
            replays += [r for r in records if r["episode"].body < args.replay]
    if not replays:
        print(f"total {time.perf_counter() - start:.0f} s")
        return
    print(
        f"\nsim A -> sim B, the sim-A scripted actions replayed open-loop ({len(replays)} episodes)"
    )
    gaps = {"arm": [], "ee": []}
    means = {"a_arm": 0.0, "b_arm": 0.0, "a_ee": 0.0, "b_ee": 0.0}
    for rec in replays:
        env = DressingEnv(
            num_envs=1,
            physics="sim_b",
            episodes=[rec["episode"]],
            horizon=10**6,
            safety_limit=1e9,
            **extra,
        )
        env.reset()
        arm_b, ee_b = [], []
        for action in rec["actions"]:
            nxt = env.step(TensorDict({"action": action.view(1, 6)}, batch_size=[1]))["next"]
            arm_b.append(float(nxt["arm_force"][0]))
            ee_b.append(float(nxt["ee_force"][0].norm()))
        arm_a, ee_a = torch.tensor(rec["arm"]), torch.tensor(rec["ee"])
        arm_b, ee_b = torch.tensor(arm_b), torch.tensor(ee_b)
        means["a_arm"] += float(arm_a.mean()) / len(replays)
        means["b_arm"] += float(arm_b.mean()) / len(replays)
        means["a_ee"] += float(ee_a.mean()) / len(replays)
        means["b_ee"] += float(ee_b.mean()) / len(replays)
        gaps["arm"].append(float((arm_b - arm_a).abs().mean() / arm_a.mean().clamp(min=1e-6)))
        gaps["ee"].append(float((ee_b - ee_a).abs().mean() / ee_a.mean().clamp(min=1e-6)))
    print(
        f"mean arm_force: sim A {means['a_arm']:.3f} N, sim B {means['b_arm']:.3f} N; "
        f"mean per-step |B - A| / mean A: {sum(gaps['arm']) / len(gaps['arm']):.0%}"
    )
    print(
        f"mean |ee_force|: sim A {means['a_ee']:.3f} N, sim B {means['b_ee']:.3f} N; "
        f"mean per-step |B - A| / mean A: {sum(gaps['ee']) / len(gaps['ee']):.0%}"
    )
    print(f"total {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
