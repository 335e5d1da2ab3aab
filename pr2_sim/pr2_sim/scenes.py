"""Scenes: which furniture layout, which objects and where. Stored as YAML in config/scenes/.

A scene file::

    name: test1
    number: 1               # the task's test_scene_num
    layout: tabletop        # furniture, see pr2_sim.furniture
    objects:                # object origin pose: x, y, z, yaw (+ optional roll, pitch)
      - {name: biscuits, pose: [0.54, -0.24, 0.61, -0.8]}

``random_scene`` generates a scene on the layout's work table from a seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from . import data_dirs, furniture
from .objects import ObjectModel, load_catalogue


@dataclass(frozen=True)
class PlacedObject:
    """A catalogue object at a pose (its origin, the base centre, in the world frame)."""

    name: str
    x: float
    y: float
    z: float
    yaw: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z])

    @property
    def quaternion(self) -> np.ndarray:
        """(w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
        return euler_to_quaternion(self.roll, self.pitch, self.yaw)


@dataclass(frozen=True)
class Scene:
    name: str
    layout: str
    objects: tuple[PlacedObject, ...]
    number: int | None = None
    source: Path | None = field(default=None, compare=False)

    @property
    def furniture(self) -> furniture.Layout:
        return furniture.layout(self.layout)

    @property
    def object_names(self) -> list[str]:
        return [o.name for o in self.objects]

    def object(self, name: str) -> PlacedObject:
        for placed in self.objects:
            if placed.name == name:
                return placed
        raise KeyError(name)

    def to_dict(self) -> dict:
        entries = []
        for o in self.objects:
            entry = {"name": o.name, "pose": [round(v, 6) for v in (o.x, o.y, o.z, o.yaw)]}
            if o.roll or o.pitch:
                entry.update(roll=o.roll, pitch=o.pitch)
            entries.append(entry)
        data = {"name": self.name, "layout": self.layout, "objects": entries}
        if self.number is not None:
            data["number"] = self.number
        return data


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy,
                     sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy])


def list_scenes(directory: str | Path | None = None) -> list[str]:
    """Names of the scene files in the scenes directory (default config/scenes)."""
    directory = Path(directory) if directory is not None else data_dirs.scenes_dir()
    return sorted(p.stem for p in directory.glob("*.yaml"))


def load_scene(name_or_path: str | Path, directory: str | Path | None = None) -> Scene:
    """A scene by name (``test1``) or by path to a YAML file.

    Raises ValueError for an unknown name (listing the known ones) or an invalid file.
    """
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.is_file():
        path = candidate
        if not path.is_file():
            raise ValueError(f"scene file not found: {path}")
    else:
        directory = Path(directory) if directory is not None else data_dirs.scenes_dir()
        path = directory / f"{name_or_path}.yaml"
        if not path.is_file():
            raise ValueError(f"unknown scene {str(name_or_path)!r}; available scenes: "
                             f"{', '.join(list_scenes(directory)) or '(none)'}")
    try:
        data = yaml.safe_load(path.read_text()) or {}
        return scene_from_dict(data, default_name=path.stem, source=path)
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"invalid scene file {path}: {error}") from error


def scene_from_dict(data: dict, default_name: str = "scene", source: Path | None = None) -> Scene:
    layout = str(data.get("layout", "tabletop"))
    furniture.layout(layout)  # validates the name
    placed = []
    for entry in data.get("objects", []) or []:
        pose = [float(v) for v in entry["pose"]]
        if len(pose) != 4:
            raise ValueError(f"object {entry.get('name')!r}: pose must be [x, y, z, yaw]")
        placed.append(PlacedObject(str(entry["name"]), *pose, roll=float(entry.get("roll", 0.0)),
                                   pitch=float(entry.get("pitch", 0.0))))
    names = [p.name for p in placed]
    if len(set(names)) != len(names):
        raise ValueError(f"an object appears twice in the scene: {names}")
    number = data.get("number")
    return Scene(str(data.get("name", default_name)), layout, tuple(placed),
                 None if number is None else int(number), source)


def validate_scene(scene: Scene, catalogue: dict[str, ObjectModel]) -> None:
    missing = [n for n in scene.object_names if n not in catalogue]
    if missing:
        raise ValueError(f"scene {scene.name!r} uses objects not in the catalogue: {missing}; "
                         f"catalogue: {sorted(catalogue)}")


# --------------------------------------------------------------------------- random scenes

def footprints_overlap(a: np.ndarray, b: np.ndarray, gap: float = 0.0) -> bool:
    """Whether two convex polygons (k, 2) come closer than ``gap`` (separating-axis test)."""
    for polygon in (a, b):
        edges = np.roll(polygon, -1, axis=0) - polygon
        normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        for normal in normals:
            pa, pb = a @ normal, b @ normal
            if pa.max() + gap <= pb.min() or pb.max() + gap <= pa.min():
                return False
    return True


# Where random objects may stand on the front table: inside the arms' comfortable reach
# and the camera's view.
RANDOM_REGION = {"x": (0.40, 0.75), "y": (-0.40, 0.40)}


def random_scene(n: int, seed: int, catalogue: dict[str, ObjectModel] | None = None,
                 layout: str = "tabletop", gap: float = 0.02, edge_margin: float = 0.03,
                 max_attempts: int = 2000) -> Scene:
    """``n`` distinct catalogue objects at random (x, y, yaw) on the work table, no overlaps.

    The same ``seed`` (and catalogue) always gives the same scene. Footprints (the objects'
    bounding boxes seen from above) keep at least ``gap`` between them and stay
    ``edge_margin`` inside the table edge.
    """
    catalogue = load_catalogue() if catalogue is None else catalogue
    if not 1 <= n <= len(catalogue):
        raise ValueError(f"n must be between 1 and the catalogue size {len(catalogue)}, got {n}")
    furn = furniture.layout(layout)
    table = furn.table(furn.work_table)
    rng = np.random.default_rng(seed)
    names = [str(v) for v in rng.choice(sorted(catalogue), size=n, replace=False)]
    region = RANDOM_REGION if layout == "tabletop" else None
    placed: list[PlacedObject] = []
    footprints: list[np.ndarray] = []
    for name in names:
        model = catalogue[name]
        for _ in range(max_attempts):
            if region is not None:
                x, y = rng.uniform(*region["x"]), rng.uniform(*region["y"])
            else:
                x, y = _random_point_on(table, rng)
            yaw = rng.uniform(-math.pi, math.pi)
            footprint = model.footprint(x, y, yaw)
            if not table.covers(footprint, margin=edge_margin).all():
                continue
            # On one surface: a footprint across a step's riser would stand in it.
            heights = table.height_at(footprint)
            if np.ptp(heights) > 0:
                continue
            if any(footprints_overlap(footprint, other, gap) for other in footprints):
                continue
            placed.append(PlacedObject(name, float(x), float(y),
                                       float(heights[0] - model.bottom_z), float(yaw)))
            footprints.append(footprint)
            break
        else:
            raise ValueError(f"could not place {name!r} without overlaps after {max_attempts} "
                             f"attempts; ask for fewer objects")
    return Scene(f"random_{n}_seed{seed}", layout, tuple(placed))


def _random_point_on(table: furniture.Table, rng: np.random.Generator) -> tuple[float, float]:
    areas = np.array([(x1 - x0) * (y1 - y0) for x0, x1, y0, y1 in table.tops])
    x0, x1, y0, y1 = table.tops[rng.choice(len(areas), p=areas / areas.sum())]
    lx, ly = rng.uniform(x0, x1), rng.uniform(y0, y1)
    c, s = math.cos(table.yaw), math.sin(table.yaw)
    return table.x + c * lx - s * ly, table.y + s * lx + c * ly


def save_scene(scene: Scene, path: str | Path) -> Path:
    path = Path(path)
    path.write_text(yaml.safe_dump(scene.to_dict(), sort_keys=False))
    return path


__all__ = ["PlacedObject", "Scene", "list_scenes", "load_scene", "random_scene", "save_scene",
           "scene_from_dict", "footprints_overlap"]
