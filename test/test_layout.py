"""The repository's layering, checked from the source: imports point down only.

Every import statement of every module (top level and inside functions) is read
with `ast`, so a lazy import cannot hide a cycle. The rules are the ones the
README's "Repository layout" draws.
"""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# Each ament package is a folder of the repository holding a Python package of its name.
PACKAGES = ("pr2_perception", "pr2_pick_place", "pr2_sim", "pr2_tools", "ros2_subset")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)[1:]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(path: Path) -> set[str]:
    """Our modules that `path` imports (resolving relative imports, and `from a import b`
    to `a.b` when b is a module of ours)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return {name for name in found if name.split(".")[0] in PACKAGES and name in MODULES}


MODULES = {module_name(p): p for package in PACKAGES for p in (ROOT / package / package).rglob("*.py")}
GRAPH = {name: imported_modules(path) - {name} for name, path in MODULES.items()}


def imports_of(prefix: str):
    """(module, imported) pairs for every module under `prefix`."""
    for name, targets in GRAPH.items():
        if name == prefix or name.startswith(prefix + "."):
            for target in targets:
                yield name, target


def under(name: str, *prefixes: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_the_module_graph_has_no_cycle():
    # Depth-first search with colours; a grey node met again closes a cycle.
    colour, cycles = {}, []

    def visit(name, stack):
        colour[name] = "grey"
        for target in sorted(GRAPH[name]):
            if colour.get(target) == "grey":
                cycles.append(stack[stack.index(target):] + [target])
            elif target not in colour:
                visit(target, stack + [target])
        colour[name] = "black"

    for name in sorted(GRAPH):
        if name not in colour:
            visit(name, [name])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


@pytest.mark.parametrize("lower, forbidden", [
    ("pr2_perception", ("pr2_pick_place", "pr2_sim", "pr2_tools", "ros2_subset")),
    ("pr2_pick_place", ("pr2_perception.nodes", "pr2_sim", "pr2_tools", "ros2_subset")),
    ("pr2_sim", ("pr2_perception.nodes", "pr2_pick_place.nodes", "pr2_tools", "ros2_subset")),
    ("pr2_perception.ros", ("pr2_perception.nodes",)),
    ("ros2_subset", ("pr2_perception", "pr2_pick_place", "pr2_sim", "pr2_tools")),
])
def test_imports_point_down_only(lower, forbidden):
    wrong = sorted(f"{a} imports {b}" for a, b in imports_of(lower) if under(b, *forbidden))
    assert not wrong, "\n".join(wrong)


def test_the_cores_are_ros_free():
    """The perception and pick-and-place cores run without ROS: only pr2_perception.ros and
    the packages' nodes touch rclpy."""
    wrong = []
    for name, path in MODULES.items():
        if (under(name, "pr2_perception", "pr2_pick_place")
                and not under(name, "pr2_perception.ros", "pr2_perception.nodes", "pr2_pick_place.nodes")):
            text = path.read_text()
            for banned in ("rclpy", "sensor_msgs", "pr2_perception_interfaces", "pr2_perception.ros"):
                if f"import {banned}" in text or f"from {banned}" in text:
                    wrong.append(f"{name} uses {banned}")
    assert not wrong, "\n".join(wrong)


def test_the_graph_is_read_from_real_imports():
    """Guard against a parser that finds nothing (and so passes the tests above trivially)."""
    assert "pr2_perception.cloud" in GRAPH["pr2_perception.filters"]
    assert "pr2_perception.ros.params" in GRAPH["pr2_perception.nodes.filter_node"]
    assert any(under(t, "pr2_sim") for t in GRAPH["pr2_tools.capture_features"])
    assert "pr2_pick_place.pick_plan" in GRAPH["pr2_pick_place.nodes.mover_node"]


def test_no_test_module_imports_another():
    """Shared test code lives in helper modules (conftest, rosutil, cliutil, ...), so running one
    test file never runs, or depends on, another's module-level set-up."""
    wrong = []
    for path in sorted((ROOT / "test").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            names = ([alias.name for alias in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            wrong += [f"{path.name} imports {name}" for name in names if name.startswith("test_")]
    assert not wrong, "\n".join(wrong)
