"""The compiled fixed-radius kernels against brute-force references."""
import numpy as np
import pytest

import reference
from pr2_perception import neighbours
from pr2_perception.neighbours import radius_components, radius_normals


@pytest.mark.parametrize("seed,n,spread,tolerance", [
    (0, 2000, 0.3, 0.015), (1, 500, 1.0, 0.05), (2, 3000, 0.1, 0.004), (3, 1, 1.0, 0.01),
])
def test_components_equal_the_kd_tree_graph(seed, n, spread, tolerance):
    xyz = np.random.default_rng(seed).uniform(0, spread, (n, 3))
    assert np.array_equal(radius_components(xyz, tolerance), reference.radius_components(xyz, tolerance))


def test_a_pair_exactly_at_the_tolerance_is_linked_and_duplicates_join():
    xyz = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, 0.5], [0.0, 0.0, 1.5]])
    assert radius_components(xyz, 0.5).tolist() == [0, 0, 0, 3]


def test_a_cloud_wider_than_the_cell_table_still_finds_every_link(monkeypatch):
    # Two tight groups 100 m apart at a 1 cm tolerance: 10^12 cells of 1 cm, so the grid
    # must coarsen its cells; the links inside each group must survive that.
    rng = np.random.default_rng(4)
    xyz = np.concatenate([rng.uniform(0, 0.05, (300, 3)), rng.uniform(0, 0.05, (300, 3)) + 100.0])
    assert np.array_equal(radius_components(xyz, 0.01), reference.radius_components(xyz, 0.01))


@pytest.mark.parametrize("spread", [1.0, 1000.0])  # 1000: ~10^13 cells of 0.1 m, so they grow
def test_the_grid_is_a_stable_sort_of_the_points_by_cell(spread):
    xyz = np.random.default_rng(5).uniform(-1, 1, (1000, 3)) * spread
    xyz[::7] = xyz[0]  # many points in one cell: their order must be kept
    found = neighbours._cell_grid(xyz, 0.1)
    for got, want in zip(found, reference.cell_grid(xyz, 0.1)):
        assert np.array_equal(got, want)
    assert found[2].prod() <= neighbours.MAX_CELLS


def test_normals_equal_a_brute_force_pca_on_a_curved_surface():
    rng = np.random.default_rng(6)
    # A noisy patch of a 5 cm sphere: every neighbourhood is curved and a little noisy.
    directions = rng.normal(size=(800, 3))
    directions[:, 2] = np.abs(directions[:, 2]) + 1.0
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    xyz = 0.05 * directions + rng.normal(scale=0.0005, size=(800, 3))
    found = radius_normals(xyz, 0.012)
    expected = reference.radius_normals(xyz, 0.012)
    assert np.allclose(np.linalg.norm(found, axis=1), 1.0, atol=1e-5)
    assert np.abs(np.einsum("ij,ij->i", found, expected)).min() > 1 - 1e-5  # same axis, either sign


def test_the_closed_form_eigenvector_is_numpys():
    rng = np.random.default_rng(9)
    for scale in (1.0, 1e-5):  # neighbourhood covariances are of order radius^2
        for _ in range(300):
            root = rng.normal(size=(3, 3))
            matrix = root @ root.T * scale
            entries = [matrix[row, column] for row, column in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]
            found = np.array(neighbours._smallest_eigenvector(*entries))
            assert abs(found @ reference.smallest_eigenvector(*entries)) > 1 - 1e-6  # either sign


def test_union_find_roots_are_the_forests_and_path_halving_keeps_them():
    rng = np.random.default_rng(10)
    n = 3000
    # A forest (every parent at or below its child) of roots, long chains and bushy trees.
    index, kind = np.arange(n), rng.random(n)
    parent = np.where(kind < 0.03, index, np.where(kind < 0.7, np.maximum(index - 1, 0),
                                                   (rng.random(n) * (index + 1)).astype(np.int64)))
    expected = reference.roots(parent)
    assert 20 < len(np.unique(expected)) < n / 10
    for i in rng.permutation(n):
        assert neighbours._root(parent, i) == expected[i]
    assert np.array_equal(reference.roots(parent), expected)


def test_normals_face_the_viewpoint():
    directions = np.random.default_rng(7).normal(size=(2000, 3))
    xyz = 0.05 * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    inward = radius_normals(xyz, 0.01, viewpoint=(0.0, 0.0, 0.0))  # seen from the centre
    radial = xyz / 0.05
    assert np.einsum("ij,ij->i", inward, radial).max() < -0.95


def test_degenerate_neighbourhoods_get_a_unit_normal():
    lonely = radius_normals(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), 0.1)
    assert np.allclose(lonely, [[0, 0, 1], [0, 0, 1]])
    line = radius_normals(np.c_[np.linspace(0, 0.1, 21), np.zeros(21), np.zeros(21)], 0.02)
    assert np.allclose(np.linalg.norm(line, axis=1), 1.0) and np.allclose(line[:, 0], 0.0, atol=1e-6)
    assert radius_normals(np.zeros((0, 3)), 0.01).shape == (0, 3)


@pytest.mark.parametrize("kernel", [lambda xyz: radius_components(xyz, 0.01),
                                    lambda xyz: radius_normals(xyz, 0.01)])
def test_non_finite_points_are_refused_by_name(kernel):
    xyz = np.random.default_rng(8).uniform(0, 1, (50, 3))
    xyz[7, 1] = np.nan
    with pytest.raises(ValueError, match="1 of 50 points have a non-finite coordinate"):
        kernel(xyz)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        kernel(xyz[:, :2])
