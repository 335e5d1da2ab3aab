"""Support surfaces: the convex-hull shortcut gives the same polygon as the full hull."""
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from pr2_perception.support import _hull_candidates, _surface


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
    from pr2_perception.support import _xy_covariance
    xyz = np.random.default_rng(12).normal([0.6, 0.0, 0.61], [0.2, 0.3, 0.01], (20000, 3)).astype(np.float32)
    np.testing.assert_allclose(_xy_covariance(xyz), np.cov(xyz[:, :2].astype(np.float64).T),
                               rtol=1e-10, atol=1e-14)
