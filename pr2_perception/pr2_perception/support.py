"""Support surfaces found in a gravity-aligned cloud, and the points standing on them.

PCL's tabletop recipe (SACSegmentation -> ConvexHull -> ExtractPolygonalPrismData),
extended to several surfaces at different heights (the challenge table's steps):

1. RANSAC for the near-horizontal plane with most inliers among the points left;
2. its inliers split into connected patches on a 2-D grid (one plane through
   two steps of equal height is two tables, not one polygon spanning the gap);
3. every patch of at least ``min_points`` points is a surface: its height, and
   the 2-D convex hull of its points; smaller patches go back to the pool;
4. repeat while a surface is found.

An object point is a point of no surface that lies above a surface's
polygon, between ``min_height`` and ``max_height`` above its plane.

Risers (the vertical face from a lower step up to a higher one) stand on the
lower step's edge, so each polygon is shrunk by ``edge_margin`` before the
test. The alternative, dropping points of vertical planes, would also drop the
flat sides of box-shaped objects, which are vertical planes too. A higher
surface may overhang a lower one (a slab over a shelf, held by a support set
back underneath): what hangs from the higher surface's edge and what is hidden
under it, linked to nothing outside, is table too (:func:`points_above`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from .checks import check_cloud, check_float, check_int
from .cloud import Cloud
from .neighbours import radius_components
from .segmentation import fit_plane

MAX_SURFACES = 8  # bounds the time spent on clutter; the challenge table has 6 tops


@dataclass(frozen=True)
class Surface:
    """One support surface in the working frame.

    ``plane``: (a, b, c, d) with the unit normal pointing up (c > 0).
    ``edges``: (E, 3) rows (p, q, r) of the polygon's edge lines, a point
    (x, y) being inside when ``p x + q y + r <= 0`` for every row.
    """

    plane: np.ndarray
    height: float
    edges: np.ndarray
    points: int
    area: float


def find_surfaces(cloud: Cloud, distance_threshold: float, iterations: int, *, max_angle_deg: float,
                  min_points: int, patch_gap: float, seed: int = 0
                  ) -> tuple[list[Surface], np.ndarray, int]:
    """``(surfaces largest first, mask of their points, largest patch seen)`` of a z-up cloud.

    ``patch_gap``: the grid cell (m) of the connected-patch split; two parts of
    a plane are one surface when they come within about this distance.
    """
    check_cloud(cloud)
    min_points = check_int(min_points, "min_points", 3)
    patch_gap = check_float(patch_gap, "patch_gap", 0.0, 10.0, low_open=True)
    on_surface = np.zeros(len(cloud), bool)
    surfaces: list[Surface] = []
    largest_seen = 0
    pool = np.arange(len(cloud))
    for attempt in range(MAX_SURFACES):
        if len(pool) < max(3, min_points):
            break
        # The whole cloud at first: no copy of the room's points.
        candidates = cloud if len(pool) == len(cloud) else cloud.select(pool)
        plane, inliers = fit_plane(candidates, distance_threshold, iterations,
                                   max_angle_deg=max_angle_deg, seed=seed + attempt)
        if inliers.sum() < min_points:
            largest_seen = max(largest_seen, int(inliers.sum()))
            break
        if plane[2] < 0:
            plane = -plane
        # take() of whole rows by index: boolean indexing of an (N, 3) array is several
        # times slower, and an index array with a column slice (xyz[members, :2]) takes
        # NumPy's slower mixed-indexing path.
        chosen = np.flatnonzero(inliers)
        members = pool[chosen]
        member_xyz = candidates.xyz.take(chosen, axis=0)
        patch = _patches(member_xyz, patch_gap)
        sizes = np.bincount(patch)
        largest_seen = max(largest_seen, int(sizes.max()))
        accepted = np.flatnonzero(sizes >= min_points)
        if len(accepted) == 0:
            break
        # A large patch that is no plate (a slab through a wall) leaves the pool too: it
        # would win the next RANSAC again, and every attempt left would find it again.
        done = np.zeros(len(cloud), bool)
        for label in accepted[np.argsort(-sizes[accepted], kind="stable")]:
            if len(accepted) == 1 and sizes[label] == len(members):  # one patch: no copy
                points, patch_xyz = members, member_xyz
            else:
                in_patch = np.flatnonzero(patch == label)
                points, patch_xyz = members[in_patch], member_xyz.take(in_patch, axis=0)
            done[points] = True
            surface = _surface(plane, patch_xyz, min_width=2 * patch_gap)
            if surface is not None:
                surfaces.append(surface)
                on_surface[points] = True
        pool = pool[~done[pool]]
    surfaces.sort(key=lambda s: -s.points)
    return surfaces, on_surface, largest_seen


def _patches(xyz: np.ndarray, cell: float) -> np.ndarray:
    """Connected-patch label (0..K-1) of each point by its x and y: 8-connected occupied
    cells of a grid."""
    # The cell index in the points' own precision (floor(x / cell) of a float32 x in float32).
    flat, rows, columns = _patch_cells(xyz, xyz.dtype.type(cell))
    occupied = np.zeros(rows * columns, bool)
    occupied[flat] = True
    labels, _ = ndimage.label(occupied.reshape(rows, columns), structure=np.ones((3, 3), bool))
    return labels.reshape(-1)[flat] - 1


@njit(cache=True, nogil=True)
def _patch_cells(xyz, cell):
    """Each (N, 3) point's cell ``floor(x / cell), floor(y / cell)``, counted from the lowest
    occupied one, as one flat index ``i * columns + j`` of a (rows, columns) grid that just
    holds them: two passes, where NumPy's division, floor, conversion, two reductions and
    two-column indexing made seven."""
    n = xyz.shape[0]
    ix = np.empty(n, np.int64)
    iy = np.empty(n, np.int64)
    low_x = low_y = np.iinfo(np.int64).max
    high_x = high_y = np.iinfo(np.int64).min
    for p in range(n):
        ix[p] = np.int64(np.floor(xyz[p, 0] / cell))
        iy[p] = np.int64(np.floor(xyz[p, 1] / cell))
        low_x, high_x = min(low_x, ix[p]), max(high_x, ix[p])
        low_y, high_y = min(low_y, iy[p]), max(high_y, iy[p])
    columns = high_y - low_y + 1
    flat = np.empty(n, np.int64)
    for p in range(n):
        flat[p] = (ix[p] - low_x) * columns + iy[p] - low_y
    return flat, high_x - low_x + 1, columns


def _surface(plane: np.ndarray, xyz: np.ndarray, min_width: float) -> Surface | None:
    """The surface of a patch, or None when it is no plate: a horizontal slab through a
    vertical face (a wall, a riser, a box side) is a strip one or two voxels wide, so a
    patch whose points spread less than ``min_width`` (standard deviation) across its
    narrow direction is not a surface."""
    if np.sqrt(max(np.linalg.eigvalsh(_xy_covariance(xyz))[0], 0.0)) < min_width:
        return None
    try:
        hull = ConvexHull(_hull_candidates(xyz))
    except QhullError:  # all points on a line: no polygon
        return None
    # qhull's facet equations are outward normals with offsets: inside is <= 0.
    return Surface(plane=plane, height=float(xyz[:, 2].mean()), edges=hull.equations.copy(),
                   points=len(xyz), area=float(hull.volume))


@njit(cache=True, nogil=True)
def _xy_covariance(xyz):
    """The 2x2 sample covariance of the (N, 3) points' x and y, in two compiled passes
    without the centred float64 copy of the points that np.cov makes."""
    n = xyz.shape[0]
    mx = my = 0.0
    for i in range(n):
        mx += xyz[i, 0]
        my += xyz[i, 1]
    mx, my = mx / n, my / n
    sxx = sxy = syy = 0.0
    for i in range(n):
        dx, dy = xyz[i, 0] - mx, xyz[i, 1] - my
        sxx += dx * dx
        sxy += dx * dy
        syy += dy * dy
    scale = 1.0 / max(n - 1, 1)
    return np.array([[sxx * scale, sxy * scale], [sxy * scale, syy * scale]])


def _hull_candidates(points: np.ndarray) -> np.ndarray:
    """The x and y (float64, (K, 2)) of the (N, 2) or (N, 3) ``points`` that can be vertices
    of their 2-D convex hull, a superset (Akl-Toussaint):
    the extreme points along x, y and both diagonals span a polygon inside the hull, and no
    point strictly inside it is a vertex. Leaves ~500 of a 15k-point table and ~900 of a
    140k-point floor, so filter and hull take about half the time of the hull of all the
    points, for the same hull (the same facet equations, bit for bit). The kernels read
    float32 points as float64, so only the few candidates are converted, not the whole
    patch."""
    extremes = np.unique(_extremes(points))
    try:
        inner = ConvexHull(points[extremes, :2].astype(np.float64)).equations
    except QhullError:  # the extremes are collinear (a thin patch): no shortcut
        return points[:, :2].astype(np.float64)
    # A margin well below the data's resolution: a point on the polygon's edge is kept.
    return points[_outside_or_on(points, inner, -1e-9), :2].astype(np.float64)


@njit(cache=True, nogil=True)
def _extremes(xy):
    """The first index of the least and of the greatest of x, y, x + y and x - y over the
    points' first two columns, in float64 (argmin then argmax per direction): one pass where
    NumPy's stack of the four directions and its eight reductions make nine."""
    found = np.zeros(8, np.int64)
    low = np.full(4, np.inf)
    high = np.full(4, -np.inf)
    for i in range(xy.shape[0]):
        x, y = np.float64(xy[i, 0]), np.float64(xy[i, 1])
        for d, value in enumerate((x, y, x + y, x - y)):
            if value < low[d]:
                low[d], found[d] = value, i
            if value > high[d]:
                high[d], found[4 + d] = value, i
    return found


@njit(cache=True, nogil=True)
def _outside_or_on(xy, edges, margin):
    """Mask of the points (first two columns, in float64) with ``p x + q y + r >= margin``
    for some edge row (p, q, r)."""
    keep = np.zeros(xy.shape[0], np.bool_)
    for i in range(xy.shape[0]):
        x, y = np.float64(xy[i, 0]), np.float64(xy[i, 1])
        for e in range(edges.shape[0]):
            if x * edges[e, 0] + y * edges[e, 1] + edges[e, 2] >= margin:
                keep[i] = True
                break
    return keep


def points_above(cloud: Cloud, surfaces: list[Surface], *, min_height: float, max_height: float,
                 edge_margin: float, on_surface: np.ndarray | None = None) -> np.ndarray:
    """Mask of the points inside a surface's polygon (shrunk by ``edge_margin``) and between
    ``min_height`` and ``max_height`` above its plane, less the points ``on_surface`` (the
    surfaces' own: a higher one's top is above a lower one) and what holds a higher surface
    up.

    A surface may lie partly under a higher one (a shelf under an overhang): its points
    there are its own, and so are objects standing on it, but the higher surface's slab is
    not an object. Of the points lower than a higher surface (less than ``min_height``
    above its plane), with chains of steps of at most ``edge_margin`` (about the gap
    between two objects, cluster_node's default tolerance) linking them:

    - those under its polygon or within ``edge_margin`` outside it that hang from it
      (linked among themselves to a point less than ``edge_margin`` below its plane) are
      the slab: its front face, its underside, a riser under its edge;
    - the other ones under it are dropped when every point linked to them is under it or
      the slab: a support set back under the slab. An object standing partly under an
      overhang is kept whole, from its part outside.

    With ``edge_margin`` 0 there are neither edge faces nor links: nothing is dropped.
    """
    check_cloud(cloud)
    keep = np.zeros(len(cloud), bool)
    if not len(cloud):
        return keep
    for surface in surfaces:
        _mark_standing(cloud.xyz, surface.plane, surface.edges, min_height, max_height,
                       edge_margin, keep)
    if on_surface is not None:
        keep &= ~on_surface
    if len(surfaces) < 2 or edge_margin <= 0:  # nothing lies under another surface, or no margin
        return keep
    candidates = np.flatnonzero(keep)
    under, depth = _below(cloud.xyz.take(candidates, axis=0), surfaces, min_height, edge_margin)
    slab = np.flatnonzero(np.isfinite(depth))
    face = np.zeros(len(candidates), bool)
    if len(slab):
        component = radius_components(cloud.xyz[candidates[slab]], edge_margin)
        top = np.full(len(slab), np.inf)
        np.minimum.at(top, component, depth[slab])
        face[slab[top[component] < edge_margin]] = True
    drop = face
    if under.any():
        component = radius_components(cloud.xyz[candidates], edge_margin)
        seen = np.zeros(len(candidates), bool)
        seen[component[~(under | face)]] = True  # the components with a point outside the slabs
        drop = face | ~seen[component]
    keep[candidates[drop]] = False
    return keep


def _below(xyz: np.ndarray, surfaces: list[Surface], min_height: float, edge_margin: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """``(under, depth)`` of (N, 3) points against the surfaces they are lower than (less
    than ``min_height`` above the plane): under one's polygon, and the least depth below the
    plane of one whose polygon they are under or within ``edge_margin`` outside of (inf for
    none). The polygon's edge rows have unit normals, so a point's largest edge value is its
    distance outside the polygon (near a corner, a lower bound)."""
    under = np.zeros(len(xyz), bool)
    depth = np.full(len(xyz), np.inf)
    for surface in surfaces:
        _mark_below(xyz, surface.plane, surface.edges, min_height, edge_margin, under, depth)
    return under, depth


@njit(cache=True, nogil=True)
def _mark_below(xyz, plane, edges, min_height, edge_margin, under, depth):
    """:func:`_below` for one surface, updating ``under`` and ``depth``: one compiled pass
    in float64, the height test first, where NumPy formed (N, edges) arrays of products."""
    for i in range(xyz.shape[0]):
        x, y, z = np.float64(xyz[i, 0]), np.float64(xyz[i, 1]), np.float64(xyz[i, 2])
        above = x * plane[0] + y * plane[1] + z * plane[2] + plane[3]
        if not above < min_height:
            continue
        outside = -np.inf
        for e in range(edges.shape[0]):
            outside = max(outside, x * edges[e, 0] + y * edges[e, 1] + edges[e, 2])
        if outside <= edge_margin:
            if outside <= 0.0:
                under[i] = True
            depth[i] = min(depth[i], max(-above, 0.0))


@njit(cache=True, nogil=True)
def _mark_standing(xyz, plane, edges, min_height, max_height, edge_margin, keep):
    """Sets ``keep`` for the points between the heights above ``plane`` and inside every edge
    of the polygon by ``edge_margin``: one compiled pass in float64, the height test first
    (most points fail it), so no (N, edges) array of products is formed."""
    for i in range(xyz.shape[0]):
        if keep[i]:
            continue
        x, y, z = np.float64(xyz[i, 0]), np.float64(xyz[i, 1]), np.float64(xyz[i, 2])
        above = x * plane[0] + y * plane[1] + z * plane[2] + plane[3]
        if not (above >= min_height and above <= max_height):
            continue
        inside = True
        for e in range(edges.shape[0]):
            if x * edges[e, 0] + y * edges[e, 1] + edges[e, 2] > -edge_margin:
                inside = False
                break
        keep[i] = inside


def without_object_tops(cloud: Cloud, surfaces: list[Surface], on_surface: np.ndarray, *,
                        max_height: float, distance_threshold: float
                        ) -> tuple[list[Surface], np.ndarray]:
    """``(surfaces, on_surface)`` less the surfaces that are the tops of objects.

    A flat object lying on a surface (a book, a box on its side) has a top large enough to
    be found as a plate. It holds nothing up: its outline lies wholly inside a lower
    surface's, less than ``max_height`` above it, where an upper shelf or slab reaches past
    the step below it. Such a top is no surface, and its points (those within
    ``distance_threshold`` of its plane, on its polygon) are the object's again.
    """
    corners = [_corners(s.edges) for s in surfaces]
    tops = [i for i, top in enumerate(surfaces) if any(
        0.0 < top.height - lower.height <= max_height and _inside(corners[i], lower.edges)
        for j, lower in enumerate(surfaces) if j != i)]
    if not tops:
        return surfaces, on_surface
    members = np.flatnonzero(on_surface)
    xyz = cloud.xyz[members].astype(np.float64)
    on_support = on_surface.copy()
    for i in tops:
        plane, edges = surfaces[i].plane, surfaces[i].edges
        near = np.abs(xyz @ plane[:3] + plane[3]) <= distance_threshold
        on_polygon = (xyz[:, :2] @ edges[:, :2].T + edges[:, 2]).max(axis=1) <= distance_threshold
        on_support[members[near & on_polygon]] = False
    return [s for i, s in enumerate(surfaces) if i not in tops], on_support


def _corners(edges: np.ndarray) -> np.ndarray:
    """(K, 2) vertices of the convex polygon whose edge lines are ``edges``: the crossings of
    two lines that are inside every line."""
    a, b = np.triu_indices(len(edges), 1)
    normals = np.stack([edges[a, :2], edges[b, :2]], axis=1)  # (P, 2, 2)
    det = np.linalg.det(normals)
    solvable = np.abs(det) > 1e-12
    offsets = -np.stack([edges[a, 2], edges[b, 2]], axis=1)[solvable, :, None]
    crossings = np.linalg.solve(normals[solvable], offsets)[:, :, 0]
    return crossings[_inside(crossings, edges, each=True, tolerance=1e-6)]


def _inside(xy: np.ndarray, edges: np.ndarray, *, each: bool = False, tolerance: float = 0.0):
    """Whether the points ``xy`` are inside the polygon ``edges`` (all of them, or ``each``)."""
    inside = (xy @ edges[:, :2].T + edges[:, 2]).max(axis=1, initial=-np.inf) <= tolerance
    return inside if each else bool(len(xy)) and bool(inside.all())
