"""The object catalogue: one folder per object, described by an ``object.yaml``.

A folder under the catalogue directory is an object when it holds ``object.yaml``. An
object has a *visual* (what the camera sees: a textured mesh) separate from its *collision*
shape (what physics, grasping and placement use), as in the course's Gazebo models::

    name: soap                    # optional, defaults to the folder name
    mass: 0.08                    # kg, carried by the collision shape
    visual:                       # optional: without it the collision shape is drawn
      mesh: soap.obj              # OBJ (or STL) next to object.yaml, in metres, in the
                                  #   object frame (z up, origin at the base centre)
      texture: texture.png        # optional; an OBJ's texture coordinates map it (2D),
                                  #   a mesh without them or a box gets it as a cube map
      scale: 1.0                  # optional, applied to the mesh's vertices
      offset: [0, 0, 0]           # optional pose of the mesh in the object frame
      yaw: 0.0                    #   (rotation about z)
    collision:
      type: box                   # box | cylinder | mesh
      size: [0.14, 0.065, 0.10]   # box: full size (x, y, z) in metres
      offset: [0.02, 0.002, 0.05] # centre of the shape in the object frame
      yaw: -1.05                  # rotation of the shape about the object's z axis
      # cylinder: radius, height (offset defaults to [0, 0, height / 2])
      # mesh: file (OBJ or STL; MuJoCo collides with its convex hull), optional scale,
      #       offset, yaw
    rgba: [0.9, 0.9, 0.9, 1]      # optional: colour of whatever has no texture
    colours:                      # optional colour shares of the texture: what the
      - {name: white, rgb: [224, 224, 224], share: 0.57}   # analytic renderer paints

The collision shape's bounds (``size``, ``box_corners``, ``bottom_z``, ``footprint``) are
what scenes rest on the table, captures rest on the stand and grasps aim at.

Adding an object is adding a folder; no code changes. The catalogue may span several
folders (the package's models/objects first, then the user's: ``$PR2_SIM_OBJECTS_DIR``,
os.pathsep-separated, and the sim node's ``objects_dirs`` parameter); object names must be
unique across them.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from . import data_dirs

SHAPES = ("box", "cylinder", "mesh")


@dataclass(frozen=True)
class Colour:
    """One colour of a texture and the share of texels it covers."""

    name: str
    rgb: tuple[int, int, int]
    share: float


@dataclass(frozen=True)
class ObjectModel:
    """A catalogue object. Lengths in metres, in the object frame (origin at the base centre).

    ``shape`` .. ``mesh_scale`` describe the collision shape; ``visual_*`` the drawn mesh."""

    name: str
    folder: Path
    mass: float
    shape: str
    """Collision shape type: box, cylinder or mesh."""
    size: tuple[float, float, float]
    """Full size of the collision shape (box size; cylinder 2r, 2r, h; mesh: its axis-aligned bounds)."""
    offset: tuple[float, float, float]
    """Where the collision shape's frame sits in the object frame (as in object.yaml)."""
    yaw: float
    """Rotation of the collision shape's frame about the object's z axis."""
    mesh_centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Centre of a collision mesh's bounds in the mesh's own frame (zero for box and cylinder)."""
    radius: float | None = None
    height: float | None = None
    mesh_file: Path | None = None
    """Collision mesh (shape "mesh" only)."""
    mesh_scale: float = 1.0
    visual_mesh: Path | None = None
    """Drawn mesh; None: the collision shape is drawn."""
    visual_scale: float = 1.0
    visual_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    visual_yaw: float = 0.0
    texture: Path | None = None
    rgba: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)
    colours: tuple[Colour, ...] = field(default_factory=tuple)

    @property
    def box_centre(self) -> np.ndarray:
        """Centre of the shape's bounding box in the object frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        mx, my, mz = self.mesh_centre
        return np.asarray(self.offset) + np.array([c * mx - s * my, s * mx + c * my, mz])

    def box_corners(self) -> np.ndarray:
        """The 8 corners (8, 3) of the bounding box in the object frame."""
        half = np.asarray(self.size) / 2
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        return (signs * half) @ rot.T + self.box_centre

    @property
    def bottom_z(self) -> float:
        """Height of the lowest point above the origin (negative if it reaches below)."""
        return float(self.box_centre[2] - self.size[2] / 2)

    @property
    def top_z(self) -> float:
        return float(self.box_centre[2] + self.size[2] / 2)

    def footprint(self, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
        """Corners (4, 2) of the bounding box's footprint when the object stands at (x, y, yaw)."""
        half = np.asarray(self.size[:2]) / 2
        local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        local = local @ np.array([[c, -s], [s, c]]).T + self.box_centre[:2]
        c, s = math.cos(yaw), math.sin(yaw)
        return local @ np.array([[c, -s], [s, c]]).T + np.array([x, y])


def _vector(value, length: int, what: str) -> tuple[float, ...]:
    values = tuple(float(v) for v in value)
    if len(values) != length:
        raise ValueError(f"{what} must have {length} numbers, got {value!r}")
    return values


def read_mesh_vertices(path: Path) -> np.ndarray:
    """Vertices (N, 3) of an OBJ or STL (ASCII or binary) file."""
    suffix = path.suffix.lower()
    if suffix == ".obj":
        rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
        return np.asarray(rows, dtype=float).reshape(-1, 3)
    if suffix == ".stl":
        raw = path.read_bytes()
        if len(raw) >= 84:
            (count,) = struct.unpack_from("<I", raw, 80)
            if 84 + 50 * count == len(raw):
                records = np.frombuffer(raw, dtype=np.uint8, offset=84).reshape(count, 50)
                return records[:, 12:48].copy().view("<f4").reshape(-1, 3).astype(float)
        rows = [line.split()[1:4] for line in raw.decode(errors="replace").splitlines()
                if line.strip().startswith("vertex")]
        return np.asarray(rows, dtype=float).reshape(-1, 3)
    raise ValueError(f"unsupported mesh format {path.suffix!r} (use .obj or .stl): {path}")


def obj_has_texcoords(path: Path) -> bool:
    return path.suffix.lower() == ".obj" and any(
        line.startswith("vt ") for line in path.read_text().splitlines())


def load_object(folder: str | Path) -> ObjectModel:
    """Read one object folder. Raises ValueError naming the folder when the yaml is invalid."""
    folder = Path(folder).resolve()
    spec_file = folder / "object.yaml"
    try:
        spec = yaml.safe_load(spec_file.read_text()) or {}
        return _parse_object(folder, spec)
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"invalid object description {spec_file}: {error}") from error


def _mesh_file(folder: Path, file: str) -> Path:
    path = folder / file
    if not path.is_file():
        raise ValueError(f"mesh file not found: {path}")
    return path


def _parse_object(folder: Path, spec: dict) -> ObjectModel:
    name = str(spec.get("name", folder.name))
    mass = float(spec["mass"])
    if mass <= 0:
        raise ValueError(f"mass must be positive, got {mass}")
    shape = spec["collision"]
    kind = shape["type"]
    if kind not in SHAPES:
        raise ValueError(f"collision.type must be one of {SHAPES}, got {kind!r}")
    offset = _vector(shape.get("offset", (0, 0, 0)), 3, "collision.offset")
    yaw = float(shape.get("yaw", 0.0))
    extra: dict = {}
    if kind == "box":
        size = _vector(shape["size"], 3, "collision.size")
    elif kind == "cylinder":
        radius, height = float(shape["radius"]), float(shape["height"])
        size = (2 * radius, 2 * radius, height)
        if "offset" not in shape:
            offset = (0.0, 0.0, height / 2)
        extra = {"radius": radius, "height": height}
    else:
        mesh_file = _mesh_file(folder, shape["file"])
        scale = float(shape.get("scale", 1.0))
        vertices = read_mesh_vertices(mesh_file) * scale
        if len(vertices) < 4:
            raise ValueError(f"mesh {mesh_file} has fewer than 4 vertices")
        low, high = vertices.min(axis=0), vertices.max(axis=0)
        size = tuple((high - low).tolist())
        extra = {"mesh_file": mesh_file, "mesh_scale": scale,
                 "mesh_centre": tuple(((high + low) / 2).tolist())}
    if any(v <= 0 for v in size):
        raise ValueError(f"collision size must be positive, got {size}")

    visual = spec.get("visual", {}) or {}
    if "mesh" in visual:
        extra.update(visual_mesh=_mesh_file(folder, visual["mesh"]),
                     visual_scale=float(visual.get("scale", 1.0)),
                     visual_offset=_vector(visual.get("offset", (0, 0, 0)), 3, "visual.offset"),
                     visual_yaw=float(visual.get("yaw", 0.0)))
    texture = visual.get("texture")
    texture_path = folder / texture if texture else None
    if texture_path is not None and not texture_path.is_file():
        raise ValueError(f"texture not found: {texture_path}")
    rgba = _vector(spec.get("rgba", (0.8, 0.8, 0.8, 1.0)), 4, "rgba")
    colours = tuple(Colour(str(c["name"]), tuple(int(v) for v in c["rgb"]), float(c["share"]))
                    for c in spec.get("colours", []) or [])
    return ObjectModel(name=name, folder=folder, mass=mass, shape=kind, size=size,
                        offset=offset, yaw=yaw, texture=texture_path, rgba=rgba,
                        colours=colours, **extra)


def load_catalogue(directories=None) -> dict[str, ObjectModel]:
    """Every object folder under the catalogue folders, by name, in folder order.

    ``directories``: one folder, a string of folders separated by os.pathsep (``a:b``), or a
    list of either. Default: the package's models/objects, then ``$PR2_SIM_OBJECTS_DIR``'s
    folders (see pr2_sim.data_dirs.objects_dirs). An object name defined in two folders is an
    error naming both: a user's object never silently replaces another.
    """
    folders = data_dirs.objects_dirs() if directories is None else data_dirs.folder_list(directories)
    if not folders:
        raise ValueError("no object catalogue folder given")
    catalogue: dict[str, ObjectModel] = {}
    origin: dict[str, Path] = {}
    for directory in folders:
        if not directory.is_dir():
            raise ValueError(f"object catalogue directory not found: {directory}")
        for spec_file in sorted(directory.glob("*/object.yaml")):
            model = load_object(spec_file.parent)
            if model.name in catalogue:
                first = origin[model.name]
                where = (f"folder {first}" if first == directory
                         else f"catalogue folders {first} and {directory}")
                raise ValueError(
                    f"object {model.name!r} is defined twice, in {where} "
                    f"({catalogue[model.name].folder} and {model.folder}); object names must "
                    f"be unique across the catalogue (rename one with `name:` in its object.yaml)")
            catalogue[model.name] = model
            origin[model.name] = directory
    return catalogue
