"""Packaging and CLI: the namespace mapping, the packaged configs, ``fcvp-rl``."""

from __future__ import annotations

import importlib
import importlib.resources
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import fcvp_rl
from fcvp_rl import cli

REPO_ROOT = Path(__file__).resolve().parents[1]

# Source folder -> the package it is installed as (pyproject.toml, package-dir).
SOURCE_ROOTS = {
    "fcvp_rl": "fcvp_rl",
    "envs": "fcvp_rl.envs",
    "algos": "fcvp_rl.algos",
    "baselines": "fcvp_rl.baselines",
    "configs": "fcvp_rl.configs",
}
GENERIC_NAMES = ("envs", "algos", "baselines", "configs")


def _python(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run this interpreter in ``cwd``, without PYTHONPATH, so only installed code is seen."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run(
        [sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=120
    )


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return _python("-m", "fcvp_rl", *args, cwd=cwd)


def test_version() -> None:
    assert fcvp_rl.__version__ == "0.1.0"


@pytest.mark.parametrize("name", sorted(set(SOURCE_ROOTS.values())))
def test_subpackages_import_under_fcvp_rl(name: str) -> None:
    module = importlib.import_module(name)
    assert module.__name__ == name
    assert module.__doc__, f"{name} has no docstring"


def test_cloth_subpackage_imports() -> None:
    if not (REPO_ROOT / "envs" / "cloth" / "__init__.py").exists():
        pytest.skip("envs/cloth/__init__.py does not exist yet")
    assert importlib.import_module("fcvp_rl.envs.cloth").__name__ == "fcvp_rl.envs.cloth"


def test_no_generic_top_level_packages(tmp_path: Path) -> None:
    """Outside the repo root, only ``fcvp_rl`` is importable; ``envs`` etc. are not."""
    code = (
        "import importlib.util, json, fcvp_rl.envs, fcvp_rl.algos, fcvp_rl.baselines\n"
        f"names = {GENERIC_NAMES!r}\n"
        "print(json.dumps({n: importlib.util.find_spec(n) is not None for n in names}))"
    )
    proc = _python("-c", code, cwd=tmp_path)
    assert proc.returncode == 0, f"is fcvp-rl installed (pip install -e .)?\n{proc.stderr}"
    found = json.loads(proc.stdout)
    assert not any(found.values()), f"generic top-level modules importable: {found}"


def test_every_subpackage_is_listed_in_pyproject() -> None:
    """The package list in pyproject.toml is explicit; a new subpackage must be added there."""
    tomllib = pytest.importorskip("tomllib", reason="tomllib needs Python >= 3.11")
    pyproject = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())
    listed = set(pyproject["tool"]["setuptools"]["packages"])
    on_disk = {
        ".".join((package, *init.parent.relative_to(REPO_ROOT / folder).parts))
        for folder, package in SOURCE_ROOTS.items()
        for init in (REPO_ROOT / folder).rglob("__init__.py")
    }
    assert on_disk <= listed, f"add to [tool.setuptools] packages: {sorted(on_disk - listed)}"
    assert listed <= on_disk, f"listed but missing on disk: {sorted(listed - on_disk)}"


def test_render_config_is_package_data() -> None:
    if not (REPO_ROOT / "configs" / "render.yaml").exists():
        pytest.skip("configs/render.yaml does not exist yet")
    resource = importlib.resources.files("fcvp_rl.configs") / "render.yaml"
    assert resource.is_file()
    assert resource.read_text().strip()


def test_every_yaml_is_package_data() -> None:
    """Each yaml under configs/ (any depth) is readable as a resource of fcvp_rl.configs."""
    root = importlib.resources.files("fcvp_rl.configs")
    for path in (REPO_ROOT / "configs").rglob("*.yaml"):
        resource = root.joinpath(*path.relative_to(REPO_ROOT / "configs").parts)
        assert resource.is_file(), f"{path} is not packaged"


def test_cli_help_lists_subcommands(tmp_path: Path) -> None:
    proc = _cli("--help", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "render" in proc.stdout
    for name, sub in cli.SUBCOMMANDS.items():
        assert name in proc.stdout and sub.help in proc.stdout


def test_cli_without_subcommand_lists_them(tmp_path: Path) -> None:
    proc = _cli(cwd=tmp_path)
    assert proc.returncode == 2
    assert "missing subcommand" in proc.stderr
    assert all(name in proc.stderr for name in cli.SUBCOMMANDS)


def test_cli_unknown_subcommand(tmp_path: Path) -> None:
    proc = _cli("no-such-command", "a=1", cwd=tmp_path)
    assert proc.returncode == 2
    assert "unknown subcommand 'no-such-command'" in proc.stderr
    assert f"valid subcommands: {', '.join(cli.SUBCOMMANDS)}" in proc.stderr
    assert not list(tmp_path.iterdir()), "an unknown subcommand must not start a hydra run"


def test_cli_version(tmp_path: Path) -> None:
    proc = _cli("--version", cwd=tmp_path)
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"fcvp-rl {fcvp_rl.__version__}"


def test_subcommand_targets_are_well_formed() -> None:
    for name, sub in cli.SUBCOMMANDS.items():
        module, sep, attr = sub.target.partition(":")
        assert sep and module.startswith("fcvp_rl.") and attr.isidentifier(), name


@pytest.mark.parametrize("name", sorted(cli.SUBCOMMANDS))
def test_subcommand_help_is_hydra_help(name: str, tmp_path: Path) -> None:
    sub = cli.SUBCOMMANDS[name]
    if not (REPO_ROOT / "configs" / f"{sub.config_name}.yaml").exists():
        pytest.skip(f"configs/{sub.config_name}.yaml does not exist yet")
    proc = _cli(name, "--help", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"{name} is powered by Hydra" in proc.stdout
    assert not list(tmp_path.iterdir()), "--help must not start a run"


def test_cli_imports_run_modules_lazily(tmp_path: Path) -> None:
    """Listing the subcommands imports none of their run modules (nor hydra)."""
    targets = sorted({sub.target.partition(":")[0] for sub in cli.SUBCOMMANDS.values()})
    code = (
        "import json, sys, fcvp_rl.cli as c\n"
        "c.main(['--help'])\n"
        f"print(json.dumps([m for m in {[*targets, 'hydra']!r} if m in sys.modules]))"
    )
    proc = _python("-c", code, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.splitlines()[-1]) == []


PROBE = """
import sys
from pathlib import Path

from hydra.core.hydra_config import HydraConfig

from fcvp_rl import cli


def probe(cfg):
    hc = HydraConfig.get()
    out = Path(hc.runtime.output_dir)
    (out / "probe.txt").write_text(f"{hc.job.name} {cfg.x} {sys.argv[0]}")


cli.SUBCOMMANDS["probe"] = cli.Subcommand("probe", "__main__:probe", "a test subcommand")
argv = sys.argv[1:]
status = cli.main(argv)
assert sys.argv[1:] == argv, "sys.argv was not restored"
sys.exit(status)
"""


@pytest.mark.parametrize(
    ("extra", "job_name"), [((), "probe"), (("hydra.job.name=custom",), "custom")]
)
def test_subcommand_runs_hydra_app(tmp_path: Path, extra: tuple[str, ...], job_name: str) -> None:
    """A subcommand composes its config with the overrides and runs in hydra's output dir."""
    config_dir = tmp_path / "conf"
    config_dir.mkdir()
    (config_dir / "probe.yaml").write_text("x: 1\n")
    args = ["probe", "--config-dir", str(config_dir), "x=3", "hydra.run.dir=run", *extra]
    proc = _python("-c", PROBE, *args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "run" / "probe.txt").read_text() == f"{job_name} 3 fcvp-rl probe"
    assert (tmp_path / "run" / ".hydra" / "config.yaml").is_file()
    assert (tmp_path / "run" / f"{job_name}.log").is_file()


def test_the_reporting_modules_import_no_simulator_and_no_torch() -> None:
    """Tables, cards' prose, statistics, studies and curves turn JSON and CSV into markdown
    and plots: importing them loads neither torch, torchrl nor SAPIEN (nor the env)."""
    code = (
        "import sys\n"
        "import fcvp_rl.core.layout, fcvp_rl.core.metrics, fcvp_rl.core.paper, fcvp_rl.core.stats\n"
        "import fcvp_rl.reporting.cards, fcvp_rl.reporting.curves, fcvp_rl.reporting.diagnostics\n"
        "import fcvp_rl.reporting.figure_card, fcvp_rl.reporting.files\n"
        "import fcvp_rl.reporting.folder_data, fcvp_rl.reporting.plots\n"
        "import fcvp_rl.reporting.prose, fcvp_rl.reporting.report, fcvp_rl.reporting.study\n"
        "import fcvp_rl.reporting.tables\n"
        "heavy = ('torch', 'torchrl', 'tensordict', 'sapien', 'fcvp_rl.envs')\n"
        "print(sorted(m for m in heavy if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]"
