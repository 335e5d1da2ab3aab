"""Plain NumPy references of the compiled (Numba) kernels, for the tests that compare them.

Each reference computes what its kernel promises with whole-array NumPy (scipy for the
neighbourhood graph), taking the kernel's arguments unless it says otherwise. Where a
kernel promises the NumPy result bit for bit, its reference does the same float operations
in the same order (products summed left to right, float32 kept float32), so the tests can
compare exactly. ``KERNELS`` names the reference of every kernel; test_kernels checks that
it lists every ``@njit`` function of the sources and that a test calls each reference.
"""
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from pr2_perception.features import rgb_to_hsv
from pr2_perception.neighbours import MAX_CELLS


# filters: the voxel grid and the voxel outlier count.

def cell_range(xyz, scale):
    """Per axis of (N, 3) points, the lowest and highest voxel index (float64), and
    whether every scaled coordinate is finite."""
    scaled = xyz * scale
    return (np.floor(scaled.min(axis=0)).astype(np.float64),
            np.floor(scaled.max(axis=0)).astype(np.float64), bool(np.isfinite(scaled).all()))


def cell_keys(xyz, scale, origin, dims):
    """Each point's voxel of a grid of ``dims`` cells from ``origin``, as one int64 key."""
    cell = np.floor(xyz * scale).astype(np.int64) - origin
    return cell[:, 0] + dims[0] * (cell[:, 1] + dims[1] * cell[:, 2])


def occupancy(key, n_cells):
    """The flat bitmap of the occupied cells: bit ``k % 64`` of word ``k // 64`` set for
    each key (the block bitmap's words, laid out over the whole grid)."""
    bits = np.zeros((n_cells + 63) // 64, np.uint64)
    cells = np.unique(key)
    np.bitwise_or.at(bits, cells // 64, np.left_shift(np.uint64(1), (cells % 64).astype(np.uint64)))
    return bits


def block_inverse(key, table, words):
    """Each point's voxel, 0..m-1 in key order, and the voxels' keys (the bitmap is the
    keys' own: it adds nothing)."""
    unique, inverse = np.unique(key, return_inverse=True)
    return inverse.astype(np.int32), unique


def voxel_means(inverse, place, m, xyz, rgb, weight):
    """The output voxels' (weighted) mean positions and rounded mean colours, and their
    weights: np.bincount's float64 sums in point order over the points whose voxel has a
    place (``place[inverse] >= 0``)."""
    voxel = place[inverse]
    kept = voxel >= 0
    voxel = voxel[kept]
    weight = np.ones(len(voxel)) if len(weight) == 0 else weight[kept]

    def sums(values):
        return np.bincount(voxel, weights=values.astype(np.float64) * weight, minlength=m)

    total = np.bincount(voxel, weights=weight, minlength=m)
    means = np.stack([sums(column) / total for column in xyz[kept].T], axis=1).astype(np.float32)
    colours = np.rint(np.stack([sums(column) / total for column in rgb[kept].T], axis=1)).astype(np.uint8)
    return means, colours, total


def runs(key):
    """The keys of the runs of equal consecutive keys, and the runs' first indices."""
    first = np.ones(len(key), bool)
    first[1:] = key[1:] != key[:-1]
    starts = np.flatnonzero(first)
    return key[starts], starts


def voxel_neighbour_counts(cloud, leaf):
    """Of ``filters.voxel_neighbour_counts(cloud, leaf)``'s arguments: for each point, the
    occupied voxels at Chebyshev distance 1 from its own (an (N, voxels) brute force)."""
    cell = np.floor(cloud.xyz.astype(np.float64) / leaf).astype(np.int64)
    occupied = np.unique(cell, axis=0)
    distance = np.abs(cell[:, None, :] - occupied[None, :, :]).max(axis=2)
    return (distance == 1).sum(axis=1)


# neighbours: the cell grid, normals and Euclidean components.

def cell_grid(xyz, radius):
    """The cell grid as a stable sort of the points by cell: the cells' edge doubles from
    ``radius`` until the grid has at most MAX_CELLS cells."""
    low = xyz.min(axis=0)
    extent = xyz.max(axis=0) - low
    edge = radius
    while np.prod(np.floor(extent / edge) + 1) > MAX_CELLS:
        edge *= 2.0
    dims = (extent / edge).astype(np.int64) + 1
    cells = np.minimum(((xyz - low) / edge).astype(np.int64), dims - 1)
    key = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    order = np.argsort(key, kind="stable")
    starts = np.concatenate([[0], np.cumsum(np.bincount(key, minlength=int(np.prod(dims))))])
    return xyz[order], cells[order], dims, order, starts, low, edge


def smallest_eigenvector(a00, a01, a02, a11, a12, a22):
    """Unit eigenvector of the smallest eigenvalue of the symmetric 3x3 matrix (any sign)."""
    matrix = np.array([[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]])
    return np.linalg.eigh(matrix)[1][:, 0]


def radius_normals(xyz, radius):
    """Of ``neighbours.radius_normals(xyz, radius)``'s arguments: the smallest principal
    axis of each point's within-radius neighbourhood (numpy eigh), of either sign."""
    distances = np.linalg.norm(xyz[:, None] - xyz[None], axis=2)
    axes = []
    for row in distances <= radius:
        members = xyz[row]
        centred = members - members.mean(axis=0)
        axes.append(np.linalg.eigh(centred.T @ centred)[1][:, 0])
    return np.array(axes)


def roots(parent):
    """The root of every node of the union-find forest ``parent`` (pointer jumping)."""
    found = parent.copy()
    while not np.array_equal(found[found], found):
        found = found[found]
    return found


def radius_components(xyz, tolerance):
    """Of ``neighbours.radius_components(xyz, tolerance)``'s arguments: the components of
    the within-tolerance graph, each labelled by its lowest index."""
    n = len(xyz)
    pairs = cKDTree(xyz).query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    lowest = np.full(labels.max() + 1, n)
    np.minimum.at(lowest, labels, np.arange(n))
    return lowest[labels]


# filters: the crop box.

def inside_limits(xyz, lo, hi):
    """Mask of the (N, 3) points within every axis's closed interval [lo, hi]; NaN is outside."""
    with np.errstate(invalid="ignore"):
        return ((xyz >= lo) & (xyz <= hi)).all(axis=1)


def kept_rows(mask, xyz, rgb, weight):
    """The masked rows of xyz, rgb and weight (an empty weight stays empty)."""
    return xyz[mask], rgb[mask], weight[mask] if len(weight) else weight


# ros.pointcloud2: the crop of the message decoder.

def _in_box(values, low, high):
    """Rows of ``values`` (one column per box axis) within every axis's closed interval;
    NaN is outside."""
    return ((values >= low) & (values <= high)).all(axis=1)


def inside_box(coordinates, words, low, high):
    """Indices of the points whose ``words`` columns lie in the box."""
    return np.flatnonzero(_in_box(coordinates[:, words], low, high))


def crop_decode(words, xyz_words, box_words, low, high, colour_word, drop_invalid):
    """x, y, z and the unpacked 0x..RRGGBB colour of the points inside the box (and finite,
    with ``drop_invalid``); the colour is None without a colour word (the kernel's colours
    are then unset)."""
    xyz = words[:, xyz_words]
    keep = _in_box(words[:, box_words], low, high)
    if drop_invalid:
        keep &= np.isfinite(xyz).all(axis=1)
    if colour_word < 0:
        return xyz[keep], None
    packed = words.view(np.uint32)[keep, colour_word]
    return xyz[keep], (np.stack([packed >> 16, packed >> 8, packed], axis=1) & 255).astype(np.uint8)


# support: surfaces and the points standing on them.

def xy_covariance(xyz):
    """The 2x2 sample covariance of the points' x and y."""
    return np.cov(xyz[:, :2].astype(np.float64).T)


def _sides(xy, edges):
    """(N, E) ``p x + q y + r`` of every point and edge row (p, q, r)."""
    return xy[:, 0, None] * edges[None, :, 0] + xy[:, 1, None] * edges[None, :, 1] + edges[None, :, 2]


def outside_or_on(xy, edges, margin):
    """Mask of the points with ``p x + q y + r >= margin`` for some edge row."""
    return (_sides(xy, edges) >= margin).any(axis=1)


def extremes(xy):
    """The argmin and then the argmax of x, y, x + y and x - y."""
    directions = np.stack([xy[:, 0], xy[:, 1], xy[:, 0] + xy[:, 1], xy[:, 0] - xy[:, 1]])
    return np.concatenate([directions.argmin(axis=1), directions.argmax(axis=1)])


def mark_standing(xyz, plane, edges, min_height, max_height, edge_margin, keep):
    """``keep`` (not changed) or the points between the heights above ``plane`` and inside
    every edge by ``edge_margin``: the mask the kernel leaves in ``keep``."""
    points = xyz.astype(np.float64)
    above = points[:, 0] * plane[0] + points[:, 1] * plane[1] + points[:, 2] * plane[2] + plane[3]
    inside = (_sides(points, edges) <= -edge_margin).all(axis=1)
    return keep | ((above >= min_height) & (above <= max_height) & inside)


def mark_below(xyz, plane, edges, min_height, edge_margin, under, depth):
    """``(under, depth)`` as the kernel leaves them (the arguments are not changed): the
    points less than ``min_height`` above the plane and at most ``edge_margin`` outside the
    polygon get the least of their depth and their distance below the plane (0 above it);
    those inside the polygon are under it."""
    points = xyz.astype(np.float64)
    above = points[:, 0] * plane[0] + points[:, 1] * plane[1] + points[:, 2] * plane[2] + plane[3]
    outside = _sides(points, edges).max(axis=1)
    near = (above < min_height) & (outside <= edge_margin)
    return under | (near & (outside <= 0.0)), np.where(near, np.minimum(depth, np.maximum(-above, 0.0)), depth)


# features and segmentation.

def hsv_bin_indices(rgb, bins):
    """The histogram bins of H, S and V: rgb_to_hsv's values, floored at ``bins`` per unit."""
    return np.clip(np.floor(rgb_to_hsv(rgb) * (bins / 1.0)).astype(np.int64), 0, bins - 1)


def hsv_counts(rgb, gains, bins):
    """The colours times ``gains``, rounded and clipped as normalise_colours does, binned in
    H, S and V and counted."""
    normalised = np.clip(np.rint(rgb.astype(np.float32) * gains), 0, 255).astype(np.uint8)
    index = hsv_bin_indices(normalised, bins) + np.arange(3) * bins
    return np.bincount(index.ravel(), minlength=3 * bins)


def turned_normal_counts(normals, c, s, bins):
    """The normals turned about the vertical (in float64, stored as float32), their
    components' histograms over [-1, 1] counted as NumPy bins a float32 array."""
    normals = np.asarray(normals, np.float64)
    turned = np.column_stack([c * normals[:, 0] - s * normals[:, 1],
                              s * normals[:, 0] + c * normals[:, 1], normals[:, 2]]).astype(np.float32)
    index = np.floor((turned - -1.0) * (bins / 2.0)).astype(np.int64)
    np.clip(index, 0, bins - 1, out=index)
    index += np.arange(3) * bins
    return np.bincount(index.ravel(), minlength=3 * bins)


def _plane_residuals(x, y, z, a, b, c, d):
    return x * a + y * b + z * c + d


def inlier_counts(columns, normals, offsets, threshold):
    """How many of the (3, S) points lie within ``threshold`` of each plane."""
    x, y, z = (row[:, None] for row in columns)
    residuals = _plane_residuals(x, y, z, normals[:, 0], normals[:, 1], normals[:, 2], offsets)
    return (np.abs(residuals) <= threshold).sum(axis=0)


def inlier_scatter(xyz, normal, offset, threshold):
    """``(count, centroid, scatter)`` of the points within ``threshold`` of the plane
    (zeros when there are none)."""
    residuals = _plane_residuals(xyz[:, 0], xyz[:, 1], xyz[:, 2], *normal, offset)
    members = xyz[np.abs(residuals) <= threshold]
    if not len(members):
        return 0, np.zeros(3), np.zeros((3, 3))
    centred = members - members.mean(axis=0)
    return len(members), members.mean(axis=0), centred.T @ centred


def plane_inliers(xyz, normal, offset, threshold):
    """Mask of the points within ``threshold`` of the plane (float64 residuals)."""
    points = xyz.astype(np.float64)
    return np.abs(_plane_residuals(points[:, 0], points[:, 1], points[:, 2], *normal, offset)) <= threshold


# pr2_sim.camera: the back-projection.

def back_project(depth, ray_factor, ray_x, ray_y, rgb, geoms, geom_objects, rotation, position,
                 min_range, max_range):
    """The pixels within range, their world points (float32), colours and object ids
    (a background geom, -1, takes ``geom_objects``' last entry)."""
    distance = depth * ray_factor
    pixels = np.flatnonzero((distance >= min_range) & (distance <= max_range))
    planar = depth[pixels]
    x, y = ray_x[pixels] * planar, ray_y[pixels] * planar
    xyz = np.stack([rotation[axis, 0] * x + rotation[axis, 1] * y + rotation[axis, 2] * planar
                    + position[axis] for axis in range(3)], axis=1)
    geom = geoms[pixels]
    return pixels, xyz, rgb[pixels], geom_objects[np.where(geom >= 0, geom, len(geom_objects) - 1)]


def patch_cells(xyz, cell):
    """Each point's (x, y) cell of edge ``cell`` (in the points' precision), from the lowest
    occupied one, as a flat index of the (rows, columns) grid that holds them."""
    index = np.floor(xyz[:, :2].T / cell).astype(np.int64)
    index -= index.min(axis=1, keepdims=True)
    rows, columns = (int(v) for v in index.max(axis=1) + 1)
    return index[0] * columns + index[1], rows, columns


# occlusion: which clusters another one may hide.

def occluded(directions, ranges, starts, tested, gap):
    """Of ``occlusion._occluded_kernel``'s arguments, per tested cluster: each candidate
    occluder (another cluster's point more than ``gap`` nearer than the cluster's farthest,
    inside its directions' box widened by ``reach``) and its nearest ray of the cluster
    (scipy's cKDTree, within ``reach``); hidden if that ray's point is within ``gap`` of the
    candidate's ray and more than ``gap`` behind it."""
    n = len(starts) - 1
    owner = np.repeat(np.arange(n), np.diff(starts))
    result = np.zeros(n, bool)
    for c in range(n):
        mine = slice(starts[c], starts[c + 1])
        if not tested[c] or starts[c] == starts[c + 1]:
            continue
        reach = gap / ranges[mine].min()
        low = directions[mine].min(axis=0) - reach
        high = directions[mine].max(axis=0) + reach
        candidate = ((owner != c) & (ranges < ranges[mine].max() - gap)
                     & (directions >= low).all(axis=1) & (directions <= high).all(axis=1))
        if not candidate.any():
            continue
        across, nearest = cKDTree(directions[mine]).query(directions[candidate],
                                                          distance_upper_bound=reach)
        hit = np.isfinite(across)
        behind = ranges[mine][nearest[hit]]
        result[c] = bool(((across[hit] * behind < gap)
                          & (behind - ranges[candidate][hit] > gap)).any())
    return result


# Each kernel (module.function) and the reference it is tested against.
KERNELS = {
    "pr2_perception.filters._cell_range": cell_range,
    "pr2_perception.filters._cell_keys": cell_keys,
    "pr2_perception.filters._block_occupancy": occupancy,
    "pr2_perception.filters._block_inverse": block_inverse,
    "pr2_perception.filters.voxel_means": voxel_means,
    "pr2_perception.filters._runs": runs,
    "pr2_perception.filters._inside_limits": inside_limits,
    "pr2_perception.filters._kept_rows": kept_rows,
    "pr2_perception.filters._block_neighbour_counts": voxel_neighbour_counts,
    "pr2_perception.filters._merge_neighbour_counts": voxel_neighbour_counts,
    "pr2_perception.neighbours._cell_grid": cell_grid,
    "pr2_perception.neighbours._smallest_eigenvector": smallest_eigenvector,
    "pr2_perception.neighbours._normals_kernel": radius_normals,
    "pr2_perception.neighbours._root": roots,
    "pr2_perception.neighbours._components_kernel": radius_components,
    "pr2_perception.occlusion._occluded_kernel": occluded,
    "pr2_perception.ros.pointcloud2._inside_box": inside_box,
    "pr2_perception.ros.pointcloud2._crop_decode": crop_decode,
    "pr2_perception.support._xy_covariance": xy_covariance,
    "pr2_perception.support._outside_or_on": outside_or_on,
    "pr2_perception.support._extremes": extremes,
    "pr2_perception.support._patch_cells": patch_cells,
    "pr2_perception.support._mark_standing": mark_standing,
    "pr2_perception.support._mark_below": mark_below,
    "pr2_perception.features._turned_normal_counts": turned_normal_counts,
    "pr2_perception.features._hsv_counts": hsv_counts,
    "pr2_perception.segmentation._inlier_counts": inlier_counts,
    "pr2_perception.segmentation._inlier_scatter": inlier_scatter,
    "pr2_perception.segmentation._plane_inliers": plane_inliers,
    "pr2_sim.camera._back_project": back_project,
}
