"""Varied lights and sensors for training captures (pr2_sim.lighting), and colour features
that a change of light moves less (pr2_perception.features' colour_normalisation)."""
import dataclasses

import numpy as np
import pytest

from pr2_perception.cloud import Cloud
from pr2_perception.features import FeatureConfig, colour_histograms, normalise_colours
from pr2_sim import analytic
from pr2_sim.lighting import (COURSE, KINECT_DEPTH_NOISE, ConditionRanges, Conditions,
                              apply_sensor, sample_light, sample_sensor, temperature_colour)
from pr2_tools import capture_features


def test_sampled_conditions_are_reproducible_and_inside_their_ranges():
    ranges = ConditionRanges()
    draws = [sample_sensor(sample_light(np.random.default_rng([7, i])), np.random.default_rng([8, i]))
             for i in range(200)]
    again = [sample_sensor(sample_light(np.random.default_rng([7, i])), np.random.default_rng([8, i]))
             for i in range(200)]
    assert draws == again
    for c in draws:
        assert ranges.temperature[0] <= c.temperature <= ranges.temperature[1]
        assert ranges.intensity[0] <= c.intensity <= ranges.intensity[1]
        assert ranges.ambient[0] <= c.ambient <= ranges.ambient[1]
        assert ranges.exposure[0] <= c.exposure <= ranges.exposure[1]
        assert ranges.gamma[0] <= c.gamma <= ranges.gamma[1]
        assert 0 <= c.colour_noise <= ranges.colour_noise[1]
        assert 0 <= c.depth_noise <= ranges.depth_noise[1]
        direction = np.asarray(c.direction)
        assert np.isclose(np.linalg.norm(direction), 1.0) and direction[2] < 0  # from above
        assert c.white_balance[1] == 1.0 and all(0.7 < g < 1.4 for g in c.white_balance)
        assert Conditions.from_dict(c.to_dict()) == c
    # The samples span the ranges, not a corner of them.
    assert min(c.temperature for c in draws) < -0.8 and max(c.temperature for c in draws) > 0.8
    assert min(c.intensity for c in draws) < 0.5 and max(c.intensity for c in draws) > 1.5
    assert min(c.gamma for c in draws) < 0.8 and max(c.gamma for c in draws) > 1.5


def test_the_temperature_line_runs_from_warm_through_white_to_cold():
    assert np.allclose(temperature_colour(0.0), 1.0)
    warm, cold = temperature_colour(-1.0), temperature_colour(1.0)
    assert warm[0] > warm[1] > warm[2] and cold[2] > cold[1] > cold[0]


def test_a_datasets_lights_and_sensors_depend_on_its_seed_only():
    lights = capture_features.capture_lights(0, 4)
    assert lights == capture_features.capture_lights(0, 4)
    assert lights != capture_features.capture_lights(1, 4)
    first = capture_features.capture_conditions(0, "soap", 5, lights)
    assert first == capture_features.capture_conditions(0, "soap", 5, lights)
    assert first.light() == lights[5 % 4].light()  # capture i under light i mod N
    assert first != capture_features.capture_conditions(0, "glue", 5, lights)
    assert capture_features.capture_conditions(0, "soap", 5, []) is None


def _plane_cloud(distance: float, n: int = 20000) -> Cloud:
    """Points on a plane ``distance`` m in front of a camera at the origin looking along +x."""
    rng = np.random.default_rng(0)
    xyz = np.column_stack([np.full(n, distance), rng.uniform(-0.05, 0.05, (n, 2))])
    return Cloud(xyz.astype(np.float32), rng.integers(40, 200, (n, 3)).astype(np.uint8))


def test_depth_noise_grows_with_the_square_of_the_distance_along_the_rays():
    conditions = dataclasses.replace(COURSE, depth_noise=KINECT_DEPTH_NOISE)
    spread = {}
    for distance in (1.0, 2.0):
        cloud = _plane_cloud(distance)
        sensed = apply_sensor(cloud, len(cloud), (0.0, 0.0, 0.0), conditions,
                              np.random.default_rng(1))
        ranges = np.linalg.norm(sensed.xyz.astype(np.float64), axis=1)
        spread[distance] = np.std(ranges - np.linalg.norm(cloud.xyz.astype(np.float64), axis=1))
        # Along the ray: the direction of each point from the camera does not change.
        before = cloud.xyz / np.linalg.norm(cloud.xyz, axis=1, keepdims=True)
        after = sensed.xyz / np.linalg.norm(sensed.xyz, axis=1, keepdims=True)
        assert np.abs(before - after).max() < 1e-5
    assert spread[1.0] == pytest.approx(KINECT_DEPTH_NOISE, rel=0.05)
    assert spread[2.0] / spread[1.0] == pytest.approx(4.0, rel=0.08)


def test_the_sensor_changes_camera_points_only_and_is_reproducible():
    cloud = _plane_cloud(1.0, 1000)
    conditions = dataclasses.replace(COURSE, white_balance=(1.1, 1.0, 0.9), exposure=1.2,
                                     colour_noise=3.0, depth_noise=2e-3)
    one = apply_sensor(cloud, 600, (0, 0, 0), conditions, np.random.default_rng(4))
    two = apply_sensor(cloud, 600, (0, 0, 0), conditions, np.random.default_rng(4))
    assert np.array_equal(one.xyz, two.xyz) and np.array_equal(one.rgb, two.rgb)
    # The haze (after the camera points) is left as it was.
    assert np.array_equal(one.xyz[600:], cloud.xyz[600:])
    assert np.array_equal(one.rgb[600:], cloud.rgb[600:])
    gain = one.rgb[:600].astype(float).mean(axis=0) / cloud.rgb[:600].astype(float).mean(axis=0)
    assert np.allclose(gain, [1.32, 1.2, 1.08], atol=0.03)
    # A perfect sensor changes nothing.
    same = apply_sensor(cloud, 1000, (0, 0, 0), COURSE, np.random.default_rng(4))
    assert np.array_equal(same.xyz, cloud.xyz) and np.array_equal(same.rgb, cloud.rgb)


def test_the_tone_response_lifts_the_mid_tones_and_keeps_black_and_full_scale():
    levels = np.array([0, 32, 64, 128, 192, 255], np.uint8)
    cloud = Cloud(np.ones((len(levels), 3), np.float32), np.repeat(levels[:, None], 3, axis=1))
    for gamma in (0.8, 1.5):
        sensed = apply_sensor(cloud, len(cloud), (0, 0, 0), dataclasses.replace(COURSE, gamma=gamma),
                              np.random.default_rng(0))
        want = np.rint(255.0 * (levels / 255.0) ** (1.0 / gamma))
        assert np.array_equal(sensed.rgb[:, 0], want.astype(np.uint8))
        assert np.array_equal(sensed.rgb[:, 0], sensed.rgb[:, 2])  # every channel alike
    # 128 of 255 at gamma 1.5 is 161: brighter mid-tones, paler colours.
    lifted = apply_sensor(cloud, len(cloud), (0, 0, 0), dataclasses.replace(COURSE, gamma=1.5),
                          np.random.default_rng(0))
    assert lifted.rgb[3, 0] == 161


def _object_clouds():
    """The analytic scene 3's objects, each one cloud (textured boxes, shaded by a sun)."""
    scene = analytic.tabletop_scene(3, width=512, height=288, haze=False)
    return [scene.cloud.select(np.flatnonzero(scene.object_index == i))
            for i in range(len(scene.names))]


def _relit(cloud: Cloud, gains) -> Cloud:
    rgb = np.clip(np.rint(cloud.rgb * np.asarray(gains)), 0, 255).astype(np.uint8)
    return Cloud(cloud.xyz, rgb)


@pytest.mark.parametrize("method, gains", [
    # grey_world keeps the brightness: its casts are pure colour (mean gain 1).
    ("grey_world", (1.29, 1.0, 0.71)), ("grey_world", (0.84, 1.0, 1.16)),
    ("grey_world_brightness", (1.0, 0.78, 0.55)), ("grey_world_brightness", (0.5, 0.5, 0.5)),
])
def test_grey_world_colours_hardly_change_when_the_light_gets_a_cast(method, gains):
    course = FeatureConfig()
    normalised = FeatureConfig(colour_normalisation=method)
    # grey_world keeps each cluster's own brightness, which a cast moves: its hue and
    # saturation histograms are what must stay; grey_world_brightness keeps all three.
    compared = slice(0, (2 if method == "grey_world" else 3) * course.colour_bins)
    for cloud in _object_clouds():
        relit = _relit(cloud, gains)
        moved = np.abs(colour_histograms(relit.rgb, course)
                       - colour_histograms(cloud.rgb, course))[compared].sum()
        kept = np.abs(colour_histograms(relit.rgb, normalised)
                      - colour_histograms(cloud.rgb, normalised))[compared].sum()
        # L1 distance of the histograms compared (each sums to 1, so at most 2 apiece).
        # What is left is rounding and the highlights the cast clipped at 255.
        assert kept < 1.2 and kept < 0.4 * moved


def test_grey_world_makes_the_mean_colour_grey_and_keeps_black_black():
    rgb = np.array([[200, 100, 50], [100, 50, 25], [0, 0, 0]], np.uint8)
    grey = normalise_colours(rgb, "grey_world").astype(float)
    assert np.allclose(grey.mean(axis=0), grey.mean(), atol=1.0)
    assert np.array_equal(grey[2], [0, 0, 0])
    assert np.allclose(normalise_colours(rgb, "grey_world_brightness").astype(float).mean(axis=0),
                       127.5, atol=1.0)
    assert normalise_colours(rgb, "none") is rgb
    with pytest.raises(ValueError, match="colour_normalisation"):
        FeatureConfig(colour_normalisation="retinex")


def test_chromaticity_features_are_distributions_of_the_configured_length():
    config = FeatureConfig(colour_normalisation="chromaticity")
    for cloud in _object_clouds()[:3]:
        histograms = colour_histograms(cloud.rgb, config)
        assert histograms.shape == (3 * config.colour_bins,)
        assert np.allclose(histograms.reshape(3, -1).sum(axis=1), 1.0)


def test_a_model_file_without_the_normalisation_field_reads_as_the_course_features():
    values = FeatureConfig().to_dict()
    del values["colour_normalisation"]
    assert FeatureConfig.from_dict(values).colour_normalisation == "none"


def test_station_captures_under_conditions_are_reproducible_and_the_world_light_comes_back():
    from pr2_sim.capture import TableCaptureStation
    from pr2_sim.objects import load_catalogue

    catalogue = {"soap": load_catalogue()["soap"]}
    station = TableCaptureStation(catalogue, 256, 144)
    warm = dataclasses.replace(COURSE, temperature=-1.0, depth_noise=2e-3, colour_noise=2.0)
    try:
        plain = station.capture("soap", 5).object_cloud
        lit = station.capture("soap", 5, conditions=warm)
        again = station.capture("soap", 5, conditions=warm)
        back = station.capture("soap", 5).object_cloud
    finally:
        station.close()
    assert lit.conditions == warm
    assert np.array_equal(lit.object_cloud.rgb, again.object_cloud.rgb)
    assert np.array_equal(lit.object_cloud.xyz, again.object_cloud.xyz)
    assert np.array_equal(back.rgb, plain.rgb) and np.array_equal(back.xyz, plain.xyz)
    # A warm sun: the object's blue falls against its red.
    ratio = lambda rgb: rgb[:, 2].astype(float).mean() / rgb[:, 0].astype(float).mean()  # noqa: E731
    assert ratio(lit.object_cloud.rgb) < 0.9 * ratio(plain.rgb)


def test_held_out_lights_are_reproducible_and_none_is_a_training_light():
    from pr2_tools import scene_check

    lights = scene_check.held_out_lights(4)
    assert list(lights) == list(scene_check.held_out_lights(4))
    assert lights["course"] is None and len(lights) == 5 + 4
    training = {c.light() for c in capture_features.capture_lights(0, 24)}
    assert not training & {c.light() for c in lights.values() if c is not None}


def test_the_light_table_counts_recognised_of_visible_and_false_unknowns():
    from pr2_tools.scene_check import SceneResult, light_table

    seen = SceneResult("test1", ["soap", "glue", "book"],
                       [("soap", "soap", 0.9, 500), ("glue", "unknown", 0.8, 200)])
    table = light_table(["warm sun"], {"warm sun": [seen]})
    assert "| warm sun | 1/2 | 1/2 (50.0 %) | 1 |" in table
