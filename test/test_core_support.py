"""Support surfaces: the convex-hull shortcut gives the same polygon as the full hull, and
the compiled passes are their NumPy references."""
import numpy as np
import pytest
from scipy.spatial import ConvexHull

import reference
from pr2_perception.support import (_hull_candidates, _mark_standing, _outside_or_on, _surface,
                                    _xy_covariance)


def _shapes():
    rng = np.random.default_rng(7)
    yield "rectangle", rng.random((20000, 2)) * (0.54, 0.914)
    angle, radius = rng.random(5000) * 2 * np.pi, np.sqrt(rng.random(5000)) * 0.3
    yield "disc", np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    yield "gaussian", rng.normal(size=(5000, 2)) * (0.2, 0.05)
    # A 5 mm grid, as voxel centres are: many points exactly on the hull's edges.
    grid = np.stack(np.meshgrid(np.arange(60), np.arange(40)), -1).reshape(-1, 2) * 0.005
    yield "grid", grid + (0.33, -0.1)
    yield "rotated grid", grid @ np.array([[0.8, -0.6], [0.6, 0.8]])


@pytest.mark.parametrize("name,xy", list(_shapes()), ids=[name for name, _ in _shapes()])
def test_hull_candidates_keep_every_hull_vertex(name, xy):
    candidates = _hull_candidates(xy)
    assert len(candidates) < len(xy) / 4  # the shortcut does drop most points
    full, reduced = ConvexHull(xy), ConvexHull(candidates)
    assert np.array_equal(reduced.equations, full.equations)
    assert reduced.volume == full.volume


def test_surface_polygon_is_the_full_hull():
    rng = np.random.default_rng(8)
    xyz = np.column_stack([rng.random((8000, 2)) * 0.4, np.full(8000, 0.61)]).astype(np.float32)
    surface = _surface(np.array([0.0, 0.0, 1.0, -0.61]), xyz, min_width=0.01)
    full = ConvexHull(xyz[:, :2].astype(np.float64))
    assert np.array_equal(surface.edges, full.equations) and surface.area == full.volume


def test_xy_covariance_is_numpys():
    xyz = np.random.default_rng(12).normal([0.6, 0.0, 0.61], [0.2, 0.3, 0.01], (20000, 3)).astype(np.float32)
    np.testing.assert_allclose(_xy_covariance(xyz), reference.xy_covariance(xyz),
                               rtol=1e-10, atol=1e-14)


def _polygon_and_points(seed, n=20000):
    """The edge rows of a random table-sized polygon, and points around it: uniform ones,
    the polygon's own vertices (on two edges each) and points on its edges' midpoints."""
    rng = np.random.default_rng(seed)
    hull = ConvexHull(rng.random((30, 2)) * (0.54, 0.9) + (0.33, -0.45))
    corners = hull.points[hull.vertices]
    xy = np.vstack([rng.random((n, 2)) * (0.8, 1.3) + (0.2, -0.65), corners,
                    (corners + np.roll(corners, 1, axis=0)) / 2])
    return hull.equations, xy, rng


@pytest.mark.parametrize("margin", [-1e-9, 0.0, 0.02])
def test_hull_candidate_mask_is_numpys(margin):
    edges, xy, _ = _polygon_and_points(13)
    found = _outside_or_on(xy, edges, margin)
    assert np.array_equal(found, reference.outside_or_on(xy, edges, margin))
    assert 0 < found.sum() < len(xy)


@pytest.mark.parametrize("edge_margin", [0.0, 0.015])
def test_standing_point_marks_are_numpys(edge_margin):
    edges, xy, rng = _polygon_and_points(14)
    normal = np.array([0.01, -0.02, 1.0]) / np.linalg.norm([0.01, -0.02, 1.0])
    plane = np.append(normal, -0.61 * normal[2])
    xyz = np.column_stack([xy, rng.uniform(0.55, 1.1, len(xy))]).astype(np.float32)
    keep = rng.random(len(xyz)) < 0.05  # points another surface already claimed stay kept
    found = keep.copy()
    _mark_standing(xyz, plane, edges, 0.01, 0.4, edge_margin, found)
    expected = reference.mark_standing(xyz, plane, edges, 0.01, 0.4, edge_margin, keep)
    assert np.array_equal(found, expected)
    assert keep.sum() < found.sum() < len(xyz)
