"""The head RGB-D camera: headless MuJoCo rendering, back-projection and the noise model.

Each frame is rendered in two passes on one EGL context: a lit colour pass (shadows on)
and a segmentation pass whose colour buffer holds geom ids and whose depth buffer gives
the depth. Depth is back-projected to a world-frame XYZRGB cloud with whole-array numpy.

Pixel convention (the ROS/OpenCV one): u to the right, v down, integer coordinates at
pixel centres, so the principal point is ((W - 1) / 2, (H - 1) / 2) and fx = fy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from pr2_perception.cloud import Cloud
from pr2_perception.filters import voxel_downsample

WIDTH, HEIGHT = 1024, 576
HORIZONTAL_FOV = 1.5
MIN_RANGE, MAX_RANGE = 0.5, 4.5
NOISE_VOXEL = 0.02
NOISE_SIGMA = 0.025
NOT_AN_OBJECT = -1
"""Object id of camera points on furniture, floor or robot."""
HAZE = -2
"""Object id of the noise model's displaced points."""


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @staticmethod
    def from_fovy(width: int, height: int, fovy_deg: float) -> "Intrinsics":
        focal = (height / 2) / math.tan(math.radians(fovy_deg) / 2)
        return Intrinsics(width, height, focal, focal, (width - 1) / 2, (height - 1) / 2)

    @property
    def horizontal_fov(self) -> float:
        return 2 * math.atan((self.width / 2) / self.fx)

    def matrix(self) -> np.ndarray:
        """The 3x3 K matrix (as in sensor_msgs/CameraInfo)."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass(frozen=True)
class CameraPose:
    """Camera pose in the world: ``position`` and ``rotation`` whose columns are the
    optical frame's axes (x right, y down, z forward) in world coordinates."""

    position: np.ndarray
    rotation: np.ndarray

    def world_to_optical(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=float) - self.position) @ self.rotation

    def optical_to_world(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, dtype=float) @ self.rotation.T + self.position


def project(points_world: np.ndarray, intrinsics: Intrinsics, pose: CameraPose) -> np.ndarray:
    """Pixel coordinates (N, 2) as (u, v) and the depth (N,) of world points."""
    optical = pose.world_to_optical(np.atleast_2d(points_world))
    z = optical[:, 2]
    u = intrinsics.fx * optical[:, 0] / z + intrinsics.cx
    v = intrinsics.fy * optical[:, 1] / z + intrinsics.cy
    return np.stack([u, v], axis=1), z


def back_project(depth: np.ndarray, intrinsics: Intrinsics, pose: CameraPose) -> np.ndarray:
    """World points (H, W, 3) of a planar depth image (metres along the optical axis)."""
    h, w = depth.shape
    u = (np.arange(w, dtype=np.float32) - np.float32(intrinsics.cx)) / np.float32(intrinsics.fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(intrinsics.cy)) / np.float32(intrinsics.fy)
    optical = np.empty((h, w, 3), dtype=np.float32)
    optical[..., 0] = u[None, :] * depth
    optical[..., 1] = v[:, None] * depth
    optical[..., 2] = depth
    rotation = pose.rotation.astype(np.float32)
    return optical @ rotation.T + pose.position.astype(np.float32)


def ray_length_factor(intrinsics: Intrinsics) -> np.ndarray:
    """Per pixel (H, W): range / depth, to turn planar depth into distance from the camera."""
    u = (np.arange(intrinsics.width) - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height) - intrinsics.cy) / intrinsics.fy
    return np.sqrt(1.0 + u[None, :] ** 2 + v[:, None] ** 2).astype(np.float32)


def reference_noise(cloud: Cloud, rng: np.random.Generator, voxel: float = NOISE_VOXEL,
                    sigma: float = NOISE_SIGMA) -> Cloud:
    """The task's haze: the cloud voxel-downsampled at ``voxel`` (the perception core's
    voxel grid), each point displaced by N(0, sigma^2) on every axis, colours kept.
    Returned alone (callers append it). Haze points are single raw points to the
    perception stack, so they carry no voxel weights."""
    voxels = voxel_downsample(cloud, voxel)
    return Cloud(voxels.xyz + rng.normal(0.0, sigma, size=voxels.xyz.shape).astype(np.float32), voxels.rgb)


@dataclass
class Frame:
    """One camera frame.

    ``cloud`` is in the world frame: first the ``n_camera_points`` camera points (row-major
    pixel order), then the noise model's haze points. ``object_ids`` gives per point the
    index of the object in ``object_names`` it belongs to (from the segmentation render),
    NOT_AN_OBJECT for furniture/floor/robot and HAZE for noise points.
    """

    cloud: Cloud
    object_ids: np.ndarray
    object_names: list[str]
    n_camera_points: int
    rgb: np.ndarray
    depth: np.ndarray
    pixels: np.ndarray
    """(n_camera_points,) flat pixel index (v * width + u) of each camera point."""
    intrinsics: Intrinsics
    pose: CameraPose
    time: float

    @property
    def camera_cloud(self) -> Cloud:
        """The camera points without the haze."""
        return self.cloud.select(slice(0, self.n_camera_points))


class RGBDCamera:
    """Renders a named MuJoCo camera of ``model`` headless and turns frames into clouds.

    Not thread-safe by itself: the caller serialises ``render`` with physics stepping
    (the Simulator holds its lock around it). The EGL context is made current only for
    the duration of a render, so any thread may call it.
    """

    def __init__(self, model: mujoco.MjModel, camera: str = "head_rgbd", width: int = WIDTH,
                 height: int = HEIGHT, shadows: bool = True, min_range: float = MIN_RANGE,
                 max_range: float = MAX_RANGE):
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(f"{width}x{height} exceeds the model's offscreen buffer "
                             f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}")
        self.model = model
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.camera_id < 0:
            raise ValueError(f"the model has no camera named {camera!r}")
        self.intrinsics = Intrinsics.from_fovy(width, height, float(model.cam_fovy[self.camera_id]))
        self.min_range, self.max_range = min_range, max_range
        self._gl = mujoco.GLContext(width, height)
        with self._gl.as_current():
            self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
            self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = self.camera_id
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._ray_factor = ray_length_factor(self.intrinsics)
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._ids = np.empty((height, width, 3), np.uint8)
        self._zbuffer = np.empty((height, width), np.float32)

    @property
    def width(self) -> int:
        return self.intrinsics.width

    @property
    def height(self) -> int:
        return self.intrinsics.height

    def pose(self, data: mujoco.MjData) -> CameraPose:
        # MuJoCo's camera frame is x right, y up, looking along -z; the optical frame flips y, z.
        mj_axes = data.cam_xmat[self.camera_id].reshape(3, 3)
        rotation = mj_axes * np.array([1.0, -1.0, -1.0])
        return CameraPose(data.cam_xpos[self.camera_id].copy(), rotation)

    def update(self, data: mujoco.MjData) -> tuple[CameraPose, float]:
        """Snapshot the scene for drawing. The only step that reads ``data`` (hold the
        physics lock for it); ``draw`` can then run while physics steps on."""
        mujoco.mjv_updateScene(self.model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        return self.pose(data), float(data.time)

    def draw(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8, planar depth (H, W) float32 metres and geom id (H, W) int32
        (-1: background) of the last ``update``."""
        with self._gl.as_current():
            mujoco.mjr_render(self._rect, self._scene, self._context)
            mujoco.mjr_readPixels(self._rgb, None, self._rect, self._context)
            flags = self._scene.flags
            saved = flags[mujoco.mjtRndFlag.mjRND_SEGMENT], flags[mujoco.mjtRndFlag.mjRND_IDCOLOR]
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
            flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
            try:
                mujoco.mjr_render(self._rect, self._scene, self._context)
                mujoco.mjr_readPixels(self._ids, self._zbuffer, self._rect, self._context)
            finally:
                flags[mujoco.mjtRndFlag.mjRND_SEGMENT], flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = saved
        # OpenGL rows start at the bottom.
        rgb = np.flipud(self._rgb).copy()
        depth = self._linear_depth(np.flipud(self._zbuffer))
        ids = np.flipud(self._ids).astype(np.int32)
        segid = ids[..., 0] | (ids[..., 1] << 8) | (ids[..., 2] << 16)
        return rgb, depth, self._segid_to_geom()[segid]

    def render(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``update`` then ``draw``."""
        self.update(data)
        return self.draw()

    def _segid_to_geom(self) -> np.ndarray:
        """Lookup from segmentation colour (scene geom index + 1, 0 = background) to geom id."""
        n = self._scene.ngeom
        table = np.full(n + 1, -1, dtype=np.int32)
        geoms = self._scene.geoms
        for i in range(n):
            geom = geoms[i]
            if geom.segid >= 0 and geom.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                table[geom.segid + 1] = geom.objid
        return table

    def _linear_depth(self, zbuffer: np.ndarray) -> np.ndarray:
        # Reverse-Z perspective depth buffer back to metres along the optical axis.
        extent = self.model.stat.extent
        near = np.float32(self.model.vis.map.znear * extent)
        far = np.float32(self.model.vis.map.zfar * extent)
        c_coef = -(far + near) / (far - near)
        d_coef = -(np.float32(2) * far * near) / (far - near)
        c_coef = np.float32(-0.5) * c_coef - np.float32(0.5)
        d_coef = np.float32(-0.5) * d_coef
        return (d_coef / (zbuffer.astype(np.float64) + c_coef)).astype(np.float32)

    def frame(self, data: mujoco.MjData, geom_to_object: np.ndarray, object_names: list[str],
              rng: np.random.Generator | None) -> Frame:
        """Render and build the cloud; ``rng`` None turns the noise model off."""
        pose, time = self.update(data)
        rgb, depth, geoms = self.draw()
        return self.make_frame(pose, time, rgb, depth, geoms, geom_to_object, object_names, rng)

    def make_frame(self, pose: CameraPose, time: float, rgb: np.ndarray, depth: np.ndarray,
                   geoms: np.ndarray, geom_to_object: np.ndarray, object_names: list[str],
                   rng: np.random.Generator | None) -> Frame:
        """Back-project a drawn frame; ``geom_to_object`` maps geom id to object index or -1."""
        distance = depth * self._ray_factor
        keep = ((distance >= self.min_range) & (distance <= self.max_range)).reshape(-1)
        pixels = np.flatnonzero(keep)
        xyz = back_project(depth, self.intrinsics, pose).reshape(-1, 3)[pixels]
        colours = rgb.reshape(-1, 3)[pixels]
        flat_geoms = geoms.reshape(-1)[pixels]
        ids = np.where(flat_geoms >= 0, geom_to_object[np.maximum(flat_geoms, 0)], NOT_AN_OBJECT)
        camera_cloud = Cloud(xyz, colours)
        clouds, id_parts = [camera_cloud], [ids.astype(np.int32)]
        if rng is not None:
            haze = reference_noise(camera_cloud, rng)
            clouds.append(haze)
            id_parts.append(np.full(len(haze), HAZE, np.int32))
        return Frame(Cloud.concatenate(clouds), np.concatenate(id_parts), list(object_names),
                     len(camera_cloud), rgb, depth, pixels, self.intrinsics, pose, time)

    def close(self) -> None:
        if self._gl is not None:
            with self._gl.as_current():
                self._context.free()
            self._gl.free()
            self._gl = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
