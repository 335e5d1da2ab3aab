"""ament_python package pr2_pick_place (metadata in setup.cfg)."""
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "pr2_pick_place"
FILES = sorted(p for p in Path("config").rglob("*") if p.is_file())

setup(
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
                (f"share/{PACKAGE}", ["package.xml"])]
    + [(f"share/{PACKAGE}/{p.parent}", [str(p)]) for p in FILES],
    entry_points={
        "console_scripts": [
            "mover_node = pr2_pick_place.nodes.mover_node:main",
            "collision_map_node = pr2_pick_place.nodes.collision_map_node:main",
        ],
        "pr2_perception.nodes": [
            "mover = pr2_pick_place.nodes.mover_node:MoverNode",
            "collision_map = pr2_pick_place.nodes.collision_map_node:CollisionMapNode",
        ],
    },
)
