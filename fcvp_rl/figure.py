"""``fcvp-rl figure``: the sim2sim comparison (the paper's Fig. 4) from one command.

Every method of ``cfg.methods`` (registered names, :mod:`fcvp_rl.baselines`) is built
from its ``configs/method/<name>.yaml``, its trained parts filled in, evaluated in sim B
on the held-out bodies of every region, once per seed of ``seeds``
(:func:`fcvp_rl.evaluate.evaluate_seeds`, the same schedule for all), and written with
:func:`fcvp_rl.report.write_figure` (both protocols' tables with 95% intervals, the
generated card, trade-off, force density and box plots, per-episode CSV) beside the
resolved config.

- ``train=false`` (the default): the trained parts are the files of ``checkpoints``
  (the committed ``results/`` ones): evaluation only, minutes.
- ``train=true``: the pipeline first runs, each stage an ``fcvp-rl`` command in a
  subprocess, into ``<run>/train/``: the vision policy in sim A, sim-B data from it
  (``collect``, p = 0.1 uniform), the force model, then every selected method that has
  a trainer (``fcvp-rl train method=<name> env=sim_b``). ``stage_overrides`` go to
  every stage (``env.horizon=...``). ``resume=true`` (same ``hydra.run.dir``) skips the
  finished stages and continues an interrupted one from its checkpoints.

A trained part a method needs is passed to it by option name: ``policy_path`` (the
vision policy), ``force_model_path`` (the force model) and ``checkpoint_path`` (the
method's own trained file, ``checkpoints.<name>``), when the method has that option
and ``method_options`` leaves it unset.
"""

from __future__ import annotations

import dataclasses
import logging
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from fcvp_rl.checkpoint import git_commit

log = logging.getLogger(__name__)

SHARED_PARTS = {"policy_path": "vision_policy", "force_model_path": "force_model"}
"""A method option -> the ``checkpoints`` entry (or trained part) it takes."""


def method_config(name: str, seed: int) -> dict[str, Any]:
    """The method's packaged yaml (``${seed}`` resolved to ``seed``)."""
    import importlib.resources

    folder = importlib.resources.files("fcvp_rl.configs") / "method"
    path = folder / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"method {name!r} has no configs/method/{name}.yaml")
    cfg = OmegaConf.merge({"seed": seed}, {"method": OmegaConf.create(path.read_text())})
    return OmegaConf.to_container(cfg.method, resolve=True)


def build_methods(
    cfg: DictConfig, parts: dict[str, str | None], seed: int | None = None
) -> dict[str, Any]:
    """Every method of ``cfg.methods``, its trained parts filled in from ``parts``.

    Args:
        cfg: the figure's config.
        parts: trained part -> its file.
        seed: the seed of the methods' own sampling (``${seed}`` in their yaml);
            ``None``: ``cfg.seed``.

    Raises:
        ValueError: an unknown method or option (before anything is evaluated).
    """
    from fcvp_rl.baselines import get_method, load_plugins, make_method

    load_plugins(list(cfg.plugins))
    overrides = OmegaConf.to_container(cfg.method_options, resolve=True)
    unknown = sorted(set(overrides) - set(cfg.methods))
    if unknown:
        raise ValueError(f"method_options names {unknown}, which methods does not list")
    methods = {}
    for name in cfg.methods:
        fields = {f.name for f in dataclasses.fields(get_method(name))}
        seeded = int(cfg.seed if seed is None else seed)
        options = {**method_config(name, seeded), **overrides.get(name, {})}
        for option, part in (*SHARED_PARTS.items(), ("checkpoint_path", name)):
            if option in fields and options.get(option) is None:
                options[option] = parts.get(part)
        methods[name] = make_method(options)
    return methods


REPO = Path(__file__).resolve().parent.parent


def _resolve(path: str | None) -> str | None:
    """A relative path from the working folder, else from the repository (``results/``)."""
    if path is None or Path(path).is_absolute() or Path(path).exists():
        return None if path is None else str(path)
    return str(REPO / path) if (REPO / path).exists() else str(path)


def _stage(args: list[str], log_path: Path) -> None:
    """Runs ``python -m fcvp_rl <args>``; raises with the log's tail if it fails."""
    command = [sys.executable, "-m", "fcvp_rl", *args]
    log.info("running %s", " ".join(command[2:]))
    with open(log_path, "w") as f:
        proc = subprocess.run(command, stdout=f, stderr=subprocess.STDOUT, text=True)
    if proc.returncode != 0:
        tail = "".join(log_path.read_text().splitlines(True)[-20:])
        raise RuntimeError(f"stage {' '.join(args[:2])} failed (log {log_path}):\n{tail}")


def _interrupted(root: Path, name: str) -> bool:
    """Whether stage ``name`` left checkpoints to resume from."""
    if name == "collect":
        return (root / "data_sim_b.partial" / "collect.json").is_file()
    return any((root / name).rglob("last.pt"))


def train_parts(cfg: DictConfig, out: Path) -> tuple[dict[str, str], list[str]]:
    """Trains what the selected methods need, each stage a subprocess; returns the parts
    (``vision_policy``, ``force_model``, ``<method>``) and the commands run."""
    from fcvp_rl.baselines import get_method
    from fcvp_rl.train import TRAINERS

    root, extra = out / "train", [str(o) for o in cfg.stage_overrides]
    root.mkdir(parents=True, exist_ok=True)
    scale, seed = f"scale={cfg.scale.name}", f"seed={cfg.seed}"
    common = [scale, seed, "progress=false", *extra]
    fields = {n: {f.name for f in dataclasses.fields(get_method(n))} for n in cfg.methods}
    needs_force = any("force_model_path" in f for f in fields.values())
    shared = ("vision_only", "force_model")  # trained first, for every method that needs them
    own = [n for n in cfg.methods if n in TRAINERS and n not in shared]
    needs_vision = needs_force or own or any("policy_path" in f for f in fields.values())
    stages: list[tuple[str, list[str]]] = []  # (name, args); its run folder holds its output
    parts: dict[str, str] = {}
    if needs_vision:
        parts["vision_policy"] = str(root / "vision_only" / "policy.pt")
        stages.append(("vision_only", ["train", "method=vision_only", "env=sim_a",
                                       f"hydra.run.dir={root / 'vision_only'}"]))  # fmt: skip
    if needs_force:
        data = root / "data_sim_b"
        stages.append(("collect", ["collect", f"policy={parts['vision_policy']}",
                                   f"size={cfg.scale.name}", f"out={data}",
                                   f"hydra.run.dir={root / 'collect'}"]))  # fmt: skip
        parts["force_model"] = str(root / "force_model" / "force_model.pt")
        stages.append(("force_model", ["train", "method=force_model", f"data={data}",
                                       f"hydra.run.dir={root / 'force_model'}"]))  # fmt: skip
    for name in own:
        parts[name] = str(root / name / "policy.pt")
        stages.append((name, ["train", f"method={name}", "env=sim_b",
                              f"method.policy_path={parts['vision_policy']}",
                              f"hydra.run.dir={root / name}"]))  # fmt: skip
    commands = []
    for name, args in tqdm(stages, desc="train", disable=not cfg.progress):
        args = [*args, *(common if args[0] == "train" else [seed, "progress=false", *extra])]
        done = root / ("data_sim_b/meta.json" if name == "collect" else f"{name}/train.json")
        if cfg.resume and done.is_file():
            log.info("resume: %s is done (%s)", name, done)
            continue
        if cfg.resume and _interrupted(root, name):  # continues from its checkpoints
            args.append("resume=true")
        commands.append("fcvp-rl " + " ".join(args))
        _stage(args, root / f"{name}.log")
    return parts, commands


def run(cfg: DictConfig) -> dict[str, Path]:
    """The ``fcvp-rl figure`` app (``configs/figure.yaml``); returns the written files."""
    from hydra.core.hydra_config import HydraConfig

    from fcvp_rl.evaluate import evaluate_seeds, schedule_env_options
    from fcvp_rl.report import PAPER_SIM2SIM, MethodResult, write_figure
    from fcvp_rl.splits import schedule

    started, commit = time.perf_counter(), git_commit()
    out = Path(HydraConfig.get().runtime.output_dir)
    size = str(cfg.size or cfg.scale.name)
    episodes = schedule(cfg.split, size)
    parts = {k: _resolve(v) for k, v in cfg.checkpoints.items()}
    build_methods(cfg, parts)  # a bad method name or option fails before any training
    commands: list[str] = []
    if cfg.train:
        trained, commands = train_parts(cfg, out)
        parts.update(trained)
    methods = build_methods(cfg, parts)

    env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
    options = schedule_env_options(env_cfg)
    seeds = [int(x) for x in (cfg.seeds if cfg.seeds is not None else [cfg.seed])]
    results, wall = {}, {}
    by_seed = {s: build_methods(cfg, parts, seed=s) for s in seeds}  # each samples with its seed
    for name, method in tqdm(methods.items(), desc="figure", disable=not cfg.progress):
        start = time.perf_counter()
        records, forces = evaluate_seeds(lambda s, name=name: by_seed[s][name],
                                         env_cfg["physics"], episodes, seeds,
                                         num_envs=int(cfg.num_envs), env_options=options,
                                         progress=bool(cfg.progress))  # fmt: skip
        wall[name] = round(time.perf_counter() - start, 1)
        log.info("%s: %d episodes in %.0f s", name, len(records), wall[name])
        trajectories = method.used_sim_b_trajectories()
        results[name] = MethodResult(records, forces, trajectories)
    meta = {
        "command": " ".join(["fcvp-rl figure", *sys.argv[1:]]),
        "commit": commit,
        "physics": env_cfg["physics"]["name"],
        "split": cfg.split,
        "size": size,
        "episodes": len(episodes),
        "seed": int(cfg.seed),
        "seeds": seeds,
        "tau": env_cfg.get("tau"),
        "safety_limit": env_cfg.get("safety_limit"),
        "horizon": env_cfg.get("horizon"),
        "train": bool(cfg.train),
        "parts": parts,
        "stages": commands,
        "eval_wall_s": wall,
        "wall_s": round(time.perf_counter() - started, 1),
    }
    paths = write_figure(out, results, meta, PAPER_SIM2SIM if cfg.paper else None)
    paths["config"] = out / "config.yaml"
    paths["config"].write_text(OmegaConf.to_yaml(cfg, resolve=True))
    print(paths["table"].read_text())
    print(f"wrote {', '.join(p.name for p in paths.values())} to {out}")
    return paths


__all__ = ["build_methods", "method_config", "run", "train_parts"]
