"""RANSAC plane segmentation and Euclidean clustering."""
import numpy as np
import pytest

import reference
from pr2_perception.cloud import Cloud
from pr2_perception.segmentation import (_inlier_counts, _inlier_scatter, _plane_inliers, euclidean_clusters,
                                         fit_plane, segment_plane)
from pr2_perception.synthetic import box_surface, plane_grid


def _table_with(*boxes):
    table = plane_grid((0.35, 0.85), (-0.4, 0.4), 0.61, 0.005)
    return table, Cloud.concatenate([table, *boxes])


def test_plane_removal_drops_the_table_and_keeps_the_objects():
    box = box_surface((0.6, 0.0, 0.66), (0.1, 0.06, 0.1), 0.005)
    table, cloud = _table_with(box)
    on_table, rest = segment_plane(cloud, 0.01)
    coefficients, inliers = fit_plane(cloud, 0.01)
    assert np.allclose(np.abs(coefficients[:3]), [0, 0, 1], atol=1e-6)
    assert abs(abs(coefficients[3]) - 0.61) < 1e-3
    assert inliers[: len(table)].all()  # every table point
    # The box keeps everything more than the threshold above the table.
    box_high = box.xyz[:, 2] > 0.61 + 0.01 + 1e-6
    assert not inliers[len(table):][box_high].any()
    assert len(rest) == box_high.sum()
    assert len(on_table) + len(rest) == len(cloud)


def test_plane_fit_prefers_the_horizontal_table_over_a_large_wall():
    table, _ = _table_with()
    wall = plane_grid((-0.4, 0.4), (0.0, 1.5), 0.0, 0.004)  # more points than the table
    wall = Cloud(wall.xyz[:, [2, 0, 1]] + np.float32([0.9, 0.0, 0.0]), wall.rgb)  # x = 0.9 plane
    assert len(wall) > len(table)
    coefficients, _ = fit_plane(Cloud.concatenate([table, wall]), 0.01)
    assert abs(coefficients[2]) > 0.99
    coefficients, _ = fit_plane(Cloud.concatenate([table, wall]), 0.01, normal_axis=None)
    assert abs(coefficients[0]) > 0.99  # unconstrained: the bigger plane wins


def test_plane_fit_is_deterministic():
    _, cloud = _table_with(box_surface((0.6, 0.0, 0.66), (0.1, 0.06, 0.1), 0.005))
    a = fit_plane(cloud, 0.01, seed=3)
    b = fit_plane(cloud, 0.01, seed=3)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


@pytest.mark.parametrize("kwargs,name", [({"distance_threshold": 0}, "distance_threshold"),
                                         ({"num_iterations": 0}, "num_iterations")])
def test_plane_rejects_bad_parameters(kwargs, name):
    _, cloud = _table_with()
    args = {"distance_threshold": 0.01, "num_iterations": 10, **kwargs}
    with pytest.raises(ValueError, match=name):
        segment_plane(cloud, **args)


def test_two_boxes_3cm_apart_are_two_clusters_and_a_box_stays_one():
    a = box_surface((0.6, 0.0, 0.66), (0.1, 0.06, 0.1), 0.005)
    b = box_surface((0.6, 0.06 + 0.03, 0.66), (0.1, 0.06, 0.1), 0.005)  # 3 cm gap in y
    cloud = Cloud.concatenate([a, b])
    clusters = euclidean_clusters(cloud, 0.015, 10, 100000)
    assert len(clusters) == 2
    members = sorted((sorted(set(np.asarray(c) < len(a))) for c in clusters))
    assert members == [[False], [True]]  # each cluster is one whole box
    assert sorted(map(len, clusters)) == sorted([len(a), len(b)])
    assert len(euclidean_clusters(a, 0.015, 10, 100000)) == 1
    # With a tolerance bigger than the gap the boxes merge.
    assert len(euclidean_clusters(cloud, 0.04, 10, 100000)) == 1


def test_cluster_size_limits_and_order():
    big = box_surface((0.6, 0.0, 0.66), (0.1, 0.06, 0.1), 0.005)
    small = box_surface((0.6, 0.3, 0.62), (0.02, 0.02, 0.02), 0.005)
    speck = Cloud(np.array([[0.2, -0.3, 0.7]]), np.zeros((1, 3)))
    cloud = Cloud.concatenate([small, speck, big])
    clusters = euclidean_clusters(cloud, 0.015, 2, 100000)
    assert [len(c) for c in clusters] == [len(big), len(small)]  # largest first, speck dropped
    assert len(euclidean_clusters(cloud, 0.015, 2, len(small))) == 1  # big one over max_size
    assert all(np.all(np.diff(c) > 0) for c in clusters)


@pytest.mark.parametrize("kwargs,name", [({"tolerance": 0}, "tolerance"),
                                         ({"min_size": 0}, "min_size"),
                                         ({"max_size": 5, "min_size": 10}, "max_size")])
def test_clustering_rejects_bad_parameters(kwargs, name):
    args = {"tolerance": 0.01, "min_size": 1, "max_size": 100, **kwargs}
    with pytest.raises(ValueError, match=name):
        euclidean_clusters(Cloud.empty(), **args)


def _table_and_clutter(seed):
    """(N, 3) points of a noisy plane at z = 0.3 and of clutter around it."""
    rng = np.random.default_rng(seed)
    return np.vstack([np.c_[rng.uniform(-1, 1, (5000, 2)), rng.normal(0.3, 0.004, 5000)],
                      rng.uniform(-1, 1, (3000, 3))]), rng


def test_inlier_scatter_is_the_numpy_mean_and_scatter_of_the_inliers():
    xyz, _ = _table_and_clutter(11)
    normal = np.array([0.001, -0.002, 1.0]) / np.linalg.norm([0.001, -0.002, 1.0])
    offset, threshold = -0.3, 0.006
    count, centroid, scatter = _inlier_scatter(xyz, normal, offset, threshold)
    want_count, want_centroid, want_scatter = reference.inlier_scatter(xyz, normal, offset, threshold)
    assert count == want_count and 3000 < count < 5500
    np.testing.assert_allclose(centroid, want_centroid, rtol=0, atol=1e-12)
    np.testing.assert_allclose(scatter, want_scatter, rtol=1e-10, atol=1e-12)
    none = _inlier_scatter(xyz, normal, 50.0, threshold)  # a plane far from every point
    assert none[0] == 0 and not none[2].any()


def test_plane_inlier_mask_is_numpys():
    xyz, _ = _table_and_clutter(13)
    normal = np.array([0.001, -0.002, 1.0]) / np.linalg.norm([0.001, -0.002, 1.0])
    for points in (xyz, xyz.astype(np.float32)):  # the kernel reads float32 clouds as float64
        found = _plane_inliers(points, normal, -0.3, 0.006)
        assert np.array_equal(found, reference.plane_inliers(points, normal, -0.3, 0.006))
        assert 3000 < found.sum() < 5500


def test_ransac_inlier_counts_are_numpys():
    xyz, rng = _table_and_clutter(12)
    # 200 hypotheses near the table's plane, as RANSAC draws them from its points.
    normals = rng.normal([0.0, 0.0, 1.0], 0.05, (200, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = -0.3 * normals[:, 2] + rng.normal(0.0, 0.01, 200)
    columns = np.ascontiguousarray(xyz.T)
    counts = _inlier_counts(columns, normals, offsets, 0.01)
    assert np.array_equal(counts, reference.inlier_counts(columns, normals, offsets, 0.01))
    assert counts.min() < 3000 < counts.max()
