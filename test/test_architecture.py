"""The package layering, checked on the sources' own import statements (ast, nothing is run).

The layers, bottom up:

- ``cnc_common``, the graph contract, imports no other package of the project;
- ``cnc_sim_plant``, ``cnc_axis_control``, ``cnc_interpolator``, ``cnc_identification`` stand on
  the contract only (``cnc_view`` may also use the interpolator's contour geometry);
- ``cnc_tools`` (launcher, CLI, bags, evaluation) and the tests may use everything.

The simulator is a leaf: no package module but its own imports ``cnc_sim_plant``, so a
driver-backed deployment ships no simulation code into the controllers. No import cycle exists
anywhere, function-level imports included, and only node and ROS-interface modules import rclpy
(a pure core and a thin node in every package).
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

pytestmark = pytest.mark.ros_free

if TYPE_CHECKING:
    from collections.abc import Iterator

ROOT = Path(__file__).resolve().parents[1]
CONTRACT = "cnc_common"
MIDDLE = ("cnc_sim_plant", "cnc_axis_control", "cnc_interpolator", "cnc_identification")
ALLOWED: dict[str, set[str]] = {
    CONTRACT: set(),
    **{package: {CONTRACT} for package in MIDDLE},
    "cnc_view": {CONTRACT, "cnc_interpolator"},
}
PROJECT = {CONTRACT, *MIDDLE, "cnc_view", "cnc_tools"}
# Modules that are ROS glue by name: nodes and the one shared ROS interface.
ROS_MODULE_WORDS = ("node", "ros_interface")


def _package_roots() -> dict[str, Path]:
    roots = {p.name: p / p.name for p in sorted((ROOT / "src").iterdir()) if (p / p.name).is_dir()}
    roots["cnc_tools"] = ROOT / "tools" / "cnc_tools"
    return roots


def _module_name(path: Path, package_root: Path) -> str:
    parts = [package_root.name, *path.relative_to(package_root).with_suffix("").parts]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, module: str) -> Iterator[str]:
    """Every module ``path`` imports, at any depth of the file, relative imports resolved."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            yield base
            # `from pkg import mod` may name a submodule: record the candidate too.
            yield from (f"{base}.{alias.name}" for alias in node.names)


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for root in _package_roots().values():
        for path in sorted(root.rglob("*.py")):
            module = _module_name(path, root)
            graph[module] = set(_imports(path, module))
    known = set(graph)
    return {m: {i for i in imported if i in known and i != m} for m, imported in graph.items()}


def _raw_imports() -> dict[str, set[str]]:
    out = {}
    for root in _package_roots().values():
        for path in sorted(root.rglob("*.py")):
            module = _module_name(path, root)
            out[module] = {name.split(".")[0] for name in _imports(path, module)}
    return out


GRAPH = _graph()
RAW = _raw_imports()


def test_the_layout_is_what_this_test_expects() -> None:
    packages = {module.split(".")[0] for module in GRAPH}
    assert {CONTRACT, *MIDDLE, "cnc_tools"} <= packages
    assert packages <= PROJECT, f"a package this test does not know: {packages - PROJECT}"
    assert len(GRAPH) > 50  # the scan found the sources


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_only_the_layers_below(package: str) -> None:
    wrong = {
        f"{module} imports {top}"
        for module, tops in RAW.items()
        if module.split(".")[0] == package
        for top in tops
        if top in PROJECT and top != package and top not in ALLOWED[package]
    }
    assert not wrong, sorted(wrong)


def test_only_the_plant_the_tools_and_tests_import_the_simulator() -> None:
    for test_dir in [ROOT / "test", *ROOT.glob("src/*/test")]:
        assert test_dir.is_dir()
    importers = {m for m, tops in RAW.items() if "cnc_sim_plant" in tops}
    outside = {m for m in importers if m.split(".")[0] not in {"cnc_sim_plant", "cnc_tools"}}
    assert not outside, sorted(outside)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Kosaraju's two passes)."""
    order: list[str] = []
    seen: set[str] = set()
    for start in sorted(graph):
        _finish_order(graph, start, seen, order)
    reverse: dict[str, set[str]] = {m: set() for m in graph}
    for module, deps in graph.items():
        for dep in deps:
            reverse[dep].add(module)
    assigned: set[str] = set()
    found = []
    for start in reversed(order):
        component: list[str] = []
        _finish_order(reverse, start, assigned, component)
        if len(component) > 1:
            found.append(sorted(component))
    return sorted(found)


def _finish_order(graph: dict[str, set[str]], start: str, seen: set[str],
                  order: list[str]) -> None:
    """Append the modules reachable from ``start`` (not yet ``seen``) in finishing order."""
    if start in seen:
        return
    seen.add(start)
    stack = [(start, iter(sorted(graph[start])))]
    while stack:
        node, children = stack[-1]
        child = next((c for c in children if c not in seen), None)
        if child is None:
            stack.pop()
            order.append(node)
        else:
            seen.add(child)
            stack.append((child, iter(sorted(graph[child]))))


def test_cycle_finder_finds_a_known_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_anywhere() -> None:
    # Package __init__ modules are skipped as edges' targets only when they are the importer's
    # own parent package (importing a submodule runs its parent's __init__, not a cycle).
    graph = {m: {i for i in deps if not m.startswith(f"{i}.")} for m, deps in GRAPH.items()}
    assert _cycles(graph) == []


def test_only_nodes_and_the_ros_interface_import_rclpy() -> None:
    offenders = {
        module for module, tops in RAW.items()
        if "rclpy" in tops and module.split(".")[0] != "cnc_tools"
        and not any(word in module.rpartition(".")[2] for word in ROS_MODULE_WORDS)
    }
    assert not offenders, sorted(offenders)
