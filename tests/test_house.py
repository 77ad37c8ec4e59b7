"""The house, read from the source: the import graph keeps its layers and has no circle, heavy
dependencies have one importer each, no module is too long, and every function-level import of
the project's own packages says why it is deferred.

The layers, from the bottom up (a module may import from its own layer or below; ``viz`` and
``experiments`` are siblings that never import each other):

    estimators -> scenarios -> slam_env._about, errors, se2, files, progress, processes,
    resources
    -> field, physics, sensors, sensing_errors, landmark_camera, odometry_errors, pilot, render,
    rays, env, episode -> evaluation -> active, dataset -> calibration -> viz | experiments
    -> bench, cli

(``active``, the active SLAM task, sits above ``evaluation`` because its reward and its
comparison use the ground-truth errors, and below ``experiments``.)
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("estimators", "scenarios", "slam_env")
MAX_LINES = 600

# (layer, module prefixes); a module belongs to the layer of its longest matching prefix
LAYERS: tuple[tuple[int, tuple[str, ...]], ...] = (
    (0, ("estimators",)),
    (1, ("scenarios",)),
    (2, ("slam_env._about", "slam_env.errors", "slam_env.se2", "slam_env.files")),
    (2, ("slam_env.progress", "slam_env.processes", "slam_env.resources")),
    (3, ("slam_env.field", "slam_env.physics", "slam_env.sensors", "slam_env.pilot")),
    (3, ("slam_env.sensing_errors", "slam_env.landmark_camera", "slam_env.odometry_errors")),
    (3, ("slam_env.render", "slam_env.rays", "slam_env.env", "slam_env.episode")),
    (4, ("slam_env.evaluation",)),
    (5, ("slam_env.active", "slam_env.dataset")),
    (6, ("slam_env.calibration",)),
    (7, ("slam_env.viz", "slam_env.experiments")),
    (8, ("slam_env.bench", "slam_env.cli")),
    (9, ("slam_env",)),  # the package face: imported by users, by nothing inside
)
SIBLINGS = ("slam_env.viz", "slam_env.experiments")

# third-party packages the bottom layer may use (anything else there is a dependency leak);
# GTSAM only in the modules of the factor-graph estimators (the optional extra slam-env[gtsam])
ESTIMATOR_DEPENDENCIES = {"numpy", "scipy", "numba"}
GTSAM_MODULES = ("estimators.factor_graph", "estimators.isam2", "estimators.smoother")

# heavy dependencies and the only modules (prefixes) that may import them
SOLE_IMPORTERS = {
    "pymunk": ("slam_env.physics",),
    "rerun": ("slam_env.viz",),
    "matplotlib": ("slam_env.experiments.plots",),
    "stable_baselines3": ("slam_env.active.learned",),
    "minari": ("slam_env.active.minari_export",),
    "gtsam": GTSAM_MODULES,
}


@dataclass(frozen=True)
class Import:
    """One import statement's edge to a project module."""

    source: str
    target: str
    line: int
    top_level: bool
    commented: bool


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def source_files() -> dict[str, Path]:
    return {
        module_name(path): path
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
    }


MODULES = source_files()


def layer(module: str) -> int:
    best, depth = None, -1
    for number, prefixes in LAYERS:
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > depth:
                best, depth = number, len(prefix)
    if best is None:
        raise AssertionError(f"{module}: in no layer of tests/test_house.py; add it there")
    return best


def _resolve(name: str) -> str | None:
    """The project module an imported name is, or None for a name of another distribution."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _statements(tree: ast.Module) -> list[tuple[ast.AST, bool, bool]]:
    """Every import with whether it runs at import time (module level, including inside
    module-level ``if``/``try`` blocks) and whether it is type-checking only."""
    top = {id(node) for node in tree.body}
    typing_only: set[int] = set()
    for node in tree.body:
        if isinstance(node, ast.If | ast.Try):
            top.update(id(child) for child in ast.walk(node))
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            typing_only.update(id(child) for child in ast.walk(node))
    return [
        (node, id(node) in top, id(node) in typing_only)
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom)
    ]


def _has_comment(lines: list[str], node: ast.AST) -> bool:
    """A ``#`` comment on the import's line(s) or on the line right above it."""
    first, last = node.lineno - 1, (node.end_lineno or node.lineno) - 1
    window = lines[max(0, first - 1) : last + 1]
    return any("#" in line for line in window)


def parse(module: str) -> tuple[list[Import], list[str], list[tuple[str, int]]]:
    """The module's project imports, its third-party top-level names, and its
    ``import slam_env`` / ``from slam_env import <name of the face>`` lines."""
    path = MODULES[module]
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    tree = ast.parse(text)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    edges, external, face = [], [], []
    for node, top_level, typing_only in _statements(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
            face += [(alias.name, node.lineno) for alias in node.names if alias.name == "slam_env"]
        else:
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                full = f"{base}.{alias.name}"
                names.append(full if full in MODULES else base)
                if base == "slam_env" and full not in MODULES:
                    face.append((f"from slam_env import {alias.name}", node.lineno))
        for name in names:
            target = _resolve(name)
            if target is None:
                if not typing_only:  # a type-only import loads nothing at run time
                    external.append(name.split(".")[0])
            elif target != module:
                edges.append(
                    Import(module, target, node.lineno, top_level, _has_comment(lines, node))
                )
    return edges, external, face


PARSED = {module: parse(module) for module in MODULES}
EDGES = [edge for edges, _external, _face in PARSED.values() for edge in edges]


def _within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def test_every_import_goes_down_the_layers():
    wrong = []
    for edge in EDGES:
        if _within(edge.target, edge.source) or _within(edge.source, edge.target):
            continue  # a package and its own modules
        source, target = layer(edge.source), layer(edge.target)
        sibling_pair = [p for p in SIBLINGS if _within(edge.source, p) or _within(edge.target, p)]
        if target > source or (len(set(sibling_pair)) == 2):
            wrong.append(f"{edge.source}:{edge.line} imports {edge.target}")
    assert not wrong, "imports that climb the layers:\n" + "\n".join(wrong)


def test_the_import_graph_has_no_circle():
    graph: dict[str, set[str]] = {}
    for edge in EDGES:
        if not _within(edge.source, edge.target):  # a face re-exporting its own modules
            graph.setdefault(edge.source, set()).add(edge.target)
    circles = []
    state: dict[str, int] = {}  # 1 on the stack, 2 done

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for successor in sorted(graph.get(node, ())):
            if state.get(successor) == 1:
                circles.append(" -> ".join([*path[path.index(successor) :], successor]))
            elif successor not in state:
                visit(successor, [*path, successor])
        state[node] = 2

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not circles, "import circles:\n" + "\n".join(circles)


def test_nothing_inside_imports_the_package_face():
    found = [
        f"{module}:{line}: {what}"
        for module, (_edges, _external, face) in PARSED.items()
        if module != "slam_env"
        for what, line in face
    ]
    assert not found, "imports of slam_env/__init__.py from inside the package:\n" + "\n".join(
        found
    )


def test_estimators_depend_on_numpy_scipy_numba_only():
    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    leaks = sorted(
        f"{module}: {name}"
        for module, (_edges, external, _face) in PARSED.items()
        if _within(module, "estimators")
        for name in external
        if name not in stdlib
        and name not in ESTIMATOR_DEPENDENCIES
        and not (name == "gtsam" and module in GTSAM_MODULES)
    )
    assert not leaks, leaks


@pytest.mark.parametrize("dependency", sorted(SOLE_IMPORTERS))
def test_a_heavy_dependency_has_one_importer(dependency):
    importers = sorted(
        module for module, (_edges, external, _face) in PARSED.items() if dependency in external
    )
    assert importers, f"nobody imports {dependency}: update SOLE_IMPORTERS"
    allowed = SOLE_IMPORTERS[dependency]
    strays = [m for m in importers if not any(_within(m, prefix) for prefix in allowed)]
    assert not strays, f"{dependency} imported outside {allowed}: {strays}"


def test_deferred_imports_of_the_project_say_why():
    silent = [
        f"{edge.source}:{edge.line} imports {edge.target}"
        for edge in EDGES
        if not edge.top_level and not edge.commented
    ]
    assert not silent, "function-level imports without a comment saying why:\n" + "\n".join(silent)


def test_no_source_file_is_too_long():
    long = [
        f"{path.relative_to(ROOT)} ({count} lines)"
        for path in MODULES.values()
        if "kernels" not in path.name
        and (count := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES
    ]
    assert not long, f"files over {MAX_LINES} lines: {long}"


def test_every_module_is_in_a_layer():
    for module in MODULES:
        layer(module)
