"""Oriented bounding boxes of object clouds, for detections that carry a box.

An object stands on its support surface, so its box keeps one axis along the surface's
normal (z, up, in the working frame) and turns only about it: the other two axes are
those of the minimum-area rectangle around the points' footprint on the surface. That is
what a grasp or a collision check of a standing object wants, and unlike a free 3-D fit
it does not tip over when one side of the object is hidden from the camera.

The rectangle comes from the footprint's convex hull: the minimum-area rectangle has a
side along one of the hull's edges (Freeman and Shapira, 1975), so every edge direction
is tried at once as a matrix of projections.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from pr2_perception.support import _hull_candidates
from pr2_perception.transforms import quaternion_from_matrix

UP = (0.0, 0.0, 1.0)
TRIM = 0.005


@dataclass(frozen=True)
class OrientedBox:
    """A box: ``center`` (3,), ``rotation`` (3, 3) whose columns are the box's axes in the
    cloud's frame, and ``size`` (3,), its full extents along those axes.

    The third axis is the one the box was fitted about; the first is the footprint's
    longer side (so ``size[0] >= size[1]``), turned less than a quarter turn either way
    from the frame's own first axis projected onto the surface.
    """

    center: np.ndarray
    rotation: np.ndarray
    size: np.ndarray

    @property
    def quaternion(self) -> np.ndarray:
        """The rotation as ``(x, y, z, w)``, w >= 0."""
        matrix = np.eye(4)
        matrix[:3, :3] = self.rotation
        return quaternion_from_matrix(matrix)[1]

    @property
    def yaw(self) -> float:
        """The angle of the first axis about the frame's z axis, rad (for boxes fitted about z)."""
        return float(np.arctan2(self.rotation[1, 0], self.rotation[0, 0]))


def oriented_box(xyz, axis=UP, trim: float = TRIM) -> OrientedBox:
    """The box around the points ``xyz`` (N, 3) with one axis along ``axis`` (the support
    surface's normal) and the smallest footprint perpendicular to it.

    The footprint's orientation is that of the minimum-area rectangle around all points;
    the extents then leave out the outermost ``trim`` share of the points at either end of
    each axis. A cluster that survived the filter still carries a few haze points next to
    its surfaces, which would otherwise widen its box by most of a centimetre. The box spans
    the points, so it starts where the object's points start: the filter keeps those from
    ``min_height`` (1 cm) above the surface, and the box is that much short of the surface.
    One point gives a box of size zero; points on a line, a box of zero width.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) == 0:
        raise ValueError(f"an oriented box needs an (N, 3) array of N >= 1 points, got shape {xyz.shape}")
    if not np.isfinite(xyz).all():
        raise ValueError("an oriented box needs finite points; remove NaN and infinite ones first")
    normal = np.asarray(axis, dtype=np.float64)
    length = np.linalg.norm(normal) if normal.shape == (3,) else 0.0
    if not np.isfinite(length) or length == 0.0:
        raise ValueError(f"the box's axis must be a non-zero 3-vector, got {axis!r}")
    normal = normal / length
    if not 0.0 <= trim < 0.5:
        raise ValueError(f"trim is the share of points left out at each end, 0 <= trim < 0.5; got {trim}")
    # A basis of the surface whose first vector is the frame's x (or y, when x is nearly
    # along the normal) flattened onto it, so that yaw 0 means "along x" as one expects.
    reference = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    across = reference - reference.dot(normal) * normal
    across /= np.linalg.norm(across)
    basis = np.stack([across, np.cross(normal, across)])   # (2, 3): rows span the surface
    footprint = xyz @ basis.T                               # (N, 2)
    heights = xyz @ normal

    u, v = _minimum_area_directions(footprint)
    # Of fewer than 1 / trim points, none is left out.
    ends = [int(trim * len(xyz)), len(xyz) - 1 - int(trim * len(xyz))]
    coordinates = np.stack([footprint @ u, footprint @ v, heights])
    (a_low, a_high), (b_low, b_high), (h_low, h_high) = np.partition(coordinates, ends, axis=1)[:, ends]
    if a_high - a_low < b_high - b_low:
        # The longer side first; (v, -u) keeps the frame right-handed with the normal.
        u, v = v, -u
        (a_low, a_high), (b_low, b_high) = (b_low, b_high), (-a_high, -a_low)
    if not -np.pi / 2 < np.arctan2(u[1], u[0]) <= np.pi / 2:
        # The same box turned half a turn, within a quarter turn of the reference.
        u, v = -u, -v
        (a_low, a_high), (b_low, b_high) = (-a_high, -a_low), (-b_high, -b_low)
    middle = (a_low + a_high) / 2 * u + (b_low + b_high) / 2 * v   # in the surface
    center = middle @ basis + (h_low + h_high) / 2 * normal
    rotation = np.column_stack([u @ basis, v @ basis, normal])
    size = np.array([a_high - a_low, b_high - b_low, h_high - h_low])
    return OrientedBox(center=center, rotation=rotation, size=size)


def _minimum_area_directions(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (u, v), v a quarter turn from u, of the minimum-area rectangle around the
    2-D ``points``."""
    try:
        # The support surfaces' shortcut drops the points that cannot be hull vertices first,
        # which halves the time of a cluster's hull.
        candidates = _hull_candidates(points)
        hull = candidates[ConvexHull(candidates).vertices]  # counter-clockwise
    except (QhullError, ValueError):
        # Fewer than three points, or all on a line: the principal direction is the
        # rectangle's long side; coincident points have none, so they keep the reference.
        centred = points - points.mean(axis=0)
        scatter = centred.T @ centred
        u = np.linalg.eigh(scatter)[1][:, -1] if scatter.any() else np.array([1.0, 0.0])
        return u, np.array([-u[1], u[0]])
    edges = np.roll(hull, -1, axis=0) - hull
    along = edges / np.linalg.norm(edges, axis=1, keepdims=True)   # (H, 2), one per edge
    normals = np.column_stack([-along[:, 1], along[:, 0]])
    a = hull @ along.T                                              # (H points, H directions)
    b = hull @ normals.T
    areas = (a.max(axis=0) - a.min(axis=0)) * (b.max(axis=0) - b.min(axis=0))
    best = int(np.argmin(areas))
    return along[best], normals[best]
