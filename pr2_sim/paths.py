"""Where the simulator's data lives: models and scene configs, found relative to the code.

The source tree keeps ``models/`` and ``config/`` next to the ``pr2_sim`` package. An
installed package (colcon) keeps them in the package's share directory. Either can be
overridden with an environment variable, so nothing here is an absolute path.
"""
from __future__ import annotations

import os
from pathlib import Path

PACKAGE_NAME = "pr2_perception"
_SOURCE_ROOT = Path(__file__).resolve().parent.parent


def _share_root() -> Path | None:
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(PACKAGE_NAME))
    except Exception:  # not installed, or no ament_index: the source tree is the only option
        return None


def _data_root(relative: str) -> Path:
    candidate = _SOURCE_ROOT / relative
    if candidate.exists():
        return candidate
    share = _share_root()
    if share is not None and (share / relative).exists():
        return share / relative
    return candidate


def models_root() -> Path:
    """The ``models`` directory (robot + objects)."""
    return Path(os.environ.get("PR2_SIM_MODELS_ROOT", _data_root("models")))


def objects_dir() -> Path:
    """Default catalogue directory: every sub-folder holding an object.yaml is an object."""
    return Path(os.environ.get("PR2_SIM_OBJECTS_DIR", models_root() / "objects"))


def robot_xml() -> Path:
    return models_root() / "pr2" / "pr2.xml"


def scenes_dir() -> Path:
    return Path(os.environ.get("PR2_SIM_SCENES_DIR", _data_root("config/scenes")))
