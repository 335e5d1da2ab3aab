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


OBJECTS_DIRS_VARIABLE = "PR2_SIM_OBJECTS_DIR"


def package_objects_dir() -> Path:
    """The package's own catalogue: every sub-folder holding an object.yaml is an object."""
    return models_root() / "objects"


def folder_list(items) -> list[Path]:
    """Folders from ``items``: one folder or a list; a string may hold several folders
    separated by os.pathsep (``a:b``, as in PATH), empty entries are skipped. A folder named
    twice is kept once, at its first place."""
    if isinstance(items, (str, os.PathLike)):
        items = [items]
    folders: list[Path] = []
    seen: set[Path] = set()
    for item in items:
        parts = str(item).split(os.pathsep) if isinstance(item, str) else [item]
        for part in parts:
            if isinstance(part, str) and not part.strip():
                continue
            folder = Path(part).expanduser()
            if folder.resolve() not in seen:
                seen.add(folder.resolve())
                folders.append(folder)
    return folders


def objects_dirs(extra=()) -> list[Path]:
    """The catalogue's folders, in order: the package's models/objects, then the folders in
    ``$PR2_SIM_OBJECTS_DIR`` (os.pathsep-separated), then ``extra`` (as for folder_list).

    Naming the package's own catalogue again is harmless (a folder is used once).
    """
    extra = [extra] if isinstance(extra, (str, os.PathLike)) else list(extra)
    return folder_list([package_objects_dir(), os.environ.get(OBJECTS_DIRS_VARIABLE, ""), *extra])


def robot_xml() -> Path:
    return models_root() / "pr2" / "pr2.xml"


def scenes_dir() -> Path:
    return Path(os.environ.get("PR2_SIM_SCENES_DIR", _data_root("config/scenes")))
