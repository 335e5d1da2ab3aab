"""ament_python package pr2_sim (metadata in setup.cfg)."""
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "pr2_sim"
FILES = [p for folder in ("config", "models") for p in sorted(Path(folder).rglob("*")) if p.is_file()]

setup(
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
                (f"share/{PACKAGE}", ["package.xml"])]
    + [(f"share/{PACKAGE}/{p.parent}", [str(p)]) for p in FILES],
    entry_points={
        "console_scripts": ["tabletop_sim = pr2_sim.sim_node:main"],
        "pr2_perception.nodes": ["sim = pr2_sim.sim_node:TabletopSimNode"],
    },
)
