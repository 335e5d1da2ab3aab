"""The packaging tells the truth: package.xml, setup.py, LICENSE and constraints.txt.

Imports are read from the source with `ast` (top level and inside functions), so
a lazy import of a library still has to be declared.
"""
import ast
import importlib.metadata
import re
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("pr2_perception", "pr2_sim", "pr2_tools", "ros2_subset")

# Top-level module -> the rosdep key that provides it. ROS packages are their own
# keys; the Python libraries' keys are the ones ros/rosdistro's rosdep/python.yaml
# defines (python3-skops-pip is the one with no definition: see package.xml).
MODULE_KEYS = {
    "rclpy": "rclpy",
    "rcl_interfaces": "rcl_interfaces",
    "ament_index_python": "ament_index_python",
    "std_msgs": "std_msgs",
    "std_srvs": "std_srvs",
    "sensor_msgs": "sensor_msgs",
    "geometry_msgs": "geometry_msgs",
    "visualization_msgs": "visualization_msgs",
    "diagnostic_msgs": "diagnostic_msgs",
    "tf2_msgs": "tf2_msgs",
    "builtin_interfaces": "builtin_interfaces",
    "pr2_perception_interfaces": "pr2_perception_interfaces",
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "numba": "python3-numba",
    "sklearn": "python3-sklearn",
    # A dependency of scikit-learn itself (pip's and Debian's python3-sklearn),
    # and imported only when present.
    "threadpoolctl": "python3-sklearn",
    "matplotlib": "python3-matplotlib",
    "PIL": "python3-pil",
    "yaml": "python3-yaml",
    "websockets": "python3-websockets",
    "tqdm": "python3-tqdm",
    "open3d": "python3-open3d-pip",
    "mujoco": "python3-mujoco-pip",
    "skops": "python3-skops-pip",
    "mcap": "python3-mcap-pip",
    "mcap_ros2": "python3-mcap-ros2-support-pip",
    "rosgraph_msgs": "rosgraph_msgs",
    "pytest": "python3-pytest",
    "psutil": "python3-psutil",
    "catkin_pkg": "python3-catkin-pkg-modules",
    "rosbags": "python3-rosbags-pip",
}
# Imported but deliberately not a dependency.
NOT_DEPENDENCIES = {
    "ros2cli": "ros2_subset hands over to it only when a full ROS install has it",
}


def third_party_imports(paths, local=()):
    """{top-level module: [files importing it]} for imports outside the standard
    library, this repository's packages and the `local` module names."""
    ours = set(PACKAGES) | set(local)
    found = {}
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.partition(".")[0]
                if top not in sys.stdlib_module_names and top not in ours:
                    found.setdefault(top, []).append(str(path.relative_to(ROOT)))
    return found


def source_files(*folders):
    return sorted(p for folder in folders for p in (ROOT / folder).rglob("*.py")
                  if "__pycache__" not in p.parts)


def declared(*kinds):
    """The keys package.xml lists in elements of the given kinds."""
    root = ElementTree.parse(ROOT / "package.xml").getroot()
    return {element.text.strip() for kind in kinds for element in root.iter(kind)}


def keys_for(imports):
    unknown = {m: files for m, files in imports.items()
               if m not in MODULE_KEYS and m not in NOT_DEPENDENCIES}
    assert not unknown, (
        f"imports with no rosdep key in MODULE_KEYS: {unknown}; declare the key in "
        "package.xml and add the module to MODULE_KEYS")
    return {MODULE_KEYS[m] for m in imports if m in MODULE_KEYS}


def test_package_xml_is_a_valid_format_3_manifest():
    package = parse_package(ROOT / "package.xml")
    package.validate()
    assert package.package_format == 3
    assert package.get_build_type() == "ament_python"


def test_every_runtime_import_is_declared_and_every_declaration_imported():
    needed = keys_for(third_party_imports(source_files(*PACKAGES)))
    runtime = declared("depend", "exec_depend")
    assert sorted(needed - runtime) == [], "imported by the code but not in package.xml"
    assert sorted(runtime - needed) == [], "in package.xml but imported by no code"


def test_every_test_import_is_declared():
    tests = source_files("test")
    local = {path.stem for path in tests}  # conftest helpers, peers, fixtures
    needed = keys_for(third_party_imports(tests, local))
    missing = needed - declared("depend", "exec_depend", "test_depend")
    assert sorted(missing) == [], "imported by the tests but not in package.xml"


def setup_keywords():
    """The keyword arguments of setup.py's setup() call that are literals."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    constants = {target.id: node.value.value for node in tree.body
                 if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant)
                 for target in node.targets if isinstance(target, ast.Name)}
    call = next(node for node in ast.walk(tree) if isinstance(node, ast.Call)
                and getattr(node.func, "id", None) == "setup")
    keywords = {}
    for keyword in call.keywords:
        if isinstance(keyword.value, ast.Constant):
            keywords[keyword.arg] = keyword.value.value
        elif isinstance(keyword.value, ast.Name) and keyword.value.id in constants:
            keywords[keyword.arg] = constants[keyword.value.id]
    return keywords


def test_setup_py_and_package_xml_agree():
    package = parse_package(ROOT / "package.xml")
    setup = setup_keywords()
    assert setup["name"] == package.name
    assert setup["version"] == package.version
    assert setup["description"] == package.description
    assert setup["license"] == "MIT"
    assert [str(licence) for licence in package.licenses] == ["MIT"]
    maintainer = package.maintainers[0]
    assert (setup["maintainer"], setup["maintainer_email"]) == (maintainer.name,
                                                                maintainer.email)


def test_licence_file_matches_the_declared_licence():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n")
    assert "Copyright (c) 2026 the pr2_perception developers\n" in text
    assert "Permission is hereby granted, free of charge" in text
    for manifest in sorted((ROOT / "interfaces").glob("*/package.xml")):
        assert [str(licence) for licence in parse_package(manifest).licenses] == ["MIT"], \
            manifest


def canonical(name):
    return re.sub(r"[-_.]+", "-", name).lower()


def test_constraints_pin_only_what_pip_installed_here():
    """Each pin names a distribution pip installed into this environment, at that
    version: not the egg-info metadata a ROS wheel carries inside it (the wheel
    ros-rclpy 7.1.6 holds an `rclpy 7.1.5` egg-info, which no index serves), and
    nothing that requirements.txt no longer pulls in."""
    installed = {}
    for dist in importlib.metadata.distributions():
        if (dist.read_text("INSTALLER") or "").strip() == "pip":
            installed[canonical(dist.metadata["Name"])] = dist.version
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.partition("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            pins[canonical(name)] = version
    assert sorted(set(pins) - set(installed)) == []
    assert {n: v for n, v in pins.items() if installed[n] != v} == {}
