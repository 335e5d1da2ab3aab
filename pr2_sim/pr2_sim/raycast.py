"""A second renderer of the scenes, independent of MuJoCo: the objects' textured meshes,
ray-cast with Open3D and shaded by a model of its own.

The classifier learns from MuJoCo's OpenGL picture. Another renderer (the course's
Gazebo, a camera's own image pipeline) draws the same objects with other shading, light
and sensor noise, and the recognition should not depend on which one drew them. Here one
ray per pixel meets the objects' own meshes (``open3d.t.geometry.RaycastingScene``); a
hit takes its colour from the mesh's texture at the interpolated texture coordinates,
is lit by one directional light (Lambert diffuse, a Blinn-Phong highlight, a shadow ray
towards the light) plus ambient light, and the sensor adds depth noise that grows with
the square of the range (a structured-light camera's), colour noise and a gamma. The
furniture is drawn solid by solid as the layout describes it (a cylinder as a prism of its
outline, as the simulator builds it; a table without solids as its tops down to the floor),
the bins as their walls, and the course's haze is added as the simulator adds it. No robot
is drawn; the camera turns with the robot's world joint (``RayCamera.yaw``).

The result carries each camera point's object, as the simulator's frames do.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from pr2_perception.cloud import Cloud
from pr2_perception.occlusion import CameraImage

from . import furniture, robot
from .analytic import camera_rays, furniture_boxes, yaw_rotation
from .camera import HAZE, MAX_RANGE, MIN_RANGE, NOT_AN_OBJECT, reference_noise
from .objects import ObjectModel
from .scenes import Scene


@dataclass(frozen=True)
class RayCamera:
    """A pinhole camera at the PR2's head mount, and its sensor's noise."""

    width: int = 640
    height: int = 480
    hfov: float = 1.02
    """Horizontal field of view (rad); 1.02 is a Kinect's 58 degrees."""
    position: tuple[float, float, float] = robot.CAMERA_MOUNT_POSITION
    pitch: float = robot.CAMERA_MOUNT_PITCH
    yaw: float = 0.0
    """The robot's world-joint yaw (rad): the mount and the view turned about the world's
    vertical through the base, as the course's robot turns to see the side tables."""
    depth_noise: float = 0.0015
    """Standard deviation of the range (m) at 1 m; it grows with the range squared."""
    colour_noise: float = 3.0
    """Standard deviation of each colour channel (of 255)."""
    gamma: float = 1.0
    """The sensor's response: a channel c in 0..1 comes out as c ** (1 / gamma)."""

    @property
    def origin(self) -> np.ndarray:
        """The camera's position in the world: the mount turned by ``yaw``."""
        return yaw_rotation(self.yaw) @ np.asarray(self.position, np.float64)

    @property
    def image(self) -> CameraImage:
        """The camera's image in the world, as a CameraInfo and tf would give it: the pinhole
        model of ``camera_rays`` (pixel centres half a pixel in from the image's edges)."""
        focal = (self.width / 2) / np.tan(self.hfov / 2)
        right, up, forward = robot.camera_axes(self.pitch)
        pose = np.eye(4)
        pose[:3, :3] = yaw_rotation(self.yaw) @ np.column_stack([right, -up, forward])
        pose[:3, 3] = self.origin
        return CameraImage(self.width, self.height, focal, focal, (self.width - 1) / 2,
                           (self.height - 1) / 2, pose)


@dataclass(frozen=True)
class RayLight:
    """One directional light and the ambient light, as RGB in 0..1."""

    direction: tuple[float, float, float] = (0.3, 0.2, -1.0)
    """Where the light shines towards (need not be unit)."""
    colour: tuple[float, float, float] = (0.8, 0.8, 0.8)
    ambient: tuple[float, float, float] = (0.35, 0.35, 0.35)
    specular: float = 0.25
    shininess: float = 24.0


@dataclass(frozen=True)
class RayFrame:
    """A rendered frame: the camera points and the haze, each point's object (an index into
    ``names``, NOT_AN_OBJECT for furniture and floor, HAZE for haze), and the picture."""

    cloud: Cloud
    object_index: np.ndarray
    names: list[str]
    image: np.ndarray
    """(height, width, 3) uint8, black where no surface lies within range."""


@dataclass(frozen=True)
class _Mesh:
    vertices: np.ndarray  # (V, 3) float64, object frame
    triangles: np.ndarray  # (T, 3) int
    uvs: np.ndarray | None  # (T, 3, 2) texture coordinates of each corner
    texture: np.ndarray | None  # (H, W, 3) float64 in 0..1
    colour: np.ndarray  # (3,) in 0..1, for a mesh without a texture


@lru_cache(maxsize=32)
def _read_mesh(path: Path, texture: Path | None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None,
                                                          np.ndarray | None]:
    import open3d as o3d

    mesh = o3d.io.read_triangle_mesh(str(path), False)
    triangles = np.asarray(mesh.triangles)
    if len(triangles) == 0:
        raise ValueError(f"{path}: no triangles (an OBJ or STL mesh is needed)")
    uvs = np.asarray(mesh.triangle_uvs).reshape(-1, 3, 2) if mesh.has_triangle_uvs() else None
    image = None
    if texture is not None:
        image = np.asarray(o3d.io.read_image(str(texture)))
        if image.ndim == 2:
            image = np.repeat(image[:, :, None], 3, axis=2)
        image = image[:, :, :3].astype(np.float64) / 255.0
    return np.asarray(mesh.vertices, np.float64), triangles, uvs, image


def object_mesh(model: ObjectModel) -> _Mesh:
    """The object's drawn mesh in its object frame: the visual mesh (scaled, turned and
    offset as object.yaml says), or its collision box when it has none. A mesh without
    texture coordinates is drawn in the object's colour."""
    colour = np.asarray(model.rgba[:3], np.float64)
    if model.visual_mesh is None:
        return _convex_mesh(model.box_corners(), colour)
    vertices, triangles, uvs, texture = _read_mesh(model.visual_mesh, model.texture)
    vertices = (model.visual_scale * vertices) @ yaw_rotation(model.visual_yaw).T
    vertices = vertices + np.asarray(model.visual_offset)
    if uvs is None or texture is None:
        return _Mesh(vertices, triangles, None, None, colour)
    return _Mesh(vertices, triangles, uvs, texture, colour)


def _box_mesh(box) -> _Mesh:
    """An analytic renderer's box (its colour in 0..255)."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = (signs * np.asarray(box.size) / 2) @ np.asarray(box.rotation).T + np.asarray(box.centre)
    return _convex_mesh(corners, np.asarray(box.colour, np.float64) / 255.0)


def _convex_mesh(points: np.ndarray, colour) -> _Mesh:
    """The convex hull of (n, 3) corner points, in one colour (0..1)."""
    from scipy.spatial import ConvexHull

    return _Mesh(points, ConvexHull(points).simplices, None, None, np.asarray(colour[:3], np.float64))


def _solid_mesh(table: furniture.Table, solid: furniture.Solid) -> _Mesh:
    """One solid of a table in the world: a box, or a cylinder as the prism of its outline."""
    if solid.shape == "cylinder":
        outline = solid.outline()
    else:
        outline = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * np.asarray(solid.half)
    outline = outline + np.asarray(solid.centre)
    corners = np.concatenate([np.column_stack([outline, np.full(len(outline), z)])
                              for z in (solid.z0, solid.z1)])
    return _convex_mesh(corners @ yaw_rotation(table.yaw).T + (table.x, table.y, 0.0), table.rgba)


def _clutter_mesh(item: furniture.FloorClutter) -> _Mesh:
    angle = np.arange(64) * (2 * np.pi / 64)
    ring = np.column_stack([item.x + item.radius * np.cos(angle), item.y + item.radius * np.sin(angle)])
    return _convex_mesh(np.concatenate([np.column_stack([ring, np.full(64, z)]) for z in (0.0, item.height)]),
                        item.rgba)


def _furniture_meshes(layout: furniture.Layout) -> list[_Mesh]:
    """The tables (solid by solid where the layout gives solids), the bins and the floor
    clutter."""
    meshes = [_solid_mesh(table, solid) for table in layout.tables for solid in table.solids]
    plain = dataclasses.replace(layout, tables=tuple(t for t in layout.tables if not t.solids))
    meshes += [_box_mesh(box) for box in furniture_boxes(plain)]
    return meshes + [_clutter_mesh(item) for item in layout.clutter]


def _floor_mesh() -> _Mesh:
    half = MAX_RANGE + 1.0
    vertices = np.array([[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]])
    return _Mesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]), None, None,
                 np.asarray(furniture.FLOOR_GREY[:3], np.float64))


def _scene_meshes(scene: Scene, catalogue: dict[str, ObjectModel]) -> tuple[list[_Mesh], np.ndarray]:
    """Every drawn mesh in the world frame, and each one's object (its index in the scene,
    NOT_AN_OBJECT for furniture, bins and floor)."""
    meshes, owners = [], []
    for index, placed in enumerate(scene.objects):
        mesh = object_mesh(catalogue[placed.name])
        pose = Rotation.from_quat(placed.quaternion, scalar_first=True).as_matrix()
        meshes.append(dataclasses.replace(mesh, vertices=mesh.vertices @ pose.T + placed.position))
        owners.append(index)
    furniture_meshes = _furniture_meshes(scene.furniture) + [_floor_mesh()]
    return meshes + furniture_meshes, np.asarray(owners + [NOT_AN_OBJECT] * len(furniture_meshes))


def _albedo(meshes: list[_Mesh], geometry: np.ndarray, primitive: np.ndarray,
            barycentric: np.ndarray) -> np.ndarray:
    """(n, 3) surface colour in 0..1 of each hit (its mesh, triangle and barycentric
    coordinates): the texel at the interpolated texture coordinates, or the mesh's colour."""
    albedo = np.empty((len(geometry), 3))
    for g, mesh in enumerate(meshes):
        on = np.flatnonzero(geometry == g)
        if not len(on):
            continue
        if mesh.texture is None:
            albedo[on] = mesh.colour
            continue
        corners = mesh.uvs[primitive[on]]  # (k, 3, 2)
        u, v = barycentric[on, 0:1], barycentric[on, 1:2]
        uv = (1 - u - v) * corners[:, 0] + u * corners[:, 1] + v * corners[:, 2]
        height, width = mesh.texture.shape[:2]
        # Texture coordinates repeat; v runs up the image (OBJ's convention).
        column = np.clip((np.mod(uv[:, 0], 1.0) * width).astype(np.int64), 0, width - 1)
        row = np.clip(((1.0 - np.mod(uv[:, 1], 1.0)) * height).astype(np.int64), 0, height - 1)
        albedo[on] = mesh.texture[row, column]
    return albedo


def _shade(raycaster, surface: np.ndarray, normals: np.ndarray, rays: np.ndarray,
           albedo: np.ndarray, light: RayLight) -> np.ndarray:
    """(n, 3) light leaving each surface point towards the camera, in 0..1: ambient, Lambert
    diffuse and a Blinn-Phong highlight, the last two only where a ray towards the light
    meets nothing."""
    import open3d as o3d

    to_light = -np.asarray(light.direction, np.float64)
    to_light /= np.linalg.norm(to_light)
    starts = surface + normals * 1e-3  # just off the surface, or it would shadow itself
    shadow_rays = np.hstack([starts, np.broadcast_to(to_light, starts.shape)]).astype(np.float32)
    lit = ~raycaster.test_occlusions(o3d.core.Tensor(shadow_rays)).numpy()
    diffuse = np.clip(normals @ to_light, 0.0, None) * lit
    halfway = to_light - rays
    halfway /= np.linalg.norm(halfway, axis=1, keepdims=True)
    highlight = light.specular * np.clip(np.einsum("ij,ij->i", normals, halfway), 0.0, None) ** light.shininess
    colour = np.asarray(light.colour)
    return (albedo * (np.asarray(light.ambient) + diffuse[:, None] * colour)
            + (highlight * lit)[:, None] * colour)


def render(scene: Scene, catalogue: dict[str, ObjectModel], camera: RayCamera = RayCamera(),
           light: RayLight = RayLight(), *, haze: bool = True, seed: int = 0) -> RayFrame:
    """``scene`` (its furniture and objects) seen by ``camera`` under ``light``."""
    import open3d as o3d

    meshes, owners = _scene_meshes(scene, catalogue)
    raycaster = o3d.t.geometry.RaycastingScene()
    for mesh in meshes:
        raycaster.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                                o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    turn = yaw_rotation(camera.yaw)
    origin = camera.origin
    rays = camera_rays(camera.width, camera.height, origin, camera.pitch, camera.hfov) @ turn.T
    hits = raycaster.cast_rays(o3d.core.Tensor(
        np.hstack([np.broadcast_to(origin, rays.shape), rays]).astype(np.float32)))
    distance = hits["t_hit"].numpy().astype(np.float64)
    pixels = np.flatnonzero(np.isfinite(distance) & (distance >= MIN_RANGE) & (distance <= MAX_RANGE))
    geometry = hits["geometry_ids"].numpy()[pixels].astype(np.int64)
    normals = hits["primitive_normals"].numpy()[pixels].astype(np.float64)
    rays, distance = rays[pixels], distance[pixels]
    normals = np.where((np.einsum("ij,ij->i", normals, rays) > 0)[:, None], -normals, normals)
    albedo = _albedo(meshes, geometry, hits["primitive_ids"].numpy()[pixels].astype(np.int64),
                     hits["primitive_uvs"].numpy()[pixels].astype(np.float64))
    light_out = _shade(raycaster, origin + rays * distance[:, None], normals, rays, albedo, light)

    # The sensor: its tone response and colour noise; its range noisier with the square of
    # the distance (a structured-light camera's), along each pixel's ray.
    rng = np.random.default_rng(seed)
    colour = np.clip(light_out, 0.0, 1.0) ** (1.0 / camera.gamma) * 255.0
    colour += rng.normal(0.0, camera.colour_noise, colour.shape)
    rgb = np.clip(np.rint(colour), 0, 255).astype(np.uint8)
    noisy = distance + rng.normal(0.0, 1.0, distance.shape) * camera.depth_noise * distance ** 2
    cloud = Cloud((origin + rays * noisy[:, None]).astype(np.float32), rgb)
    image = np.zeros((camera.height * camera.width, 3), np.uint8)
    image[pixels] = rgb
    owner = owners[geometry]
    if haze:
        noise = reference_noise(cloud, np.random.default_rng(seed + 1))
        cloud = Cloud.concatenate([cloud, noise])
        owner = np.concatenate([owner, np.full(len(noise), HAZE)])
    return RayFrame(cloud, owner, scene.object_names, image.reshape(camera.height, camera.width, 3))
