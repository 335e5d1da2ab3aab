"""Where each of our ament packages keeps its data: its config/ and models/ folders.

In a source checkout (our develop install) they sit in the package's folder, beside its
Python package; in a normal colcon install they are under share/<package>. Every package
of the repository finds its own data through ``data_root(<its name>)``.
"""
from functools import lru_cache
from pathlib import Path

PACKAGE = "pr2_perception"
CHECKOUT = Path(__file__).resolve().parent.parent.parent
"""The repository folder of a source checkout: each package is a folder in it."""


@lru_cache(maxsize=None)
def data_root(package: str = PACKAGE) -> Path:
    """The folder holding ``package``'s config/ and models/."""
    checkout = CHECKOUT / package
    if (checkout / "package.xml").is_file() and (checkout / package).is_dir():
        return checkout
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(package))


def config_dir(package: str = PACKAGE) -> Path:
    return data_root(package) / "config"


def models_dir(package: str = PACKAGE) -> Path:
    return data_root(package) / "models"


def resolve_data_path(path, package: str = PACKAGE) -> Path:
    """A user-given path: as given if it exists (or is absolute), else inside ``package``'s data.

    So the default `models/classifier/model.skops` works from any directory,
    while a user's own relative path is taken relative to where they are.
    """
    path = Path(path).expanduser()
    if path.is_absolute() or path.exists():
        return path
    return data_root(package) / path
