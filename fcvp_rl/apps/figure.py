"""``fcvp-rl figure``: the sim2sim comparison (the paper's Fig. 4) from one command.

Every method of ``cfg.methods`` (registered names, :mod:`fcvp_rl.baselines`) is built
from its ``configs/method/<name>.yaml``, its trained parts filled in, evaluated in sim B
on the held-out bodies of every region, once per seed of ``seeds``
(:func:`fcvp_rl.engine.evaluate.evaluate_seeds`, the same schedule for all), and written with
:func:`fcvp_rl.reporting.report.write_figure` (both protocols' tables with 95% intervals, the
generated card, trade-off, force density and box plots, per-episode CSV) beside the
resolved config.

- ``train=false`` (the default): the trained parts are the files of ``checkpoints``
  (the committed ``results/`` ones): evaluation only, minutes.
- ``train=true``: the pipeline first runs, each stage an ``fcvp-rl`` command in a
  subprocess, into ``<run>/train/`` (:func:`~fcvp_rl.pipeline.stages.plan_stages`): the parts the
  methods use (the vision policy in sim A; sim-B data from it, ``collect`` with p = 0.1 uniform, and
  the force model on it), then every selected method that has a trainer of its own (``fcvp-rl train
  method=<name>``). A method from ``plugins`` trains the same way, its yaml found on
  ``hydra.searchpath``, which the stages inherit. ``stage_overrides`` go to every stage
  (``env.horizon=...``). ``resume=true`` (same ``hydra.run.dir``) skips the finished stages and
  continues an interrupted one from its checkpoints. ``stage_launcher.cluster=slurm`` (or ``local``)
  runs each stage as a job of submitit's executor (the engine of hydra's submitit launcher), with
  ``stage_launcher.parameters`` (``timeout_min``, ``slurm_partition``, ``gpus_per_node``, ...); the
  figure waits for each before the next, which takes its output.
- ``resume=true`` also keeps a row the folder's earlier figure evaluated when nothing it
  depends on changed (:func:`~fcvp_rl.pipeline.cache.row_key`: the built method's options, its files
  by their contents, the env, the row's schedule, the seeds, the env slots), so adding a row to a
  study evaluates that row only; ``metrics.json``'s ``meta.rows`` names each row's key and the
  commit that evaluated it, and the card lists the reused ones. The code is not in the key: after a
  change to the evaluation, run without ``resume`` (or in a fresh folder). Each row is kept as
  soon as it is evaluated (``rows.partial/``, removed once the figure's files are written), so a
  run stopped between rows resumes after the last row it finished.

``variants`` adds rows that run a method again with other options: row name ->
``{method: <registered name>, <option>: <value>, ...}``, e.g.
``+variants.fcvp_h3={method:fcvp,force_model_path:results/force_model_h3_cpu/force_model.pt}``.
A variant is built as its method is (the method's yaml, then ``method_options`` of its
method, then the variant's options; its trained parts filled in the same way), evaluated
on the same schedule and reported as a row of its own; its method's ``Training`` (what it
trained on, whether it is privileged) is the row's.

A study (``+study=<name>``, :mod:`fcvp_rl.reporting.study`) may train parts of its own,
``study.parts``: part name -> the overrides of its ``fcvp-rl train-force-model`` stage
(``[model.history=3]``), trained on ``study.data`` (a dataset folder; ``null``: the
sim-B data of ``train=true``, else collected with the vision policy of ``checkpoints``)
into ``<run>/train/<part>/``, whatever ``train`` says; a variant takes one with
``parts: {force_model: <part>}``. ``resume=true`` skips the finished ones. A variant's
``elastic_scales`` gives its episodes those garment spring scales in turn (the
elasticity study's seen and unseen garments).

A trained part a method uses (``Training.uses``) is passed to it by option name
(:data:`~fcvp_rl.baselines.PART_OPTIONS`): ``policy_path`` (``vision_only``'s policy)
and ``force_model_path`` (the force model), and ``checkpoint_path`` takes the method's
own trained file (``checkpoints.<name>``), when the method has that option and
``method_options`` leaves it unset.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from fcvp_rl.core.checkpoint import git_commit
from fcvp_rl.core.paper import PAPER_SIM2SIM
from fcvp_rl.core.stats import TRAIN_SEED
from fcvp_rl.engine.evaluate import config_seeds, evaluate_seeds
from fcvp_rl.engine.rollout import schedule_env_options
from fcvp_rl.pipeline.cache import clear_rows, earlier_rows, row_key, save_row
from fcvp_rl.pipeline.rows import (
    build_methods,
    figure_rows,
    figure_schedule,
    part_files,
    per_seed_mean,
    resolve_path,
    row_env,
    row_episodes,
    seed_parts,
    training_seeds,
    variants,
)
from fcvp_rl.pipeline.stages import part_outputs, study_stages, train_parts
from fcvp_rl.reporting.report import MethodResult, write_figure
from fcvp_rl.reporting.study import check_study, write_study

log = logging.getLogger(__name__)


def _used(methods: list[Any]) -> tuple[Any, Any, Any]:
    """The sim-B trajectories, frames and training-time cost of a row's methods (one per
    training seed): their mean per seed."""
    return (per_seed_mean([m.used_sim_b_trajectories() for m in methods]),
            per_seed_mean([m.used_sim_b_frames() for m in methods]),
            per_seed_mean([m.used_sim_b_cost() for m in methods]))  # fmt: skip


def _checkpoint_parts(cfg: DictConfig) -> dict[str, Any]:
    """``cfg.checkpoints`` with each path resolved (a list: one file per training seed)."""
    return {k: [resolve_path(p) for p in v] if OmegaConf.is_list(v) else resolve_path(v)
            for k, v in cfg.checkpoints.items()}  # fmt: skip


def _seeded_methods(cfg: DictConfig, parts: dict[str, Any],
                    seeds: list[int]) -> dict[int, dict[str, Any]]:  # fmt: skip
    """Each evaluation seed's methods: the k-th seed samples with itself and acts with the
    k-th training seed's parts."""
    return {s: build_methods(cfg, seed_parts(parts, k), seed=s) for k, s in enumerate(seeds)}


def _row(method: Any, seeded: list[Any], env_of_row: dict[str, Any], schedule_of_row: list,
         seeds: list[int], num_envs: int) -> tuple[bool, str]:  # fmt: skip
    """Whether a row's methods differ by training seed, and the row's resume key."""
    retrained = len({json.dumps(part_files(m), default=str) for m in seeded}) > 1
    acting = seeded if retrained else method  # a row's key covers each seed's files
    return retrained, row_key(acting, env_of_row, schedule_of_row, seeds, num_envs)


def row_keys(cfg: DictConfig) -> dict[str, str]:
    """Every row's resume key (:func:`~fcvp_rl.pipeline.cache.row_key`) for a
    ``train=false`` figure config, without evaluating: what ``resume=true`` compares with
    the folder's ``metrics.json``."""
    _, episodes = figure_schedule(cfg)
    parts, seeds = _checkpoint_parts(cfg), config_seeds(cfg)
    env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
    by_seed = _seeded_methods(cfg, parts, seeds)
    return {name: _row(method, [by_seed[s][name] for s in seeds], row_env(cfg, env_cfg, name),
                       row_episodes(cfg, episodes, name), seeds, int(cfg.num_envs))[1]
            for name, method in build_methods(cfg, seed_parts(parts, 0)).items()}  # fmt: skip


def run(cfg: DictConfig) -> dict[str, Path]:
    """The ``fcvp-rl figure`` app (``configs/figure.yaml``); returns the written files."""

    started, commit = time.perf_counter(), git_commit()
    out = Path(HydraConfig.get().runtime.output_dir)
    size, episodes = figure_schedule(cfg)
    parts = _checkpoint_parts(cfg)
    seeds = config_seeds(cfg)
    trained_seeds = training_seeds(parts)
    if trained_seeds > 1 and len(seeds) != trained_seeds:
        raise ValueError(
            f"checkpoints give {trained_seeds} training seeds: seeds must list "
            f"as many evaluation seeds (the k-th acts at the k-th), not {seeds}"
        )
    if trained_seeds > 1 and cfg.train:
        raise ValueError("train=true trains one seed of each part: give checkpoints as files")
    own = study_stages(cfg, out / "train", seed_parts(parts, 0))
    parts.update(part_outputs(own))
    build_methods(cfg, seed_parts(parts, 0))  # a bad method or option fails before training
    env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
    for row in figure_rows(cfg):  # and a bad env option of a row
        row_env(cfg, env_cfg, row)
    study = None if cfg.study is None else OmegaConf.to_container(cfg.study, resolve=True)
    if study is not None:
        check_study(study, list(figure_rows(cfg)))
    commands: list[str] = []
    if cfg.train:
        trained, commands = train_parts(cfg, out)
        parts.update(trained)
    if own:  # after train=true's stages: a study's collection takes the trained policy
        commands += train_parts(cfg, out, study_stages(cfg, out / "train", parts))[1]
    methods = build_methods(cfg, seed_parts(parts, 0))

    results, wall, rows = {}, {}, {}
    earlier = earlier_rows(out) if cfg.resume else {}
    by_seed = _seeded_methods(cfg, parts, seeds)
    for name, method in tqdm(methods.items(), desc="figure", disable=not cfg.progress):
        schedule_of_row = row_episodes(cfg, episodes, name)
        env_of_row = row_env(cfg, env_cfg, name)
        seeded = [by_seed[s][name] for s in seeds]
        retrained, key = _row(method, seeded, env_of_row, schedule_of_row, seeds,
                              int(cfg.num_envs))  # fmt: skip
        entry, result, seconds = earlier.get(name, ({}, None, None))
        if result is not None and entry.get("key") == key:
            log.info("resume: %s evaluated before (commit %s), kept", name, entry.get("commit"))
            # what it trained on is its checkpoints', read anew (a count added since)
            result.sim_b_trajectories, result.sim_b_frames, result.training_cost = _used(seeded)
            results[name] = result
            if seconds is not None:
                wall[name] = seconds
            rows[name] = {"key": key, "commit": entry.get("commit"), "reused": True}
            continue
        start = time.perf_counter()
        records, forces = evaluate_seeds(lambda s, name=name: by_seed[s][name],
                                         env_cfg["physics"], schedule_of_row, seeds,
                                         num_envs=int(cfg.num_envs),
                                         env_options=schedule_env_options(env_of_row),
                                         progress=bool(cfg.progress))  # fmt: skip
        wall[name] = round(time.perf_counter() - start, 1)
        log.info("%s: %d episodes in %.0f s", name, len(records), wall[name])
        if retrained:  # the training seed of the parts that acted: the bootstrap's level
            for record in records:
                record[TRAIN_SEED] = seeds.index(record["seed"])
        trajectories, frames, cost = _used(seeded if retrained else [method])
        results[name] = MethodResult(records, forces, trajectories,
                                     privileged=method.is_privileged(), sim_b_frames=frames,
                                     training_cost=cost,
                                     train_seeds=len(seeded) if retrained else 1)  # fmt: skip
        rows[name] = {"key": key, "commit": commit, "reused": False}
        save_row(out, name, rows[name], results[name], wall[name])  # a stopped run keeps it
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
        "variants": variants(cfg),
        "stages": commands,
        "eval_wall_s": wall,
        "rows": rows,
        "wall_s": round(time.perf_counter() - started, 1),
    }
    paths = write_figure(out, results, meta, PAPER_SIM2SIM if cfg.paper else None)
    if study is not None:
        paths.update(write_study(out, study))
    paths["config"] = out / "config.yaml"
    paths["config"].write_text(OmegaConf.to_yaml(cfg, resolve=True))
    clear_rows(out)  # the files hold every row now
    print(paths["table"].read_text())
    print(f"wrote {', '.join(p.name for p in paths.values())} to {out}")
    return paths


__all__ = ["row_keys", "run"]
