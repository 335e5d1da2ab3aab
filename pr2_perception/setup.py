"""ament_python package pr2_perception (metadata in setup.cfg)."""
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "pr2_perception"
FILES = [p for folder in ("config", "models") for p in sorted(Path(folder).rglob("*")) if p.is_file()]

setup(
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
                (f"share/{PACKAGE}", ["package.xml"])]
    + [(f"share/{PACKAGE}/{p.parent}", [str(p)]) for p in FILES],
    entry_points={
        "console_scripts": [
            "filter_node = pr2_perception.nodes.filter_node:main",
            "cluster_node = pr2_perception.nodes.cluster_node:main",
            "classifier_node = pr2_perception.nodes.classifier_node:main",
            "perception_container = pr2_perception.nodes.container:main",
        ],
        # The nodes perception_container loads by name (the Python counterpart of
        # components); other packages add theirs to the same group.
        "pr2_perception.nodes": [
            "filter = pr2_perception.nodes.filter_node:FilterNode",
            "cluster = pr2_perception.nodes.cluster_node:ClusterNode",
            "classifier = pr2_perception.nodes.classifier_node:ClassifierNode",
        ],
    },
)
