"""size_study: partial views of captured clusters, and the size tests calibrated on them."""
import numpy as np

from pr2_perception.cloud import Cloud
from pr2_perception.features import shape_features
from pr2_perception.pipeline import load_params
from pr2_tools import defaults, size_study
from pr2_tools.colour_study import features_of

# Three boxes (m) of distinct sizes and colours: each left out looks like none of the others.
BOXES = {"big": ((0.20, 0.10, 0.06), (200, 40, 40)), "mid": ((0.12, 0.06, 0.04), (40, 200, 40)),
         "small": ((0.06, 0.03, 0.02), (40, 40, 200))}


def _box(rng, size, colour, n=600) -> Cloud:
    xyz = rng.uniform(-0.5, 0.5, (n, 3)) * np.asarray(size) * rng.uniform(0.97, 1.03, 3)
    rgb = np.clip(np.asarray(colour) + rng.normal(0, 8, (n, 3)), 0, 255).astype(np.uint8)
    return Cloud(xyz.astype(np.float32), rgb)


def _captures(per_light=6, lights=2, seed=4):
    rng = np.random.default_rng(seed)
    clusters, labels, groups = [], [], []
    for name, (size, colour) in BOXES.items():
        for light in range(lights):
            for _ in range(per_light):
                clusters.append(_box(rng, size, colour))
                labels.append(name)
                groups.append(light)
    return clusters, np.array(labels), np.array(groups)


def test_a_view_keeping_every_point_is_the_whole_cluster_and_a_cut_one_is_smaller():
    clusters, _, _ = _captures(per_light=1, lights=1)
    whole = np.log(np.stack([shape_features(c.xyz) for c in clusters]))
    full = size_study.partial_sizes(clusters, 3, (1.0, 1.0), seed=0)
    np.testing.assert_allclose(full, np.repeat(whole[:, None, :], 3, axis=1), atol=1e-6)
    half = size_study.partial_sizes(clusters, 5, (0.4, 0.6), seed=0)
    # Half a box cut at a random heading: its extents' product shrinks, by about half when
    # the cut is square to a side (a slanted cut's piece has slanted principal axes).
    shrink = half.sum(axis=2) - whole.sum(axis=1)[:, None]
    assert np.all(shrink < np.log(0.9)) and np.all(shrink > np.log(0.4)), shrink
    assert np.log(0.8) > shrink.mean() > np.log(0.6), shrink.mean()
    np.testing.assert_array_equal(half, size_study.partial_sizes(clusters, 5, (0.4, 0.6), 0))
    assert not np.array_equal(half, size_study.partial_sizes(clusters, 5, (0.4, 0.6), 1))


def test_thresholds_from_partial_views_accept_them_and_references_of_whole_ones_do_not():
    clusters, labels, groups = _captures()
    config = load_params(defaults.params_file()).classifier.feature_config
    # Seen from behind and above, as the robot's head camera sees the table (straight above
    # a cluster the view's heading, which the normals are turned to, is undefined).
    features = features_of(clusters, config, (-0.6, 0.0, 0.8))
    results = size_study.compare(features, labels, groups, clusters, config, views=4,
                                 keep=(0.3, 0.6), seed=0)
    assert set(results) == set(size_study.VARIANTS)
    left_out, whole_over = results["whole"]
    assert left_out == {"big": 1.0, "mid": 1.0, "small": 1.0}
    # Whole-capture thresholds reject most views that keep under 60 % of a box ...
    assert whole_over > 0.5, whole_over
    # ... thresholds set on such views accept almost all views of another seed.
    assert results["thresholds"][1] < 0.05, results["thresholds"]
    # The price: a whole mid box now passes for a partial view of the big one.
    assert results["thresholds"][0]["mid"] < 0.5, results["thresholds"]


def test_bad_keep_is_refused_with_a_clear_message(capsys):
    assert size_study.main(["missing.npz", "--keep", "0.9,0.3"]) == 2
    assert "--keep '0.9,0.3'" in capsys.readouterr().err
