"""Plane segmentation (RANSAC) and Euclidean clustering."""
from __future__ import annotations

import numpy as np
from numba import njit

from .checks import check_cloud, check_float, check_int
from .cloud import Cloud
from .neighbours import radius_components


def fit_plane(
    cloud: Cloud,
    distance_threshold: float,
    num_iterations: int = 200,
    *,
    score_points: int = 4096,
    normal_axis=(0.0, 0.0, 1.0),
    max_angle_deg: float = 20.0,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC plane fit; returns ``(coefficients (a, b, c, d), inlier mask)``.

    All ``num_iterations`` hypotheses are drawn and scored at once: each is
    scored on the same random subset of ``score_points`` points (a compiled count
    of the points within ``distance_threshold``), and the winner is refined by a least-squares fit to all of its
    inliers. With ``normal_axis`` set, hypotheses whose normal is more than
    ``max_angle_deg`` from that axis are discarded, so a large box face can
    never win over the table (``normal_axis=None`` accepts any plane).
    Seeded, so the same cloud always gives the same plane.
    """
    check_cloud(cloud)
    distance_threshold = check_float(distance_threshold, "distance_threshold", 0.0, 1.0,
                                     low_open=True)
    num_iterations = check_int(num_iterations, "num_iterations", 1, 100_000)
    score_points = check_int(score_points, "score_points", 3, 10_000_000)
    max_angle_deg = check_float(max_angle_deg, "max_angle_deg", 0.0, 90.0)
    n = len(cloud)
    if n < 3:
        raise ValueError(f"segment_plane needs at least 3 points, the cloud has {n}")
    # The float32 points as they are: the kernels read them as float64, so no float64 copy
    # of the cloud is made (the whole view's 180k voxels: 4 MB, a third of the fit's time).
    xyz = cloud.xyz
    rng = np.random.default_rng(seed)

    triples = xyz[rng.integers(0, n, size=(num_iterations, 3))].astype(np.float64)
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    lengths = np.linalg.norm(normals, axis=1)
    valid = lengths > 1e-12
    normals[valid] /= lengths[valid, None]
    if normal_axis is not None:
        axis = np.asarray(normal_axis, np.float64)
        if axis.shape != (3,) or not np.isfinite(axis).all() or np.linalg.norm(axis) == 0:
            raise ValueError(f"normal_axis must be a non-zero 3-vector or None, got {normal_axis!r}")
        axis /= np.linalg.norm(axis)
        valid &= np.abs(normals @ axis) >= np.cos(np.radians(max_angle_deg))
    if not valid.any():
        return np.array([0.0, 0.0, 0.0, 0.0]), np.zeros(n, bool)
    normals = normals[valid]
    offsets = -np.einsum("ij,ij->i", normals, triples[valid, 0])

    subset = xyz if n <= score_points else xyz[rng.choice(n, score_points, replace=False)]
    scores = _inlier_counts(np.ascontiguousarray(subset.T, np.float64), normals, offsets,
                            distance_threshold)
    best = int(np.argmax(scores))
    normal, offset = normals[best], offsets[best]

    count, centroid, scatter = _inlier_scatter(xyz, normal, offset, distance_threshold)
    if count >= 3:
        # Least-squares refinement: the plane through the inliers' centroid
        # along their covariance's smallest eigenvector.
        _, vectors = np.linalg.eigh(scatter)
        refined = vectors[:, 0]
        if refined @ normal < 0:
            refined = -refined
        normal, offset = refined, -refined @ centroid
    normal = np.ascontiguousarray(normal)  # an eigenvector is a column view: one layout for the kernel
    return np.append(normal, offset), _plane_inliers(xyz, normal, float(offset), distance_threshold)


@njit(cache=True, nogil=True)
def _inlier_counts(columns, normals, offsets, threshold):
    """How many of the (3, S) ``columns`` points lie within ``threshold`` of each plane
    (``normals`` (H, 3), ``offsets`` (H,)). Compiled, as NumPy's (S, H) matrix of residuals
    takes about ten times as long for 4096 points and 200 planes."""
    x, y, z = columns[0], columns[1], columns[2]
    counts = np.zeros(normals.shape[0], np.int64)
    for h in range(normals.shape[0]):
        a, b, c, d = normals[h, 0], normals[h, 1], normals[h, 2], offsets[h]
        inside = 0
        for i in range(x.shape[0]):
            inside += abs(x[i] * a + y[i] * b + z[i] * c + d) <= threshold
        counts[h] = inside
    return counts


@njit(cache=True, nogil=True)
def _plane_inliers(xyz, normal, offset, threshold):
    """Mask of the (N, 3) points within ``threshold`` of the plane, in float64: one pass,
    where NumPy's matrix product, sum, absolute value and comparison make four over
    (N,) float64 temporaries."""
    a, b, c = normal[0], normal[1], normal[2]
    inside = np.empty(xyz.shape[0], np.bool_)
    for i in range(xyz.shape[0]):
        inside[i] = abs(np.float64(xyz[i, 0]) * a + np.float64(xyz[i, 1]) * b
                        + np.float64(xyz[i, 2]) * c + offset) <= threshold
    return inside


@njit(cache=True, nogil=True)
def _inlier_scatter(xyz, normal, offset, threshold):
    """``(count, centroid (3,), scatter (3, 3))`` of the (N, 3) points within ``threshold``
    of the plane: their mean and the sum of their centred outer products, in two compiled
    passes without the copy of the inliers that selecting them for NumPy's mean and matrix
    product makes (a third of NumPy's time on a table or on the room's floor). The sums run
    in point order, so the refined plane may differ from one of NumPy's pairwise sums in
    the last bits (the same inliers and surfaces on every scene, tested)."""
    a, b, c = normal[0], normal[1], normal[2]
    count = 0
    total = np.zeros(3)
    for i in range(xyz.shape[0]):
        if abs(xyz[i, 0] * a + xyz[i, 1] * b + xyz[i, 2] * c + offset) <= threshold:
            count += 1
            for axis in range(3):
                total[axis] += xyz[i, axis]
    centroid = total / max(count, 1)
    scatter = np.zeros((3, 3))
    for i in range(xyz.shape[0]):
        if abs(xyz[i, 0] * a + xyz[i, 1] * b + xyz[i, 2] * c + offset) <= threshold:
            dx, dy, dz = xyz[i, 0] - centroid[0], xyz[i, 1] - centroid[1], xyz[i, 2] - centroid[2]
            scatter[0, 0] += dx * dx
            scatter[0, 1] += dx * dy
            scatter[0, 2] += dx * dz
            scatter[1, 1] += dy * dy
            scatter[1, 2] += dy * dz
            scatter[2, 2] += dz * dz
    scatter[1, 0], scatter[2, 0], scatter[2, 1] = scatter[0, 1], scatter[0, 2], scatter[1, 2]
    return count, centroid, scatter


def segment_plane(
    cloud: Cloud,
    distance_threshold: float,
    num_iterations: int = 200,
    **kwargs,
) -> tuple[Cloud, Cloud]:
    """Split ``cloud`` into ``(plane inliers, the rest)``; see :func:`fit_plane` for options."""
    _, inliers = fit_plane(cloud, distance_threshold, num_iterations, **kwargs)
    return cloud.select(inliers), cloud.select(~inliers)


def euclidean_clusters(
    cloud: Cloud, tolerance: float, min_size: int, max_size: int
) -> list[np.ndarray]:
    """Index arrays of the Euclidean clusters of ``cloud`` (PCL EuclideanClusterExtraction).

    Two points are in the same cluster when a chain of points links them with
    every step at most ``tolerance`` metres. Clusters with fewer than
    ``min_size`` or more than ``max_size`` points are dropped. The result is
    ordered by decreasing size (ties by lowest point index), each array sorted.

    Implementation: the connected components of the "within ``tolerance``" graph, found
    by a compiled union-find over a cell grid (:func:`.neighbours.radius_components`).
    """
    check_cloud(cloud)
    tolerance = check_float(tolerance, "tolerance", 0.0, 10.0, low_open=True)
    min_size = check_int(min_size, "min_size", 1)
    max_size = check_int(max_size, "max_size", 1)
    if max_size < min_size:
        raise ValueError(f"max_size must be >= min_size ({min_size}), got {max_size}")
    if len(cloud) == 0:
        return []
    # Labels are each component's lowest point index, so a stable sort by label lists the
    # components in order of their first point, members in index order.
    labels = radius_components(cloud.xyz, tolerance)
    order = np.argsort(labels, kind="stable")
    first = np.flatnonzero(np.r_[True, labels[order][1:] != labels[order][:-1]])
    sizes = np.diff(np.r_[first, len(order)])
    kept = np.flatnonzero((sizes >= min_size) & (sizes <= max_size))
    kept = kept[np.argsort(-sizes[kept], kind="stable")]  # decreasing size, ties by first point
    return [order[first[k]:first[k] + sizes[k]] for k in kept]
