"""The compiled fixed-radius kernels against brute-force references."""
import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from pr2_perception import neighbours
from pr2_perception.neighbours import radius_components, radius_normals


def reference_components(xyz, tolerance):
    """Components of the within-tolerance graph, each labelled by its lowest index."""
    n = len(xyz)
    pairs = cKDTree(xyz).query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    lowest = np.full(labels.max() + 1, n)
    np.minimum.at(lowest, labels, np.arange(n))
    return lowest[labels]


def reference_normals(xyz, radius):
    """Smallest principal axis of each point's within-radius neighbourhood (numpy eigh)."""
    distances = np.linalg.norm(xyz[:, None] - xyz[None], axis=2)
    normals = []
    for row in distances <= radius:
        members = xyz[row]
        centred = members - members.mean(axis=0)
        normals.append(np.linalg.eigh(centred.T @ centred)[1][:, 0])
    return np.array(normals)


@pytest.mark.parametrize("seed,n,spread,tolerance", [
    (0, 2000, 0.3, 0.015), (1, 500, 1.0, 0.05), (2, 3000, 0.1, 0.004), (3, 1, 1.0, 0.01),
])
def test_components_equal_the_kd_tree_graph(seed, n, spread, tolerance):
    xyz = np.random.default_rng(seed).uniform(0, spread, (n, 3))
    assert np.array_equal(radius_components(xyz, tolerance), reference_components(xyz, tolerance))


def test_a_pair_exactly_at_the_tolerance_is_linked_and_duplicates_join():
    xyz = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, 0.5], [0.0, 0.0, 1.5]])
    assert radius_components(xyz, 0.5).tolist() == [0, 0, 0, 3]


def test_a_cloud_wider_than_the_cell_table_still_finds_every_link(monkeypatch):
    # Two tight groups 100 m apart at a 1 cm tolerance: 10^12 cells of 1 cm, so the grid
    # must coarsen its cells; the links inside each group must survive that.
    rng = np.random.default_rng(4)
    xyz = np.concatenate([rng.uniform(0, 0.05, (300, 3)), rng.uniform(0, 0.05, (300, 3)) + 100.0])
    assert np.array_equal(radius_components(xyz, 0.01), reference_components(xyz, 0.01))


def test_the_grid_buckets_every_point_once_in_cell_order():
    xyz = np.random.default_rng(5).uniform(-1, 1, (1000, 3))
    ordered, cells, dims, order, starts = neighbours._cell_grid(xyz, 0.1)
    assert sorted(order.tolist()) == list(range(1000))
    assert np.array_equal(ordered, xyz[order])
    key = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    assert np.all(np.diff(key) >= 0) and starts[-1] == 1000
    assert np.array_equal(np.diff(starts), np.bincount(key, minlength=len(starts) - 1))
    assert (cells >= 0).all() and (cells < dims).all()


def test_normals_equal_a_brute_force_pca_on_a_curved_surface():
    rng = np.random.default_rng(6)
    # A noisy patch of a 5 cm sphere: every neighbourhood is curved and a little noisy.
    directions = rng.normal(size=(800, 3))
    directions[:, 2] = np.abs(directions[:, 2]) + 1.0
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    xyz = 0.05 * directions + rng.normal(scale=0.0005, size=(800, 3))
    found = radius_normals(xyz, 0.012)
    expected = reference_normals(xyz, 0.012)
    assert np.allclose(np.linalg.norm(found, axis=1), 1.0, atol=1e-5)
    assert np.abs(np.einsum("ij,ij->i", found, expected)).min() > 1 - 1e-5  # same axis, either sign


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
