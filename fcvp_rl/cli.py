"""The ``fcvp-rl`` command line: ``fcvp-rl <subcommand> [hydra overrides...]``.

Each subcommand is a hydra app over the package configs (``pkg://fcvp_rl.configs``).
It composes its config, then calls a ``run(cfg)`` function with the composed
``DictConfig``; runs write to hydra's output directory
(``HydraConfig.get().runtime.output_dir``). The module that holds the function is
imported only when its subcommand runs, so ``fcvp-rl --help`` stays fast.

Examples::

    fcvp-rl --help              # list the subcommands
    fcvp-rl render --help       # hydra's help for one subcommand: its config, groups
    fcvp-rl render              # run on the built-in defaults
    fcvp-rl render key=value    # ... with hydra overrides
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from fcvp_rl import __version__

CONFIG_PATH = "pkg://fcvp_rl.configs"
"""Where every subcommand's hydra config is searched."""

PROG = "fcvp-rl"


@dataclass(frozen=True)
class Subcommand:
    """One ``fcvp-rl`` subcommand.

    Attributes:
        config_name: Hydra config name, a yaml file in ``configs/`` without ``.yaml``.
        target: ``"module:function"``; the function is called with the composed
            ``DictConfig``.
        help: One-line description, shown by ``fcvp-rl --help``.
    """

    config_name: str
    target: str
    help: str


SUBCOMMANDS: dict[str, Subcommand] = {
    "train": Subcommand(
        config_name="train",
        target="fcvp_rl.apps.train:run",
        help="Train a method (a policy, a force model) from a config.",
    ),
    "train-force-model": Subcommand(
        config_name="force_model",
        target="fcvp_rl.apps.train:run_force_model",
        help="Train the force dynamics model (a part of fcvp and force_only) on sim-B data.",
    ),
    "eval": Subcommand(
        config_name="eval",
        target="fcvp_rl.apps.eval:run",
        help="Evaluate a policy on a fixed episode schedule: per-region table and CSV.",
    ),
    "collect": Subcommand(
        config_name="collect",
        target="fcvp_rl.apps.collect:run",
        help="Collect sim-B transitions (policy + uniform actions) for the force model.",
    ),
    "figure": Subcommand(
        config_name="figure",
        target="fcvp_rl.apps.figure:run",
        help="The sim2sim comparison: every method evaluated in sim B, table and plots.",
    ),
    "calibrate-tau": Subcommand(
        config_name="calibrate_tau",
        target="fcvp_rl.apps.calibrate:run",
        help="The force threshold tau from collected sim-B data (a force percentile).",
    ),
    "diagnose": Subcommand(
        config_name="diagnose",
        target="fcvp_rl.apps.diagnose:run",
        help="A force model against the simulator: rank correlation, feasibility, regret.",
    ),
    "curves": Subcommand(
        config_name="curves",
        target="fcvp_rl.apps.curves:run",
        help="A head's learning curves over its training seeds: validation with intervals.",
    ),
    "card": Subcommand(
        config_name="card",
        target="fcvp_rl.apps.card:run",
        help="Regenerate a results folder's card.md (and README blocks) from its data.",
    ),
    "methods": Subcommand(
        config_name="methods",
        target="fcvp_rl.apps.methods:run",
        help="List the registered methods and how each is trained.",
    ),
    "render": Subcommand(
        config_name="render",
        target="fcvp_rl.apps.render:run",
        help="Simulate a cloth scene and render it.",
    ),
}
"""Subcommand name -> what it runs. Add a subcommand by adding an entry here."""


def _usage() -> str:
    """Return the top-level help text: usage and the subcommands that exist."""
    width = max(len(name) for name in SUBCOMMANDS)
    lines = [
        f"usage: {PROG} <subcommand> [hydra overrides...]",
        f"       {PROG} <subcommand> --help",
        "",
        "subcommands:",
        *(f"  {name:<{width}}  {sub.help}" for name, sub in SUBCOMMANDS.items()),
        "",
        "options:",
        "  -h, --help  show this message and exit",
        "  --version   show the version and exit",
        "",
        f"Each subcommand is a hydra app over {CONFIG_PATH};",
        f"`{PROG} <subcommand> --help` shows its config and the override syntax.",
    ]
    return "\n".join(lines)


def _load_target(target: str) -> Callable[..., Any]:
    """Import ``"module:function"`` and return the function.

    Args:
        target: ``"package.module:function"``.

    Returns:
        The callable named by ``target``.
    """
    module_name, _, attr = target.partition(":")
    return getattr(importlib.import_module(module_name), attr)


def run_subcommand(name: str, overrides: Sequence[str]) -> None:
    """Run one subcommand as a hydra app.

    Hydra reads its command line from ``sys.argv``, so ``sys.argv`` is set to the
    program name followed by the overrides only, and restored afterwards. The job
    name (``hydra.job.name``: the log file's name, the app name in ``--help``) is the
    subcommand's name unless an override sets it.

    Args:
        name: A key of :data:`SUBCOMMANDS`.
        overrides: Hydra arguments and overrides, e.g. ``["seed=1", "--cfg", "job"]``.
    """
    import hydra  # here, not at the top: `fcvp-rl --help` answers without it
    from omegaconf import DictConfig

    sub = SUBCOMMANDS[name]

    def task(cfg: DictConfig) -> None:
        _load_target(sub.target)(cfg)

    # Hydra names the job after the last component of the task function's module.
    # (An override prepended to argv would break hydra's argparse as soon as the
    # user's arguments start with a flag such as --config-dir.)
    task.__module__ = f"{__name__}.{name}"
    task.__name__ = task.__qualname__ = name
    main_decorator = hydra.main(
        config_path=CONFIG_PATH, config_name=sub.config_name, version_base="1.3"
    )
    app = main_decorator(task)
    saved_argv = sys.argv
    sys.argv = [f"{PROG} {name}", *overrides]
    try:
        app()
    finally:
        sys.argv = saved_argv


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fcvp-rl`` and ``python -m fcvp_rl``.

    Args:
        argv: Arguments after the program name; ``sys.argv[1:]`` when ``None``.

    Returns:
        The exit status: 0 on success, 2 for a missing or unknown subcommand.
        Hydra exits by itself (``SystemExit``) after ``--help`` and on errors.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        print(_usage(), file=sys.stderr)
        print(f"\n{PROG}: error: missing subcommand", file=sys.stderr)
        return 2
    name, rest = args[0], args[1:]
    if name in ("-h", "--help"):
        print(_usage())
        return 0
    if name == "--version":
        print(f"{PROG} {__version__}")
        return 0
    if name not in SUBCOMMANDS:
        valid = ", ".join(SUBCOMMANDS)
        print(
            f"{PROG}: error: unknown subcommand {name!r} (valid subcommands: {valid})\n"
            f"Run `{PROG} --help` for descriptions.",
            file=sys.stderr,
        )
        return 2
    run_subcommand(name, rest)
    return 0
