"""Point-cloud filters: pass-through crops, voxel grid, voxel and statistical outlier removal.

All functions take and return :class:`~pr2_perception.cloud.Cloud` and work on
whole arrays. The voxel grid's passes over the points (cell range, keys, occupied
cells, means) and the voxel outlier count are compiled (Numba) loops: each gives the
NumPy formulation's result bit for bit in one pass over the points, where NumPy makes
several over whole arrays. They are the first stage of the tabletop pipeline, whose
order (crop, then voxel, then outliers) is chosen for speed; see ``pipeline.py``.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numba import njit

from .checks import check_cloud, check_float, check_int, check_interval
from .cloud import Cloud

AXES = {"x": 0, "y": 1, "z": 2}

# The front table of the reference scene: top at z = 0.61, spanning
# x 0.33..0.87 and y -0.457..0.457 (0.54 * 0.914 m centred on x = 0.6).
# z starts 5 mm below the top: the plane fit still sees the table surface,
# and the strip of the table's front face that survives the crop lies within
# the plane's distance threshold, so it leaves with the table instead of
# becoming a cluster. z ends 30 cm above the top: the tallest object (snacks,
# 0.235 m, slightly tilted) plus margin. x and y are the table's own edges:
# they drop the dropboxes (|y| > 0.56) and the side tables.
TABLE_TOP_Z = 0.61
TABLE_CROP_LIMITS: dict[str, tuple[float, float]] = {
    "x": (0.33, 0.87),
    "y": (-0.457, 0.457),
    "z": (round(TABLE_TOP_Z - 0.005, 6), round(TABLE_TOP_Z + 0.30, 6)),
}


def _axis_index(axis) -> int:
    if isinstance(axis, str) and axis.lower() in AXES:
        return AXES[axis.lower()]
    if not isinstance(axis, bool) and isinstance(axis, (int, np.integer)) and 0 <= axis <= 2:
        return int(axis)
    raise ValueError(f"axis must be one of 'x', 'y', 'z' (or 0, 1, 2), got {axis!r}")


def pass_through_mask(cloud: Cloud, axis, min: float, max: float) -> np.ndarray:  # noqa: A002
    """Boolean mask of the points with ``min <= coordinate <= max`` on ``axis``."""
    check_cloud(cloud)
    column = _axis_index(axis)
    lo, hi = check_interval(min, max, f"crop on axis {axis!r}")
    values = cloud.xyz[:, column]
    return (values >= lo) & (values <= hi)


def crop_pass_through(cloud: Cloud, axis, min: float, max: float) -> Cloud:  # noqa: A002
    """Keep the points whose ``axis`` coordinate lies in ``[min, max]`` (PCL PassThrough)."""
    return cloud.select(pass_through_mask(cloud, axis, min, max))


def crop_box_mask(cloud: Cloud, limits: Mapping) -> np.ndarray:
    """Mask of the points inside every ``{axis: (min, max)}`` interval of ``limits``."""
    check_cloud(cloud)
    if not isinstance(limits, Mapping) or not limits:
        raise ValueError(f"limits must be a non-empty mapping axis -> (min, max), got {limits!r}")
    lo = np.full(3, -np.inf, np.float32)
    hi = np.full(3, np.inf, np.float32)
    for axis, interval in limits.items():
        column = _axis_index(axis)
        try:
            a, b = interval
        except (TypeError, ValueError):
            raise ValueError(
                f"limits[{axis!r}] must be a pair (min, max), got {interval!r}"
            ) from None
        a, b = check_interval(a, b, f"crop on axis {axis!r}")
        lo[column] = max(lo[column], a)
        hi[column] = min(hi[column], b)
    # Comparisons on contiguous (3, N) rows are faster than on (N, 3) columns.
    rows = np.ascontiguousarray(cloud.xyz.T)
    mask = np.ones(len(cloud), bool)
    for row in range(3):
        if np.isfinite(lo[row]):
            mask &= rows[row] >= lo[row]
        if np.isfinite(hi[row]):
            mask &= rows[row] <= hi[row]
    return mask


def crop_box(cloud: Cloud, limits: Mapping = TABLE_CROP_LIMITS) -> Cloud:
    """Apply pass-through crops on several axes at once (default: the front table region)."""
    return cloud.select(crop_box_mask(cloud, limits))


# Voxel keys are int64 products of the three axes' cell counts; a cloud may span at most
# 2**20 cells per axis (5 km at a 5 mm leaf), so that no key can overflow.
MAX_CELLS_PER_AXIS = 1 << 20


def voxel_keys(columns: np.ndarray, leaf: float, pad: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(key, dims)`` of (3, N) float32 coordinate rows: each point's voxel (cells of edge
    ``leaf`` aligned to the origin) as one int64 ``x + dims[0] * (y + dims[1] * z)`` of a
    grid of ``dims`` (3,) cells whose lowest occupied cell lies ``pad`` cells from its
    corner on every axis (``pad`` free cells on each side). A voxel index is
    floor(coordinate * (1 / leaf)) in float32, as NumPy computes it on a float32 array.
    ValueError when a coordinate is not finite or the cloud spans more cells than a key
    can hold, instead of integers that wrapped round."""
    scale = np.float32(1.0 / leaf)
    low, high, finite = _cell_range(columns, scale)
    if not finite:
        raise ValueError("the cloud has points with a non-finite coordinate: drop them first "
                         "(filter_scene does)")
    if ((high - low) >= MAX_CELLS_PER_AXIS).any() or (np.abs(np.concatenate([low, high])) >= 2**40).any():
        extent = (high - low) * leaf
        raise ValueError(f"the cloud spans {np.round(extent, 1).tolist()} m, more than "
                         f"{MAX_CELLS_PER_AXIS} voxels of {leaf} m per axis: crop it to the workspace "
                         f"(crop_x, crop_y, crop_z) or use a larger voxel")
    dims = (high - low).astype(np.int64) + 1 + 2 * pad
    return _cell_keys(columns, scale, low.astype(np.int64) - pad, dims), dims


@njit(cache=True, nogil=True)
def _cell_range(columns, scale):
    """Per axis, the lowest and highest voxel index of (3, N) ``columns`` (as float64), and
    whether every coordinate was finite: the extremes of the scaled coordinates, floored
    once (floor is monotonic), in one pass where NumPy's floor, min, max and conversion
    make four over whole arrays."""
    low = np.empty(3)
    high = np.empty(3)
    finite = True
    for axis in range(3):
        row = columns[axis]
        lowest, highest = np.inf, -np.inf
        for i in range(row.shape[0]):
            scaled = row[i] * scale
            lowest = min(lowest, scaled)
            highest = max(highest, scaled)
            finite &= np.isfinite(scaled)
        low[axis], high[axis] = np.floor(lowest), np.floor(highest)
    return low, high, finite


@njit(cache=True, nogil=True)
def _cell_keys(columns, scale, origin, dims):
    key = np.empty(columns.shape[1], np.int64)
    for i in range(columns.shape[1]):
        x = np.int64(np.floor(columns[0, i] * scale)) - origin[0]
        y = np.int64(np.floor(columns[1, i] * scale)) - origin[1]
        z = np.int64(np.floor(columns[2, i] * scale)) - origin[2]
        key[i] = x + dims[0] * (y + dims[1] * z)
    return key


def voxel_downsample(cloud: Cloud, leaf: float) -> Cloud:
    """One point per occupied cubic voxel of edge ``leaf`` metres (PCL VoxelGrid).

    The output point is the mean position of the voxel's points and its colour
    the rounded mean colour; its ``weight`` is how many camera points it
    stands for (the sum of the input weights), so centroids stay unbiased. Voxels are
    aligned to the world origin (not to the cloud's bounding box), so the grid does not
    shift from frame to frame.
    Output order is by voxel index, so the result is deterministic.
    """
    check_cloud(cloud)
    leaf = check_float(leaf, "leaf", 0.0, 10.0, low_open=True)
    n = len(cloud)
    if n == 0:
        return Cloud.empty()
    # Work on (3, N) rows: reductions along the first axis of an (N, 3) array
    # are about ten times slower than along contiguous rows.
    columns = np.ascontiguousarray(cloud.xyz.T)
    key, dims = voxel_keys(columns, leaf)
    n_cells = int(dims[0]) * int(dims[1]) * int(dims[2])
    if n_cells <= max(8 * n, 1 << 21):
        # Bounded region (e.g. after the table crop): a dense occupancy grid is
        # O(N + cells) and avoids sorting the keys.
        inverse, m = _dense_inverse(key, n_cells)
    else:
        inverse, m = _sparse_inverse(key, n_cells)
    weight = np.empty(0) if cloud.weight is None else cloud.weight.astype(np.float64)
    xyz, rgb, total = voxel_means(inverse, m, columns, np.ascontiguousarray(cloud.rgb.T), weight)
    return Cloud(xyz, rgb, total.astype(np.float32))


@njit(cache=True, nogil=True)
def _dense_inverse(key, n_cells):
    """Each point's voxel (0..m-1, in key order) and m, from keys below ``n_cells``."""
    slot = np.zeros(n_cells, np.int32)
    for k in key:
        slot[k] = 1
    m = 0
    for k in range(n_cells):
        if slot[k]:
            slot[k] = m
            m += 1
    inverse = np.empty(key.shape[0], np.int32)
    for i in range(key.shape[0]):
        inverse[i] = slot[key[i]]
    return inverse, m


@njit(cache=True, nogil=True)
def voxel_means(inverse, m, columns, colours, weight):
    """Per voxel (``inverse``: each point's voxel, 0..m-1): the mean position (float32) and
    rounded mean colour of (3, N) ``columns`` and ``colours``, weighted by ``weight`` (by 1
    when it is empty), and the voxel's total weight (float64). The sums run in point order
    in float64, as np.bincount's do, so the result is the NumPy formulation's (np.bincount
    sums) bit for bit."""
    sums = np.zeros((m, 7))
    weighted = weight.shape[0] > 0
    for i in range(inverse.shape[0]):
        v = inverse[i]
        w = weight[i] if weighted else 1.0
        for row in range(3):
            sums[v, row] += np.float64(columns[row, i]) * w
            sums[v, 3 + row] += np.float64(colours[row, i]) * w
        sums[v, 6] += w
    xyz = np.empty((m, 3), np.float32)
    rgb = np.empty((m, 3), np.uint8)
    for v in range(m):
        for row in range(3):
            xyz[v, row] = sums[v, row] / sums[v, 6]
            rgb[v, row] = np.uint8(np.rint(sums[v, 3 + row] / sums[v, 6]))
    return xyz, rgb, sums[:, 6].copy()


def _sparse_inverse(key: np.ndarray, key_range: int) -> tuple[np.ndarray, int]:
    """Each point's voxel (0..m-1, in key order) and m, for keys spread too wide for a dense
    grid. Only the keys of runs of equal consecutive keys are sorted: a camera cloud in
    pixel order has runs of a few points per voxel (neighbouring pixels share one), so
    the sort is several times shorter (the simulator's whole room at 2 cm: 577k points,
    ~110k runs); any other order costs one extra pass."""
    run_keys, starts = _runs(key)
    _, run_voxel, counts = _group(run_keys, key_range)
    lengths = np.diff(np.append(starts, len(key)))
    return np.repeat(run_voxel.astype(np.int32), lengths), len(counts)


@njit(cache=True, nogil=True)
def _runs(key):
    """The keys of the runs of equal consecutive ``key`` values, and the runs' first indices."""
    run_keys = np.empty(key.shape[0], np.int64)
    starts = np.empty(key.shape[0], np.int64)
    runs = 0
    for i in range(key.shape[0]):
        if runs == 0 or key[i] != run_keys[runs - 1]:
            run_keys[runs], starts[runs] = key[i], i
            runs += 1
    return run_keys[:runs].copy(), starts[:runs].copy()


def _group(key: np.ndarray, key_range: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``np.unique(key, return_inverse=True, return_counts=True)`` of non-negative keys below
    ``key_range`` in half its time (on the 577k points of the simulator's whole room): one
    argsort, of 32-bit keys when they fit."""
    if key_range <= np.iinfo(np.int32).max:
        key = key.astype(np.int32)
    order = np.argsort(key)
    ordered = key[order]
    first = np.empty(len(key), bool)
    first[:1] = True
    np.not_equal(ordered[1:], ordered[:-1], out=first[1:])
    inverse = np.empty(len(key), np.intp)
    inverse[order] = np.cumsum(first) - 1
    starts = np.flatnonzero(first)
    counts = np.diff(np.append(starts, len(key)))
    return ordered[starts].astype(np.int64), inverse, counts


def statistical_outlier_mask(cloud: Cloud, mean_k: int, std_dev_mul: float) -> np.ndarray:
    """Mask of the inliers of a statistical outlier filter (PCL semantics).

    For every point the mean distance to its ``mean_k`` nearest neighbours
    (itself excluded) is computed; a point is an outlier when that mean is
    above ``mu + std_dev_mul * sigma`` of all those means.
    """
    check_cloud(cloud)
    mean_k = check_int(mean_k, "mean_k", 1, 1000)
    std_dev_mul = check_float(std_dev_mul, "std_dev_mul", 0.0, 100.0, low_open=True)
    n = len(cloud)
    if n < 2:
        return np.ones(n, bool)
    import open3d as o3d  # deferred: importing Open3D costs about a second

    # Open3D counts the point itself among its neighbours (at distance 0),
    # which scales every mean by k / (k + 1) and so leaves the decision
    # unchanged; asking for k + 1 gives PCL's k real neighbours. Measured:
    # the same mask as a scipy cKDTree query, 25 % faster.
    k = min(mean_k, n - 1)
    points = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.xyz.astype(np.float64)))
    _, kept = points.remove_statistical_outlier(nb_neighbors=k + 1, std_ratio=std_dev_mul)
    mask = np.zeros(n, bool)
    mask[np.asarray(kept, np.int64)] = True
    return mask


def remove_statistical_outliers(cloud: Cloud, mean_k: int, std_dev_mul: float) -> Cloud:
    """The cloud without its statistical outliers; see :func:`statistical_outlier_mask`."""
    return cloud.select(statistical_outlier_mask(cloud, mean_k, std_dev_mul))


def voxel_neighbour_counts(cloud: Cloud, leaf: float) -> np.ndarray:
    """How many of the 26 voxels around each point's own (edge ``leaf``, aligned to the
    world origin as in :func:`voxel_downsample`) hold a point of ``cloud``; (N,) int."""
    check_cloud(cloud)
    leaf = check_float(leaf, "leaf", 0.0, 10.0, low_open=True)
    n = len(cloud)
    if n == 0:
        return np.zeros(0, np.int64)
    key, dims = voxel_keys(np.ascontiguousarray(cloud.xyz.T), leaf, pad=1)  # no wrap-around
    if int(dims[0]) * int(dims[1]) * int(dims[2]) <= max(64 * n, 1 << 23):
        # Bounded region (the table crop: ~1.2M voxels): a dense occupancy grid.
        return _dense_neighbour_counts(key, dims)
    return _sparse_neighbour_counts(key, int(dims[0]), int(dims[0]) * int(dims[1]))


@njit(cache=True, nogil=True)
def _dense_neighbour_counts(key, dims):
    """:func:`voxel_neighbour_counts` from keys of a grid with a free cell on every side:
    26 look-ups per point in an occupancy grid, so the time follows the points rather than
    the grid's cells (the table crop's 25k voxels lie in a grid of 1.2M cells)."""
    occupied = np.zeros(dims[0] * dims[1] * dims[2], np.uint8)
    for k in key:
        occupied[k] = 1
    row, plane = dims[0], dims[0] * dims[1]
    counts = np.empty(key.shape[0], np.int64)
    for i in range(key.shape[0]):
        total = -1  # the point's own voxel
        for dz in (-plane, 0, plane):
            for dy in (-row, 0, row):
                centre = key[i] + dz + dy
                total += occupied[centre - 1] + occupied[centre] + occupied[centre + 1]
        counts[i] = total
    return counts


def _sparse_neighbour_counts(key: np.ndarray, row: int, plane: int) -> np.ndarray:
    """:func:`voxel_neighbour_counts` of a spread-out cloud (a dense grid would not fit), from
    each point's voxel key ``x + row * y + plane * z`` (a free voxel on every side).

    Keys sorted by (z, y, x) put a voxel's x-neighbours next to it and each neighbouring
    row's three candidates side by side; the sorted keys of a neighbouring row's start
    (key + row offset - 1) rise with the key, so one pointer per row offset walks the keys
    once: nine merge walks rather than a search per voxel and row, which take three times
    as long on the 343k voxels of the simulator's whole room.
    """
    # The voxel grid's output is already sorted and unique (one point per voxel, ordered by
    # voxel index): no sort then.
    if len(key) < 2 or bool((key[1:] > key[:-1]).all()):
        keys, inverse = key, None
    else:
        keys, inverse, _ = _group(key, int(key.max()) + 1)
    offsets = np.array([dz * plane + dy * row for dz in (-1, 0, 1) for dy in (-1, 0, 1)], np.int64)
    counts = _merge_neighbour_counts(np.ascontiguousarray(keys, np.int64), offsets)
    return counts if inverse is None else counts[inverse]


@njit(cache=True, nogil=True)
def _merge_neighbour_counts(keys, offsets):
    """For each of the sorted, distinct ``keys``: how many keys lie within 1 of key + offset
    for some row offset (the voxel's own key not counted)."""
    m = keys.shape[0]
    counts = np.full(m, -1, np.int64)  # the voxel itself is met in the offset-0 row
    for offset in offsets:
        j = 0
        for i in range(m):
            start = keys[i] + offset - 1
            while j < m and keys[j] < start:
                j += 1
            k = j
            while k < m and keys[k] <= start + 2:
                counts[i] += 1
                k += 1
    return counts


def voxel_outlier_mask(cloud: Cloud, leaf: float, min_neighbours: int) -> np.ndarray:
    """Mask of the points with at least ``min_neighbours`` of the 26 voxels around their own
    occupied: PCL's RadiusOutlierRemoval, counted on the voxel grid.

    Meant for the output of ``voxel_downsample(cloud, leaf)`` (one point per
    voxel). A surface sampled at ``leaf`` occupies 8 or more of a voxel's
    neighbours, 5 or more along its edges; the task's haze (a sparse 2 cm
    copy of the scene, displaced) occupies 0 to 2 away from the surfaces.
    On the test scenes it keeps 99 % of the object points the statistical
    filter (k 10, std_dev_mul 0.5) keeps, for the same recognition, in ~0.5 ms
    where that filter takes ~25 ms: hence the pipeline's default.
    """
    min_neighbours = check_int(min_neighbours, "min_neighbours", 0, 26)
    return voxel_neighbour_counts(cloud, leaf) >= min_neighbours


def remove_voxel_outliers(cloud: Cloud, leaf: float, min_neighbours: int) -> Cloud:
    """The cloud without its voxel outliers; see :func:`voxel_outlier_mask`."""
    return cloud.select(voxel_outlier_mask(cloud, leaf, min_neighbours))
