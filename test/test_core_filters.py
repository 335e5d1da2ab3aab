"""Filters: crops, voxel grid, voxel and statistical outlier removal."""
import numpy as np
import pytest

import reference
from pr2_perception.cloud import Cloud
from pr2_perception.filters import (BLOCK_SHIFT, MAX_BITMAP_CELLS, TABLE_CROP_LIMITS,
                                    _block_inverse, _block_occupancy, _cell_keys, _cell_range,
                                    _inside_limits, _kept_rows, _runs, crop_box, crop_box_mask,
                                    crop_pass_through,
                                    remove_statistical_outliers, remove_voxel_outliers,
                                    statistical_outlier_mask, voxel_downsample, voxel_means,
                                    voxel_cells, voxel_keys, voxel_neighbour_counts,
                                    voxel_outlier_mask)
from pr2_perception.synthetic import box_surface, plane_grid


def test_crop_pass_through_keeps_the_closed_interval():
    cloud = Cloud(np.array([[0, 0, 0.5], [0, 0, 0.6], [0, 0, 0.7], [0, 0, 0.9]]), np.zeros((4, 3)))
    kept = crop_pass_through(cloud, "z", 0.6, 0.7)
    assert np.allclose(kept.xyz[:, 2], [0.6, 0.7])
    assert len(crop_pass_through(cloud, 2, 0.0, 1.0)) == 4


@pytest.mark.parametrize("axis", ["w", 3, None])
def test_crop_rejects_unknown_axis(axis):
    with pytest.raises(ValueError, match="axis"):
        crop_pass_through(Cloud.empty(), axis, 0.0, 1.0)


def test_crop_rejects_reversed_interval():
    with pytest.raises(ValueError, match="minimum <= maximum"):
        crop_pass_through(Cloud.empty(), "x", 1.0, 0.0)


def test_default_table_crop_drops_dropbox_and_floor_keeps_objects():
    points = np.array([
        [0.6, 0.0, 0.70],   # an object on the table
        [0.6, 0.0, 0.61],   # table top
        [0.0, 0.71, 0.70],  # inside the left dropbox
        [2.0, 0.0, 0.0],    # floor
        [0.6, 0.0, 0.95],   # above the tallest object
    ])
    kept = crop_box(Cloud(points, np.zeros((5, 3))))
    assert np.allclose(kept.xyz, points[:2])
    assert TABLE_CROP_LIMITS["z"][0] < 0.61 < TABLE_CROP_LIMITS["z"][1]


def test_crop_box_keeps_exactly_the_points_numpy_keeps_bounds_included_nan_dropped():
    rng = np.random.default_rng(4)
    xyz = rng.uniform(-1.0, 1.0, (5000, 3)).astype(np.float32)
    xyz[:130] = 0.0  # inside the box, but for what each group below changes
    xyz[:100, 0] = 0.25  # on a bound: kept
    xyz[100:110, 1] = np.nan  # on an axis the crop does not limit: dropped all the same
    xyz[110:120, 2] = np.inf  # above z's 0.75
    xyz[120:130, 0] = np.nan
    limits = {"x": (-0.5, 0.25), "z": (-100.0, 0.75)}
    kept = crop_box_mask(Cloud(xyz, np.zeros((5000, 3), np.uint8)), limits)
    with np.errstate(invalid="ignore"):
        expected = (xyz[:, 0] >= -0.5) & (xyz[:, 0] <= 0.25) & ~np.isnan(xyz[:, 1]) & (xyz[:, 2] >= -100.0) & (xyz[:, 2] <= 0.75)
    np.testing.assert_array_equal(kept, expected)
    assert kept[:100].all() and not kept[100:110].any() and not kept[120:130].any()
    assert not kept[110:120].any()
    lo, hi = np.array([-0.5, -np.inf, -100.0], np.float32), np.array([0.25, np.inf, 0.75], np.float32)
    np.testing.assert_array_equal(_inside_limits(xyz, lo, hi), reference.inside_limits(xyz, lo, hi))
    weighted = Cloud(xyz, rng.integers(0, 256, (5000, 3), dtype=np.uint8),
                     rng.uniform(1, 4, 5000).astype(np.float32))
    for weight in (weighted.weight, np.empty(0, np.float32)):
        for ours, theirs in zip(_kept_rows(expected, xyz, weighted.rgb, weight),
                                reference.kept_rows(expected, xyz, weighted.rgb, weight)):
            np.testing.assert_array_equal(ours, theirs)
    for cloud in (weighted, Cloud(weighted.xyz, weighted.rgb)):
        cropped, selected = crop_box(cloud, limits), cloud.select(expected)
        for ours, theirs in ((cropped.xyz, selected.xyz), (cropped.rgb, selected.rgb)):
            np.testing.assert_array_equal(ours, theirs)
        assert (cropped.weight is None) == (cloud.weight is None)
        if cloud.weight is not None:
            np.testing.assert_array_equal(cropped.weight, selected.weight)


def test_voxel_downsample_averages_position_and_colour():
    xyz = np.array([[0.001, 0.001, 0.001], [0.003, 0.003, 0.003], [0.011, 0.0, 0.0]])
    rgb = np.array([[0, 100, 200], [10, 110, 210], [50, 50, 50]])
    out = voxel_downsample(Cloud(xyz, rgb), 0.01)
    assert len(out) == 2
    order = np.argsort(out.xyz[:, 0])
    assert np.allclose(out.xyz[order[0]], [0.002, 0.002, 0.002], atol=1e-6)
    assert out.rgb[order[0]].tolist() == [5, 105, 205]
    assert out.rgb[order[1]].tolist() == [50, 50, 50]


def test_voxel_downsample_one_point_per_voxel_on_a_large_sparse_cloud():
    rng = np.random.default_rng(1)
    xyz = rng.uniform(-50, 50, size=(5000, 3))  # too many cells for a bitmap
    out = voxel_downsample(Cloud(xyz, np.zeros_like(xyz)), 0.05)
    cells = np.floor(out.xyz / 0.05)
    assert len(np.unique(cells, axis=0)) == len(out) == len(np.unique(np.floor(xyz / 0.05), axis=0))


@pytest.mark.parametrize("leaf", [0, -0.01, float("nan"), "1"])
def test_voxel_downsample_rejects_bad_leaf(leaf):
    with pytest.raises(ValueError, match="leaf"):
        voxel_downsample(Cloud.empty(), leaf)


def test_outlier_removal_removes_haze_and_keeps_surfaces():
    rng = np.random.default_rng(0)
    surface = Cloud.concatenate([
        plane_grid((0.35, 0.85), (-0.3, 0.3), 0.61, 0.005),
        box_surface((0.6, 0.0, 0.66), (0.1, 0.06, 0.1), 0.005),
    ])
    # The task's haze: a 2 cm voxel copy displaced by sigma 2.5 cm.
    seeds = voxel_downsample(surface, 0.02)
    haze_xyz = seeds.xyz + rng.normal(0, 0.025, seeds.xyz.shape)
    cloud = Cloud.concatenate([surface, Cloud(haze_xyz, seeds.rgb)])
    is_haze = np.arange(len(cloud)) >= len(surface)
    # Haze that is clearly off the surfaces (the harmful part).
    from scipy.spatial import cKDTree
    off_surface = cKDTree(surface.xyz).query(cloud.xyz)[0] > 0.01

    kept = statistical_outlier_mask(cloud, 10, 0.5)
    assert kept[~is_haze].mean() > 0.97
    assert kept[is_haze & off_surface].mean() < 0.05
    assert len(remove_statistical_outliers(cloud, 10, 0.5)) == kept.sum()


def _hazy_surfaces(seed=0):
    rng = np.random.default_rng(seed)
    surface = Cloud.concatenate([
        plane_grid((0.35, 0.85), (-0.3, 0.3), 0.61, 0.005),
        box_surface((0.6, 0.0, 0.66), (0.1, 0.06, 0.1), 0.005),
    ])
    # The task's haze: a 2 cm voxel copy displaced by sigma 2.5 cm.
    seeds = voxel_downsample(surface, 0.02)
    haze = Cloud(seeds.xyz + rng.normal(0, 0.025, seeds.xyz.shape), seeds.rgb)
    return surface, haze


def test_voxel_outlier_removal_removes_haze_and_keeps_surfaces():
    surface, haze = _hazy_surfaces()
    voxels = voxel_downsample(Cloud.concatenate([surface, haze]), 0.005)
    from scipy.spatial import cKDTree
    # Voxels of the surfaces, and the haze voxels clearly off them (the harmful part).
    distance = cKDTree(surface.xyz).query(voxels.xyz)[0]
    on_surface, off_surface = distance < 0.003, distance > 0.01
    kept = voxel_outlier_mask(voxels, 0.005, 5)
    assert kept[on_surface].mean() > 0.97
    assert kept[off_surface].mean() < 0.05
    assert len(remove_voxel_outliers(voxels, 0.005, 5)) == kept.sum()


def test_voxel_neighbour_counts_count_occupied_neighbour_voxels():
    # A 3 x 3 x 3 block of voxel centres, a lone point 2 voxels away, and
    # two points in one voxel next to the block (one occupied voxel).
    grid = np.stack(np.meshgrid(*[np.arange(3)] * 3, indexing="ij"), -1).reshape(-1, 3)
    xyz = np.vstack([(grid + 0.5) * 0.01, [[0.055, 0.015, 0.015]],
                     [[0.0351, 0.015, 0.015], [0.0352, 0.016, 0.016]]])
    cloud = Cloud(xyz, np.zeros(xyz.shape, np.uint8))
    counts = voxel_neighbour_counts(cloud, 0.01)
    assert counts[13] == 26 and counts[0] == 7  # the centre; a corner (7 + nothing else)
    assert counts[27] == 0  # the lone point: its neighbour voxels are empty
    assert counts[28] == counts[29] == 9  # one block face, not each other (same voxel)
    # The same counts when the cloud is spread out (the sparse code path).
    far = Cloud(np.vstack([xyz, [[500.0, -500.0, 500.0]]]), np.zeros((31, 3), np.uint8))
    assert np.array_equal(voxel_neighbour_counts(far, 0.01)[:30], counts)
    assert voxel_neighbour_counts(far, 0.01)[30] == 0


@pytest.mark.parametrize("name,value", [("leaf", 0), ("leaf", float("nan")),
                                        ("min_neighbours", -1), ("min_neighbours", 27),
                                        ("min_neighbours", 2.5)])
def test_voxel_outlier_removal_rejects_bad_parameters(name, value):
    args = {"leaf": 0.005, "min_neighbours": 5, name: value}
    with pytest.raises(ValueError, match=name):
        remove_voxel_outliers(Cloud.empty(), **args)


@pytest.mark.parametrize("name,value", [("mean_k", 0), ("mean_k", 2.5), ("std_dev_mul", 0.0),
                                        ("std_dev_mul", float("inf"))])
def test_outlier_removal_rejects_bad_parameters(name, value):
    args = {"mean_k": 10, "std_dev_mul": 1.0, name: value}
    with pytest.raises(ValueError, match=name):
        remove_statistical_outliers(Cloud.empty(), **args)


def test_filters_accept_empty_clouds():
    assert len(voxel_downsample(Cloud.empty(), 0.01)) == 0
    assert len(remove_statistical_outliers(Cloud.empty(), 10, 1.0)) == 0
    assert len(remove_voxel_outliers(Cloud.empty(), 0.005, 5)) == 0
    assert len(crop_box(Cloud.empty())) == 0


def test_voxel_weights_keep_the_centroid_of_the_camera_points():
    # A surface sampled 9x denser on one half (as a camera sees a near face):
    # the voxel grid evens the density out, its weights restore the true mean.
    rng = np.random.default_rng(3)
    dense = rng.uniform([0.0, 0.0, 0.0], [0.05, 0.1, 0.001], size=(9000, 3))
    sparse = rng.uniform([0.05, 0.0, 0.0], [0.1, 0.1, 0.001], size=(1000, 3))
    raw = Cloud(np.vstack([dense, sparse]), np.zeros((10000, 3), np.uint8))
    voxels = voxel_downsample(raw, 0.005)
    assert voxels.weight.sum() == pytest.approx(len(raw))
    true_mean = raw.centroid()
    assert abs(voxels.xyz.mean(axis=0)[0] - true_mean[0]) > 0.015  # the unweighted mean is biased
    np.testing.assert_allclose(voxels.centroid(), true_mean, atol=1e-4)
    # Downsampling again keeps the total and the mean; a selection keeps the weights.
    coarser = voxel_downsample(voxels, 0.02)
    assert coarser.weight.sum() == pytest.approx(len(raw))
    np.testing.assert_allclose(coarser.centroid(), true_mean, atol=1e-4)
    half = voxels.select(voxels.xyz[:, 0] >= 0.05)
    assert half.weight.sum() == pytest.approx(1000, abs=60)


@pytest.mark.parametrize("order", ["voxel grid output", "shuffled with repeats"])
def test_spread_out_neighbour_counts_match_a_brute_force_count(order):
    # ~40 % of a 10^3 block occupied, plus a point 1 km away on every axis: no bitmap would
    # fit its grid, so the sorted-key path counts; the block's counts must not depend on
    # the path.
    rng = np.random.default_rng(4)
    leaf = 0.01
    cells = np.argwhere(rng.random((10, 10, 10)) < 0.4)
    xyz = (cells + 0.5) * leaf
    if order == "shuffled with repeats":
        xyz = np.vstack([xyz, xyz[rng.integers(0, len(xyz), 200)] + 0.001])[rng.permutation(len(xyz) + 200)]
    block = Cloud(xyz, np.zeros(xyz.shape, np.uint8))
    if order == "voxel grid output":
        block = voxel_downsample(block, leaf)
    far = Cloud(np.vstack([block.xyz, [[1000.0, 1000.0, 1000.0]]]), np.zeros((len(block) + 1, 3), np.uint8))
    expected = reference.voxel_neighbour_counts(block, leaf)
    assert expected.max() > 15 and (expected < 5).any()  # a mix of dense and sparse voxels
    assert np.array_equal(voxel_neighbour_counts(block, leaf), expected)  # a bitmap
    _, dims = voxel_keys(far.xyz, leaf, pad=1)
    assert np.prod(dims.astype(float)) > MAX_BITMAP_CELLS
    sparse = voxel_neighbour_counts(far, leaf)
    assert np.array_equal(sparse[:-1], expected) and sparse[-1] == 0
    # The voxel grid's own keys and bitmap count the same, on either path.
    for cloud in (block, far):
        cells = voxel_cells(cloud, leaf)
        assert (cells.table is None) == (cloud is far)
        assert np.array_equal(cells.neighbour_counts(), voxel_neighbour_counts(cells.means(), leaf))


def test_sparse_voxel_grid_groups_like_unique():
    # The room-sized path of the voxel grid: one point per voxel, weights = counts, and
    # the output ordered by voxel index, like the bitmap path's.
    from pr2_perception.filters import _group
    rng = np.random.default_rng(5)
    for key_range in (50, 10**6, 2**40):
        key = rng.integers(0, key_range, 5000)
        expected = np.unique(key, return_inverse=True, return_counts=True)
        for got, want in zip(_group(key, key_range), expected):
            assert np.array_equal(got, want.reshape(-1))
    xyz = np.vstack([rng.random((3000, 3)) * 0.05, [[90.0, -90.0, 90.0]]]).astype(np.float32)
    cloud = Cloud(xyz, rng.integers(0, 256, xyz.shape).astype(np.uint8))
    voxels = voxel_downsample(cloud, 0.01)
    cell = np.floor(cloud.xyz.astype(np.float64) / 0.01).astype(np.int64)
    unique, counts = np.unique(cell[:, ::-1], axis=0, return_counts=True)  # (z, y, x) order
    assert len(voxels) == len(unique)
    assert np.array_equal(voxels.weight, counts.astype(np.float32))
    assert np.array_equal(np.floor(voxels.xyz.astype(np.float64) / 0.01).astype(np.int64), unique[:, ::-1])


def _table_points(seed, n=20000):
    """(N, 3) float32 points of a seeded table-sized block, as the voxel grid gets them."""
    rng = np.random.default_rng(seed)
    return rng.uniform([0.33, -0.46, 0.6], [0.87, 0.46, 0.9], (n, 3)).astype(np.float32)


def _points_about_the_origin(seed, n=20_000):
    """(N, 3) float32 points either side of the origin, with coordinates on cell boundaries
    (whole multiples of 5 mm, -0.0) where a floor and a truncation part."""
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(-0.5, 0.5, (n, 3)).astype(np.float32)
    xyz[:9] = np.array([-1.0, -0.5, -0.005, -0.0, 0.0, 0.005, 0.5, -0.0025, -1e-7],
                       np.float32)[:, None]
    return xyz


@pytest.mark.parametrize("points", [_table_points, _points_about_the_origin])
@pytest.mark.parametrize("seed", [0, 1])
def test_voxel_cell_range_and_keys_are_numpys(seed, points):
    xyz, scale = points(seed), np.float32(1 / 0.005)
    low, high, finite = _cell_range(xyz, scale)
    want_low, want_high, want_finite = reference.cell_range(xyz, scale)
    assert np.array_equal(low, want_low) and np.array_equal(high, want_high) and finite is want_finite
    origin, dims = low.astype(np.int64) - 1, (high - low).astype(np.int64) + 3  # a free cell around
    assert np.array_equal(_cell_keys(xyz, scale, origin, dims),
                          reference.cell_keys(xyz, scale, origin, dims))
    for bad in (np.nan, np.inf):
        spoilt = xyz.copy()
        spoilt[7, seed] = bad
        assert _cell_range(spoilt, scale)[2] is reference.cell_range(spoilt, scale)[2] is False


def _flat_bitmap(table, words, n_cells):
    """The block bitmap's words laid out over the whole grid (zeros for empty blocks)."""
    flat = np.zeros(len(table) * 8, np.uint64)
    occupied = np.flatnonzero(table >= 0)
    for block in occupied:
        flat[8 * block:8 * block + 8] = words[8 * table[block]:8 * table[block] + 8]
    return flat[:(n_cells + 63) // 64]


def test_voxel_bitmap_inverse_and_runs_are_numpys():
    rng = np.random.default_rng(2)
    # Pixel-ordered keys: runs of a few equal keys, a key coming back after others.
    # Bits at both ends of a word and of a block, in the last, partly used word
    # (5000 = 78 * 64 + 8) and in blocks no other key reaches.
    n_cells = 5000
    key = np.repeat(rng.integers(0, n_cells, 400), rng.integers(1, 5, 400)).astype(np.int64)
    key = np.concatenate([key, [0, 63, 64, 511, 512, 4999, 4999]])
    table, words = _block_occupancy(key, n_cells)
    assert len(table) == (n_cells >> BLOCK_SHIFT) + 1 and len(words) == 8 * (table >= 0).sum()
    occupied = table[table >= 0]
    assert np.array_equal(occupied, np.arange(len(occupied)))  # slots rise with the block
    assert np.array_equal(_flat_bitmap(table, words, n_cells), reference.occupancy(key, n_cells))
    inverse, keys = _block_inverse(key, table, words)
    want_inverse, want_keys = reference.block_inverse(key, table, words)
    assert np.array_equal(inverse, want_inverse) and inverse.dtype == np.int32
    assert np.array_equal(keys, want_keys)
    for keys in (key, key[:1], key[:0]):
        for got, want in zip(_runs(keys), reference.runs(keys)):
            assert np.array_equal(got, want)


def _voxel_means_case(seed, m, n, weighted, dropped, in_runs):
    """Points, their voxels (0..m-1, each used), and each voxel's place: its own, or -1 for
    a ``dropped`` share of them, the first and last among them, the others numbered in
    order. ``in_runs``: the points come in runs of one voxel (1 to 9 long), as a camera's
    neighbouring pixels do, each voxel met in several runs; otherwise in random order."""
    rng = np.random.default_rng(seed)
    voxels = n // 5 if in_runs else n  # runs of 1 to 9 points: 5 on average
    inverse = rng.permutation(np.concatenate([np.arange(m), rng.integers(0, m, voxels - m)]))
    if in_runs:
        inverse = np.repeat(inverse, rng.integers(1, 10, voxels))
    inverse = inverse.astype(np.int32)
    n = len(inverse)
    xyz = _table_points(seed, n)
    rgb = rng.integers(0, 256, (n, 3)).astype(np.uint8)
    weight = rng.uniform(1, 9, n).astype(np.float32).astype(np.float64) if weighted else np.empty(0)
    keep = rng.random(m) >= dropped
    if dropped:
        keep[[0, m - 1]] = False
    place = np.full(m, -1, np.int32)
    place[keep] = np.arange(keep.sum(), dtype=np.int32)
    return inverse, place, int(keep.sum()), xyz, rgb, weight


@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("dropped", [0.0, 0.3])
@pytest.mark.parametrize("in_runs", [False, True])
def test_voxel_means_are_numpys_bit_for_bit(weighted, dropped, in_runs):
    case = _voxel_means_case(3, 3000, 60000, weighted, dropped, in_runs)
    assert case[2] < 3000 if dropped else case[2] == 3000
    if in_runs:  # runs of one voxel, and each voxel's points spread over several runs
        runs = np.count_nonzero(np.diff(case[0])) + 1
        assert len(case[0]) > 2 * runs and runs > 3 * 3000
    for got, want in zip(voxel_means(*case), reference.voxel_means(*case)):
        assert got.dtype == want.dtype and np.array_equal(got, want)


def test_voxel_cells_average_only_the_kept_voxels_bit_for_bit():
    # The pipeline's order (count, then average the kept voxels) against the grid's (average
    # every voxel, then select), on the bitmap path and on a cloud too wide for a bitmap.
    rng = np.random.default_rng(6)
    block = Cloud(rng.uniform([0.3, -0.4, 0.6], [0.9, 0.4, 0.9], (40000, 3)).astype(np.float32),
                  rng.integers(0, 256, (40000, 3)).astype(np.uint8))
    far = Cloud.concatenate([block, Cloud(np.array([[30.0, 30.0, 30.0]], np.float32),
                                          np.zeros((1, 3), np.uint8))])
    for cloud in (block, far):
        cells = voxel_cells(cloud, 0.01)
        assert (cells.table is None) == (cloud is far)
        keep = cells.neighbour_counts() >= 5
        assert 0 < keep.sum() < len(keep)
        want, got = voxel_downsample(cloud, 0.01).select(keep), cells.means(keep)
        for g, w in ((got.xyz, want.xyz), (got.rgb, want.rgb), (got.weight, want.weight)):
            assert np.array_equal(g, w)
    none_kept = voxel_cells(block, 0.01)
    assert len(none_kept.means(np.zeros(none_kept.m, bool))) == 0
