"""Which clusters of one view may be partly hidden by another cluster.

A camera sees one surface per ray. Where another object stands between part of a cluster's
object and the camera, that part is missing from the cluster, which then looks smaller than
the object is; its size is a lower bound, not a measurement (the open set's size test,
:mod:`.classifier`, uses it so). The evidence is in the view itself: seen from the camera,
a hidden part lies behind an edge of the occluder, so some point of the occluder is nearer
the camera than the cluster and, along the rays, next to it: its ray passes within ``gap``
of a point of the cluster, measured across the ray at that point's range.

This sees only occluders that are clusters of the same view: an object hidden by something
that is no cluster (a robot arm, an object below the filter's min_height) or cut by the
image's edge is not flagged.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

# Across the rays, m: the voxel grid (5 mm) and the outlier filter each wear a voxel or two
# off every cluster's edge, so the points either side of an occluding edge are up to about
# four voxels apart; the same distance is the least depth step that counts (clusters are at
# least the clustering tolerance, 1.5 cm, apart anyway).
OCCLUSION_GAP = 0.02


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
    result = np.zeros(n, bool)
    tested = np.ones(n, bool) if only is None else np.asarray(only)
    if tested.shape != (n,) or tested.dtype != bool:
        raise ValueError(f"only must be an ({n},) bool array, one flag per cluster, got "
                         f"{tested.dtype} {tested.shape}")
    if n < 2:
        return result
    sizes = np.array([len(xyz) for xyz in clusters_xyz])
    if not sizes.any():
        return result
    owner = np.repeat(np.arange(n), sizes)
    rays = np.concatenate([np.asarray(xyz, np.float64).reshape(-1, 3)
                           for xyz in clusters_xyz]) - viewpoint
    ranges = np.linalg.norm(rays, axis=1)
    if not (ranges > 0).all():
        raise ValueError("a cluster point lies at the viewpoint: the viewpoint must be the "
                         "camera's position, away from every cluster")
    directions = rays / ranges[:, None]
    starts = np.concatenate([[0], np.cumsum(sizes)])
    for c in range(n):  # per cluster, every point at once
        mine = slice(starts[c], starts[c + 1])
        if not tested[c] or starts[c] == starts[c + 1]:
            continue
        mine_ranges = ranges[mine]
        # The widest angle (chord between unit directions ~ angle) a gap subtends here.
        reach = gap / mine_ranges.min()
        low = directions[mine].min(axis=0) - reach
        high = directions[mine].max(axis=0) + reach
        # Candidate occluders: other clusters' points in front, within the angular box.
        candidate = ((owner != c) & (ranges < mine_ranges.max() - gap)
                     & (directions >= low).all(axis=1) & (directions <= high).all(axis=1))
        if not candidate.any():
            continue
        # Each candidate's nearest ray of this cluster: the point it would hide.
        across, nearest = cKDTree(directions[mine]).query(directions[candidate],
                                                          distance_upper_bound=reach)
        hit = np.isfinite(across)
        behind = mine_ranges[nearest[hit]]
        result[c] = bool(((across[hit] * behind < gap)
                          & (behind - ranges[candidate][hit] > gap)).any())
    return result
