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
from numba import njit, types
from numba.extending import intrinsic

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
    # An unbounded side compares with an infinity, which every finite value passes; a point
    # with a NaN coordinate fails a comparison on any axis, so it leaves with the crop.
    return _inside_limits(np.ascontiguousarray(cloud.xyz, np.float32), *_box_limits(limits))


def _box_limits(limits: Mapping) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` (3,) float32 of ``{axis: (min, max)}`` limits, infinite on an axis they
    leave free; ValueError for a malformed one."""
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
    return lo, hi


@njit(cache=True, nogil=True)
def _inside_limits(xyz, lo, hi):
    """Mask of the (N, 3) float32 points with ``lo <= coordinate <= hi`` on every axis: one
    pass over the points as they lie, where NumPy's six comparisons want the coordinates as
    contiguous rows (a transposed copy of the cloud) and make six passes (the simulator's
    577k points on a 2-core AMD EPYC: 5.3 -> 2.9 ms, the same mask)."""
    mask = np.empty(xyz.shape[0], np.bool_)
    lo_x, lo_y, lo_z, hi_x, hi_y, hi_z = lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
    for i in range(xyz.shape[0]):
        x, y, z = xyz[i, 0], xyz[i, 1], xyz[i, 2]
        mask[i] = (x >= lo_x) & (x <= hi_x) & (y >= lo_y) & (y <= hi_y) & (z >= lo_z) & (z <= hi_z)
    return mask


def crop_box(cloud: Cloud, limits: Mapping = TABLE_CROP_LIMITS) -> Cloud:
    """Apply pass-through crops on several axes at once (default: the front table region):
    ``cloud.select(crop_box_mask(cloud, limits))``, the kept rows copied as the mask is
    made (the simulator's 577k points to 151k: 5.4 -> 4.2 ms on a 2-core AMD EPYC)."""
    check_cloud(cloud)
    xyz = np.ascontiguousarray(cloud.xyz, np.float32)
    mask = _inside_limits(xyz, *_box_limits(limits))
    weight = np.empty(0, np.float32) if cloud.weight is None else cloud.weight
    xyz, rgb, weight = _kept_rows(mask, xyz, np.ascontiguousarray(cloud.rgb), weight)
    return Cloud(xyz, rgb, None if cloud.weight is None else weight)


@njit(cache=True, nogil=True)
def _kept_rows(mask, xyz, rgb, weight):
    """The rows of (N, 3) ``xyz`` and ``rgb`` and of ``weight`` (N, or empty for none) where
    ``mask`` is set, in order: one compiled copy, where take() with the mask's indices
    makes three passes over an index array."""
    kept = 0
    for i in range(mask.shape[0]):
        kept += mask[i]
    out_xyz = np.empty((kept, 3), xyz.dtype)
    out_rgb = np.empty((kept, 3), rgb.dtype)
    weighted = weight.shape[0] > 0
    out_weight = np.empty(kept if weighted else 0, weight.dtype)
    row = 0
    for i in range(mask.shape[0]):
        if mask[i]:
            for axis in range(3):
                out_xyz[row, axis] = xyz[i, axis]
                out_rgb[row, axis] = rgb[i, axis]
            if weighted:
                out_weight[row] = weight[i]
            row += 1
    return out_xyz, out_rgb, out_weight


# Voxel keys are int64 products of the three axes' cell counts; a cloud may span at most
# 2**20 cells per axis (5 km at a 5 mm leaf), so that no key can overflow.
MAX_CELLS_PER_AXIS = 1 << 20


def voxel_keys(xyz: np.ndarray, leaf: float, pad: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(key, dims)`` of (N, 3) float32 points: each point's voxel (cells of edge ``leaf``
    aligned to the origin) as one int64 ``x + dims[0] * (y + dims[1] * z)`` of a grid of
    ``dims`` (3,) cells whose lowest occupied cell lies ``pad`` cells from its corner on
    every axis (``pad`` free cells on each side). A voxel index is
    floor(coordinate * (1 / leaf)) in float32, as NumPy computes it on a float32 array.
    ValueError when a coordinate is not finite or the cloud spans more cells than a key
    can hold, instead of integers that wrapped round."""
    xyz = np.ascontiguousarray(xyz, np.float32)  # as the kernels read it (a no-op for a Cloud's)
    scale = np.float32(1.0 / leaf)
    low, high, finite = _cell_range(xyz, scale)
    if not finite:
        raise ValueError("the cloud has points with a non-finite coordinate: drop them first "
                         "(filter_scene does)")
    if ((high - low) >= MAX_CELLS_PER_AXIS).any() or (np.abs(np.concatenate([low, high])) >= 2**40).any():
        extent = (high - low) * leaf
        raise ValueError(f"the cloud spans {np.round(extent, 1).tolist()} m, more than "
                         f"{MAX_CELLS_PER_AXIS} voxels of {leaf} m per axis: crop it to the workspace "
                         f"(crop_x, crop_y, crop_z) or use a larger voxel")
    dims = (high - low).astype(np.int64) + 1 + 2 * pad
    return _cell_keys(xyz, scale, low.astype(np.int64) - pad, dims), dims


@njit(cache=True, nogil=True)
def _cell_range(xyz, scale):
    """Per axis, the lowest and highest voxel index of (N, 3) points (as float64), and
    whether every coordinate was finite: the extremes of the scaled coordinates, floored
    once (floor is monotonic), in one pass over the points as they lie, where NumPy's
    floor, min, max and conversion make four over whole arrays (and want the coordinates
    as contiguous rows: a transposed copy of the cloud). The extremes are kept in scalars,
    not an array that every point would load and store."""
    low_x = low_y = low_z = np.float32(np.inf)
    high_x = high_y = high_z = np.float32(-np.inf)
    finite = True
    for i in range(xyz.shape[0]):
        x, y, z = xyz[i, 0] * scale, xyz[i, 1] * scale, xyz[i, 2] * scale
        low_x, high_x = min(low_x, x), max(high_x, x)
        low_y, high_y = min(low_y, y), max(high_y, y)
        low_z, high_z = min(low_z, z), max(high_z, z)
        finite &= np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
    lowest = np.array([low_x, low_y, low_z], np.float32)
    highest = np.array([high_x, high_y, high_z], np.float32)
    return np.floor(lowest).astype(np.float64), np.floor(highest).astype(np.float64), finite


@njit(cache=True, nogil=True)
def _cell_keys(xyz, scale, origin, dims):
    """Each (N, 3) C-contiguous point's key ``x + dims[0] * (y + dims[1] * z)`` of its cell
    counted from ``origin``. The coordinates are read from the flat array: indexing it as
    (i, axis) took four times as long here (577k points: 4.9 -> 1.2 ms)."""
    key = np.empty(xyz.shape[0], np.int64)
    origin_x, origin_y, origin_z = origin[0], origin[1], origin[2]
    row, layer = dims[0], dims[0] * dims[1]
    flat = xyz.reshape(-1)
    for i in range(xyz.shape[0]):
        x = np.int64(np.floor(flat[3 * i] * scale)) - origin_x
        y = np.int64(np.floor(flat[3 * i + 1] * scale)) - origin_y
        z = np.int64(np.floor(flat[3 * i + 2] * scale)) - origin_z
        key[i] = x + row * y + layer * z
    return key


@intrinsic
def _popcount(typingctx, word):
    """The set bits of a uint64 (the CPU's population count)."""
    def codegen(context, builder, signature, args):
        return builder.ctpop(args[0])
    return types.uint64(types.uint64), codegen


@dataclass(frozen=True)
class VoxelCells:
    """The voxel grid (edge ``leaf``) of a cloud before any voxel is averaged: each point's
    voxel (``inverse``, 0..m-1 in key order), the m voxels' ``keys`` in a grid of ``dims``
    cells with a free cell on every side, and the points themselves. The outlier count runs
    on the keys first (:meth:`neighbour_counts`) and only the voxels it keeps are averaged
    (:meth:`means`): the sparse voxels of the haze and of far surfaces, half of a room's,
    never are.

    ``table`` and ``words``: the grid's occupancy as a two-level bitmap
    (:func:`_block_occupancy`), for a grid of up to MAX_BITMAP_CELLS cells; None for a
    wider one, whose count then walks the sorted keys."""

    leaf: float
    inverse: np.ndarray
    keys: np.ndarray
    dims: np.ndarray
    xyz: np.ndarray
    rgb: np.ndarray
    weight: np.ndarray
    table: np.ndarray | None = None
    words: np.ndarray | None = None

    @property
    def m(self) -> int:
        return len(self.keys)

    def neighbour_counts(self) -> np.ndarray:
        """:func:`voxel_neighbour_counts` of the voxels, in key order."""
        if self.table is None:
            return _merge_neighbour_counts(self.keys, _row_offsets(self.dims))
        return _block_neighbour_counts(self.keys, self.table, self.words, self.dims)

    def means(self, keep: np.ndarray | None = None) -> Cloud:
        """:func:`voxel_downsample`'s output, or ``select(keep)`` of it (a boolean mask of
        the m voxels) with only the kept voxels averaged: the same points bit for bit."""
        if keep is None:
            place, m = np.arange(self.m, dtype=np.int32), self.m
        else:
            # Each voxel's place among the kept ones, -1 for a dropped one (voxel_means
            # skips its points).
            kept = np.flatnonzero(keep)
            place = np.full(len(keep), -1, np.int32)
            place[kept] = np.arange(len(kept), dtype=np.int32)
            m = len(kept)
        if m == 0:
            return Cloud.empty()
        xyz, rgb, total = voxel_means(self.inverse, place, m, self.xyz, self.rgb, self.weight)
        return Cloud(xyz, rgb, total.astype(np.float32))


def voxel_cells(cloud: Cloud, leaf: float) -> VoxelCells:
    """The voxels (edge ``leaf``) of ``cloud``'s points, not yet averaged; see :class:`VoxelCells`."""
    check_cloud(cloud)
    leaf = check_float(leaf, "leaf", 0.0, 10.0, low_open=True)
    weight = np.empty(0) if cloud.weight is None else cloud.weight.astype(np.float64)
    if len(cloud) == 0:
        return VoxelCells(leaf, np.zeros(0, np.int32), np.zeros(0, np.int64), np.ones(3, np.int64),
                          cloud.xyz, cloud.rgb, weight)
    # A free cell on every side, for the outlier count; it keeps the keys' order.
    key, dims = voxel_keys(cloud.xyz, leaf, pad=1)
    n_cells = int(dims[0]) * int(dims[1]) * int(dims[2])
    if n_cells <= MAX_BITMAP_CELLS:
        table, words = _block_occupancy(key, n_cells)
        inverse, keys = _block_inverse(key, table, words)
        return VoxelCells(leaf, inverse, keys, dims, cloud.xyz, cloud.rgb, weight, table, words)
    inverse, keys = _sparse_inverse(key, n_cells)
    return VoxelCells(leaf, inverse, keys, dims, cloud.xyz, cloud.rgb, weight)


def voxel_downsample(cloud: Cloud, leaf: float) -> Cloud:
    """One point per occupied cubic voxel of edge ``leaf`` metres (PCL VoxelGrid).

    The output point is the mean position of the voxel's points and its colour
    the rounded mean colour; its ``weight`` is how many camera points it
    stands for (the sum of the input weights), so centroids stay unbiased. Voxels are
    aligned to the world origin (not to the cloud's bounding box), so the grid does not
    shift from frame to frame.
    Output order is by voxel index, so the result is deterministic.
    """
    return voxel_cells(cloud, leaf).means()


# The largest grid (cells) the voxel grid and the outlier count mark in an occupancy bitmap
# (its block table: 4 MB at most); a wider cloud sorts its keys instead.
MAX_BITMAP_CELLS = 1 << 29
# The occupancy bitmap is kept in blocks of 2**BLOCK_SHIFT consecutive cells (eight 64-bit
# words), only the occupied blocks stored. The whole view at 5 mm is a grid of 200M cells:
# a flat bitmap of 25 MB to zero and scan, with a 13 MB table of running counts for the
# voxel index, both read at random by the points; ~34k of its 400k blocks are occupied:
# 2 MB of words and a 1.6 MB table.
BLOCK_SHIFT = 9


@njit(cache=True, nogil=True)
def _block_occupancy(key, n_cells):
    """The occupancy bitmap of the keys of a grid of ``n_cells``, in blocks: ``table[b]``
    is the slot of block b (cells ``b << BLOCK_SHIFT`` on) or -1 when none of its cells is
    occupied, and ``words[8 * slot + w]`` the block's w-th word: bit ``k & 63`` of word
    ``(k >> 6) & 7`` set for every key k. The occupied blocks' slots rise with the block,
    so walks through the grid in key order read the words in rising order too."""
    table = np.full((n_cells >> BLOCK_SHIFT) + 1, -1, np.int32)
    last = -1
    for k in key:
        if k != last:  # neighbouring pixels in one voxel: a run of equal keys
            table[k >> BLOCK_SHIFT] = 0
            last = k
    slots = 0
    for b in range(table.shape[0]):
        if table[b] == 0:
            table[b] = slots
            slots += 1
    words = np.zeros(8 * slots, np.uint64)
    last = -1
    for k in key:
        if k != last:
            words[8 * table[k >> BLOCK_SHIFT] + ((k >> 6) & 7)] |= np.uint64(1) << np.uint64(k & 63)
            last = k
    return table, words


@njit(cache=True, nogil=True)
def _block_inverse(key, table, words):
    """Each point's voxel (0..m-1, in key order) and the m voxels' keys, from the keys'
    occupancy bitmap (:func:`_block_occupancy`): the number of occupied cells below its
    own, as the count of set bits of the words before its word (a running count per word,
    in slot order, which is block order) plus those below its bit in its word. One count
    per word rather than per block: a point then takes one word's bits, not up to eight
    (the whole view at 5 mm: 6-8 -> 3.5-4 ms)."""
    below = np.empty(words.shape[0], np.int32)
    m = 0
    for w in range(words.shape[0]):
        below[w] = m
        m += np.int32(_popcount(words[w]))
    inverse = np.empty(key.shape[0], np.int32)
    voxel_keys = np.empty(m, np.int64)
    last, voxel = -1, 0
    for i in range(key.shape[0]):
        k = key[i]
        if k != last:  # neighbouring pixels in one voxel: a run of equal keys
            word = 8 * table[k >> BLOCK_SHIFT] + ((k >> 6) & 7)
            voxel = below[word] + np.int32(
                _popcount(words[word] & ((np.uint64(1) << np.uint64(k & 63)) - np.uint64(1))))
            voxel_keys[voxel] = k
            last = k
        inverse[i] = voxel
    return inverse, voxel_keys


@njit(cache=True, nogil=True)
def voxel_means(inverse, place, m, xyz, rgb, weight):
    """Per output voxel (``place[inverse[i]]``: point i's voxel's place, 0..m-1, or -1 for a
    point left out): the mean position (float32) and rounded mean colour of (N, 3) ``xyz``
    and ``rgb``, weighted by ``weight`` (by 1 when it is empty), and the voxel's total
    weight (float64). The sums run in point order in float64, as np.bincount's do, so the
    result is the NumPy formulation's (np.bincount sums) bit for bit.

    A camera cloud in pixel order comes in runs of points of one voxel (neighbouring pixels
    share it: the simulator's whole view at 2 cm has 140k runs of its 577k points). A run is
    summed in registers, starting from its voxel's sums so far, and its voxel's row of the
    table of sums is read and written once a run, not once a point: the same additions in
    the same order. On that view this is 2.5 times faster at 2 cm than summing every point
    into the table, and within 5 % of it at 5 mm or with the points shuffled."""
    n = inverse.shape[0]
    weighted = weight.shape[0] > 0
    sums = np.zeros((m, 7))
    current = -1
    x = y = z = r = g = b = w_sum = 0.0
    for i in range(n):
        v = place[inverse[i]]
        if v != current:
            if current >= 0:
                row = sums[current]
                row[0], row[1], row[2], row[3], row[4], row[5], row[6] = x, y, z, r, g, b, w_sum
            current = v
            if v < 0:
                continue
            row = sums[v]
            x, y, z, r, g, b, w_sum = row[0], row[1], row[2], row[3], row[4], row[5], row[6]
        elif v < 0:
            continue
        w = weight[i] if weighted else 1.0
        x += np.float64(xyz[i, 0]) * w
        y += np.float64(xyz[i, 1]) * w
        z += np.float64(xyz[i, 2]) * w
        r += np.float64(rgb[i, 0]) * w
        g += np.float64(rgb[i, 1]) * w
        b += np.float64(rgb[i, 2]) * w
        w_sum += w
    if current >= 0:
        row = sums[current]
        row[0], row[1], row[2], row[3], row[4], row[5], row[6] = x, y, z, r, g, b, w_sum
    means = np.empty((m, 3), np.float32)
    colours = np.empty((m, 3), np.uint8)
    for v in range(m):
        for axis in range(3):
            means[v, axis] = sums[v, axis] / sums[v, 6]
            colours[v, axis] = np.uint8(np.rint(sums[v, 3 + axis] / sums[v, 6]))
    return means, colours, sums[:, 6].copy()


def _sparse_inverse(key: np.ndarray, key_range: int) -> tuple[np.ndarray, np.ndarray]:
    """Each point's voxel (0..m-1, in key order) and the m voxels' keys, for keys spread too
    wide for a bitmap. Only the keys of runs of equal consecutive keys are sorted: a camera
    cloud in pixel order has runs of a few points per voxel (neighbouring pixels share one),
    so the sort is several times shorter (the simulator's whole room at 2 cm: 577k points,
    ~110k runs); any other order costs one extra pass."""
    run_keys, starts = _runs(key)
    keys, run_voxel, _ = _group(run_keys, key_range)
    lengths = np.diff(np.append(starts, len(key)))
    return np.repeat(run_voxel.astype(np.int32), lengths), keys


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
    key, dims = voxel_keys(cloud.xyz, leaf, pad=1)  # no wrap-around
    n_cells = int(dims[0]) * int(dims[1]) * int(dims[2])
    if n_cells <= MAX_BITMAP_CELLS:
        # Up to a room (the table crop: ~1.2M cells, the whole view 200M): a bitmap.
        return _block_neighbour_counts(key, *_block_occupancy(key, n_cells), dims)
    return _sparse_neighbour_counts(key, dims)


def _row_offsets(dims: np.ndarray) -> np.ndarray:
    """The key offsets of the nine rows of cells (along x) around a cell's, itself included."""
    row, plane = int(dims[0]), int(dims[0]) * int(dims[1])
    return np.array([dz * plane + dy * row for dz in (-1, 0, 1) for dy in (-1, 0, 1)], np.int64)


@njit(cache=True, nogil=True)
def _block_neighbour_counts(key, table, words, dims):
    """:func:`voxel_neighbour_counts` from keys of a grid with a free cell on every side and
    their occupancy bitmap (:func:`_block_occupancy`): 26 look-ups per point, so the time
    follows the points rather than the grid's cells (the table crop's 25k voxels lie in a
    grid of 1.2M cells). Points in key order (the voxel grid's) read each of the nine
    neighbouring rows' blocks and words in rising order: nine streams through the bitmap
    rather than random reads."""
    row, plane = dims[0], dims[0] * dims[1]
    counts = np.empty(key.shape[0], np.int64)
    for i in range(key.shape[0]):
        total = -1  # the point's own voxel
        for dz in (-plane, 0, plane):
            for dy in (-row, 0, row):
                # The row's three cells from key - 1, as three bits of one or two words.
                k = key[i] + dz + dy - 1
                w = k >> 6
                shift = np.uint64(k & 63)
                slot = table[w >> 3]
                three = words[8 * slot + (w & 7)] >> shift if slot >= 0 else np.uint64(0)
                if shift > np.uint64(61):
                    slot = table[(w + 1) >> 3]
                    if slot >= 0:
                        three |= words[8 * slot + ((w + 1) & 7)] << (np.uint64(64) - shift)
                total += np.int64(_popcount(three & np.uint64(7)))
        counts[i] = total
    return counts


def _sparse_neighbour_counts(key: np.ndarray, dims: np.ndarray) -> np.ndarray:
    """:func:`voxel_neighbour_counts` of a spread-out cloud (no bitmap of its grid would fit),
    from each point's voxel key of a grid of ``dims`` cells with a free cell on every side:
    the counts of its distinct keys (:func:`_merge_neighbour_counts`), per point."""
    keys, inverse, _ = _group(key, int(key.max()) + 1)
    return _merge_neighbour_counts(np.ascontiguousarray(keys, np.int64), _row_offsets(dims))[inverse]


@njit(cache=True, nogil=True)
def _merge_neighbour_counts(keys, offsets):
    """For each of the sorted, distinct ``keys``: how many keys lie within 1 of key + offset
    for some row offset (the voxel's own key not counted).

    Keys sorted by (z, y, x) put a voxel's x-neighbours next to it and each neighbouring
    row's three candidates side by side; the sorted keys of a neighbouring row's start
    (key + row offset - 1) rise with the key, so one pointer per row offset walks the keys
    once: nine merge walks rather than a search per voxel and row, which take three times
    as long on the 343k voxels of the simulator's whole room."""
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
