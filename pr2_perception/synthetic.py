"""Synthetic tabletop clouds for tests and benchmarks (no simulator needed).

A small analytic ray caster renders the reference scene (front table, side
tables, dropboxes, floor, objects as their collision boxes with textured
faces) through the PR2 torso camera of the reference facts: 1024 * 576 pixels,
horizontal field of view 1.5 rad, at (0.015, 0.022, 1.39) pitched down
0.75 rad, points kept between 0.5 and 4.5 m. The "haze" of the task is then
added: a 2 cm voxel copy of the cloud with every point displaced by Gaussian
noise of sigma 2.5 cm on each axis.

The result carries ground truth (object index per point, haze flag), so tests
can check what each filter kept and dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cloud import Cloud
from .filters import voxel_downsample

CAMERA_POSITION = (0.015, 0.022, 1.39)
CAMERA_PITCH = 0.75
CAMERA_HFOV = 1.5
CAMERA_SIZE = (1024, 576)
RANGE = (0.5, 4.5)
SUN_DIRECTION = np.array([-0.5, 0.1, -0.9]) / np.linalg.norm([-0.5, 0.1, -0.9])

_WHITE = (224, 224, 224)
_GREY = (128, 128, 128)
_NAVY = (32, 32, 96)
_RED = (224, 32, 32)
_DARK_RED = (96, 32, 32)

# name: (collision box size, box offset (x, y, z) in the object frame, box yaw,
#        dominant colours (rgb, share)); from the reference facts.
OBJECTS: dict[str, tuple] = {
    "biscuits": ((0.19, 0.06, 0.15), (0.015, 0.01, 0.075), 2.2,
                 [((32, 96, 224), 64), (_NAVY, 13), (_WHITE, 12), ((32, 224, 224), 4)]),
    "book": ((0.13, 0.02, 0.206), (0.0, 0.0, 0.103), 2.3,
             [((160, 224, 32), 45), (_GREY, 20), (_WHITE, 15), (_DARK_RED, 15)]),
    "eraser": ((0.135, 0.06, 0.05), (0.02, 0.02, 0.02), -0.95,
               [(_NAVY, 41), (_WHITE, 25), ((32, 160, 160), 18), ((160, 224, 224), 9)]),
    "glue": ((0.054, 0.032, 0.133), (0.0, 0.0, 0.067), -0.95,
             [(_WHITE, 79), ((192, 192, 192), 9), (_RED, 7)]),
    "snacks": ((0.165, 0.06, 0.235), (0.04, 0.02, 0.117), 2.1,
               [((160, 32, 32), 67), (_WHITE, 11), ((224, 160, 160), 6), ((224, 128, 32), 5)]),
    "soap": ((0.14, 0.065, 0.10), (0.02, 0.002, 0.05), -1.05,
             [(_WHITE, 57), (_RED, 23), ((32, 32, 224), 15)]),
    "soap2": ((0.065, 0.04, 0.105), (-0.002, 0.005, 0.05), -1.0,
              [(_DARK_RED, 38), ((160, 160, 224), 32), (_WHITE, 20)]),
    "sticky_notes": ((0.043, 0.055, 0.12), (0.0, 0.0, 0.06), 0.68,
                     [((224, 224, 32), 66), (_WHITE, 18), (_GREY, 5)]),
}

# Object origin poses (x, y, z, yaw) of the three test scenes.
SCENES: dict[int, list[tuple[str, tuple[float, float, float, float]]]] = {
    1: [("biscuits", (0.54, -0.24, 0.61, -0.8)), ("soap", (0.56, 0.0, 0.61, -1.35)),
        ("soap2", (0.46, 0.22, 0.6125, 0.0))],
    2: [("biscuits", (0.57, -0.246, 0.61, -0.82)), ("book", (0.59, 0.28, 0.61, 0.0)),
        ("glue", (0.634, 0.132, 0.6095, 0.0)), ("soap", (0.56, 0.0, 0.61, 0.0)),
        ("soap2", (0.46, 0.225, 0.6125, 0.0))],
    3: [("biscuits", (0.59, -0.23, 0.61, 0.0)), ("book", (0.5, 0.08, 0.61, -1.76)),
        ("eraser", (0.6, 0.2655, 0.615, 0.0)), ("glue", (0.6199, 0.1301, 0.6095, 0.0)),
        ("snacks", (0.4176, -0.3612, 0.61, 0.0)), ("soap", (0.68, 0.0, 0.61, 0.1)),
        ("soap2", (0.46, -0.05, 0.6125, -1.57)), ("sticky_notes", (0.45, 0.22, 0.61, 0.0))],
}


@dataclass(frozen=True)
class Box:
    """An oriented box: centre, full size, yaw about z, and either one colour or a palette."""

    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0
    colour: tuple[int, int, int] = (77, 77, 77)
    palette: tuple | None = None  # ((rgb, share), ...) textured in 1.5 cm patches
    label: int = -1  # object index, -1 for furniture


@dataclass(frozen=True)
class SyntheticScene:
    cloud: Cloud
    object_index: np.ndarray  # (N,) int: index into ``names``, -1 furniture/floor, -2 haze
    names: list[str]
    boxes: list[Box]

    @property
    def is_haze(self) -> np.ndarray:
        return self.object_index == -2


def furniture() -> list[Box]:
    grey = (77, 77, 77)
    boxes = [
        Box((0.6, 0.0, 0.305), (0.54, 0.914, 0.61), 0.0, grey),
        Box((0.0, 0.7, 0.305), (0.54, 0.914, 0.61), 1.57, grey),
        Box((0.0, -0.7, 0.305), (0.54, 0.914, 0.61), 1.57, grey),
    ]
    for y, colour in ((0.71, (178, 0, 51)), (-0.71, (0, 178, 178))):
        # Open-top bin, 0.3 (along world y) * 0.6 (along world x) * 0.2, base at z = 0.605.
        wall = 0.01
        boxes += [
            Box((0.0, y, 0.605 + wall / 2), (0.6, 0.3, wall), 0.0, colour),
            Box((0.3 - wall / 2, y, 0.705), (wall, 0.3, 0.2), 0.0, colour),
            Box((-0.3 + wall / 2, y, 0.705), (wall, 0.3, 0.2), 0.0, colour),
            Box((0.0, y + 0.15 - wall / 2, 0.705), (0.6, wall, 0.2), 0.0, colour),
            Box((0.0, y - 0.15 + wall / 2, 0.705), (0.6, wall, 0.2), 0.0, colour),
        ]
    return boxes


def object_box(name: str, pose, label: int) -> Box:
    size, offset, box_yaw, palette = OBJECTS[name]
    x, y, z, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    centre = (x + c * offset[0] - s * offset[1], y + s * offset[0] + c * offset[1], z + offset[2])
    return Box(centre, size, yaw + box_yaw, palette=tuple(palette), label=label)


def camera_rays(width: int, height: int, position=CAMERA_POSITION, pitch=CAMERA_PITCH,
                hfov=CAMERA_HFOV) -> np.ndarray:
    """Unit ray directions (height * width, 3) in the world, row-major from the top-left pixel."""
    focal = (width / 2) / np.tan(hfov / 2)
    forward = np.array([np.cos(pitch), 0.0, -np.sin(pitch)])
    up = np.array([np.sin(pitch), 0.0, np.cos(pitch)])
    right = np.array([0.0, -1.0, 0.0])
    u = (np.arange(width) + 0.5 - width / 2) / focal
    v = (np.arange(height) + 0.5 - height / 2) / focal
    rays = (forward[None, None] + u[None, :, None] * right[None, None]
            - v[:, None, None] * up[None, None])
    rays = rays.reshape(-1, 3)
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def _intersect_box(origin, rays, box: Box):
    """Distance to the box along each ray (inf on a miss) and the local hit normal axis/sign."""
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    to_local = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    o = to_local @ (np.asarray(origin) - np.asarray(box.centre))
    d = rays @ to_local.T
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
    cell = np.floor(local / 0.015).astype(np.int64)
    h = (cell[:, 0] * 73856093) ^ (cell[:, 1] * 19349663) ^ (cell[:, 2] * 83492791) ^ (seed * 2654435761)
    u = (h % 10007) / 10007.0
    return colours[np.searchsorted(cumulative, u).clip(0, len(colours) - 1)]


def render(boxes, width: int = CAMERA_SIZE[0], height: int = CAMERA_SIZE[1], *, floor: bool = True,
           position=CAMERA_POSITION, pitch=CAMERA_PITCH, colour_noise: float = 4.0,
           seed: int = 0):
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
        best_box[closer] = -2
    keep = (best >= RANGE[0]) & (best <= RANGE[1])
    rays, best, best_box = rays[keep], best[keep], best_box[keep]
    best_axis, best_sign = best_axis[keep], best_sign[keep]
    xyz = origin + rays * best[:, None]
    rgb = np.zeros_like(xyz)
    normal = np.zeros_like(xyz)
    labels = np.full(len(xyz), -1)
    normal[best_box == -2] = (0.0, 0.0, 1.0)
    rgb[best_box == -2] = 46
    for i, box in enumerate(boxes):
        on = best_box == i
        if not on.any():
            continue
        c, s = np.cos(box.yaw), np.sin(box.yaw)
        local_normal = np.zeros((on.sum(), 3))
        local_normal[np.arange(on.sum()), best_axis[on]] = best_sign[on]
        normal[on] = local_normal @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        if box.palette:
            rel = xyz[on] - box.centre
            local = rel @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            rgb[on] = _palette_colour(local + np.asarray(box.size) / 2, box.palette, i)
        else:
            rgb[on] = box.colour
        labels[on] = box.label
    shade = 0.4 + 0.8 * np.clip(-(normal @ SUN_DIRECTION), 0.0, None)
    rgb = rgb * np.clip(shade, 0.0, 1.25)[:, None] / 1.1 + rng.normal(0, colour_noise, rgb.shape)
    cloud = Cloud(xyz.astype(np.float32), np.clip(np.rint(rgb), 0, 255).astype(np.uint8))
    return cloud, labels


def add_haze(cloud: Cloud, *, leaf: float = 0.02, sigma: float = 0.025, seed: int = 0) -> Cloud:
    """The task's noise: a ``leaf`` voxel copy displaced by N(0, sigma) per axis (colours kept)."""
    rng = np.random.default_rng(seed)
    haze = voxel_downsample(cloud, leaf)
    return Cloud(haze.xyz + rng.normal(0.0, sigma, haze.xyz.shape).astype(np.float32), haze.rgb)


def tabletop_scene(objects=1, *, width: int = CAMERA_SIZE[0], height: int = CAMERA_SIZE[1],
                   haze: bool = True, with_furniture: bool = True, seed: int = 0) -> SyntheticScene:
    """Render a test scene (1, 2, 3) or a list of ``(name, (x, y, z, yaw))`` objects."""
    placed = SCENES[objects] if isinstance(objects, int) else list(objects)
    names = [name for name, _ in placed]
    boxes = [object_box(name, pose, i) for i, (name, pose) in enumerate(placed)]
    if with_furniture:
        boxes = furniture() + boxes
    cloud, labels = render(boxes, width, height, seed=seed, floor=with_furniture)
    if haze:
        noise = add_haze(cloud, seed=seed + 1)
        cloud = Cloud.concatenate([cloud, noise])
        labels = np.concatenate([labels, np.full(len(noise), -2)])
    return SyntheticScene(cloud, labels, names, boxes)


def plane_grid(x_range, y_range, z: float, spacing: float, colour=(77, 77, 77)) -> Cloud:
    """A horizontal rectangle of points on a regular grid."""
    xs = np.arange(x_range[0], x_range[1] + spacing / 2, spacing)
    ys = np.arange(y_range[0], y_range[1] + spacing / 2, spacing)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    xyz = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)
    return Cloud(xyz.astype(np.float32), np.broadcast_to(np.asarray(colour, np.uint8), xyz.shape))


def box_surface(centre, size, spacing: float, face_colours=None, yaw: float = 0.0) -> Cloud:
    """Points on a box's top and four sides (not its bottom) on a regular grid.

    ``face_colours``: six RGB triples for the faces -x, +x, -y, +y, -z (unused), +z.
    """
    face_colours = face_colours or [(200, 40, 40), (40, 200, 40), (40, 40, 200),
                                    (200, 200, 40), (0, 0, 0), (200, 40, 200)]
    half = np.asarray(size, np.float64) / 2
    parts, colours = [], []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        grids = [np.arange(-half[a], half[a] + spacing / 2, spacing) for a in others]
        g0, g1 = np.meshgrid(*grids, indexing="ij")
        for sign_index, sign in enumerate((-1.0, 1.0)):
            if axis == 2 and sign < 0:
                continue  # the bottom rests on the table
            face = np.empty((g0.size, 3))
            face[:, axis] = sign * half[axis]
            face[:, others[0]] = g0.ravel()
            face[:, others[1]] = g1.ravel()
            parts.append(face)
            colours.append(np.broadcast_to(np.asarray(face_colours[2 * axis + sign_index]),
                                           face.shape))
    xyz = np.concatenate(parts)
    c, s = np.cos(yaw), np.sin(yaw)
    xyz = xyz @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) + np.asarray(centre)
    # Edge points are shared by two faces: keep one copy of each.
    _, first = np.unique(np.round(xyz / (spacing / 4)).astype(np.int64), axis=0, return_index=True)
    first.sort()
    return Cloud(xyz[first].astype(np.float32), np.concatenate(colours)[first].astype(np.uint8))
