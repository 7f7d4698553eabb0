"""A results folder's data as templates read it (:class:`FolderData`): its ``*.json`` files by
stem, its sub-folders', a figure's comparison rows and a training run's scalar logs."""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

PROTOCOLS = ("paper", "robot", "fcvp")
"""The groups of a row's summary: the two protocols and FCVP's own metrics."""


class TemplateError(ValueError):
    """A template that does not render: an unknown name, a bad placeholder, a literal."""



@dataclass
class FolderData:
    """What a folder's placeholders read.

    Args:
        files: stem -> the parsed ``*.json`` of the folder.
        folder: the folder (for its logs); ``None`` for data without files.
        root: where ``@<folder>`` placeholders are resolved from.
    """

    files: dict[str, Any]
    folder: Path | None = None
    root: Path = Path(".")
    _others: dict[str, FolderData] = field(default_factory=dict)

    @classmethod
    def load(cls, folder: str | Path, root: str | Path | None = None) -> FolderData:
        """The data of ``folder``: its ``*.json`` files and its sub-folders', by their
        path without ``.json`` (``metrics``, ``force_model/train``)."""
        folder = Path(folder)
        files = {}
        for path in sorted([*folder.glob("*.json"), *folder.glob("*/*.json")]):
            try:
                files[path.relative_to(folder).with_suffix("").as_posix()] = json.loads(
                    path.read_text()
                )
            except json.JSONDecodeError as err:
                raise TemplateError(f"{path}: not JSON ({err})") from err
        if (folder / "config.yaml").is_file():  # the run's config, as hydra saved it
            files.setdefault("config", yaml.safe_load((folder / "config.yaml").read_text()))
        return cls(files, folder, Path(root) if root is not None else repo_root(folder))

    @classmethod
    def from_metrics(cls, metrics: Mapping[str, Any]) -> FolderData:
        """Data of one ``metrics.json`` only (no folder)."""
        return cls({"metrics": dict(metrics)})

    def other(self, folder: str) -> FolderData:
        if folder not in self._others:
            path = self.root / folder
            if not path.is_dir():
                raise TemplateError(f"@{folder}: no such folder under {self.root}")
            self._others[folder] = FolderData.load(path, self.root)
        return self._others[folder]

    @property
    def rows(self) -> dict[str, Mapping]:
        return (self.files.get("metrics") or {}).get("methods") or {}

    def row(self, name: str) -> Mapping:
        if name not in self.rows:
            raise TemplateError(f"no row {name!r}; rows: {sorted(self.rows)}")
        return self.rows[name]

    def entry(self, row: str, metric: str, region: str | None = None) -> dict:
        """A row's ``{"value", "ci"}`` of ``<protocol>.<metric>`` (all regions, or one)."""
        protocol, _, name = metric.partition(".")
        if protocol not in PROTOCOLS or not name:
            raise TemplateError(f"{metric!r}: a metric is <protocol>.<name>, protocol one of "
                                f"{PROTOCOLS}")  # fmt: skip
        summary = self.row(row)["summary"]
        scope = summary["all"] if region is None else summary["regions"].get(region)
        if scope is None:
            raise TemplateError(
                f"{row}: no region {region!r}; regions: {sorted(summary['regions'])}"
            )
        group = scope.get(protocol) or {}
        if name not in group:
            raise TemplateError(f"{row}: no metric {metric!r}; {protocol} has {sorted(group)}")
        return group[name]

    def log(self, spec: str) -> dict[int, float]:
        """A scalar log of a training run, frames -> value: ``<stage>/<kind>/<name>``
        (a head's ``logs/<stage>/logs/scalars/<kind>/<name>.csv``), else any
        ``logs/<spec>.csv``."""
        if self.folder is None:
            raise TemplateError(f"log:{spec}: logs are a run folder's")
        parts = spec.split("/")
        path = self.folder / "logs" / f"{spec}.csv"
        if len(parts) == 3 and not path.is_file():
            path = head_log_path(self.folder, *parts)
        if not path.is_file():
            raise TemplateError(f"log:{spec}: no file {path}")
        return read_scalars(path)



def head_log_path(folder: Path, stage: str, kind: str, name: str) -> Path:
    """Where a published head run keeps a stage's scalar log (TorchRL's CSV logger)."""
    return folder / "logs" / stage / "logs" / "scalars" / kind / f"{name}.csv"



def read_scalars(path: Path) -> dict[int, float]:
    """A scalar log's ``frames,value`` rows: frames -> value."""
    with open(path, newline="") as f:
        return {int(float(frames)): float(value) for frames, value in csv.reader(f)}



def repo_root(folder: Path) -> Path:
    for parent in [folder.resolve(), *folder.resolve().parents]:
        if (parent / "pyproject.toml").is_file():
            return parent
    return Path(".")



KEY = re.compile(r"\[([^\]]*)\]|([^.\[\]]+)")
"""One key of a dotted path; ``[...]`` holds a key with dots (``summary.[a/policy.pt]``)."""



def dotted_value(value: Any, dotted: str, where: str) -> Any:
    for match in KEY.finditer(dotted or ""):
        key = match.group(1) if match.group(1) is not None else match.group(2)
        if isinstance(value, list) and key.lstrip("-").isdigit():
            value = value[int(key)]
        elif isinstance(value, Mapping) and key in value:
            value = value[key]
        else:
            keys = sorted(value) if isinstance(value, Mapping) else type(value).__name__
            raise TemplateError(f"{where}: no key {key!r} (there: {keys})")
    return value


__all__ = [
    "PROTOCOLS",
    "FolderData",
    "TemplateError",
    "dotted_value",
    "head_log_path",
    "read_scalars", "repo_root",
]
