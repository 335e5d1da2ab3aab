"""ament_python package ros2_subset (metadata in setup.cfg)."""
from setuptools import find_packages, setup

PACKAGE = "ros2_subset"

setup(
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
                (f"share/{PACKAGE}", ["package.xml"])],
)
