"""What a grasp must touch or pass through, asked of a collision map's voxels.

The map (:mod:`.collision_map`) holds every voxel perception has seen; a planner keeping
the arm clear of it must still let the hand reach its target. These queries answer, for a
grasp at a point: which voxels are the target itself (connected to the point), which are
the support under it that the fingertips come down to, and what stands over the target's
footprint in the hand's way. They take the map's voxel centres as plain arrays, so any
planner can ask them of any map.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .collision_map import rows_in, voxel_keys


def without_voxels(points: np.ndarray, voxels: np.ndarray, voxel_size: float) -> np.ndarray:
    """``points`` less those falling in the voxels (cells ``voxel_size`` a side) of ``voxels``."""
    points = np.asarray(points, float).reshape(-1, 3)
    if not len(points) or not len(voxels):
        return points
    cells = np.floor(points / voxel_size).astype(np.int64)  # one per point, in order
    return points[~rows_in(cells, voxel_keys(voxels, voxel_size))]


def connected_object(points: np.ndarray, keys: np.ndarray, centre, radius: float,
                     seed_distance: float, seed_height: float | None = None) -> np.ndarray:
    """Indices of the object at ``centre`` among object voxels (centres ``points``, cells
    ``keys``): the voxels 26-connected to one within ``seed_distance`` of ``centre``'s
    vertical line (a centroid may lie inside a hollow object's points), and within
    ``seed_height`` of its height when given (an overhang over the object, on that line
    too, is no part of it), clipped to the vertical cylinder of ``radius`` about it."""
    centre = np.asarray(centre, float).reshape(3)
    horizontal = np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1])
    candidates = np.flatnonzero(horizontal <= radius)
    seeds = horizontal[candidates] <= seed_distance
    if seed_height is not None:
        seeds &= np.abs(points[candidates, 2] - centre[2]) <= seed_height
    if not seeds.any():
        return np.empty(0, np.int64)
    # Neighbours (faces, edges, corners) are within sqrt(3) cells of each other.
    pairs = cKDTree(keys[candidates]).query_pairs(np.sqrt(3) + 1e-6, output_type="ndarray")
    n = len(candidates)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, component = connected_components(graph, directed=False)
    return candidates[np.isin(component, np.unique(component[seeds]))]


def clear_grasp(points: np.ndarray, centre, voxel_size: float, object_radius: float,
                support_radius: float, seed_distance: float = 0.03,
                seed_height: float | None = None) -> np.ndarray:
    """``points`` (an unlabelled map's voxel centres) without what a grasp at ``centre`` must
    touch or come close to: the support under the target within ``support_radius`` (its
    most populated voxel layer below ``centre``, and the layers either side, which its
    noisy points reach: the fingertips come down to a few centimetres over it) and whatever
    stands on it connected to ``centre``
    within ``object_radius`` (the target, if the map's publisher has not removed it;
    clipped, so a neighbour merged with it by smeared edges keeps its far side; seeded
    within ``seed_height`` of ``centre``'s height when given, see connected_object)."""
    points = np.asarray(points, float).reshape(-1, 3)
    centre = np.asarray(centre, float).reshape(3)
    keys = np.floor(points / voxel_size).astype(np.int64)
    horizontal = np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1])
    below = (horizontal <= support_radius) & (points[:, 2] < centre[2])
    if not below.any():
        return points
    layers, counts = np.unique(keys[below, 2], return_counts=True)
    support = layers[np.argmax(counts)]
    on_support = (horizontal <= support_radius) & (np.abs(keys[:, 2] - support) <= 1)
    above = np.flatnonzero(keys[:, 2] > support + 1)
    target = above[connected_object(points[above], keys[above], centre, object_radius, seed_distance,
                                    seed_height)]
    on_support[target] = True
    return points[~on_support]


def over_footprint(points: np.ndarray, centre, axes, widths, top: float, height: float,
                   margin: float = 0.0) -> np.ndarray:
    """The voxels of ``points`` (a map without the target) over the target's footprint, the
    rectangle about ``centre`` (x, y) along the columns of ``axes`` (2, 2) with ``widths``
    (2,), grown by ``margin``, between its ``top`` and ``height`` above it: what a hand
    coming straight down onto it would pass through. Empty when the space is clear; an
    overhang (a shelf above a lower step) or a neighbour leaning over the target fills it."""
    points = np.asarray(points, float).reshape(-1, 3)
    local = (points[:, :2] - np.asarray(centre, float)[:2]) @ np.asarray(axes, float)
    inside = (np.abs(local) <= np.asarray(widths, float) / 2 + margin).all(axis=1)
    return points[inside & (points[:, 2] > top) & (points[:, 2] <= top + height)]
