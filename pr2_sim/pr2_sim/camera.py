"""The head RGB-D camera: headless MuJoCo rendering, back-projection and the noise model.

Each frame is rendered in two passes on one EGL context: a lit colour pass (shadows on,
multisampled as the model asks) and a segmentation pass whose colour buffer holds geom ids
and whose depth buffer gives the depth. Depth is back-projected to a world-frame XYZRGB
cloud in a compiled (Numba) pass.
A render and its back-projection make a ``View``; frames are made from a view with fresh
haze each time, so a scene that did not move need not be rendered again.

Pixel convention (the ROS/OpenCV one): u to the right, v down, integer coordinates at
pixel centres, so the principal point is ((W - 1) / 2, (H - 1) / 2) and fx = fy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np
from numba import njit

from pr2_perception.cloud import Cloud
from pr2_perception.filters import voxel_downsample
from pr2_perception.occlusion import CameraImage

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


def pixel_rays(intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel, row-major (H * W,) float32 each: x and y of the optical-frame point at unit
    depth, ((u - cx) / fx, (v - cy) / fy, 1). A pixel's point is its ray times its planar
    depth; the rays depend on the intrinsics only, so a camera computes them once. Kept as
    two flat columns: gathering the kept pixels' entries of a 1-D array is several times
    faster than gathering rows of an (H * W, 3) one."""
    u = (np.arange(intrinsics.width, dtype=np.float32) - np.float32(intrinsics.cx)) \
        / np.float32(intrinsics.fx)
    v = (np.arange(intrinsics.height, dtype=np.float32) - np.float32(intrinsics.cy)) \
        / np.float32(intrinsics.fy)
    shape = (intrinsics.height, intrinsics.width)
    return (np.broadcast_to(u[None, :], shape).reshape(-1),
            np.broadcast_to(v[:, None], shape).reshape(-1))


def ray_length_factor(intrinsics: Intrinsics) -> np.ndarray:
    """Per pixel (H, W): range / depth, to turn planar depth into distance from the camera."""
    u = (np.arange(intrinsics.width) - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height) - intrinsics.cy) / intrinsics.fy
    return np.sqrt(1.0 + u[None, :] ** 2 + v[:, None] ** 2).astype(np.float32)


@njit(cache=True, nogil=True)
def _back_project(depth, ray_factor, ray_x, ray_y, rgb, geoms, geom_objects, rotation, position,
                  min_range, max_range):
    """The kept pixels (range between ``min_range`` and ``max_range``) as world points: each
    pixel's cached ray times its planar depth, rotated and moved by the camera pose, with
    its colour and object id. Flat (H * W,) inputs in pixel order; float32 throughout, the
    whole-array NumPy formulation's result bit for bit. One pass counts the kept pixels,
    one fills them in: NumPy, gathering each column of the kept pixels separately, takes
    four times as long at 1024 x 576."""
    n = depth.shape[0]
    kept = 0
    for p in range(n):
        distance = depth[p] * ray_factor[p]
        if distance >= min_range and distance <= max_range:
            kept += 1
    pixels = np.empty(kept, np.int64)
    xyz = np.empty((kept, 3), np.float32)
    colours = np.empty((kept, 3), np.uint8)
    ids = np.empty(kept, np.int32)
    k = 0
    for p in range(n):
        planar = depth[p]
        distance = planar * ray_factor[p]
        if not (distance >= min_range and distance <= max_range):
            continue
        x, y = ray_x[p] * planar, ray_y[p] * planar
        for axis in range(3):
            xyz[k, axis] = (rotation[axis, 0] * x + rotation[axis, 1] * y
                            + rotation[axis, 2] * planar + position[axis])
            colours[k, axis] = rgb[p, axis]
        geom = geoms[p]
        ids[k] = geom_objects[geom if geom >= 0 else geom_objects.shape[0] - 1]
        pixels[k] = p
        k += 1
    return pixels, xyz, colours, ids


def compile_kernels() -> None:
    """Compile (or load from Numba's on-disk cache) the camera's kernels with the argument
    types a render passes them, so a simulator's first moving frame does not wait."""
    flat = np.ones(4, np.float32)
    _back_project(flat, flat, flat, flat, np.zeros((4, 3), np.uint8), np.zeros(4, np.int32),
                  np.zeros(1, np.int32), np.eye(3, dtype=np.float32), np.zeros(3, np.float32),
                  np.float32(0.0), np.float32(2.0))
    # The haze's voxel grid: dense for a small view, sparse for a whole room (more 2 cm
    # cells than a dense grid holds), as two points 10 m apart are.
    for far in (0.0, 10.0):
        voxel_copy(Cloud(np.array([[0.0, 0.0, 0.0], [far, far, far]], np.float32),
                         np.zeros((2, 3), np.uint8)))


def reference_noise(cloud: Cloud, rng: np.random.Generator, voxel: float = NOISE_VOXEL,
                    sigma: float = NOISE_SIGMA) -> Cloud:
    """The task's haze: the cloud voxel-downsampled at ``voxel`` (the perception core's
    voxel grid), each point displaced by N(0, sigma^2) on every axis, colours kept.
    Returned alone (callers append it). Haze points are single raw points to the
    perception stack, so they carry no voxel weights."""
    voxels = voxel_copy(cloud, voxel)
    return Cloud(displaced(voxels.xyz, rng, sigma), voxels.rgb)


def voxel_copy(cloud: Cloud, voxel: float = NOISE_VOXEL) -> Cloud:
    """The haze before its displacement: the perception core's voxel grid of the camera
    cloud at ``voxel`` (one point per occupied cube at the mean of its points, with their
    rounded mean colour, in voxel-index order), without weights: haze points are single
    raw points to the perception stack."""
    if cloud.weight is not None:
        raise ValueError("voxel_copy is for camera clouds, which carry no weights")
    voxels = voxel_downsample(cloud, voxel)
    return Cloud(voxels.xyz, voxels.rgb)


def displaced(xyz: np.ndarray, rng: np.random.Generator, sigma: float = NOISE_SIGMA,
              out: np.ndarray | None = None) -> np.ndarray:
    """``xyz`` (float32) plus a fresh N(0, sigma^2) draw per coordinate, into ``out`` if given.
    The only per-frame part of the haze: its voxel copy is the scene's, drawn once a render."""
    return np.add(xyz, rng.normal(0.0, sigma, size=xyz.shape).astype(np.float32), out=out)


class View:
    """One render of the scene, back-projected: everything in a frame that stays the same
    while nothing moves. The Simulator keeps it until a body, the head or the base moves,
    and builds each frame's cloud from it with fresh noise.

    Its arrays are shared by every frame made from it, so they are read-only.
    """

    def __init__(self, pose: CameraPose, intrinsics: Intrinsics, rgb: np.ndarray, depth: np.ndarray,
                 pixels: np.ndarray, cloud: Cloud, object_ids: np.ndarray):
        self.pose, self.intrinsics = pose, intrinsics
        self.rgb, self.depth, self.pixels, self.object_ids = rgb, depth, pixels, object_ids
        self.cloud = cloud
        for array in (rgb, depth, pixels, object_ids, cloud.xyz, cloud.rgb, pose.position,
                      pose.rotation):
            array.flags.writeable = False
        self._haze_voxels: Cloud | None = None

    @property
    def haze_voxels(self) -> Cloud:
        """The haze before its displacement: the camera cloud's voxel copy (made at the first
        noisy frame of this view, then reused: it depends on the geometry only)."""
        if self._haze_voxels is None:
            self._haze_voxels = voxel_copy(self.cloud, NOISE_VOXEL)
        return self._haze_voxels

    def frame(self, time: float, object_names: list[str], rng: np.random.Generator | None) -> "Frame":
        """A frame of this view at ``time``: the camera points and, unless ``rng`` is None,
        a freshly displaced haze (so no two noisy frames are the same)."""
        if rng is None:
            return Frame(self, Cloud.empty(), list(object_names), time)
        voxels = self.haze_voxels
        haze = Cloud(displaced(voxels.xyz, rng, NOISE_SIGMA), voxels.rgb)
        return Frame(self, haze, list(object_names), time)


@dataclass
class Frame:
    """One camera frame: the ``view``'s camera points and this frame's ``haze``.

    ``cloud`` is in the world frame: first the ``n_camera_points`` camera points (row-major
    pixel order), then the noise model's haze points. ``object_ids`` gives per point the
    index of the object in ``object_names`` it belongs to (from the segmentation render),
    NOT_AN_OBJECT for furniture/floor/robot and HAZE for noise points. Both are joined on
    first use only: the simulator node sends the view's points and the haze as they are
    (a 10 MB copy a frame saved). The image, depth, pixels and pose are the ``view``'s:
    frames of a scene that did not move share them.
    """

    view: View
    haze: Cloud
    object_names: list[str]
    time: float

    @cached_property
    def cloud(self) -> Cloud:
        if not len(self.haze):
            return self.view.cloud
        return Cloud.concatenate([self.view.cloud, self.haze])

    @cached_property
    def object_ids(self) -> np.ndarray:
        if not len(self.haze):
            return self.view.object_ids
        return np.concatenate([self.view.object_ids, np.full(len(self.haze), HAZE, np.int32)])

    @property
    def n_camera_points(self) -> int:
        return len(self.view.cloud)

    @property
    def rgb(self) -> np.ndarray:
        return self.view.rgb

    @property
    def depth(self) -> np.ndarray:
        return self.view.depth

    @property
    def pixels(self) -> np.ndarray:
        """(n_camera_points,) flat pixel index (v * width + u) of each camera point."""
        return self.view.pixels

    @property
    def intrinsics(self) -> Intrinsics:
        return self.view.intrinsics

    @property
    def pose(self) -> CameraPose:
        return self.view.pose

    @property
    def camera_cloud(self) -> Cloud:
        """The camera points without the haze (the view's read-only arrays)."""
        return self.view.cloud

    @property
    def camera_image(self) -> CameraImage:
        """Where the image lies in the world, as the camera's CameraInfo and tf give it."""
        intrinsics, pose = self.intrinsics, np.eye(4)
        pose[:3, :3], pose[:3, 3] = self.pose.rotation, self.pose.position
        return CameraImage(intrinsics.width, intrinsics.height, intrinsics.fx, intrinsics.fy,
                           intrinsics.cx, intrinsics.cy, pose)


def _no_gl_context(error: Exception) -> RuntimeError:
    """The one-line error for a camera that gets no OpenGL context: the kind MUJOCO_GL chose
    when mujoco was first imported (pr2_sim sets egl unless told otherwise: headless, on
    any GPU or Mesa's software renderer) could not make one, e.g. glfw without a display."""
    chosen = mujoco.GLContext.__module__.rpartition(".")[2]
    return RuntimeError(f"cannot render the camera with a {chosen} OpenGL context ({error}); "
                        f"headless, set MUJOCO_GL=egl before anything imports mujoco (pr2_sim "
                        f"does when it is imported first)")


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
        try:
            self._gl = mujoco.GLContext(width, height)
            with self._gl.as_current():
                self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
                mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        except (mujoco.FatalError, RuntimeError, ImportError) as error:
            raise _no_gl_context(error) from None
        self._segment_context = self._single_sample_context()
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = self.camera_id
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._ray_factor = ray_length_factor(self.intrinsics)
        self._ray_x, self._ray_y = pixel_rays(self.intrinsics)
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._ids = np.empty((height, width, 3), np.uint8)
        self._zbuffer = np.empty((height, width), np.float32)
        compile_kernels()  # at start-up, not in the first moving frame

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

    def _single_sample_context(self) -> mujoco.MjrContext:
        """A second MjrContext for the segmentation pass: no multisampling, no shadow map.

        mjr_render turns multisampling off for a segmentation pass (ids must not be blended
        at edges), so every sample of a pixel gets the pixel-centre id and depth, and the ids
        and depth equal a single-sample buffer's bit for bit (test_sim_camera checks it);
        writing and resolving the model's 4 samples per pixel only made the pass cost about
        twice as much on the software renderer. The pass draws no shadows, so it needs no
        shadow map."""
        context = self.context(offsamples=0, shadowsize=0)
        context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        return context

    def context(self, offsamples: int, shadowsize: int) -> mujoco.MjrContext:
        """A rendering context on this camera's EGL context with its own offscreen buffer of
        ``offsamples`` samples per pixel and a ``shadowsize`` shadow map (0: none, so no
        shadows), the caller's to free. The model is the simulator's own: its settings are
        restored at once."""
        model = self.model
        quality = model.vis.quality
        saved = quality.offsamples, quality.shadowsize
        quality.offsamples, quality.shadowsize = offsamples, shadowsize
        try:
            with self._gl.as_current():
                context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50)
                mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, context)
        finally:
            quality.offsamples, quality.shadowsize = saved
        return context

    def free(self, context: mujoco.MjrContext) -> None:
        """Free a context made by ``context``."""
        with self._gl.as_current():
            context.free()

    def draw(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8, planar depth (H, W) float32 metres and geom id (H, W) int32
        (-1: background) of the last ``update``."""
        rgb = self.colour_pass()
        depth, geoms = self.segmentation_pass()
        return rgb, depth, geoms

    def colour_pass(self, context: mujoco.MjrContext | None = None) -> np.ndarray:
        """RGB (H, W, 3) uint8 of the last ``update``: the lit pass (shadows, multisampling),
        with the camera's own context or ``context`` (see ``context``: to compare settings)."""
        context = self._context if context is None else context
        with self._gl.as_current():
            # Each context renders into its own offscreen buffer: bind it before its pass.
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, context)
            mujoco.mjr_render(self._rect, self._scene, context)
            mujoco.mjr_readPixels(self._rgb, None, self._rect, context)
        return np.flipud(self._rgb).copy()  # OpenGL rows start at the bottom

    def segmentation_pass(self) -> tuple[np.ndarray, np.ndarray]:
        """Planar depth (H, W) float32 metres and geom id (H, W) int32 (-1: background) of
        the last ``update``, from the single-sample segmentation pass."""
        with self._gl.as_current():
            self._segment(self._segment_context)
        depth = self._linear_depth(np.flipud(self._zbuffer))
        table = self._segid_to_geom()
        colour = np.flipud(self._ids)
        if len(table) <= 256:
            # Segmentation colours encode (scene geom index + 1) little-endian in R, G, B:
            # with fewer than 256 scene geoms G and B are 0, and the red byte is the index.
            segid = colour[..., 0]
        else:
            colour = colour.astype(np.int32)
            segid = colour[..., 0] | (colour[..., 1] << 8) | (colour[..., 2] << 16)
        return depth, table[segid]

    def _segment(self, context: mujoco.MjrContext) -> None:
        """The segmentation pass of the last ``update`` with ``context`` into the id and depth
        buffers (call with the GL context current)."""
        flags = self._scene.flags
        saved = flags[mujoco.mjtRndFlag.mjRND_SEGMENT], flags[mujoco.mjtRndFlag.mjRND_IDCOLOR]
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, context)
            mujoco.mjr_render(self._rect, self._scene, context)
            mujoco.mjr_readPixels(self._ids, self._zbuffer, self._rect, context)
        finally:
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT], flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = saved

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
        return self.view(pose, rgb, depth, geoms, geom_to_object).frame(time, object_names, rng)

    def view(self, pose: CameraPose, rgb: np.ndarray, depth: np.ndarray, geoms: np.ndarray,
             geom_to_object: np.ndarray) -> View:
        """Back-project a drawn frame; ``geom_to_object`` maps geom id to object index or -1."""
        # Background pixels have geom -1, which indexes the appended NOT_AN_OBJECT.
        geom_objects = np.append(geom_to_object, NOT_AN_OBJECT).astype(np.int32)
        pixels, xyz, colours, ids = _back_project(
            depth.reshape(-1), self._ray_factor.reshape(-1), self._ray_x, self._ray_y,
            rgb.reshape(-1, 3), geoms.reshape(-1).astype(np.int32), geom_objects,
            pose.rotation.astype(np.float32), pose.position.astype(np.float32),
            np.float32(self.min_range), np.float32(self.max_range))
        return View(pose, self.intrinsics, rgb, depth, pixels, Cloud(xyz, colours), ids)

    def close(self) -> None:
        if self._gl is not None:
            with self._gl.as_current():
                self._context.free()
                self._segment_context.free()
            self._gl.free()
            self._gl = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
