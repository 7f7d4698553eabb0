"""``train=true``'s training stages (and a study's): what each is, in which order they run
(:func:`plan_stages`, :func:`study_stages`), and running them, each an ``fcvp-rl`` command in
a subprocess or a submitit job (:func:`train_parts`); a finished stage is skipped on
``resume=true``."""

from __future__ import annotations

import logging
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import submitit
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from fcvp_rl.baselines import PART_OPTIONS, get_method
from fcvp_rl.pipeline.rows import figure_rows, resolve_path

log = logging.getLogger(__name__)


def checkpoint_part(name: str, *, _root_: DictConfig) -> str:
    """``${part:<name>}`` in a config: ``checkpoints.<name>`` as a path that works from any
    folder (:func:`~fcvp_rl.pipeline.rows.resolve_path`), for a study's stage overrides
    (``init_from=${part:force_model}``): a stage runs where the figure runs, and the
    committed parts' paths are the repository's.

    Raises:
        ValueError: a part unknown to ``checkpoints``, or one of several training seeds
            (a stage starts from one checkpoint).
    """
    path = _root_.get("checkpoints", {}).get(name)
    if path is None:
        raise ValueError(f"${{part:{name}}}: checkpoints has no {name!r}")
    if OmegaConf.is_list(path):
        raise ValueError(f"${{part:{name}}}: checkpoints.{name} holds {len(path)} training "
                         "seeds' files; a stage starts from one")  # fmt: skip
    return resolve_path(str(path))


if not OmegaConf.has_resolver("part"):
    OmegaConf.register_new_resolver("part", checkpoint_part)


@dataclass(frozen=True)
class Stage:
    """One training stage of ``train=true``: an ``fcvp-rl`` command run in a subprocess.

    Args:
        name: its folder under ``<run>/train/`` (and its log, ``<name>.log``).
        args: the command's arguments (the stage's inputs filled in).
        output: the file or folder it makes, which later stages and methods take.
        done: the file whose presence says the stage finished.
        extra: more files it makes that rows may take, each a part of its own
            (``<name>@<file stem>``: a head's snapshots).
    """

    name: str
    args: tuple[str, ...]
    output: Path
    done: Path
    extra: tuple[Path, ...] = ()



def plan_stages(cfg: DictConfig, root: Path) -> list[Stage]:
    """The stages the selected methods need, each after the stages it uses: the parts of
    every method's ``Training.uses`` (``vision_only``, then sim-B data collected with it
    and the force model on that data), then each method with a trainer of its own
    (``fcvp-rl train method=<name> env=<its last sim>``, its used parts as options)."""

    names = dict.fromkeys(method for method, _ in figure_rows(cfg).values())
    classes = [get_method(name) for name in names]
    trained = [cls for cls in classes if cls.has_trainer()]
    needed = {part for cls in classes for part in cls.training.uses}
    if "force_model" in needed or any(cls.name == "vision_only" for cls in trained):
        needed.add("vision_only")  # the force model's data comes from the vision policy
    forwarded = [f"plugins=[{','.join(map(str, cfg.plugins))}]", *_searchpath()]
    stages: list[Stage] = []

    def method_stage(cls) -> Stage:
        folder = root / cls.name
        inputs = [f"method.{PART_OPTIONS[part]}={outputs[part]}" for part in cls.training.uses]
        args = ("train", f"method={cls.name}", f"env={cls.training.sims[-1]}", *inputs,
                *forwarded, f"hydra.run.dir={folder}")  # fmt: skip
        return Stage(cls.name, args, folder / "policy.pt", folder / "train.json")

    outputs: dict[str, Path] = {}
    if "vision_only" in needed:
        stages.append(method_stage(get_method("vision_only")))
        outputs["vision_only"] = stages[-1].output
    if "force_model" in needed:
        data = root / "data_sim_b"
        stages.append(Stage("collect", ("collect", f"policy={outputs['vision_only']}",
                                        f"size={cfg.scale.name}", f"out={data}",
                                        f"hydra.run.dir={root / 'collect'}"),
                            data, data / "meta.json"))  # fmt: skip
        folder = root / "force_model"
        stages.append(Stage("force_model", ("train-force-model", f"data={data}",
                                            f"hydra.run.dir={folder}"),
                            folder / "force_model.pt", folder / "train.json"))  # fmt: skip
        outputs["force_model"] = stages[-1].output
    stages += [method_stage(cls) for cls in trained if cls.name != "vision_only"]
    return stages



def _searchpath() -> list[str]:
    """The running app's ``hydra.searchpath`` as an override, for the stages' own apps."""

    if not HydraConfig.initialized() or not HydraConfig.get().searchpath:
        return []
    return [f"hydra.searchpath=[{','.join(HydraConfig.get().searchpath)}]"]



def run_logged(command: list[str], log_path: str) -> int:
    """Runs ``command`` with its output in ``log_path``; its exit status (what a stage's
    job runs, here or on a cluster node)."""
    with open(log_path, "w") as f:
        return subprocess.run(command, stdout=f, stderr=subprocess.STDOUT, text=True).returncode



def _stage(args: list[str], log_path: Path, launcher: DictConfig | None = None) -> None:
    """Runs ``python -m fcvp_rl <args>``: a subprocess here, or (``launcher.cluster``
    ``local`` or ``slurm``) one job of submitit's executor, waited for (the next stage
    takes its output); raises with the log's tail if it fails."""
    command = [sys.executable, "-m", "fcvp_rl", *args]
    log.info("running %s", " ".join(command[2:]))
    cluster = None if launcher is None else launcher.get("cluster")
    if cluster is None:
        status = run_logged(command, str(log_path))
    else:

        executor = submitit.AutoExecutor(folder=log_path.parent / "submitit", cluster=cluster)
        given = launcher.get("parameters")
        params = OmegaConf.to_container(given, resolve=True) if given else {}
        executor.update_parameters(name=f"fcvp-rl-{log_path.stem}", **params)
        job = executor.submit(run_logged, command, str(log_path))
        log.info("stage %s: submitit job %s (%s)", log_path.stem, job.job_id, cluster)
        status = job.result()
    if status != 0:
        tail = "".join(log_path.read_text().splitlines(True)[-20:])
        raise RuntimeError(f"stage {' '.join(args[:2])} failed (log {log_path}):\n{tail}")



def finished(stage: Stage) -> bool:
    """Whether ``stage`` finished and its output is still there: a committed results
    folder may keep a stage's ``train.json`` but not the file it made, and resuming there
    must train it again rather than hand a missing file to a method."""
    if stage.done.is_file() and not stage.output.exists():
        log.warning("resume: %s has %s but not %s: training it again",
                    stage.name, stage.done.name, stage.output)  # fmt: skip
        return False
    return stage.done.is_file()



def _interrupted(root: Path, stage: Stage) -> bool:
    """Whether ``stage`` left checkpoints (a partial collection) to resume from."""
    if stage.args[0] == "collect":
        return (stage.output.with_name(stage.output.name + ".partial") / "collect.json").is_file()
    return any((root / stage.name).rglob("last.pt"))



ENVLESS = ("train-force-model",)
"""Stage commands without an env or env slots: they learn from a dataset."""



def _applicable(overrides: list[str], command: str) -> list[str]:
    """The stage overrides a command takes: all, but for :data:`ENVLESS` ones those of
    the env (``env.<key>``, ``+env.<key>``) and of its slots (``num_envs``), and for
    ``collect``, which trains nothing, those of the budgets (``budgets.<key>``)."""

    def key(override: str) -> str:
        return override.lstrip("+~").split("=", 1)[0]

    if command == "collect":
        return [o for o in overrides if not key(o).startswith("budgets.")]
    if command not in ENVLESS:
        return overrides
    return [o for o in overrides if not (key(o).startswith("env.") or key(o) == "num_envs")]



def study_stages(cfg: DictConfig, root: Path, parts: dict[str, str | None]) -> list[Stage]:
    """The stages of a study's own parts (``study.parts``), after the collection of their
    data: ``study.collect`` (overrides of ``fcvp-rl collect``) collects the study's own;
    else one is collected when neither ``study.data`` nor ``train=true``'s gives it. The
    collection takes the vision policy of ``parts``.

    A part is a force model (a list: its ``fcvp-rl train-force-model`` overrides, on that
    data) or a method's training (``{train: [fcvp-rl train overrides], snapshots: [...]}``:
    its ``policy.pt``, and each ``finetune/snapshots/<name>.pt`` as part
    ``<part>@<name>``)."""
    study = cfg.get("study") or {}
    if not study.get("parts"):
        return []
    # a force model learns from data; a method's training collects its own experience
    needs_data = not all(isinstance(spec, Mapping) for spec in study["parts"].values())
    stages = []
    data = study.get("data") or (root / "data_sim_b")
    own = study.get("collect")  # overrides of a collection of the study's own
    if needs_data and (own is not None or (not study.get("data") and not cfg.train)):
        if parts.get("vision_only") is None:
            raise ValueError("a study's parts need data: set study.data or checkpoints.vision_only")
        name = "collect" if own is None else f"collect_{study['name']}"
        data = root / ("data_sim_b" if own is None else f"data_{study['name']}")
        stages.append(Stage(name, ("collect", f"policy={parts['vision_only']}",
                                   f"size={cfg.scale.name}", f"out={data}", *map(str, own or []),
                                   f"hydra.run.dir={root / name}"),
                            data, data / "meta.json"))  # fmt: skip
    for name, spec in study["parts"].items():
        folder = root / str(name)
        if isinstance(spec, Mapping):  # a method's training: {train: [...], snapshots: [...]}
            args = ("train", *map(str, spec["train"]), f"hydra.run.dir={folder}")
            snapshots = tuple(folder / "finetune" / "snapshots" / f"{s}.pt"
                              for s in spec.get("snapshots", ()))  # fmt: skip
            stages.append(Stage(str(name), args, folder / "policy.pt", folder / "train.json",
                                snapshots))  # fmt: skip
            continue
        args = ("train-force-model", f"data={data}", *map(str, spec), f"hydra.run.dir={folder}")
        stages.append(Stage(str(name), args, folder / "force_model.pt", folder / "train.json"))
    return stages



def part_outputs(stages: list[Stage]) -> dict[str, str]:
    """The trained part each stage makes (stage name -> its output; ``<name>@<stem>`` ->
    each of its ``extra`` files): every stage but a collection, whose data only later
    stages read."""
    parts = {}
    for stage in stages:
        if stage.args[0] != "collect":
            parts[stage.name] = str(stage.output)
            parts.update({f"{stage.name}@{p.stem}": str(p) for p in stage.extra})
    return parts



def train_parts(
    cfg: DictConfig, out: Path, stages: list[Stage] | None = None
) -> tuple[dict[str, str], list[str]]:
    """Runs training stages, each a subprocess: ``stages``, or (``None``) what the
    selected methods need (:func:`plan_stages`); returns the parts (``vision_only``,
    ``force_model``, ``<method>``, a study's) and the commands run."""
    root, extra = out / "train", [str(o) for o in cfg.stage_overrides]
    root.mkdir(parents=True, exist_ok=True)
    common = [f"seed={cfg.seed}", "progress=false"]
    commands = []
    stages = plan_stages(cfg, root) if stages is None else stages
    for stage in tqdm(stages, desc="train", disable=not cfg.progress):
        command, *own = stage.args
        budgets = [] if command == "collect" else [f"scale={cfg.scale.name}"]
        # the figure's defaults first, the stage's own overrides last: a part's own
        # seed=1 (a study's second training seed) wins over the figure's seed
        args = [command, *budgets, *common, *_applicable(extra, command), *own]
        if cfg.resume and finished(stage):
            log.info("resume: %s is done (%s)", stage.name, stage.done)
            continue
        if cfg.resume and _interrupted(root, stage):  # continues from its checkpoints
            args.append("resume=true")
        commands.append("fcvp-rl " + " ".join(args))
        _stage(args, root / f"{stage.name}.log", cfg.get("stage_launcher"))
        missing = [str(p) for p in (stage.output, *stage.extra) if not p.exists()]
        if missing:  # a row would find out only when it loads the file
            raise RuntimeError(f"stage {stage.name} finished without {missing} (log "
                               f"{root / f'{stage.name}.log'})")  # fmt: skip
    return part_outputs(stages), commands


__all__ = [
    "ENVLESS",
    "Stage",
    "checkpoint_part",
    "finished",
    "part_outputs",
    "plan_stages",
    "run_logged",
    "study_stages",
    "train_parts",
]
