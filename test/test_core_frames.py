"""The working frame (transforms, auto-levelling) and support surfaces found, not assumed."""
import numpy as np
import pytest

from pr2_perception.cloud import Cloud
from pr2_perception.frames import auto_level, rotation_onto_z, transform_cloud, transform_points
from pr2_perception.pipeline import FilterParams, cluster_objects, filter_scene
from pr2_sim import robot
from pr2_sim.analytic import tabletop_scene

WIDTH, HEIGHT = 512, 288


def _camera_from_world(position=robot.CAMERA_MOUNT_POSITION, pitch=robot.CAMERA_MOUNT_PITCH):
    """4x4 world -> camera optical frame (z forward, x right, y down) of the torso camera."""
    forward = np.array([np.cos(pitch), 0.0, -np.sin(pitch)])
    right = np.array([0.0, -1.0, 0.0])
    down = np.cross(forward, right)
    camera_to_world = np.eye(4)
    camera_to_world[:3, :3] = np.column_stack([right, down, forward])
    camera_to_world[:3, 3] = position
    return np.linalg.inv(camera_to_world)


def test_transforms_and_the_rotation_onto_z():
    rng = np.random.default_rng(0)
    for vector in [*rng.normal(size=(5, 3)), (0, 0, -1.0), (0, 0, 1.0)]:
        rotation = rotation_onto_z(vector)
        assert np.allclose(rotation @ (np.asarray(vector) / np.linalg.norm(vector)), (0, 0, 1))
        assert np.allclose(rotation @ rotation.T, np.eye(3)) and np.linalg.det(rotation) > 0
    cloud = Cloud(rng.normal(size=(10, 3)), np.zeros((10, 3)), np.arange(10))
    matrix = _camera_from_world()
    moved = transform_cloud(cloud, matrix)
    assert np.allclose(moved.xyz, transform_points(cloud.xyz, matrix), atol=1e-5)
    assert np.array_equal(moved.weight, cloud.weight)
    with pytest.raises(ValueError, match="rigid"):
        transform_cloud(cloud, np.diag([2.0, 1, 1, 1]))


def test_a_tilted_camera_cloud_without_transform_is_auto_levelled_and_its_objects_found():
    scene = tabletop_scene(1, width=WIDTH, height=HEIGHT, seed=5)
    to_camera = _camera_from_world()
    in_camera = transform_cloud(scene.cloud, to_camera)  # what a real camera would publish
    result = filter_scene(in_camera, FilterParams())
    assert result.levelling.levelled and result.problem is None
    # Up in the camera frame is the world's +z seen from the camera.
    assert np.allclose(result.levelling.up, to_camera[:3, :3] @ (0, 0, 1), atol=0.01)
    assert result.levelling.tilt_deg == pytest.approx(np.degrees(robot.CAMERA_MOUNT_PITCH), abs=1)
    clusters, _ = cluster_objects(result.objects)
    to_world = np.linalg.inv(to_camera) @ np.linalg.inv(result.transform)
    found = sorted(transform_points(c.centroid(), to_world)[:2].round(2).tolist() for c in clusters)
    # World-frame path with the table's crop, for comparison.
    world, _, _ = filter_scene(scene.cloud, FilterParams(auto_level=False, crop_x=[0.33, 0.87],
                                                         crop_y=[-0.457, 0.457], crop_z=[0.605, 0.91]))
    expected = sorted(c.centroid()[:2].round(2).tolist() for c in cluster_objects(world)[0])
    assert len(found) == len(expected) == 3
    assert np.abs(np.array(found) - np.array(expected)).max() <= 0.015


def _grid(x, y, z, step=0.004):
    """Points on an axis-aligned rectangle: two of x, y, z are (min, max), one a number."""
    axes = [np.arange(v[0], v[1] + 1e-9, step) if isinstance(v, tuple) else np.array([v]) for v in (x, y, z)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _box(cx, cy, base, sx, sy, sz):
    x, y, top = (cx - sx / 2, cx + sx / 2), (cy - sy / 2, cy + sy / 2), base + sz
    return np.concatenate([_grid(x, y, top), _grid(x[0], y, (base, top)), _grid(x[1], y, (base, top)),
                           _grid(x, y[0], (base, top)), _grid(x, y[1], (base, top))])


def _stepped_table(seed=0):
    """Two steps (z 0.55 at x 0..0.5, z 0.825 at x 0.5..1), the riser between, three boxes."""
    parts = [_grid((0.0, 0.5), (0.0, 0.6), 0.55), _grid((0.5, 1.0), (0.0, 0.6), 0.825),
             _grid(0.5, (0.0, 0.6), (0.55, 0.825)), _grid((0.0, 1.0), (-1.0, 1.6), 0.0),  # floor
             _box(0.25, 0.30, 0.55, 0.08, 0.06, 0.12), _box(0.10, 0.12, 0.55, 0.05, 0.05, 0.08),
             _box(0.75, 0.30, 0.825, 0.06, 0.06, 0.10)]
    xyz = np.concatenate(parts)
    xyz += np.random.default_rng(seed).normal(0, 0.001, xyz.shape)
    return Cloud(xyz, np.full(xyz.shape, 100))


@pytest.mark.parametrize("levelled", ["given", "auto"])
def test_surfaces_at_two_heights_carry_all_objects_and_the_riser_is_none(levelled):
    cloud = _stepped_table()
    params = FilterParams(surface_min_points=500)
    if levelled == "given":
        result = filter_scene(cloud, params, to_working=np.eye(4))
    else:  # the same scene seen from a camera above it, in its own frame
        pose = np.eye(4)
        pose[:3, :3] = rotation_onto_z((0.3, -0.5, 1.0)).T
        pose[:3, 3] = (0.5, 0.3, 1.6)
        result = filter_scene(transform_cloud(cloud, np.linalg.inv(pose)), params)
        assert result.levelling.levelled
    heights = sorted(result.surface_heights)
    assert len(heights) == 3 and heights[1] - heights[0] == pytest.approx(0.55, abs=0.01)
    assert heights[2] - heights[1] == pytest.approx(0.275, abs=0.01)
    to_scene = np.eye(4) if levelled == "given" else pose @ np.linalg.inv(result.transform)
    centroids = [transform_points(c.centroid(), to_scene) for c in cluster_objects(result.objects)[0]]
    found = sorted(np.round(c[:2], 2).tolist() for c in centroids)
    assert found == [[0.1, 0.12], [0.25, 0.3], [0.75, 0.3]]  # and nothing at the riser (x = 0.5)


def test_without_the_edge_margin_the_riser_would_be_an_object():
    result = filter_scene(_stepped_table(), FilterParams(surface_min_points=500, surface_edge_margin=0.0),
                          to_working=np.eye(4))
    xs = [c.centroid()[0] for c in cluster_objects(result.objects)[0]]
    assert any(abs(x - 0.5) < 0.02 for x in xs)


def test_clear_failures_name_the_cause_and_the_parameter():
    empty = filter_scene(Cloud.empty())
    assert len(empty.objects) == 0 and "empty" in empty.problem
    cloud = _stepped_table()
    missed = filter_scene(cloud, FilterParams(crop_x=[5.0, 6.0]), to_working=np.eye(4))
    assert "no points in the workspace" in missed.problem and "crop_x" in missed.problem
    small = filter_scene(cloud, FilterParams(surface_min_points=10**6), to_working=np.eye(4))
    assert "no support surface" in small.problem and "surface_min_points" in small.problem
    fine = filter_scene(cloud, FilterParams(surface_min_points=500), to_working=np.eye(4))
    assert fine.problem is None and fine.points["objects"] == len(fine.objects) > 0


def test_auto_level_on_a_level_world_cloud_keeps_z_up():
    cloud = _stepped_table()
    levelling = auto_level(cloud)
    assert levelling.levelled and levelling.up[2] > 0.999 and levelling.sensor_in_working is None
