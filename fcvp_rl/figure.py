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
  subprocess, into ``<run>/train/`` (:func:`plan_stages`): the parts the methods use
  (the vision policy in sim A; sim-B data from it, ``collect`` with p = 0.1 uniform, and
  the force model on it), then every selected method that has a trainer of its own
  (``fcvp-rl train method=<name>``). A method from ``plugins`` trains the same way, its
  yaml found on ``hydra.searchpath``, which the stages inherit. ``stage_overrides`` go to
  every stage (``env.horizon=...``). ``resume=true`` (same ``hydra.run.dir``) skips the
  finished stages and continues an interrupted one from its checkpoints.
  ``stage_launcher.cluster=slurm`` (or ``local``) runs each stage as a job of
  submitit's executor (the engine of hydra's submitit launcher), with
  ``stage_launcher.parameters`` (``timeout_min``, ``slurm_partition``, ``gpus_per_node``,
  ...); the figure waits for each before the next, which takes its output.
- ``resume=true`` also keeps a row the folder's earlier figure evaluated when nothing it
  depends on changed (:func:`row_key`: the built method's options, its files by their
  contents, the env, the row's schedule, the seeds, the env slots), so adding a row to a
  study evaluates that row only; ``metrics.json``'s ``meta.rows`` names each row's key
  and the commit that evaluated it, and the card lists the reused ones. The code is not
  in the key: after a change to the evaluation, run without ``resume`` (or in a fresh
  folder).

``variants`` adds rows that run a method again with other options: row name ->
``{method: <registered name>, <option>: <value>, ...}``, e.g.
``+variants.fcvp_h3={method:fcvp,force_model_path:results/force_model_h3_cpu/force_model.pt}``.
A variant is built as its method is (the method's yaml, then ``method_options`` of its
method, then the variant's options; its trained parts filled in the same way), evaluated
on the same schedule and reported as a row of its own; its method's ``Training`` (what it
trained on, whether it is privileged) is the row's.

A study (``+study=<name>``, :mod:`fcvp_rl.study`) may train parts of its own,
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

import dataclasses
import hashlib
import json
import logging
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from fcvp_rl.checkpoint import git_commit

log = logging.getLogger(__name__)


def method_config(name: str, seed: int) -> dict[str, Any]:
    """The method's yaml (``${seed}`` resolved to ``seed``), from the config search path of
    the running app (the packaged configs and any ``hydra.searchpath``), else the package.

    Raises:
        ValueError: when no ``method/<name>.yaml`` is found.
    """
    for folder in _config_folders():
        path = folder / "method" / f"{name}.yaml"
        if path.is_file():
            cfg = OmegaConf.merge({"seed": seed}, {"method": OmegaConf.create(path.read_text())})
            return OmegaConf.to_container(cfg.method, resolve=True)
    raise ValueError(f"method {name!r} has no method/{name}.yaml on the config search path")


def _config_folders() -> list:
    """The running hydra app's config folders (file and pkg sources), else the package's."""
    import importlib.resources

    from hydra.core.hydra_config import HydraConfig

    packaged = importlib.resources.files("fcvp_rl.configs")
    if not HydraConfig.initialized():
        return [packaged]
    folders = []
    for source in HydraConfig.get().runtime.config_sources:
        if source.schema == "file":
            folders.append(Path(source.path))
        elif source.schema == "pkg":
            folders.append(importlib.resources.files(source.path))
    return folders or [packaged]


def _variants(cfg: DictConfig) -> dict[str, Any]:
    """``cfg.variants`` as plain data (``{}`` when a config has none)."""
    variants = cfg.get("variants")
    return {} if variants is None else OmegaConf.to_container(variants, resolve=True)


def figure_rows(cfg: DictConfig) -> dict[str, tuple[str, dict[str, Any]]]:
    """Every row of the figure: row name -> (registered method, its options over the
    method's yaml): ``cfg.methods`` (no options of their own), then ``cfg.variants``.

    Raises:
        ValueError: a variant without a ``method``, or named as a method or another row.
    """
    rows: dict[str, tuple[str, dict[str, Any]]] = {str(n): (str(n), {}) for n in cfg.methods}
    for row, spec in _variants(cfg).items():
        spec = dict(spec or {})
        if "method" not in spec:
            raise ValueError(f"variant {row!r} needs a method: {{method: <registered name>, ...}}")
        if row in rows:
            raise ValueError(f"variant {row!r} has the name of a row of methods")
        rows[row] = (str(spec.pop("method")), spec)
    return rows


def build_methods(
    cfg: DictConfig, parts: dict[str, str | None], seed: int | None = None
) -> dict[str, Any]:
    """Every row of the figure (:func:`figure_rows`), its trained parts filled in from
    ``parts``: each the method's yaml, ``method_options`` of that method, then the
    variant's own options.

    Args:
        cfg: the figure's config.
        parts: trained part (a key of :data:`~fcvp_rl.baselines.PART_OPTIONS` or a method
            name) -> its file.
        seed: the seed of the methods' own sampling (``${seed}`` in their yaml);
            ``None``: ``cfg.seed``.

    Returns:
        Row name -> its method, in the order of ``methods``, then ``variants``.

    Raises:
        ValueError: an unknown method or option (before anything is evaluated).
    """
    from fcvp_rl.baselines import PART_OPTIONS, get_method, load_plugins, make_method

    load_plugins(list(cfg.plugins))
    overrides = OmegaConf.to_container(cfg.method_options, resolve=True)
    rows = figure_rows(cfg)
    unknown = sorted(set(overrides) - {method for method, _ in rows.values()})
    if unknown:
        raise ValueError(f"method_options names {unknown}, which methods does not list "
                         "(nor any variant)")  # fmt: skip
    methods = {}
    for row, (name, extra) in rows.items():
        fields = {f.name for f in dataclasses.fields(get_method(name))}
        seeded = int(cfg.seed if seed is None else seed)
        instead = dict(extra.get("parts") or {})  # a variant's own parts (a study's)
        extra = {k: v for k, v in extra.items() if k not in ROW_KEYS}
        for option in FILE_OPTIONS:  # a variant's own files
            if option in extra:
                extra[option] = _resolve(extra[option])
        # a part for an option: by the part's name (force_model) or by the option's
        takes = {PART_OPTIONS.get(k, k): v for k, v in instead.items()}
        unknown = sorted(set(instead.values()) - set(parts))
        if unknown or not set(takes) <= fields & set(FILE_OPTIONS):
            raise ValueError(f"variant {row!r}: parts {instead} must map {sorted(PART_OPTIONS)}"
                             f" or file options to trained parts {sorted(parts)}")  # fmt: skip
        options = {**method_config(name, seeded), **overrides.get(name, {}), **extra}
        if options.pop("name") != name:
            raise ValueError(f"row {row!r}: a variant's method is given by method, not name")
        for option, part in takes.items():
            options[option] = parts[part]
        for part, option in (*PART_OPTIONS.items(), (name, "checkpoint_path")):
            if option in fields and options.get(option) is None:
                options[option] = parts.get(part)
        methods[row] = make_method({"name": name, **options})
    return methods


FILE_OPTIONS = ("policy_path", "force_model_path", "checkpoint_path", "proposal_path")
"""The method options that take a trained file: a variant's own are found from any folder,
and a variant's ``parts`` may fill them (``parts: {checkpoint_path: <part>}``)."""

ROW_KEYS = ("parts", "elastic_scales", "env")
"""A variant's keys that are not its method's options: the trained parts it takes
instead of the figure's, the spring scales its episodes take in turn, and env options
over the figure's (``env: {tau: 4.0}``: the row runs, and is scored, at that tau)."""


def row_env(cfg: DictConfig, env_cfg: dict[str, Any], row: str) -> dict[str, Any]:
    """The env config of ``row``: the figure's, with the variant's ``env`` options over it
    (the physics stays the figure's: every row is tested in one simulator).

    Raises:
        ValueError: a variant's ``env`` that sets the physics or an option the figure's
            env config does not have.
    """
    extra = dict(figure_rows(cfg)[row][1].get("env") or {})
    bad = sorted(k for k in extra if k == "physics" or k not in env_cfg)
    if bad:
        raise ValueError(f"variant {row!r}: env options {bad} are not the figure env's options "
                         f"(it has {sorted(k for k in env_cfg if k != 'physics')})")  # fmt: skip
    return {**env_cfg, **extra}


def figure_schedule(cfg: DictConfig) -> tuple[str, list]:
    """The figure's schedule size (``size``, else the scale's name) and its episodes on
    its split (:func:`fcvp_rl.splits.schedule`)."""
    from fcvp_rl.splits import schedule

    size = str(cfg.size or cfg.scale.name)
    return size, schedule(cfg.split, size)


def row_episodes(cfg: DictConfig, episodes: list, row: str) -> list:
    """The schedule of ``row``: the figure's, with the variant's ``elastic_scales`` (if it
    has any) in turn (:func:`~fcvp_rl.splits.cycle_scales`)."""
    from fcvp_rl.splits import cycle_scales

    scales = figure_rows(cfg)[row][1].get("elastic_scales")
    return episodes if scales is None else cycle_scales(episodes, scales)


REPO = Path(__file__).resolve().parent.parent


def training_seeds(parts: dict[str, Any]) -> int:
    """How many training seeds ``parts`` gives: the length of the parts given as lists
    (one file per training seed: ``checkpoints.multimodal: [s0.pt, s1.pt, s2.pt]``),
    else 1.

    Raises:
        ValueError: two lists of other lengths.

    Examples:
        >>> training_seeds({"vision_only": "pi.pt", "multimodal": ["a.pt", "b.pt"]})
        2
    """
    counts = {len(v) for v in parts.values() if isinstance(v, list)}
    if len(counts) > 1:
        lengths = sorted(counts)
        raise ValueError(f"checkpoints give training seeds in lists of lengths {lengths}: "
                         "each list holds one file per training seed")  # fmt: skip
    return counts.pop() if counts else 1


def seed_parts(parts: dict[str, Any], k: int) -> dict[str, Any]:
    """The parts of training seed ``k``: each list's ``k``-th file, the others as given."""
    return {name: v[k] if isinstance(v, list) else v for name, v in parts.items()}


def _part_files(method: Any) -> list[Any]:
    """The trained files a built method acts with (its part options and checkpoint)."""
    from fcvp_rl.baselines import PART_OPTIONS

    options = (*PART_OPTIONS.values(), "checkpoint_path")
    return [getattr(method, o) for o in options if hasattr(method, o)]


def _per_seed_mean(values: list[Any]) -> Any:
    """The mean per training seed of counts (or of cost dicts); ``None`` if one is unknown."""
    if any(v is None for v in values):
        return None
    if isinstance(values[0], dict):
        return {k: _per_seed_mean([v.get(k) for v in values]) for k in values[0]}
    mean = sum(values) / len(values)
    return round(mean) if all(isinstance(v, int) for v in values) else mean


def _resolve(path: str | None) -> str | None:
    """A relative path from the working folder, else from the repository (``results/``)."""
    if path is None or Path(path).is_absolute() or Path(path).exists():
        return None if path is None else str(path)
    return str(REPO / path) if (REPO / path).exists() else str(path)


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
    from fcvp_rl.baselines import PART_OPTIONS, get_method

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
    from hydra.core.hydra_config import HydraConfig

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
        import submitit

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


def _fingerprint(value: Any) -> Any:
    """``value`` with every path of an existing file replaced by its contents' digest and
    every function by its name (its address changes from run to run)."""
    if callable(value):
        return f"{getattr(value, '__module__', '')}.{getattr(value, '__qualname__', value)}"
    if isinstance(value, dict):
        return {k: _fingerprint(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_fingerprint(v) for v in value]
    if isinstance(value, str | Path) and Path(value).is_file():
        from fcvp_rl.collect import file_sha256

        return "sha256:" + file_sha256(value)
    return value


def row_key(method: Any, env: dict[str, Any], episodes: list, seeds: list[int],
            num_envs: int) -> str:  # fmt: skip
    """The digest of what a row's evaluation depends on (``resume=true`` keeps a row whose
    key is unchanged): the built method's options, a file among them by its contents (a
    checkpoint moved keeps its key, one retrained changes it), the env's config, the row's
    schedule, the seeds and the env slots (a batch of another size steps the cloth in
    other float order). ``method`` may be a list, one per training seed.

    Examples:
        >>> from fcvp_rl.baselines import make_method
        >>> a = row_key(make_method({"name": "vision_random"}), {}, [], [0], 4)
        >>> a == row_key(make_method({"name": "vision_random"}), {}, [], [1], 4)
        False
    """

    def options_of(m: Any) -> dict[str, Any]:
        return {f.name: getattr(m, f.name) for f in dataclasses.fields(m)}

    several = isinstance(method, list)  # one method per training seed
    options = [options_of(m) for m in method] if several else options_of(method)
    kind = type(method[0] if several else method).__name__
    payload = {"method": kind, "options": options, "env": env,
               "episodes": episodes, "seeds": seeds, "num_envs": num_envs}  # fmt: skip
    text = json.dumps(_fingerprint(payload), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _earlier_rows(out: Path) -> dict[str, tuple[dict, Any, float | None]]:
    """The rows the figure already in ``out`` evaluated: row -> (its ``meta.rows`` entry,
    its result, its evaluation's seconds); ``{}`` when there is none or it does not load
    (then every row is evaluated again, and the files are rewritten whole)."""
    from fcvp_rl.report import FILES, load_figure

    if not (out / FILES["metrics"]).is_file():
        return {}
    try:
        earlier = load_figure(out)
    except (OSError, ValueError, KeyError) as err:
        log.warning("resume: the figure in %s does not load (%s): evaluating every row",
                    out, err)  # fmt: skip
        return {}
    rows = earlier["meta"].get("rows") or {}
    walls = earlier["meta"].get("eval_wall_s") or {}
    return {name: (rows[name], result, walls.get(name))
            for name, result in earlier["results"].items() if name in rows}  # fmt: skip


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
    return part_outputs(stages), commands


def _used(methods: list[Any]) -> tuple[Any, Any, Any]:
    """The sim-B trajectories, frames and training-time cost of a row's methods (one per
    training seed): their mean per seed."""
    return (_per_seed_mean([m.used_sim_b_trajectories() for m in methods]),
            _per_seed_mean([m.used_sim_b_frames() for m in methods]),
            _per_seed_mean([m.used_sim_b_cost() for m in methods]))  # fmt: skip


def run(cfg: DictConfig) -> dict[str, Path]:
    """The ``fcvp-rl figure`` app (``configs/figure.yaml``); returns the written files."""
    from hydra.core.hydra_config import HydraConfig

    from fcvp_rl.evaluate import config_seeds, evaluate_seeds
    from fcvp_rl.paper import PAPER_SIM2SIM
    from fcvp_rl.report import MethodResult, write_figure
    from fcvp_rl.rollout import schedule_env_options
    from fcvp_rl.stats import TRAIN_SEED

    started, commit = time.perf_counter(), git_commit()
    out = Path(HydraConfig.get().runtime.output_dir)
    size, episodes = figure_schedule(cfg)
    parts = {k: [_resolve(p) for p in v] if OmegaConf.is_list(v) else _resolve(v)
             for k, v in cfg.checkpoints.items()}  # fmt: skip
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
        from fcvp_rl.study import check_study

        check_study(study, list(figure_rows(cfg)))
    commands: list[str] = []
    if cfg.train:
        trained, commands = train_parts(cfg, out)
        parts.update(trained)
    if own:  # after train=true's stages: a study's collection takes the trained policy
        commands += train_parts(cfg, out, study_stages(cfg, out / "train", parts))[1]
    methods = build_methods(cfg, seed_parts(parts, 0))

    results, wall, rows = {}, {}, {}
    earlier = _earlier_rows(out) if cfg.resume else {}
    # each seed's methods sample with that seed; with training seeds, the k-th evaluation
    # seed acts with the k-th training seed's parts
    by_seed = {s: build_methods(cfg, seed_parts(parts, k), seed=s) for k, s in enumerate(seeds)}
    for name, method in tqdm(methods.items(), desc="figure", disable=not cfg.progress):
        schedule_of_row = row_episodes(cfg, episodes, name)
        env_of_row = row_env(cfg, env_cfg, name)
        seeded = [by_seed[s][name] for s in seeds]
        retrained = len({json.dumps(_part_files(m), default=str) for m in seeded}) > 1
        acting = seeded if retrained else method  # a row's key covers each seed's files
        key = row_key(acting, env_of_row, schedule_of_row, seeds, int(cfg.num_envs))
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
        "variants": _variants(cfg),
        "stages": commands,
        "eval_wall_s": wall,
        "rows": rows,
        "wall_s": round(time.perf_counter() - started, 1),
    }
    paths = write_figure(out, results, meta, PAPER_SIM2SIM if cfg.paper else None)
    if study is not None:
        from fcvp_rl.study import write_study

        paths.update(write_study(out, study))
    paths["config"] = out / "config.yaml"
    paths["config"].write_text(OmegaConf.to_yaml(cfg, resolve=True))
    print(paths["table"].read_text())
    print(f"wrote {', '.join(p.name for p in paths.values())} to {out}")
    return paths


__all__ = [
    "build_methods",
    "figure_rows",
    "finished",
    "method_config",
    "row_key",
    "run",
    "study_stages",
    "train_parts",
]
