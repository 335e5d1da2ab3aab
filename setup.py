"""ament_python package: the perception nodes, the simulator and their tools."""
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "pr2_perception"


def data_tree(folder):
    """(install dir, [files]) pairs that copy `folder` under share/<package>/."""
    pairs = {}
    for path in sorted(Path(folder).rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            pairs.setdefault(f"share/{PACKAGE}/{path.parent}", []).append(str(path))
    return sorted(pairs.items())


# Executables for `ros2 run pr2_perception <name>`: node name -> entry point.
EXECUTABLES = {
    "tabletop_sim": "pr2_sim.sim_node:main",
    "filter_node": "pr2_perception.nodes.filter_node:main",
    "cluster_node": "pr2_perception.nodes.cluster_node:main",
    "classifier_node": "pr2_perception.nodes.classifier_node:main",
    "mover_node": "pr2_perception.nodes.mover_node:main",
    "collision_map_node": "pr2_perception.nodes.collision_map_node:main",
    "perception_container": "pr2_perception.nodes.container:main",
    "bringup": "pr2_tools.bringup:main",
    "detect_cloud": "pr2_tools.detect_cloud:main",
    "capture_features": "pr2_tools.capture_features:main",
    "train_svm": "pr2_tools.train_svm:main",
    "scene_check": "pr2_tools.scene_check:main",
    "demo": "pr2_tools.demo:main",
    "viewer": "pr2_tools.viewer:main",
    "save_cloud": "pr2_tools.save_cloud:main",
}

# Nodes the container can load by name (the Python counterpart of components).
COMPOSABLE_NODES = {
    "filter": "pr2_perception.nodes.filter_node:FilterNode",
    "cluster": "pr2_perception.nodes.cluster_node:ClusterNode",
    "classifier": "pr2_perception.nodes.classifier_node:ClassifierNode",
    "mover": "pr2_perception.nodes.mover_node:MoverNode",
    "collision_map": "pr2_perception.nodes.collision_map_node:CollisionMapNode",
    "sim": "pr2_sim.sim_node:TabletopSimNode",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["pr2_perception*", "pr2_sim*", "pr2_tools*", "ros2_subset*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ]
    + data_tree("config")
    + data_tree("models"),
    install_requires=["setuptools"],
    # The viewer serves its page from the package, so a plain (non-develop) install needs it too.
    package_data={"pr2_tools": ["viewer_page/*"]},
    zip_safe=False,
    maintainer="pr2_perception maintainers",
    maintainer_email="maintainers@pr2-perception.dev",
    description="PR2 tabletop pick-and-place perception for ROS 2 Jazzy, with a MuJoCo simulator.",
    license="MIT",
    entry_points={
        "console_scripts": [f"{name} = {target}" for name, target in EXECUTABLES.items()],
        "pr2_perception.nodes": [f"{name} = {target}" for name, target in COMPOSABLE_NODES.items()],
    },
)
