"""Which clusters of one view may be partly hidden by another cluster.

A camera sees one surface per ray. Where another object stands between part of a cluster's
object and the camera, that part is missing from the cluster, which then looks smaller than
the object is; its size is a lower bound, not a measurement (the open set's size test,
:mod:`.classifier`, uses it so). The evidence is in the view itself: seen from the camera,
a hidden part lies behind an edge of the occluder, so some point of the occluder is nearer
the camera than the cluster and, along the rays, next to it: its ray passes within ``gap``
of a point of the cluster, measured across the ray at that point's range.

This sees only occluders that are clusters of the same view: an object hidden by something
that is no cluster (a robot arm, an object below the filter's min_height) is not flagged.

The image's own edge hides the rest of an object that stands across it. Where the camera's
image is known (:class:`CameraImage`: a CameraInfo's size and intrinsics, and the optical
frame's pose from tf), :func:`cut_by_image_edge` flags the clusters with a point within the
same ``gap`` of the image's border.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from .frames import check_transform
from .neighbours import _cell_grid

# Across the rays, m: the voxel grid (5 mm) and the outlier filter each wear a voxel or two
# off every cluster's edge, so the points either side of an occluding edge are up to about
# four voxels apart; the same distance is the least depth step that counts (clusters are at
# least the clustering tolerance, 1.5 cm, apart anyway).
OCCLUSION_GAP = 0.02


@dataclass(frozen=True)
class CameraImage:
    """Where a pinhole camera's image lies: ``width`` x ``height`` pixels, the intrinsics of a
    CameraInfo's K (``fx``, ``fy``, ``cx``, ``cy``; pixel centres at whole numbers, pixel
    (0, 0) the top left one) and ``pose``, the 4x4 transform from the optical frame (x
    right, y down, z forward) into the clusters' frame."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    pose: np.ndarray

    def __post_init__(self):
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"the camera image's {name} must be a whole number of pixels >= 1, "
                                 f"got {value!r}")
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if not np.isfinite(value) or (name in ("fx", "fy") and not value > 0):
                raise ValueError(f"the camera image's {name} must be a finite number"
                                 f"{' > 0' if name in ('fx', 'fy') else ''}, got {value!r}: "
                                 f"check the camera's CameraInfo (K)")
        object.__setattr__(self, "pose", check_transform(self.pose, "the camera image's pose"))

    @classmethod
    def from_k(cls, width: int, height: int, k, pose) -> "CameraImage":
        """From a CameraInfo's row-major 3x3 K (9 numbers)."""
        k = np.asarray(k, np.float64).reshape(-1)
        if k.shape != (9,):
            raise ValueError(f"K must have 9 numbers (a row-major 3x3 matrix), got {k.shape[0]}")
        return cls(int(width), int(height), float(k[0]), float(k[4]), float(k[2]), float(k[5]), pose)

    @property
    def origin(self) -> np.ndarray:
        """The camera's position in the clusters' frame."""
        return self.pose[:3, 3].copy()

    def border_distances(self, xyz: np.ndarray) -> np.ndarray:
        """(n,) the distance (m) of each point inside the image's view from its border, across
        the optical axis at the point's depth; negative outside the view or behind the camera."""
        optical = (np.asarray(xyz, np.float64).reshape(-1, 3) - self.pose[:3, 3]) @ self.pose[:3, :3]
        x, y, z = optical[:, 0], optical[:, 1], optical[:, 2]
        # The view's four sides, at depth z: the outer edges of the border pixels.
        left, right = (-0.5 - self.cx) / self.fx * z, (self.width - 0.5 - self.cx) / self.fx * z
        top, bottom = (-0.5 - self.cy) / self.fy * z, (self.height - 0.5 - self.cy) / self.fy * z
        inside = np.minimum(np.minimum(x - left, right - x), np.minimum(y - top, bottom - y))
        return np.where(z > 0, inside, -np.inf)


def cut_by_image_edge(clusters_xyz: Sequence[np.ndarray], image: CameraImage,
                      gap: float = OCCLUSION_GAP, only: np.ndarray | None = None) -> np.ndarray:
    """(len(clusters_xyz),) bool: whether each cluster ((m, 3) points in the frame of
    ``image.pose``) has a point within ``gap`` of the border of ``image``'s view, or outside
    it: its object may go on beyond the image's edge. ``only`` as in :func:`occluded`."""
    if not isinstance(image, CameraImage):
        raise TypeError(f"image must be a pr2_perception.occlusion.CameraImage, got "
                        f"{type(image).__name__}")
    tested = _tested(only, len(clusters_xyz))
    return np.array([bool(test and len(xyz) and image.border_distances(xyz).min() < gap)
                     for xyz, test in zip(clusters_xyz, tested)], bool)


def _tested(only, n: int) -> np.ndarray:
    """``only`` as (n,) bool: the clusters to test (all when None)."""
    tested = np.ones(n, bool) if only is None else np.asarray(only)
    if tested.shape != (n,) or tested.dtype != bool:
        raise ValueError(f"only must be an ({n},) bool array, one flag per cluster, got "
                         f"{tested.dtype} {tested.shape}")
    return tested


def occluded(clusters_xyz: Sequence[np.ndarray], viewpoint, gap: float = OCCLUSION_GAP,
             only: np.ndarray | None = None) -> np.ndarray:
    """(len(clusters_xyz),) bool: whether each cluster ((m, 3) points, all in one frame)
    may be partly hidden from the camera at ``viewpoint`` (a 3-vector, that frame) by
    another of them (see the module docstring). ``only``: (n,) bool, the clusters to test
    (the others are False, though they still hide the ones tested); all when None."""
    viewpoint = np.asarray(viewpoint, np.float64)
    if viewpoint.shape != (3,) or not np.isfinite(viewpoint).all():
        raise ValueError(f"viewpoint must be a finite 3-vector, got {viewpoint!r}")
    if not gap > 0:
        raise ValueError(f"gap must be > 0, got {gap!r}")
    n = len(clusters_xyz)
    tested = _tested(only, n)
    sizes = np.array([len(xyz) for xyz in clusters_xyz], np.int64)
    if n < 2 or not sizes.any():
        return np.zeros(n, bool)
    rays = np.concatenate([np.asarray(xyz, np.float64).reshape(-1, 3)
                           for xyz in clusters_xyz]) - viewpoint
    ranges = np.linalg.norm(rays, axis=1)
    if not (ranges > 0).all():
        raise ValueError("a cluster point lies at the viewpoint: the viewpoint must be the "
                         "camera's position, away from every cluster")
    starts = np.concatenate([[0], np.cumsum(sizes)])
    return _occluded_kernel(rays / ranges[:, None], ranges, starts, tested, float(gap))


@njit(cache=True, nogil=True)
def _occluded_kernel(directions, ranges, starts, tested, gap):
    """:func:`occluded` of the clusters' points (cluster c: ``starts[c]:starts[c + 1]``) as
    unit ``directions`` from the viewpoint and ``ranges``. Per tested cluster: every point
    of another cluster at least ``gap`` nearer than the cluster's farthest, within the
    cluster's directions' box widened by the widest angle a gap subtends there (``reach``),
    takes its nearest ray of the cluster within ``reach`` (from a cell grid of the
    cluster's directions); the cluster is hidden if that ray's point lies within ``gap`` of
    the candidate's ray, across it, and more than ``gap`` behind the candidate."""
    n = starts.shape[0] - 1
    result = np.zeros(n, np.bool_)
    low, high, cell = np.empty(3), np.empty(3), np.empty(3, np.int64)
    for c in range(n):
        first, last = starts[c], starts[c + 1]
        if not tested[c] or first == last:
            continue
        mine = directions[first:last]
        nearest, farthest = ranges[first:last].min(), ranges[first:last].max()
        # The widest angle (chord between unit directions ~ angle) a gap subtends here.
        reach = gap / nearest
        for axis in range(3):
            low[axis] = mine[:, axis].min() - reach
            high[axis] = mine[:, axis].max() + reach
        ordered, _, dims, order, cell_starts, corner, edge = _cell_grid(mine, reach)
        for q in range(directions.shape[0]):
            if (first <= q < last) or ranges[q] >= farthest - gap:
                continue
            inside = True
            for axis in range(3):
                if not (low[axis] <= directions[q, axis] <= high[axis]):
                    inside = False
            if not inside:
                continue
            for axis in range(3):
                # Clamped one cell beyond the grid: the scan below then still reaches it.
                cell[axis] = min(max(np.int64(np.floor((directions[q, axis] - corner[axis]) / edge)),
                                     -1), dims[axis])
            best, best_point = reach * reach, -1
            for cx in range(max(cell[0] - 1, 0), min(cell[0] + 2, dims[0])):
                for cy in range(max(cell[1] - 1, 0), min(cell[1] + 2, dims[1])):
                    row = (cx * dims[1] + cy) * dims[2]
                    for slot in range(cell_starts[row + max(cell[2] - 1, 0)],
                                      cell_starts[row + min(cell[2] + 1, dims[2] - 1) + 1]):
                        dx = ordered[slot, 0] - directions[q, 0]
                        dy = ordered[slot, 1] - directions[q, 1]
                        dz = ordered[slot, 2] - directions[q, 2]
                        chord = dx * dx + dy * dy + dz * dz
                        if chord < best:
                            best, best_point = chord, first + order[slot]
            if best_point < 0:
                continue
            behind = ranges[best_point]
            if np.sqrt(best) * behind < gap and behind - ranges[q] > gap:
                result[c] = True
                break
    return result
