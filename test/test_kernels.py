"""Every compiled (Numba) kernel is compiled by setup's warm-up and has a NumPy reference.

The kernels are found in the sources (every function decorated with ``njit``), so a new
kernel is checked without being listed anywhere. The warm-up runs in fresh processes, as
``make setup`` runs it: a dispatcher lists a signature once it has compiled one or
loaded one from Numba's on-disk cache, and a kernel a warm-up misses lists none. A frame
run after the warm-up must then compile nothing more (no argument types the warm-up
missed), and a second process must load every kernel from the cache.
"""
import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import reference

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = (ROOT / "pr2_perception" / "pr2_perception", ROOT / "pr2_sim" / "pr2_sim")


def _is_njit(decorator) -> bool:
    target = decorator.func if isinstance(decorator, ast.Call) else decorator
    name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", None)
    return name == "njit"


def _kernels() -> list[str]:
    """``module.function`` of every njit function of the packages' sources."""
    found = []
    for package in PACKAGES:
        for path in sorted(package.rglob("*.py")):
            parts = path.relative_to(package.parent).with_suffix("").parts
            module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            # ast.walk: a kernel nested in a function is listed too, and then reported as
            # missing, since no warm-up can reach it by name.
            found += [f"{module}.{node.name}" for node in ast.walk(ast.parse(path.read_text()))
                      if isinstance(node, ast.FunctionDef) and any(map(_is_njit, node.decorator_list))]
    return found


KERNELS = _kernels()


def _setup_warm_up() -> str:
    """The Python code scripts/setup.sh runs to compile the kernels (its step 7)."""
    text = (ROOT / "scripts" / "setup.sh").read_text()
    found = re.search(r'compiling the Numba kernels"\n\s*"\$PY" -c "([^"]+)"', text)
    assert found, "scripts/setup.sh no longer compiles the kernels with \"$PY\" -c \"...\""
    return found.group(1)


# What a frame does after start-up, in the warmed process: a table, two boxes and a
# 6 m floor, decoded from a message with and without a box (filter_node's two ways) and
# filtered without a workspace hint, so the voxel grid and the outlier count take their
# sparse paths; then clustering, features and the simulator's haze voxels.
FRAME = """
from pr2_perception.cloud import Cloud
from pr2_perception.features import FeatureConfig
from pr2_perception.pipeline import cluster_objects, featurise, filter_scene
from pr2_perception.ros.pointcloud2 import cloud_to_msg, msg_to_cloud
from pr2_perception.synthetic import box_surface, plane_grid
from pr2_sim.camera import voxel_copy

scene = Cloud.concatenate([
    plane_grid((0.35, 0.85), (-0.3, 0.3), 0.61, 0.005),
    box_surface((0.6, -0.1, 0.66), (0.06, 0.06, 0.1), 0.005),
    box_surface((0.6, 0.15, 0.66), (0.06, 0.06, 0.1), 0.005),
    plane_grid((-3.0, 3.0), (-3.0, 3.0), 0.0, 0.05),
])
message = cloud_to_msg(scene)
clusters = []
for cloud in (msg_to_cloud(message), msg_to_cloud(message, box={"z": (0.3, 2.0)})):
    clusters += cluster_objects(filter_scene(cloud).objects)[0]
for cluster in clusters:
    featurise(cluster, FeatureConfig())
voxel_copy(scene)
"""

PROBE = """
import importlib, json, sys

job = json.load(sys.stdin)

def report():
    signatures = {}
    for name in job["kernels"]:
        module, _, function = name.rpartition(".")
        kernel = getattr(importlib.import_module(module), function, None)
        if hasattr(kernel, "signatures"):
            signatures[name] = {"signatures": [str(s) for s in kernel.signatures],
                                "cache_hits": sum(kernel.stats.cache_hits.values())}
    return signatures

exec(job["warm_up"])
result = {"warmed": report()}
if job["frame"]:
    exec(job["frame"])
    result.update(after_frame=report(), clusters=len(clusters))
print(json.dumps(result))
"""


def _probe(tmp_path, frame: bool) -> dict:
    """Run setup's warm-up (and a frame after it) in a fresh interpreter; the kernels'
    signatures and cache hits as it leaves them."""
    job = {"kernels": KERNELS, "warm_up": _setup_warm_up(), "frame": FRAME if frame else None}
    done = subprocess.run([sys.executable, "-c", PROBE], input=json.dumps(job), cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    """A fresh process: the kernels compiled, or loaded from the cache when it is current."""
    return _probe(tmp_path_factory.mktemp("first"), frame=True)


def test_the_sources_have_kernels_in_every_compiled_module():
    modules = {name.rpartition(".")[0] for name in KERNELS}
    assert {"pr2_perception.filters", "pr2_perception.neighbours", "pr2_perception.support",
            "pr2_perception.segmentation", "pr2_perception.features",
            "pr2_perception.ros.pointcloud2", "pr2_sim.camera"} <= modules
    assert len(KERNELS) == len(set(KERNELS))


def test_setups_warm_up_compiles_every_kernel(first_run):
    warmed = first_run["warmed"]
    missing = [name for name in KERNELS if name not in warmed]
    assert not missing, f"not module-level Numba dispatchers: {missing}"
    cold = [name for name in KERNELS if not warmed[name]["signatures"]]
    assert not cold, (f"no warm-up compiles {cold}: call them from pipeline.warm_up, "
                      f"ros.pointcloud2.compile_decoder or a compile_kernels")


def test_a_frame_after_the_warm_up_compiles_nothing(first_run):
    assert first_run["clusters"] >= 4  # the boxes, decoded both ways: every stage ran
    before, after = first_run["warmed"], first_run["after_frame"]
    grown = {name: sorted(set(after[name]["signatures"]) - set(before[name]["signatures"]))
             for name in before}
    grown = {name: added for name, added in grown.items() if added}
    assert not grown, f"compiled on first use, with argument types no warm-up passes: {grown}"


def test_kernels_loaded_from_the_cache_list_their_signatures(first_run, tmp_path):
    # The first run left every kernel in the cache: a second process loads them all and
    # compiles none, and loaded kernels count as warmed. This is also where a kernel only
    # other kernels call shows: a caller compiled in the first run compiles it along, a
    # caller loaded from the cache does not.
    second = _probe(tmp_path, frame=False)["warmed"]
    not_loaded = [name for name in KERNELS if not second.get(name, {}).get("cache_hits")]
    assert not not_loaded, f"not loaded from the cache by the warm-up: {not_loaded}"
    assert all(second[name]["signatures"] for name in KERNELS), second


def test_every_kernel_has_a_numpy_reference_that_a_test_compares_it_with():
    assert sorted(reference.KERNELS) == sorted(KERNELS)
    tests = "".join(path.read_text() for path in Path(__file__).parent.glob("test_*.py"))
    called = set(re.findall(r"\breference\.(\w+)\(", tests))
    unused = sorted({function.__name__ for function in reference.KERNELS.values()} - called)
    assert not unused, f"references no test calls: {unused}"
