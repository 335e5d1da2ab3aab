"""ament_python package pr2_tools (metadata in setup.cfg)."""
from setuptools import find_packages, setup

PACKAGE = "pr2_tools"
TOOLS = ("bringup", "demo", "detect_cloud", "capture_features", "train_svm", "scene_check",
         "viewer", "save_cloud", "foxglove_bridge")

setup(
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
                (f"share/{PACKAGE}", ["package.xml"])],
    # The viewer serves its page from the package, so a plain (non-develop) install needs it too.
    package_data={PACKAGE: ["viewer_page/*"]},
    entry_points={"console_scripts": [f"{tool} = {PACKAGE}.{tool}:main" for tool in TOOLS]},
)
