"""The packaging tells the truth: each package's package.xml and setup.cfg, LICENSE and
constraints.txt.

Imports are read from the source with `ast` (top level and inside functions), so
a lazy import of a library still has to be declared.
"""
import ast
import configparser
import importlib.metadata
import re
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parent.parent
# Our ament_python packages: each a folder of the repository with its Python package inside.
PACKAGES = ("pr2_perception", "pr2_pick_place", "pr2_sim", "pr2_tools", "ros2_subset")
INTERFACES = ("pr2_perception_interfaces", "tf2_msgs", "vision_msgs")
# Packages a package starts the executables of, or reads the data of, without importing them.
RUN_NOT_IMPORTED = {"pr2_tools": {"pr2_pick_place"}}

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
    "vision_msgs": "vision_msgs",
    "builtin_interfaces": "builtin_interfaces",
    "pr2_perception_interfaces": "pr2_perception_interfaces",
    **{package: package for package in PACKAGES},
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
    "foxglove": "python3-foxglove-sdk-pip",
    "google": "python3-protobuf",   # google.protobuf
}
# Imported but deliberately not a dependency.
NOT_DEPENDENCIES = {
    "ros2cli": "ros2_subset hands over to it only when a full ROS install has it",
}


def third_party_imports(paths, local=()):
    """{top-level module: [files importing it]} for imports outside the standard
    library, this repository's packages and the `local` module names."""
    ours = set(local)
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


def manifest(package):
    folder = ROOT / "interfaces" / package if package in INTERFACES else ROOT / package
    return folder / "package.xml"


def declared(package, *kinds):
    """The keys ``package``'s package.xml lists in elements of the given kinds."""
    root = ElementTree.parse(manifest(package)).getroot()
    return {element.text.strip() for kind in kinds for element in root.iter(kind)}


def closure(package):
    """Every key ``package`` pulls in at run time, through our own packages' manifests."""
    found, todo = set(), [package]
    while todo:
        for key in declared(todo.pop(), "depend", "exec_depend") - found:
            found.add(key)
            if key in PACKAGES or key in INTERFACES:
                todo.append(key)
    return found


def keys_for(imports):
    unknown = {m: files for m, files in imports.items()
               if m not in MODULE_KEYS and m not in NOT_DEPENDENCIES}
    assert not unknown, (
        f"imports with no rosdep key in MODULE_KEYS: {unknown}; declare the key in "
        "package.xml and add the module to MODULE_KEYS")
    return {MODULE_KEYS[m] for m in imports if m in MODULE_KEYS}


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_is_a_valid_format_3_manifest(package):
    parsed = parse_package(manifest(package))
    parsed.validate()
    assert parsed.name == package
    assert parsed.package_format == 3
    assert parsed.get_build_type() == "ament_python"


@pytest.mark.parametrize("package", PACKAGES)
def test_every_runtime_import_is_declared_and_every_declaration_imported(package):
    needed = keys_for(third_party_imports(source_files(f"{package}/{package}"))) - {package}
    needed |= RUN_NOT_IMPORTED.get(package, set())
    runtime = declared(package, "depend", "exec_depend")
    assert sorted(needed - runtime) == [], "imported by the code but not in package.xml"
    assert sorted(runtime - needed) == [], "in package.xml but imported by no code"


def test_every_test_import_is_declared():
    """The tests at the repository's root exercise every package: what they import is a
    dependency of some package (their own libraries are pr2_tools' test_depend)."""
    tests = source_files("test")
    local = {path.stem for path in tests}  # conftest helpers, peers, fixtures
    needed = keys_for(third_party_imports(tests, local))
    everything = set().union(*(declared(p, "depend", "exec_depend", "test_depend") for p in PACKAGES))
    assert sorted(needed - everything - set(PACKAGES)) == [], "imported by the tests but declared nowhere"


@pytest.mark.parametrize("package, banned", [
    ("pr2_perception", {"python3-mujoco-pip", "python3-websockets", "python3-mcap-pip",
                        "python3-mcap-ros2-support-pip", "pr2_sim", "pr2_tools", "pr2_pick_place",
                        "python3-matplotlib", "python3-tqdm"}),
    ("pr2_pick_place", {"python3-mujoco-pip", "python3-websockets", "python3-mcap-pip", "pr2_sim",
                        "pr2_tools"}),
])
def test_a_robot_installs_no_simulator_browser_or_bag_library_with_perception(package, banned):
    assert sorted(closure(package) & banned) == []


def test_the_closure_follows_our_manifests():
    """Guard against a closure that finds nothing (and so passes the test above trivially):
    the tools pull in MuJoCo through pr2_sim, and open3d through pr2_perception."""
    assert {"pr2_sim", "python3-mujoco-pip", "python3-open3d-pip", "rclpy"} <= closure("pr2_tools")
    assert "python3-open3d-pip" not in declared("pr2_tools", "exec_depend")


@pytest.mark.parametrize("package", PACKAGES)
def test_setup_cfg_and_package_xml_agree(package):
    parsed = parse_package(manifest(package))
    config = configparser.ConfigParser(interpolation=None)
    config.read(ROOT / package / "setup.cfg")
    setup = config["metadata"]
    assert setup["name"] == parsed.name
    assert setup["version"] == parsed.version
    assert setup["description"] == parsed.description
    assert setup["license"] == "MIT"
    assert [str(licence) for licence in parsed.licenses] == ["MIT"]
    maintainer = parsed.maintainers[0]
    assert (setup["maintainer"], setup["maintainer_email"]) == (maintainer.name, maintainer.email)
    # ament's `ros2 run <package> <executable>` looks in lib/<package>.
    assert config["develop"]["script_dir"] == config["install"]["install_scripts"] == f"$base/lib/{package}"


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
