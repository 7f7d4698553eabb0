"""The package's layers: every import, at the top of a module or inside a function, goes
down the layer order of ``docs/architecture.md``, and the modules import no cycle.

The order, lowest first: ``core``, ``reporting`` (JSON in, markdown and PNG out: it reads
only ``core``), ``envs``, ``data`` and ``models``, ``algos`` and ``transforms``,
``baselines``, ``engine``, ``training``, ``pipeline``, ``apps``, then the command line. A
module may import its own layer and the layers below it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

SOURCES = {"fcvp_rl": REPO / "fcvp_rl", "fcvp_rl.envs": REPO / "envs",
           "fcvp_rl.algos": REPO / "algos", "fcvp_rl.baselines": REPO / "baselines"}  # fmt: skip
"""Package -> its source folder (``pyproject.toml``'s package-dir)."""

LAYERS = (
    ("core",),
    ("reporting",),
    ("envs",),
    ("data", "models"),
    ("algos", "transforms"),
    ("baselines",),
    ("engine",),
    ("training",),
    ("pipeline",),
    ("apps",),
    ("cli", "__main__"),
)
"""The layers, lowest first; each names sub-packages (or modules) of ``fcvp_rl``."""

RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}

LIGHT = ("fcvp_rl.core", "fcvp_rl.core.layout", "fcvp_rl.core.metrics", "fcvp_rl.core.paper",
         "fcvp_rl.core.stats")  # fmt: skip
"""What of ``core`` the reporting layer may read: the modules without torch."""


def modules() -> dict[str, Path]:
    """Every module of the package: dotted name -> file."""
    found = {}
    for package, folder in SOURCES.items():
        for path in folder.rglob("*.py"):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            name = ".".join((package, *parts))
            if package == "fcvp_rl" and parts and parts[0] in ("envs", "algos", "baselines"):
                continue  # not there: those live in their own folders
            found[name] = path
    return found


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules that module ``name`` imports, anywhere in its file."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{anchor}.{base}" if base else anchor
            targets = [base, *(f"{base}.{a.name}" for a in node.names)]
        else:
            continue
        for target in targets:
            while target and target not in known:  # `from pkg import module` or a name
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def layer(name: str) -> str:
    """The layer of module ``name``: its first part below ``fcvp_rl``."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    found = modules()
    return {name: imports(name, path, set(found)) for name, path in found.items()}


def test_the_walker_sees_every_layer_and_function_level_imports(graph, tmp_path) -> None:
    """The test can fail: it finds the modules of every layer, and an import inside a
    function, relative or not, counts as an edge."""
    assert {layer(m) for m in graph} >= set(RANK)
    path = tmp_path / "probe.py"
    path.write_text("def f():\n    from fcvp_rl.core import stats\n    from ..engine import x\n")
    known = {"fcvp_rl.core", "fcvp_rl.core.stats", "fcvp_rl.engine"}
    assert imports("fcvp_rl.apps.probe", path, known) == set(known)


def test_every_import_goes_down_the_layers(graph) -> None:
    against = []
    for source, targets in graph.items():
        if layer(source) == "__init__":  # the package's lazy names: strings, no import
            continue
        for target in targets:
            if layer(target) == "__init__":
                continue  # fcvp_rl itself: __version__
            up = RANK[layer(target)] > RANK[layer(source)]
            heavy = layer(source) == "reporting" and layer(target) == "core"
            if up or (heavy and target not in LIGHT):
                against.append(f"{source} -> {target}")
    assert not against, "imports against the layer order:\n" + "\n".join(sorted(against))


def test_no_import_cycle(graph) -> None:
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for target in sorted(graph.get(node, ())):
            if target.rpartition(".")[0] == node or node.rpartition(".")[0] == target:
                continue  # a package and its own modules (its __init__ re-exports them)
            if state.get(target) == 1:
                return [*path[path.index(target):], target]
            if target not in state and (cycle := visit(target)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            pytest.fail("import cycle: " + " -> ".join(cycle))
