"""Where the package's data lives: config/ and models/.

In a source checkout (our develop install) they sit beside the Python
packages; in a normal colcon install they are under share/pr2_perception.
"""
from functools import lru_cache
from pathlib import Path

PACKAGE = "pr2_perception"


@lru_cache(maxsize=None)
def data_root() -> Path:
    checkout = Path(__file__).resolve().parent.parent
    if (checkout / "config").is_dir() and (checkout / "models").is_dir():
        return checkout
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(PACKAGE))


def config_dir() -> Path:
    return data_root() / "config"


def models_dir() -> Path:
    return data_root() / "models"


def resolve_data_path(path) -> Path:
    """A user-given path: as given if it exists (or is absolute), else inside the package data.

    So the default `models/classifier/model.skops` works from any directory,
    while a user's own relative path is taken relative to where they are.
    """
    path = Path(path).expanduser()
    if path.is_absolute() or path.exists():
        return path
    return data_root() / path
