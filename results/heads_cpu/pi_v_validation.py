"""pi_v on the sim-B heads' validation schedule: the reference a head's curve leaves.

The heads' validation (training bodies, gowns and cardigans of
``configs/method/multimodal_safe_rl.yaml``'s cpu fine-tuning block, every region, the
paper protocol, 16 env slots) at a head's seed (the argument, default 0: a seed-k head
validates at seed k) with the vision policy acting alone; writes the score, dressed ratio
and violation with their 95% intervals as JSON to stdout.

    python results/heads_cpu/pi_v_validation.py > results/heads_cpu/pi_v_validation.json
    python results/heads_cpu/pi_v_validation.py 1 > results/heads_cpu/pi_v_validation_s1.json
"""

import json
import sys
import time

from omegaconf import OmegaConf

from fcvp_rl.baselines import make_method
from fcvp_rl.core.checkpoint import git_commit
from fcvp_rl.core.stats import score_interval
from fcvp_rl.engine.evaluate import evaluate
from fcvp_rl.engine.rollout import validation_options
from fcvp_rl.envs import Episode, load_env_config

SEED = int(sys.argv[1]) if len(sys.argv) > 1 else 0
SUFFIX = f"_s{SEED}" if SEED else ""
COMMAND = (f"python results/heads_cpu/pi_v_validation.py{f' {SEED}' if SEED else ''} > "
           f"results/heads_cpu/pi_v_validation{SUFFIX}.json")  # fmt: skip

head = OmegaConf.load("configs/method/multimodal_safe_rl.yaml")
val = OmegaConf.to_container(head.budgets.cpu.finetune.validation)
sim = load_env_config("sim_b")
episodes = [Episode(r, b, g) for r in range(4) for b in val["bodies"] for g in val["garments"]]
options = validation_options(sim, val["horizon"], stop_at_limit=False)
policy = make_method({"name": "vision_only", "policy_path": "results/vision_only_cpu/policy.pt"})
start = time.perf_counter()
records, _ = evaluate(policy, sim["physics"], episodes, num_envs=16, seed=SEED,
                      env_options=options, progress=False)  # fmt: skip
tau = float(sim["tau"])
metrics = {
    "score": lambda r: r["dressed_ratio"] - r["avg_force_violation"] / tau,
    "dressed_ratio": lambda r: r["dressed_ratio"],
    "force_violation": lambda r: r["avg_force_violation"],
}
out = {"command": COMMAND, "commit": git_commit(), "seed": SEED, "episodes": len(records)}
out |= {name: score_interval(records, f) for name, f in metrics.items()}
out["wall_s"] = round(time.perf_counter() - start, 1)
print(json.dumps(out, indent=2))
