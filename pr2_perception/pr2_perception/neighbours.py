"""Fixed-radius neighbourhoods of a point cloud: surface normals and Euclidean clusters.

Both questions are "which points lie within ``radius`` of this one". The points are
bucketed into cubic cells of edge >= ``radius`` (a counting sort), so every neighbour of a
point lies in its own cell or one of the 26 around it; compiled loops (Numba) visit those
cells' points and keep the ones truly within ``radius``. Compiled loops, because on scene
3's 10k object points (2-core Xeon, one thread) they find the normals of all eight
clusters in 5-6 ms and the clusters in a third of the time Open3D's DBSCAN takes
(``python bench/bench_core.py``: 7.6 against 23.9 ms, the same clusters). Whole-array
NumPy is no faster than Open3D here: its formulations (pair lists with sparse products,
dense moment grids with summed-area tables, batched eigh) pay for arrays of all pairs or
of empty cells, and ``np.linalg.eigh`` alone takes 13 ms for 10k 3x3 matrices.

The kernels are compiled on first use and cached on disk next to this file
(``cache=True``); :func:`compile_kernels` does it up front, so a node's first frame does
not pay the few seconds.
"""
from __future__ import annotations

import numpy as np
from numba import njit

# The dense table of cell starts may hold at most this many cells (32 MB of int64); a
# cloud that spans more gets larger cells, which only costs more candidate points.
MAX_CELLS = 1 << 22


@njit(cache=True, nogil=True)
def _cell_grid(xyz, radius):
    """Bucket (N, 3) float64 points into cells of edge >= ``radius`` (a counting sort).

    Returns ``(ordered, cells, dims, order, starts, low, edge)``: the points in cell order
    (``xyz[order]``), their (N, 3) int64 cells, the grid's (3,) dims and the (n_cells + 1,)
    starts: the points of cell ``k`` (a linear index, z fastest) are
    ``ordered[starts[k]:starts[k + 1]]``, so the three cells along z around a point are
    one contiguous run. A point p lies in cell ``floor((p - low) / edge)`` on each axis
    (the grid's corner ``low``, (3,), and its cells' ``edge``).
    """
    n = xyz.shape[0]
    low = np.empty(3)
    extent = np.empty(3)
    for axis in range(3):
        low[axis] = xyz[:, axis].min()
        extent[axis] = xyz[:, axis].max() - low[axis]
    edge = radius
    while ((np.floor(extent[0] / edge) + 1) * (np.floor(extent[1] / edge) + 1)
           * (np.floor(extent[2] / edge) + 1)) > MAX_CELLS:
        edge *= 2.0
    dims = np.empty(3, np.int64)
    for axis in range(3):
        dims[axis] = np.int64(extent[axis] / edge) + 1
    cells = np.empty((n, 3), np.int64)
    key = np.empty(n, np.int64)
    starts = np.zeros(dims[0] * dims[1] * dims[2] + 1, np.int64)
    for i in range(n):
        for axis in range(3):
            # min(): a coordinate at the very top of the extent can round onto dims.
            cells[i, axis] = min(np.int64((xyz[i, axis] - low[axis]) / edge), dims[axis] - 1)
        key[i] = (cells[i, 0] * dims[1] + cells[i, 1]) * dims[2] + cells[i, 2]
        starts[key[i] + 1] += 1
    for k in range(1, starts.shape[0]):
        starts[k] += starts[k - 1]
    fill = starts[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):  # stable: points of a cell keep their input order
        order[fill[key[i]]] = i
        fill[key[i]] += 1
    ordered = np.empty((n, 3))
    sorted_cells = np.empty((n, 3), np.int64)
    for slot in range(n):
        ordered[slot] = xyz[order[slot]]
        sorted_cells[slot] = cells[order[slot]]
    return ordered, sorted_cells, dims, order, starts, low, edge


@njit(cache=True, nogil=True)
def _smallest_eigenvector(a00, a01, a02, a11, a12, a22):
    """Unit eigenvector of the smallest eigenvalue of a symmetric 3x3 matrix (closed form:
    the eigenvalue from the trigonometric solution of the characteristic cubic, the vector
    as the longest cross product of two rows of A - lambda I)."""
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)
    if p2 <= 0.0:  # a multiple of the identity: every direction is an eigenvector
        return 0.0, 0.0, 1.0
    p = np.sqrt(p2 / 6.0)
    det = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
           + a02 * (a01 * a12 - b11 * a02)) / (p * p * p)
    half = min(1.0, max(-1.0, det / 2.0))
    smallest = q + 2.0 * p * np.cos(np.arccos(half) / 3.0 + 2.0 * np.pi / 3.0)
    m00, m11, m22 = a00 - smallest, a11 - smallest, a22 - smallest
    # The normal is perpendicular to every row of A - lambda I: the cross product of two
    # rows, the longest of the three pairs (two rows may be nearly parallel).
    c0x, c0y, c0z = a01 * a12 - a02 * m11, a02 * a01 - m00 * a12, m00 * m11 - a01 * a01
    c1x, c1y, c1z = a01 * m22 - a02 * a12, a02 * a02 - m00 * m22, m00 * a12 - a01 * a02
    c2x, c2y, c2z = m11 * m22 - a12 * a12, a12 * a02 - a01 * m22, a01 * a12 - m11 * a02
    l0 = c0x * c0x + c0y * c0y + c0z * c0z
    l1 = c1x * c1x + c1y * c1y + c1z * c1z
    l2 = c2x * c2x + c2y * c2y + c2z * c2z
    if l0 >= l1 and l0 >= l2:
        best_x, best_y, best_z, best = c0x, c0y, c0z, l0
    elif l1 >= l2:
        best_x, best_y, best_z, best = c1x, c1y, c1z, l1
    else:
        best_x, best_y, best_z, best = c2x, c2y, c2z, l2
    if best <= 0.0:
        return 0.0, 0.0, 1.0
    norm = np.sqrt(best)
    return best_x / norm, best_y / norm, best_z / norm


@njit(cache=True, nogil=True)
def _normals_kernel(xyz, cells, dims, order, starts, radius, viewpoint, orient):
    n = xyz.shape[0]
    normals = np.empty((n, 3), np.float32)
    # Per point, the count and moments of its neighbourhood about the point itself (small
    # numbers: no cancellation when the covariance is formed): count, x, y, z, xx, xy, xz,
    # yy, yz, zz. Each pair within the radius is met once, from its first point in cell
    # order, and counts for both: the offset is negated for the second point (exactly),
    # the second moments are the same. A sixth faster than visiting every neighbourhood in
    # full, with the same normals (scene 3's clusters, 2-core Xeon).
    moments = np.zeros((n, 10))
    r2 = radius * radius
    for i in range(n):
        px, py, pz = xyz[i, 0], xyz[i, 1], xyz[i, 2]
        moments[i, 0] += 1.0  # the point itself, at offset 0
        z_low, z_high = max(cells[i, 2] - 1, 0), min(cells[i, 2] + 1, dims[2] - 1)
        for cx in range(max(cells[i, 0] - 1, 0), min(cells[i, 0] + 2, dims[0])):
            for cy in range(max(cells[i, 1] - 1, 0), min(cells[i, 1] + 2, dims[1])):
                row = (cx * dims[1] + cy) * dims[2]
                for j in range(max(starts[row + z_low], i + 1), starts[row + z_high + 1]):
                    dx, dy, dz = xyz[j, 0] - px, xyz[j, 1] - py, xyz[j, 2] - pz
                    if dx * dx + dy * dy + dz * dz > r2:
                        continue
                    second = (dx * dx, dx * dy, dx * dz, dy * dy, dy * dz, dz * dz)
                    moments[i, 0] += 1.0
                    moments[j, 0] += 1.0
                    moments[i, 1] += dx
                    moments[i, 2] += dy
                    moments[i, 3] += dz
                    moments[j, 1] -= dx
                    moments[j, 2] -= dy
                    moments[j, 3] -= dz
                    for k in range(6):
                        moments[i, 4 + k] += second[k]
                        moments[j, 4 + k] += second[k]
    for i in range(n):
        count = moments[i, 0]
        mx, my, mz = moments[i, 1] / count, moments[i, 2] / count, moments[i, 3] / count
        nx, ny, nz = _smallest_eigenvector(
            moments[i, 4] / count - mx * mx, moments[i, 5] / count - mx * my,
            moments[i, 6] / count - mx * mz, moments[i, 7] / count - my * my,
            moments[i, 8] / count - my * mz, moments[i, 9] / count - mz * mz)
        if orient and (nx * (viewpoint[0] - xyz[i, 0]) + ny * (viewpoint[1] - xyz[i, 1])
                       + nz * (viewpoint[2] - xyz[i, 2])) < 0.0:
            nx, ny, nz = -nx, -ny, -nz
        point = order[i]
        normals[point, 0], normals[point, 1], normals[point, 2] = nx, ny, nz
    return normals


def _points(xyz) -> np.ndarray:
    """(N, 3) float64 C-contiguous points; ValueError naming the problem otherwise (the
    kernels would size their cell grid from a NaN or an infinity)."""
    xyz = np.ascontiguousarray(xyz, np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {xyz.shape}")
    bad = int(np.count_nonzero(~np.isfinite(xyz).all(axis=1)))
    if bad:
        raise ValueError(f"{bad} of {len(xyz)} points have a non-finite coordinate: drop them "
                         "first (filter_scene does)")
    return xyz


def radius_normals(xyz: np.ndarray, radius: float, viewpoint=None) -> np.ndarray:
    """(N, 3) float32 unit normals: the smallest principal axis of the points within
    ``radius`` of each point (itself included), flipped to face ``viewpoint`` when one is
    given (the sign is arbitrary otherwise). A point whose neighbourhood has no preferred
    direction (itself alone, or points all at one place) gets (0, 0, 1)."""
    xyz = _points(xyz)
    if len(xyz) == 0:
        return np.zeros((0, 3), np.float32)
    orient = viewpoint is not None
    viewpoint = np.asarray(viewpoint if orient else (0.0, 0.0, 0.0), np.float64)
    ordered, cells, dims, order, starts, _, _ = _cell_grid(xyz, float(radius))
    return _normals_kernel(ordered, cells, dims, order, starts, float(radius), viewpoint, orient)


@njit(cache=True, nogil=True)
def _root(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]  # path halving
        i = parent[i]
    return i


@njit(cache=True, nogil=True)
def _components_kernel(xyz, cells, dims, order, starts, tolerance):
    n = xyz.shape[0]
    parent = np.arange(n)  # union-find over positions in cell order
    t2 = tolerance * tolerance
    for i in range(n):
        px, py, pz = xyz[i, 0], xyz[i, 1], xyz[i, 2]
        # i's root, kept current through this loop's own unions (the only ones made
        # meanwhile), so each linked partner costs one root search, not two.
        a = _root(parent, i)
        z_low, z_high = max(cells[i, 2] - 1, 0), min(cells[i, 2] + 1, dims[2] - 1)
        for cx in range(max(cells[i, 0] - 1, 0), min(cells[i, 0] + 2, dims[0])):
            for cy in range(max(cells[i, 1] - 1, 0), min(cells[i, 1] + 2, dims[1])):
                row = (cx * dims[1] + cy) * dims[2]
                # Only partners later in cell order: each pair is looked at once.
                for j in range(max(starts[row + z_low], i + 1), starts[row + z_high + 1]):
                    dx, dy, dz = xyz[j, 0] - px, xyz[j, 1] - py, xyz[j, 2] - pz
                    if dx * dx + dy * dy + dz * dz <= t2:
                        b = _root(parent, j)
                        if a != b:
                            parent[max(a, b)] = min(a, b)
                            a = min(a, b)
    # Name each component by its lowest original point index.
    lowest = np.full(n, n, np.int64)
    for i in range(n):
        root = _root(parent, i)
        lowest[root] = min(lowest[root], order[i])
    labels = np.empty(n, np.int64)
    for i in range(n):
        labels[order[i]] = lowest[_root(parent, i)]
    return labels


def radius_components(xyz: np.ndarray, tolerance: float) -> np.ndarray:
    """(N,) int64 component of every point: points are linked when at most ``tolerance``
    apart, and a component is everything a chain of links reaches. The label is the lowest
    point index of the component."""
    xyz = _points(xyz)
    if len(xyz) == 0:
        return np.zeros(0, np.int64)
    ordered, cells, dims, order, starts, _, _ = _cell_grid(xyz, float(tolerance))
    return _components_kernel(ordered, cells, dims, order, starts, float(tolerance))


def compile_kernels() -> None:
    """Compile (or load from the on-disk cache) every kernel on a tiny cloud."""
    xyz = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]])
    radius_normals(xyz, 0.02, (0.0, 0.0, 1.0))
    radius_components(xyz, 0.02)
    # The kernels that only other kernels call: a caller loaded from the cache carries
    # their code and leaves their own dispatchers empty, so a direct call (a test's) would
    # still compile them. Loaded here with the argument types their callers pass.
    _smallest_eigenvector(1.0, 0.0, 0.0, 1.0, 0.0, 1.0)
    _root(np.arange(2), 1)
