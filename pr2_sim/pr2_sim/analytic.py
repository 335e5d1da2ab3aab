"""Analytic tabletop clouds for tests and benchmarks: the task's scenes without MuJoCo.

A small ray caster renders a scene (its furniture layout, pr2_sim.furniture; its objects
from the scene files, pr2_sim.scenes, and the catalogue, pr2_sim.objects) through the
reference head camera: the mount of pr2_sim.robot, the field of view, resolution and
range of pr2_sim.camera. Furniture is drawn as solid tables and the bins' walls, every
object as its bounding box with faces textured in 1.5 cm patches of its catalogue
colour shares, under the world's sun. The task's haze is the camera's own noise model
(pr2_sim.camera.reference_noise).

The result carries ground truth (object index per point, haze flag), so tests can check
what each filter kept and dropped. It is not the simulator's picture (no shadows, no
robot, no MuJoCo textures) but the same geometry, in a few hundred milliseconds.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation

from pr2_perception.cloud import Cloud

from . import furniture, robot, world
from .camera import (HAZE, HEIGHT, HORIZONTAL_FOV, MAX_RANGE, MIN_RANGE, NOT_AN_OBJECT, WIDTH,
                     reference_noise)
from .objects import ObjectModel, load_catalogue
from .scenes import PlacedObject, Scene, load_scene

SUN_DIRECTION = np.asarray(world.SUN_DIRECTION) / np.linalg.norm(world.SUN_DIRECTION)
_FLOOR = -2  # the floor's index among the hit surfaces (boxes count from 0)


def yaw_rotation(yaw: float) -> np.ndarray:
    """Rotation matrix about the world's z axis."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rgb(rgba) -> tuple[int, int, int]:
    return tuple(int(v) for v in np.rint(np.asarray(rgba[:3]) * 255))


@dataclass(frozen=True, eq=False)
class Box:
    """An oriented box: centre, full size, ``rotation`` (columns: the box's axes in the
    world) and either one colour or a palette."""

    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    colour: tuple[int, int, int] = (77, 77, 77)
    palette: tuple | None = None  # ((rgb, share), ...) textured in 1.5 cm patches
    label: int = NOT_AN_OBJECT  # object index, NOT_AN_OBJECT for furniture


@dataclass(frozen=True)
class AnalyticScene:
    cloud: Cloud
    object_index: np.ndarray
    """(N,) int: index into ``names``, NOT_AN_OBJECT for furniture and floor, HAZE for haze."""
    names: list[str]
    boxes: list[Box]

    @property
    def is_haze(self) -> np.ndarray:
        return self.object_index == HAZE


@lru_cache(maxsize=1)
def _package_catalogue() -> dict[str, ObjectModel]:
    return load_catalogue()


def furniture_boxes(layout: furniture.Layout) -> list[Box]:
    """The layout's tables and bins as boxes. A table is its solids, or else its tops
    extruded to the floor: from the camera that is its top and its front face; the legs of
    the MuJoCo table would cost a ray-casting pass each and change nothing above the table.
    Bins are the walls the MuJoCo world builds (furniture.Bin.boxes)."""
    boxes = []
    for table in layout.tables:
        rotation = yaw_rotation(table.yaw)
        if table.solids:  # slabs over open shelves, supports, pedestals; a cylinder as its box
            for solid in table.solids:
                centre = rotation @ np.array([*solid.centre, (solid.z0 + solid.z1) / 2])
                boxes.append(Box(tuple(centre + (table.x, table.y, 0.0)),
                                 (2 * solid.half[0], 2 * solid.half[1], solid.z1 - solid.z0),
                                 rotation, _rgb(table.rgba)))
            continue
        for (x0, x1, y0, y1), height in zip(table.tops, table.heights):
            centre = rotation @ np.array([(x0 + x1) / 2, (y0 + y1) / 2, height / 2])
            boxes.append(Box(tuple(centre + (table.x, table.y, 0.0)), (x1 - x0, y1 - y0, height),
                             rotation, _rgb(table.rgba)))
    for bin_ in layout.dropboxes:
        rotation = yaw_rotation(bin_.yaw)
        for _, half, centre in bin_.boxes():
            boxes.append(Box(tuple(np.asarray(bin_.position) + rotation @ np.asarray(centre)),
                             tuple(2 * np.asarray(half)), rotation, _rgb(bin_.rgba)))
    return boxes


def placed_box(placed: PlacedObject, model: ObjectModel, label: int) -> Box:
    """The bounding box of catalogue object ``model`` at ``placed``'s pose (tilt included)."""
    pose = Rotation.from_quat(placed.quaternion, scalar_first=True).as_matrix()
    centre = placed.position + pose @ model.box_centre
    palette = tuple((c.rgb, c.share) for c in model.colours) or None
    return Box(tuple(centre), tuple(model.size), pose @ yaw_rotation(model.yaw),
               _rgb(model.rgba), palette, label)


def object_box(name: str, pose, label: int, catalogue: dict[str, ObjectModel] | None = None) -> Box:
    """Catalogue object ``name`` standing at ``pose`` = (x, y, z, yaw) of its origin."""
    catalogue = _package_catalogue() if catalogue is None else catalogue
    return placed_box(PlacedObject(name, *pose), catalogue[name], label)


def camera_rays(width: int, height: int, position=robot.CAMERA_MOUNT_POSITION,
                pitch=robot.CAMERA_MOUNT_PITCH, hfov=HORIZONTAL_FOV) -> np.ndarray:
    """Unit ray directions (height * width, 3) in the world, row-major from the top-left pixel."""
    focal = (width / 2) / np.tan(hfov / 2)
    right, up, forward = robot.camera_axes(pitch)
    u = (np.arange(width) + 0.5 - width / 2) / focal
    v = (np.arange(height) + 0.5 - height / 2) / focal
    rays = (forward[None, None] + u[None, :, None] * right[None, None]
            - v[:, None, None] * up[None, None])
    rays = rays.reshape(-1, 3)
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def _intersect_box(origin, rays, box: Box):
    """Distance to the box along each ray (inf on a miss), the local hit normal's axis, and
    the rays in the box's frame (slab method, all rays at once)."""
    o = box.rotation.T @ (np.asarray(origin) - np.asarray(box.centre))
    d = rays @ box.rotation
    half = np.asarray(box.size) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (-half - o) * inv
        t2 = (half - o) * inv
    t_near = np.minimum(t1, t2)
    t_far = np.maximum(t1, t2).min(axis=1)
    axis = t_near.argmax(axis=1)
    t_near = t_near.max(axis=1)
    hit = (t_near <= t_far) & (t_near > 0)
    t = np.where(hit, t_near, np.inf)
    return t, axis, d


def _palette_colour(local, palette, seed: int) -> np.ndarray:
    colours = np.array([p[0] for p in palette], np.float64)
    shares = np.array([p[1] for p in palette], np.float64)
    cumulative = np.cumsum(shares) / shares.sum()
    # A hash of the 1.5 cm cell picks its colour: patches in the catalogue's shares,
    # the same on every render.
    cell = np.floor(local / 0.015).astype(np.int64)
    h = (cell[:, 0] * 73856093) ^ (cell[:, 1] * 19349663) ^ (cell[:, 2] * 83492791) ^ (seed * 2654435761)
    u = (h % 10007) / 10007.0
    return colours[np.searchsorted(cumulative, u).clip(0, len(colours) - 1)]


def render(boxes, width: int = WIDTH, height: int = HEIGHT, *, floor: bool = True,
           position=robot.CAMERA_MOUNT_POSITION, pitch=robot.CAMERA_MOUNT_PITCH,
           colour_noise: float = 4.0, seed: int = 0):
    """Ray-cast ``boxes`` (and the floor); returns (Cloud, label per point)."""
    rng = np.random.default_rng(seed)
    origin = np.asarray(position, np.float64)
    rays = camera_rays(width, height, position, pitch)
    n = len(rays)
    best = np.full(n, np.inf)
    best_box = np.full(n, -1)
    best_axis = np.zeros(n, np.int64)
    best_sign = np.zeros(n)
    for i, box in enumerate(boxes):
        t, axis, d = _intersect_box(origin, rays, box)
        closer = t < best
        best[closer] = t[closer]
        best_box[closer] = i
        best_axis[closer] = axis[closer]
        best_sign[closer] = -np.sign(d[closer, axis[closer]])
    if floor:
        with np.errstate(divide="ignore"):
            t_floor = np.where(rays[:, 2] < 0, -origin[2] / rays[:, 2], np.inf)
        closer = t_floor < best
        best[closer] = t_floor[closer]
        best_box[closer] = _FLOOR
    keep = (best >= MIN_RANGE) & (best <= MAX_RANGE)
    rays, best, best_box = rays[keep], best[keep], best_box[keep]
    best_axis, best_sign = best_axis[keep], best_sign[keep]
    xyz = origin + rays * best[:, None]
    rgb = np.zeros_like(xyz)
    normal = np.zeros_like(xyz)
    labels = np.full(len(xyz), NOT_AN_OBJECT)
    normal[best_box == _FLOOR] = (0.0, 0.0, 1.0)
    rgb[best_box == _FLOOR] = _rgb(furniture.FLOOR_GREY)
    for i, box in enumerate(boxes):
        on = best_box == i
        if not on.any():
            continue
        local_normal = np.zeros((on.sum(), 3))
        local_normal[np.arange(on.sum()), best_axis[on]] = best_sign[on]
        normal[on] = local_normal @ box.rotation.T
        if box.palette:
            local = (xyz[on] - box.centre) @ box.rotation
            rgb[on] = _palette_colour(local + np.asarray(box.size) / 2, box.palette, i)
        else:
            rgb[on] = box.colour
        labels[on] = box.label
    shade = 0.4 + 0.8 * np.clip(-(normal @ SUN_DIRECTION), 0.0, None)
    rgb = rgb * np.clip(shade, 0.0, 1.25)[:, None] / 1.1 + rng.normal(0, colour_noise, rgb.shape)
    cloud = Cloud(xyz.astype(np.float32), np.clip(np.rint(rgb), 0, 255).astype(np.uint8))
    return cloud, labels


def tabletop_scene(scene: int | str | Scene = 1, *, width: int = WIDTH, height: int = HEIGHT,
                   haze: bool = True, with_furniture: bool = True, seed: int = 0,
                   catalogue: dict[str, ObjectModel] | None = None) -> AnalyticScene:
    """Render a scene: a test scene number (1, 2, 3), a scene name or file (config/scenes)
    or a Scene. ``with_furniture`` False leaves out the furniture and the floor."""
    if not isinstance(scene, Scene):
        scene = load_scene(f"test{scene}" if isinstance(scene, int) else scene)
    catalogue = _package_catalogue() if catalogue is None else catalogue
    boxes = [placed_box(placed, catalogue[placed.name], i) for i, placed in enumerate(scene.objects)]
    if with_furniture:
        boxes = furniture_boxes(scene.furniture) + boxes
    cloud, labels = render(boxes, width, height, seed=seed, floor=with_furniture)
    if haze:
        noise = reference_noise(cloud, np.random.default_rng(seed + 1))
        cloud = Cloud.concatenate([cloud, noise])
        labels = np.concatenate([labels, np.full(len(noise), HAZE)])
    return AnalyticScene(cloud, labels, scene.object_names, boxes)
