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
from dataclasses import dataclass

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


@dataclass(frozen=True)
class VoxelGrid:
    """A voxel grid's output (``cloud``, one point per voxel in key order) and, when its grid
    fits an occupancy bitmap, the voxels' keys of a grid with a free cell on every side
    (``dims`` cells), and the bitmap: the outlier count then needs neither new keys nor a
    new bitmap (:meth:`neighbour_counts`)."""

    cloud: Cloud
    leaf: float
    keys: np.ndarray | None = None
    bits: np.ndarray | None = None
    dims: np.ndarray | None = None

    def neighbour_counts(self) -> np.ndarray:
        """:func:`voxel_neighbour_counts` of the grid's output."""
        if self.bits is None:
            return voxel_neighbour_counts(self.cloud, self.leaf)
        return _bitmap_neighbour_counts(self.keys, self.bits, self.dims)


def voxel_downsample(cloud: Cloud, leaf: float) -> Cloud:
    """One point per occupied cubic voxel of edge ``leaf`` metres (PCL VoxelGrid).

    The output point is the mean position of the voxel's points and its colour
    the rounded mean colour; its ``weight`` is how many camera points it
    stands for (the sum of the input weights), so centroids stay unbiased. Voxels are
    aligned to the world origin (not to the cloud's bounding box), so the grid does not
    shift from frame to frame.
    Output order is by voxel index, so the result is deterministic.
    """
    return voxel_grid(cloud, leaf).cloud


def voxel_grid(cloud: Cloud, leaf: float) -> VoxelGrid:
    """:func:`voxel_downsample`'s output with what the outlier count can reuse."""
    cells = voxel_cells(cloud, leaf)
    return VoxelGrid(cells.means(), leaf, cells.keys, cells.bits, cells.dims)


@dataclass(frozen=True)
class VoxelCells:
    """Each point's voxel (``inverse``, 0..m-1 in key order) before any voxel is averaged,
    with the points' (3, N) rows, so the outlier count can run first and only the voxels it
    keeps be averaged (:meth:`means`): the haze's lone voxels, half of a room's, never are.
    ``keys``, ``bits`` and ``dims`` as in :class:`VoxelGrid` (None without a bitmap)."""

    leaf: float
    inverse: np.ndarray
    m: int
    columns: np.ndarray
    colours: np.ndarray
    weight: np.ndarray
    keys: np.ndarray | None = None
    bits: np.ndarray | None = None
    dims: np.ndarray | None = None

    def neighbour_counts(self) -> np.ndarray:
        """:func:`voxel_neighbour_counts` of the voxels, in key order."""
        if self.bits is None:
            return voxel_neighbour_counts(self.means(), self.leaf)
        return _bitmap_neighbour_counts(self.keys, self.bits, self.dims)

    def means(self, keep: np.ndarray | None = None) -> Cloud:
        """:func:`voxel_downsample`'s output, or ``select(keep)`` of it (a boolean mask of
        the m voxels) with only the kept voxels averaged: the same points bit for bit."""
        inverse, m = self.inverse, self.m
        if keep is not None:
            # Each voxel's place among the kept ones, -1 for a dropped one (voxel_means
            # skips its points).
            kept = np.flatnonzero(keep)
            place = np.full(len(keep), -1, np.int32)
            place[kept] = np.arange(len(kept), dtype=np.int32)
            inverse, m = place[inverse], len(kept)
        if m == 0:
            return Cloud.empty()
        xyz, rgb, total = voxel_means(inverse, m, self.columns, self.colours, self.weight)
        return Cloud(xyz, rgb, total.astype(np.float32))


def voxel_cells(cloud: Cloud, leaf: float) -> VoxelCells:
    """The voxels (edge ``leaf``) of ``cloud``'s points, not yet averaged; see :class:`VoxelCells`."""
    check_cloud(cloud)
    leaf = check_float(leaf, "leaf", 0.0, 10.0, low_open=True)
    n = len(cloud)
    if n == 0:
        return VoxelCells(leaf, np.zeros(0, np.int32), 0, np.zeros((3, 0), np.float32),
                          np.zeros((3, 0), np.uint8), np.empty(0))
    # Work on (3, N) rows: reductions along the first axis of an (N, 3) array
    # are about ten times slower than along contiguous rows.
    columns = np.ascontiguousarray(cloud.xyz.T)
    # A free cell on every side, for the outlier count; it keeps the keys' order.
    key, dims = voxel_keys(columns, leaf, pad=1)
    n_cells = int(dims[0]) * int(dims[1]) * int(dims[2])
    bits = keys = None
    if n_cells <= MAX_BITMAP_CELLS:
        # A room-sized region (the whole view at 5 mm: 200M cells, 25 MB of bits) or less:
        # an occupancy bitmap is O(N + cells / 64) and avoids sorting the keys.
        bits = _occupancy(key, n_cells)
        inverse, keys = _bitmap_inverse(key, bits)
        m = len(keys)
    else:
        inverse, m = _sparse_inverse(key, n_cells)
    weight = np.empty(0) if cloud.weight is None else cloud.weight.astype(np.float64)
    return VoxelCells(leaf, inverse, m, columns, np.ascontiguousarray(cloud.rgb.T), weight, keys,
                      bits, None if bits is None else dims)


# The largest grid (cells) the voxel grid and the outlier count mark in an occupancy bitmap:
# 64 MB of bits, zeroed and scanned in a few ms; a wider cloud sorts its keys instead.
MAX_BITMAP_CELLS = 1 << 29


@njit(cache=True, nogil=True)
def _occupancy(key, n_cells):
    """The bitmap of the occupied cells of a grid of ``n_cells``: bit ``k & 63`` of word
    ``k >> 6`` set for every key k."""
    bits = np.zeros((n_cells + 63) >> 6, np.uint64)
    for k in key:
        bits[k >> 6] |= np.uint64(1) << np.uint64(k & 63)
    return bits


@njit(cache=True, nogil=True)
def _bitmap_inverse(key, bits):
    """Each point's voxel (0..m-1, in key order) and the m voxels' keys, from the occupancy
    bitmap of the keys:
    the number of occupied cells below its own, as the running count of set bits of the
    words before its word plus those below its bit in it. The time follows the points and
    the cells / 64 words, where a slot per cell took 32 times the memory."""
    before = np.empty(bits.shape[0], np.int32)
    m = 0
    for w in range(bits.shape[0]):
        before[w] = m
        x = bits[w]
        if not x:  # most words of a room's grid
            continue
        # The set bits of a word, by adding neighbouring fields (SWAR).
        x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
        x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
        x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
        m += np.int32((x * np.uint64(0x0101010101010101)) >> np.uint64(56))
    inverse = np.empty(key.shape[0], np.int32)
    voxel_keys = np.empty(m, np.int64)
    for i in range(key.shape[0]):
        k = key[i]
        if i and k == key[i - 1]:  # neighbouring pixels in one voxel: a run of equal keys
            inverse[i] = inverse[i - 1]
            continue
        x = bits[k >> 6] & ((np.uint64(1) << np.uint64(k & 63)) - np.uint64(1))
        x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
        x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
        x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
        inverse[i] = before[k >> 6] + np.int32((x * np.uint64(0x0101010101010101)) >> np.uint64(56))
        voxel_keys[inverse[i]] = k
    return inverse, voxel_keys


# The most voxels whose running sums (56 bytes each, 2 MB) voxel_means keeps in one table.
SUMS_IN_CACHE = 1 << 15


@njit(cache=True, nogil=True)
def voxel_means(inverse, m, columns, colours, weight):
    """Per voxel (``inverse``: each point's voxel, 0..m-1, or -1 for a point left out): the
    mean position (float32) and rounded mean colour of (3, N) ``columns`` and ``colours``, weighted by ``weight`` (by 1
    when it is empty), and the voxel's total weight (float64). The sums run in point order
    in float64, as np.bincount's do, so the result is the NumPy formulation's (np.bincount
    sums) bit for bit.

    A table of running sums (56 bytes a voxel) that fits in a core's cache (the table crop's
    26k voxels) takes every point in turn. A larger one (the whole view's 340k voxels:
    19 MB) would miss the cache at almost every point: the points are then put in voxel
    order (a stable counting sort, whose per-voxel counts do fit) and each voxel is summed
    in registers."""
    n = inverse.shape[0]
    weighted = weight.shape[0] > 0
    if m <= SUMS_IN_CACHE:
        sums = np.zeros((m, 7))
        for i in range(n):
            v = inverse[i]
            if v < 0:
                continue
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
    start = np.zeros(m + 1, np.int32)
    for i in range(n):
        # A left-out point (-1) counts in start[0]: the voxels' runs in ``order`` then
        # begin that many places later, and its first places stay unused.
        start[inverse[i] + 1] += 1
    for v in range(m):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    order = np.empty(n, np.int32)
    for i in range(n):
        v = inverse[i]
        if v >= 0:
            order[fill[v]] = i
            fill[v] += 1
    xyz = np.empty((m, 3), np.float32)
    rgb = np.empty((m, 3), np.uint8)
    total = np.empty(m)
    for v in range(m):
        x = y = z = r = g = b = w_sum = 0.0
        for j in range(start[v], start[v + 1]):
            i = order[j]
            w = weight[i] if weighted else 1.0
            x += np.float64(columns[0, i]) * w
            y += np.float64(columns[1, i]) * w
            z += np.float64(columns[2, i]) * w
            r += np.float64(colours[0, i]) * w
            g += np.float64(colours[1, i]) * w
            b += np.float64(colours[2, i]) * w
            w_sum += w
        xyz[v, 0], xyz[v, 1], xyz[v, 2] = x / w_sum, y / w_sum, z / w_sum
        rgb[v, 0] = np.uint8(np.rint(r / w_sum))
        rgb[v, 1] = np.uint8(np.rint(g / w_sum))
        rgb[v, 2] = np.uint8(np.rint(b / w_sum))
        total[v] = w_sum
    return xyz, rgb, total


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
    if int(dims[0]) * int(dims[1]) * int(dims[2]) <= MAX_BITMAP_CELLS:
        # Up to a room (the table crop: ~1.2M cells, the whole view 200M): a bitmap.
        return _bitmap_neighbour_counts(key, _occupancy(key, int(np.prod(dims))), dims)
    return _sparse_neighbour_counts(key, int(dims[0]), int(dims[0]) * int(dims[1]))


@njit(cache=True, nogil=True)
def _bitmap_neighbour_counts(key, bits, dims):
    """:func:`voxel_neighbour_counts` from keys of a grid with a free cell on every side:
    26 look-ups per point in an occupancy bitmap, so the time follows the points rather than
    the grid's cells (the table crop's 25k voxels lie in a grid of 1.2M cells). Points in
    key order (the voxel grid's output) read each of the nine neighbouring rows' bits in
    rising order: nine streams through the bitmap rather than random reads."""
    row, plane = dims[0], dims[0] * dims[1]
    counts = np.empty(key.shape[0], np.int64)
    for i in range(key.shape[0]):
        total = -1  # the point's own voxel
        for dz in (-plane, 0, plane):
            for dy in (-row, 0, row):
                # The row's three cells from key - 1, as three bits of one or two words.
                k = key[i] + dz + dy - 1
                shift = np.uint64(k & 63)
                three = bits[k >> 6] >> shift
                if shift > np.uint64(61):
                    three |= bits[(k >> 6) + 1] << (np.uint64(64) - shift)
                total += (three & np.uint64(1)) + ((three >> np.uint64(1)) & np.uint64(1)) + \
                    ((three >> np.uint64(2)) & np.uint64(1))
        counts[i] = total
    return counts


def _sparse_neighbour_counts(key: np.ndarray, row: int, plane: int) -> np.ndarray:
    """:func:`voxel_neighbour_counts` of a spread-out cloud (no bitmap of its grid would fit), from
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
