"""A collected dataset's card data: what its meta.json records and what its forces hold.

Reads a ``fcvp-rl collect`` folder (loading it checks every column file's size and
checksums against its meta.json) and writes JSON to stdout: the collection's counts,
bodies and garments per region, the digest of its meta.json (which holds every column
file's checksums, so it names the data), and the next-step constrained force's quantiles
and the shares of steps above tau, the safety limit and 100 N.

    python results/data_sim_b_paper/summarize.py /work/data/sim_b_paper \
        > results/data_sim_b_paper/summary.json
"""

import hashlib
import json
import sys
from pathlib import Path

import torch

from fcvp_rl.core.checkpoint import git_commit
from fcvp_rl.data.dataset import load_dataset

QUANTILES = {"p50": 0.5, "p90": 0.9, "p95": 0.95, "p99": 0.99, "max": 1.0}

folder = Path(sys.argv[1])
data, meta = load_dataset(folder)  # sizes and checksums checked here
force = data["next", "force"].reshape(-1).clone()
region = data["region"].reshape(-1)
episode = data["episode"].reshape(-1)
options = meta["env_options"]
limits = {"tau": options["tau"], "safety_limit": options["safety_limit"], "n100": 100.0}
regions = {}
for r in sorted({e[0] for e in meta["schedule"]}):
    entries = [e for e in meta["schedule"] if e[0] == r]
    regions[str(r)] = {
        "trajectories": len(entries),
        "bodies": sorted({e[1] for e in entries}),
        "garments": sorted({e[2] for e in entries}),
        "steps": int((region == r).sum()),
    }
over_safety = force > options["safety_limit"]
json.dump({
    "command": " ".join(["python", "results/data_sim_b_paper/summarize.py", *sys.argv[1:]]),
    "commit": git_commit(),
    "meta_sha256": hashlib.sha256((folder / "meta.json").read_bytes()).hexdigest(),
    "bytes": sum(f["bytes"] for f in meta["files"].values()),
    **{k: meta[k] for k in ("trajectories", "steps", "uniform_steps", "split", "size",
                            "seed", "policy", "policy_sha256", "p", "commits", "wall_s")},
    "physics": meta["physics"]["name"],
    "env_options": options,
    "training_cost": meta["training_cost"],
    "regions": regions,
    "force_quantiles": {k: float(torch.quantile(force, q)) for k, q in QUANTILES.items()},
    "share_above": {k: float((force > v).float().mean()) for k, v in limits.items()},
    "trajectories_above_safety_limit": int(episode[over_safety].unique().numel()),
}, sys.stdout, indent=1)
print()
