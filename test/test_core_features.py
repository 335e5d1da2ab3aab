"""Feature vectors and FeatureConfig."""
import numpy as np
import pytest

import reference
from pr2_perception.cloud import Cloud
from pr2_perception.features import (SHAPE_LENGTH, SHAPE_TRIM, FeatureConfig, _quantiles,
                                     compute_features, estimate_normals, normal_histograms, rgb_to_hsv,
                                     shape_features)
from pr2_perception.synthetic import box_surface, plane_grid

VIEWPOINT = (0.0, 0.0, 1.4)
COLOURS = [(200, 40, 40), (40, 200, 40), (40, 40, 200), (200, 200, 40), (0, 0, 0),
           (200, 40, 200)]


def _box(yaw=0.0, spacing=0.004, colours=COLOURS, seed=0):
    """A box with 0.5 mm of sensor noise (exact planes put every normal on a bin edge)."""
    box = box_surface((0.6, 0.0, 0.66), (0.12, 0.06, 0.1), spacing, colours, yaw=yaw)
    noise = np.random.default_rng(seed).normal(0, 0.0005, box.xyz.shape)
    return Cloud(box.xyz + noise, box.rgb)


def _l1(a, b):
    return np.abs(a - b).sum()


def test_feature_vector_layout_and_normalisation():
    config = FeatureConfig()
    features = compute_features(_box(), config, VIEWPOINT)
    assert features.shape == (config.length,) == (6 * 32 + SHAPE_LENGTH,)
    assert config.appearance_length == 6 * 32  # the histograms, which the SVC sees
    for block in features[:6 * 32].reshape(6, 32):
        assert block.sum() == pytest.approx(1.0)  # each histogram is a distribution


def test_normals_are_binned_over_minus_one_to_one_and_face_the_viewpoint():
    plane = plane_grid((0.4, 0.8), (-0.2, 0.2), 0.61, 0.005)
    normals = estimate_normals(plane, 0.02, VIEWPOINT)
    assert np.allclose(normals, [0, 0, 1], atol=1e-4)
    features = compute_features(plane, FeatureConfig(), VIEWPOINT)
    nx, ny, nz = features[96:192].reshape(3, 32)
    assert nz[-1] == pytest.approx(1.0)  # nz = +1: the top bin (a (0, 256) range would say bin 0)
    assert nx[16] == pytest.approx(1.0) and ny[16] == pytest.approx(1.0)  # 0 is mid-range
    below = estimate_normals(plane, 0.02, (0.6, 0.0, 0.0))
    assert np.allclose(below, [0, 0, -1], atol=1e-4)


def test_features_do_not_depend_on_the_point_count():
    config = FeatureConfig()
    box = _box()
    full = compute_features(box, config, VIEWPOINT)
    doubled = compute_features(Cloud.concatenate([box, box]), config, VIEWPOINT)
    assert np.allclose(full[:96], doubled[:96])  # the colour part exactly
    rng = np.random.default_rng(0)
    half = compute_features(box.select(rng.permutation(len(box))[: len(box) // 2]), config,
                            VIEWPOINT)
    dense = compute_features(_box(spacing=0.002), config, VIEWPOINT)  # 4x the points
    grey = compute_features(_box(colours=[(90, 90, 90)] * 6), config, VIEWPOINT)
    slab = box_surface((0.6, 0.0, 0.62), (0.2, 0.2, 0.02), 0.004, COLOURS)
    slab = Cloud(slab.xyz + np.random.default_rng(1).normal(0, 0.0005, slab.xyz.shape), slab.rgb)
    flat = compute_features(slab, config, VIEWPOINT)
    for resampled in (half, dense):
        # Colour: only sampling noise; normals: the density changes their noise a little,
        # far less than another shape does.
        assert _l1(full[:96], resampled[:96]) < 0.02 * _l1(full[:96], grey[:96])
        assert _l1(full[96:], resampled[96:]) < 0.35 * _l1(full[96:], flat[96:])


def test_colour_part_is_invariant_to_a_rotation_about_z():
    config = FeatureConfig()
    upright = compute_features(_box(), config, VIEWPOINT)
    rotated = compute_features(_box(yaw=1.1), config, VIEWPOINT)
    assert np.array_equal(upright[:96], rotated[:96])
    # nz does not change under a rotation about z either (up to noise); nx, ny do.
    nz_change = _l1(upright[96 + 64:], rotated[96 + 64:])
    assert nz_change < 0.1
    assert _l1(upright[96:96 + 64], rotated[96:96 + 64]) > 10 * nz_change


def _about_z(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_normals_are_turned_so_that_the_view_comes_from_minus_x():
    from pr2_perception.features import view_turn

    xyz = np.array([[1.0, 1.0, 0.5], [1.0, 1.2, 0.7]])  # centroid (1, 1.1)
    viewpoint = (1.0, 3.1, 1.4)  # straight along +y from the centroid
    turn = view_turn(xyz, viewpoint)
    assert np.allclose(turn, (0.0, 1.0))  # a quarter turn anticlockwise
    config = FeatureConfig(normal_bins=4)  # bins of width 0.5 over [-1, 1]
    # The face towards the viewpoint now faces -x: nx in the first bin, ny and nz in the third.
    assert normal_histograms(np.array([[0.0, 1.0, 0.0]], np.float32), config, turn).tolist() == \
        [1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0]
    # One across the view stays across it (ny 1: the last bin); nz stays.
    assert normal_histograms(np.array([[1.0, 0.0, 0.6]], np.float32), config, turn).tolist() == \
        [0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1]


@pytest.mark.parametrize("normalisation", ["none", "grey_world", "grey_world_brightness"])
def test_compiled_colour_histograms_are_numpys_bit_for_bit(normalisation):
    # The NumPy formulation: the normalised colours (normalise_colours), converted to HSV and
    # binned. A cluster with a dark channel gets a gain that rounds values past 255.
    from pr2_perception.features import _histograms, _hsv_counts, colour_histograms, normalise_colours

    rng = np.random.default_rng(7)
    config = FeatureConfig(colour_normalisation=normalisation)
    for rgb in (rng.integers(0, 256, (3000, 3)), rng.integers(0, 256, (500, 3)) * [1, 1, 0] // [1, 4, 1],
                np.array([[0, 0, 0], [255, 255, 255]])):
        rgb = rgb.astype(np.uint8)
        expected = _histograms(rgb_to_hsv(normalise_colours(rgb, normalisation)), 32, 0.0, 1.0)
        assert np.array_equal(colour_histograms(rgb, config), expected)
        gains = rng.uniform(0.5, 3.0, 3).astype(np.float32)
        assert np.array_equal(_hsv_counts(rgb, gains, 32), reference.hsv_counts(rgb, gains, 32))


@pytest.mark.parametrize("bins", [32, 7])
def test_compiled_turned_normal_histograms_are_numpys_bit_for_bit(bins):
    from pr2_perception.features import _turned_normal_counts

    rng = np.random.default_rng(bins)
    normals = rng.normal(size=(20000, 3))
    normals = (normals / np.linalg.norm(normals, axis=1, keepdims=True)).astype(np.float32)
    # Components on the bins' edges, and at -1 and 1 exactly.
    normals[:6] = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]],
                           np.float32)
    for c, s in ((1.0, 0.0), (0.0, -1.0), (np.cos(2.3), np.sin(2.3)), (np.cos(-0.4), np.sin(-0.4))):
        assert np.array_equal(_turned_normal_counts(normals, c, s, bins),
                              reference.turned_normal_counts(normals, c, s, bins)), (c, s)


@pytest.mark.parametrize("yaw", [1.57, -1.57, 3.0])
def test_the_normals_part_is_the_same_when_the_robot_turns_to_the_object(yaw):
    # A robot turned to a side table sees a box as it sees the same box in front of it: the
    # box and the viewpoint turned together about the vertical through the robot.
    config = FeatureConfig()
    ahead = compute_features(_box(), config, VIEWPOINT)
    box, turn = _box(), _about_z(yaw)
    side = compute_features(Cloud((box.xyz @ turn.T).astype(np.float32), box.rgb), config,
                            turn @ np.asarray(VIEWPOINT))
    assert np.array_equal(ahead[:96], side[:96])
    # What differs is float rounding of normals on a bin's edge; the box turned alone (the
    # test above) moves the same histograms by far more.
    alone = compute_features(_box(yaw=1.1), config, VIEWPOINT)
    assert _l1(ahead[96:192], side[96:192]) < 0.1 * _l1(ahead[96:192], alone[96:192])


@pytest.mark.parametrize("n", [1, 2, 3, 49, 50, 51, 2832])
def test_the_size_s_quantiles_are_numpys_bit_for_bit(n):
    # 1 to 3 points put both order statistics at the ends; 49-51 move (n - 1) * 0.02 across
    # a whole index; repeated values tie.
    rng = np.random.default_rng(n)
    rows = rng.normal(0, 0.05, (3, n))
    rows[1] = np.round(rows[1], 2)
    qs = (SHAPE_TRIM, 1.0 - SHAPE_TRIM, 0.0, 0.5, 1.0)
    for q, found in zip(qs, _quantiles(rows, *qs)):
        assert np.array_equal(found, np.quantile(rows, q, axis=1)), q


def test_the_size_is_the_box_s_extents_whatever_its_pose_and_density():
    # The box is 12 x 6 x 10 cm; the trimmed extents leave out 2 % of the points at either
    # end of each axis (haze), within the faces at either end here.
    for yaw in (0.0, 0.4, 1.1, 2.5):
        size = shape_features(_box(yaw=yaw).xyz)
        assert size.shape == (SHAPE_LENGTH,)
        assert np.allclose(size, (0.12, 0.1, 0.06), rtol=0.08), (yaw, size)
    # Tilted or lying on a face, the principal axes turn with it.
    c, s = np.cos(0.3), np.sin(0.3)
    about_x = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    c, s = np.cos(1.2), np.sin(1.2)
    about_y = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    tilted = _box().xyz @ (about_x @ about_y).T
    assert np.allclose(shape_features(tilted), shape_features(_box().xyz), rtol=0.02)
    dense = shape_features(_box(spacing=0.002).xyz)
    assert np.allclose(dense, shape_features(_box().xyz), rtol=0.03)
    # The size is the last values of the feature vector; a point gives the floor.
    features = compute_features(_box(yaw=0.4), FeatureConfig(), VIEWPOINT)
    assert np.array_equal(features[-SHAPE_LENGTH:], shape_features(_box(yaw=0.4).xyz))
    assert (shape_features(np.zeros((5, 3))) > 0).all()


def test_rgb_to_hsv_matches_known_colours():
    hsv = rgb_to_hsv(np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [128, 128, 128],
                               [0, 0, 0]]))
    assert np.allclose(hsv[:, 0], [0, 1 / 3, 2 / 3, 0, 0], atol=1e-6)
    assert np.allclose(hsv[:, 1], [1, 1, 1, 0, 0])
    assert np.allclose(hsv[:, 2], [1, 1, 1, 128 / 255, 0], atol=1e-6)


def test_feature_config_differences_and_validation():
    a = FeatureConfig()
    b = FeatureConfig(colour_bins=16, normal_radius=0.03)
    assert a.differences(b) == {"colour_bins": (32, 16), "normal_radius": (0.0125, 0.03)}
    assert FeatureConfig.from_dict(b.to_dict()) == b
    assert FeatureConfig(use_normals=False).length == 96 + SHAPE_LENGTH
    with pytest.raises(ValueError, match="colour_space"):
        FeatureConfig(colour_space="lab")
    with pytest.raises(ValueError, match="colour_bins"):
        FeatureConfig(colour_bins=1)
    with pytest.raises(ValueError, match="unknown FeatureConfig fields"):
        FeatureConfig.from_dict({"bins": 3, "version": FeatureConfig().version})
    # A model's features from another computation (version 1: Open3D's nearest normals):
    # refused, naming the fix.
    old = dict(a.to_dict(), version=1, normal_max_nn=30)
    with pytest.raises(ValueError, match="version 1.*retrain the model"):
        FeatureConfig.from_dict(old)
    # Version 2 (without the size): refused the same way.
    with pytest.raises(ValueError, match="version 2.*size appended.*retrain the model"):
        FeatureConfig.from_dict(dict(a.to_dict(), version=2))
    with pytest.raises(ValueError, match="empty"):
        compute_features(Cloud.empty(), a)


@pytest.mark.parametrize("bins", [32, 7])
def test_compiled_hsv_counts_equal_the_numpy_formulation_for_every_colour(bins):
    from pr2_perception.features import _histograms, _hsv_counts, colour_histograms
    code = np.arange(1 << 24, dtype=np.uint32)
    every = np.stack([(code >> 16) & 255, (code >> 8) & 255, code & 255], axis=1).astype(np.uint8)
    # Counted in chunks of 256 colours: a colour binned wrong moves a count, which another
    # colour of its chunk would have to move back to hide it.
    chunk, ones = 256, np.ones(3, np.float32)
    index = reference.hsv_bin_indices(every, bins) + np.arange(3) * bins
    index += (np.arange(len(every)) // chunk * 3 * bins)[:, None]
    expected = np.bincount(index.ravel(), minlength=len(every) // chunk * 3 * bins)
    found = np.concatenate([_hsv_counts(part, ones, bins) for part in every.reshape(-1, chunk, 3)])
    assert np.array_equal(found, expected)
    # ... and the histograms built from them are the NumPy histograms.
    config = FeatureConfig(colour_bins=bins)
    sample = every[np.random.default_rng(0).integers(0, len(every), 5000)]
    assert np.array_equal(colour_histograms(sample, config), _histograms(rgb_to_hsv(sample), bins, 0.0, 1.0))
