"""The simulator's data folders: the robot and object models, the scene files.

They live in the pr2_sim package's data root (pr2_perception.paths.data_root: its folder
in the source checkout, or share/pr2_sim of an installed package). Each can be pointed elsewhere with an
environment variable (PR2_SIM_MODELS_ROOT, PR2_SIM_SCENES_DIR; PR2_SIM_OBJECTS_DIR adds
catalogue folders), so nothing here is an absolute path.
"""
from __future__ import annotations

import os
from pathlib import Path

from pr2_perception import paths

PACKAGE = "pr2_sim"
MODELS_ROOT_VARIABLE = "PR2_SIM_MODELS_ROOT"
SCENES_DIR_VARIABLE = "PR2_SIM_SCENES_DIR"
OBJECTS_DIRS_VARIABLE = "PR2_SIM_OBJECTS_DIR"


def models_root() -> Path:
    """The ``models`` directory (robot + objects)."""
    # The override is read first: with it set, no data root has to be found at all.
    override = os.environ.get(MODELS_ROOT_VARIABLE)
    return Path(override) if override else paths.models_dir(PACKAGE)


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
    override = os.environ.get(SCENES_DIR_VARIABLE)
    return Path(override) if override else paths.config_dir(PACKAGE) / "scenes"
