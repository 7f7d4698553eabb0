"""The figure's rows: every method of ``cfg.methods`` and every variant, built from its
method yaml with its trained parts filled in (:func:`build_methods`), its env and its
schedule; a row's parts may hold one file per training seed (:func:`training_seeds`)."""

from __future__ import annotations

import dataclasses
import importlib.resources
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from fcvp_rl.baselines import PART_OPTIONS, get_method, load_plugins, make_method
from fcvp_rl.engine.splits import cycle_scales, schedule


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



def variants(cfg: DictConfig) -> dict[str, Any]:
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
    for row, spec in variants(cfg).items():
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
                extra[option] = resolve_path(extra[option])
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
    its split (:func:`fcvp_rl.engine.splits.schedule`)."""

    size = str(cfg.size or cfg.scale.name)
    return size, schedule(cfg.split, size)



def row_episodes(cfg: DictConfig, episodes: list, row: str) -> list:
    """The schedule of ``row``: the figure's, with the variant's ``elastic_scales`` (if it
    has any) in turn (:func:`~fcvp_rl.engine.splits.cycle_scales`)."""

    scales = figure_rows(cfg)[row][1].get("elastic_scales")
    return episodes if scales is None else cycle_scales(episodes, scales)



REPO = Path(__file__).resolve().parents[2]
"""The source checkout: a relative checkpoint path is looked up here too (``results/``)."""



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



def part_files(method: Any) -> list[Any]:
    """The trained files a built method acts with (its part options and checkpoint)."""

    options = (*PART_OPTIONS.values(), "checkpoint_path")
    return [getattr(method, o) for o in options if hasattr(method, o)]



def per_seed_mean(values: list[Any]) -> Any:
    """The mean per training seed of counts (or of cost dicts); ``None`` if one is unknown."""
    if any(v is None for v in values):
        return None
    if isinstance(values[0], dict):
        return {k: per_seed_mean([v.get(k) for v in values]) for k in values[0]}
    mean = sum(values) / len(values)
    return round(mean) if all(isinstance(v, int) for v in values) else mean



def resolve_path(path: str | None) -> str | None:
    """A relative path from the working folder, else from the repository (``results/``)."""
    if path is None or Path(path).is_absolute() or Path(path).exists():
        return None if path is None else str(path)
    return str(REPO / path) if (REPO / path).exists() else str(path)


__all__ = [
    "FILE_OPTIONS",
    "REPO",
    "ROW_KEYS",
    "build_methods",
    "figure_rows",
    "figure_schedule",
    "method_config",
    "part_files",
    "per_seed_mean",
    "resolve_path",
    "row_env",
    "row_episodes",
    "seed_parts",
    "training_seeds",
    "variants",
]
