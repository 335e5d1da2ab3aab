"""The working frame: rigid transforms of clouds, and auto-levelling a cloud that has no transform.

The filter works in a gravity-aligned frame (z up), because "above the table"
and "near-horizontal" only mean something there. A cloud arrives in any frame;
the caller gives the 4x4 transform into the working frame when it knows one
(tf, a camera pose). When it does not, :func:`auto_level` takes "up" from the
cloud itself: the normal of its dominant plane, turned toward the sensor.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import check_cloud, check_float, check_int
from .cloud import Cloud
from .segmentation import fit_plane

IDENTITY = np.eye(4)


def check_transform(transform, name: str = "transform") -> np.ndarray:
    """A finite 4x4 rigid transform (rotation part orthonormal, last row 0 0 0 1)."""
    matrix = np.asarray(transform, np.float64)
    if matrix.shape != (4, 4) or not np.isfinite(matrix).all():
        raise ValueError(f"{name} must be a finite 4x4 matrix, got shape {matrix.shape}")
    rotation = matrix[:3, :3]
    if (not np.allclose(matrix[3], (0, 0, 0, 1)) or not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-5)
            or np.linalg.det(rotation) < 0):
        raise ValueError(f"{name} must be a rigid transform (a rotation and a translation)")
    return matrix


def is_identity(transform) -> bool:
    return transform is None or np.allclose(transform, IDENTITY, atol=1e-9)


def transform_cloud(cloud: Cloud, transform) -> Cloud:
    """``cloud`` with every point mapped by the 4x4 ``transform`` (colours and weights kept)."""
    check_cloud(cloud)
    matrix = check_transform(transform)
    if is_identity(matrix):
        return cloud
    # float32 product: the points are float32 anyway, and it is twice as fast as float64.
    xyz = cloud.xyz @ matrix[:3, :3].T.astype(np.float32) + matrix[:3, 3].astype(np.float32)
    return Cloud(xyz, cloud.rgb, cloud.weight)


def transform_points(points, transform) -> np.ndarray:
    """(N, 3) points (or one 3-vector) mapped by ``transform``, float64."""
    matrix = check_transform(transform)
    points = np.asarray(points, np.float64)
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def rotation_onto_z(vector) -> np.ndarray:
    """The smallest rotation (3x3) that turns the unit ``vector`` onto +z (Rodrigues' formula)."""
    v = np.asarray(vector, np.float64)
    v = v / np.linalg.norm(v)
    axis = np.cross(v, (0.0, 0.0, 1.0))
    sine, cosine = np.linalg.norm(axis), v[2]
    if sine < 1e-12:
        # Already +z, or exactly -z: then half a turn about x.
        return np.eye(3) if cosine > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / sine
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + sine * cross + (1 - cosine) * cross @ cross


@dataclass(frozen=True)
class Levelling:
    """What :func:`auto_level` found and assumed.

    ``transform``: cloud frame -> working frame (a rotation about the cloud's
    origin, so the sensor stays where it was). ``up``: the working frame's +z
    in the cloud frame. ``tilt_deg``: how far ``up`` is from the nearest axis
    of the cloud frame (a camera optical frame's "up" is -y). ``assumption``:
    one line saying how the direction of ``up`` was decided.
    ``levelled`` is False when no plane could be fitted (the transform is then
    the identity).
    """

    transform: np.ndarray
    levelled: bool
    up: np.ndarray
    tilt_deg: float
    nearest_axis: str
    sensor_in_working: np.ndarray | None
    assumption: str


def auto_level(cloud: Cloud, distance_threshold: float = 0.01, iterations: int = 200, *,
               level_tolerance_deg: float = 10.0, sample_points: int = 20000,
               seed: int = 0) -> Levelling:
    """The rotation that makes the normal of ``cloud``'s dominant plane +z.

    The plane is a RANSAC fit with no angle constraint on a random sample of
    the camera points. Sampled camera points rather than a voxel grid on
    purpose: the dominant plane should be what the camera was aimed at, which
    pixels measure, while a voxel grid measures area and so favours whatever
    is far away (on the PCL mug scan the wall behind the table has 1.7 times
    the table's 2 cm voxels, but 0.4 times its pixels).

    The normal is turned toward the sensor, taken to be the cloud's origin (a
    camera sees a table's top from above). Exception: a cloud whose z axis is
    already within ``level_tolerance_deg`` of the plane's normal is taken as
    z-up (REP 103: world and base frames are z up, and their origin is often
    on the floor, below the table, so "toward the origin" would point down).
    """
    check_cloud(cloud)
    distance_threshold = check_float(distance_threshold, "distance_threshold", 0.0, 1.0, low_open=True)
    sample_points = check_int(sample_points, "sample_points", 3)
    level_tolerance_deg = check_float(level_tolerance_deg, "level_tolerance_deg", 0.0, 90.0)
    rng = np.random.default_rng(seed)
    sample = cloud if len(cloud) <= sample_points else cloud.select(
        np.sort(rng.choice(len(cloud), sample_points, replace=False)))
    if len(sample) >= 3:
        coefficients, inliers = fit_plane(sample, distance_threshold, iterations, normal_axis=None,
                                          seed=seed)
    if len(sample) < 3 or inliers.sum() < 3:
        return Levelling(IDENTITY.copy(), False, np.array([0.0, 0.0, 1.0]), 0.0, "+z", None,
                         "no plane found: the cloud's own z axis is taken as up")
    normal, offset = coefficients[:3], coefficients[3]
    if abs(normal[2]) >= np.cos(np.radians(level_tolerance_deg)):
        up = normal if normal[2] > 0 else -normal
        sensor = None
        assumption = (f"the cloud's z axis is within {level_tolerance_deg:g} deg of the dominant "
                      "plane's normal: the frame is taken as z-up (REP 103)")
    else:
        # The origin's signed distance from the plane is `offset`: make it positive.
        up = normal if offset >= 0 else -normal
        sensor = np.zeros(3)
        assumption = ("up = the dominant plane's normal, turned toward the sensor "
                      "(taken to be the cloud's origin)")
    rotation = rotation_onto_z(up)
    transform = np.eye(4)
    transform[:3, :3] = rotation
    axis = int(np.argmax(np.abs(up)))
    sign = "+" if up[axis] > 0 else "-"
    tilt = float(np.degrees(np.arccos(min(1.0, abs(up[axis])))))
    return Levelling(transform, True, up, tilt, sign + "xyz"[axis], sensor, assumption)
