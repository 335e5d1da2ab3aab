"""The head camera: mount and intrinsics from the facts, projection, noise model, ground truth."""
import math

import numpy as np
import pytest

import reference
from pr2_perception.cloud import Cloud
from pr2_perception.filters import voxel_downsample
from pr2_sim.camera import (HAZE, NOISE_SIGMA, NOT_AN_OBJECT, Intrinsics, _back_project,
                            pixel_rays, project, ray_length_factor, reference_noise, voxel_copy)
from pr2_sim import world
from pr2_sim.robot import CAMERA_MOUNT_PITCH, CAMERA_MOUNT_POSITION
from pr2_sim.scenes import Scene
from pr2_sim.simulator import Simulator

MOUNT = np.array(CAMERA_MOUNT_POSITION)
PITCH = CAMERA_MOUNT_PITCH


def reference_pixel(point, width=1024, height=576, hfov=1.5):
    """Where the facts say a world point appears (pinhole, pixel centres at integers)."""
    forward = np.array([math.cos(PITCH), 0.0, -math.sin(PITCH)])
    right = np.array([0.0, -1.0, 0.0])
    down = np.cross(forward, right)
    d = np.asarray(point) - MOUNT
    focal = (width / 2) / math.tan(hfov / 2)
    return (width - 1) / 2 + focal * d @ right / (d @ forward), (height - 1) / 2 + focal * d @ down / (d @ forward)


@pytest.fixture(scope="module")
def empty_room():
    sim = Simulator(Scene("empty", "tabletop", ()), noise=False)
    yield sim
    sim.close()


def test_camera_mount_and_field_of_view(empty_room):
    frame = empty_room.capture()
    assert frame.pose.position == pytest.approx(MOUNT, abs=1e-3)
    optical_axis = frame.pose.rotation[:, 2]
    assert optical_axis == pytest.approx([math.cos(PITCH), 0, -math.sin(PITCH)], abs=2e-3)
    assert frame.intrinsics.horizontal_fov == pytest.approx(1.5, abs=1e-6)
    assert (frame.intrinsics.width, frame.intrinsics.height) == (1024, 576)
    assert frame.rgb.shape == (576, 1024, 3)


def test_known_point_projects_to_the_expected_pixel_and_back(empty_room):
    frame = empty_room.capture()
    point = np.array([0.6, 0.1, 0.61])  # on the front table top
    expected = reference_pixel(point)
    pixel, depth = project(point[None], frame.intrinsics, frame.pose)
    assert pixel[0] == pytest.approx(expected, abs=1.0)
    u, v = np.rint(pixel[0]).astype(int)
    index = np.searchsorted(frame.pixels, v * frame.intrinsics.width + u)
    assert frame.pixels[index] == v * frame.intrinsics.width + u
    assert frame.cloud.xyz[index] == pytest.approx(point, abs=0.005)


def test_table_top_height_seen_by_the_camera(empty_room):
    frame = empty_room.capture()
    xyz = frame.cloud.xyz
    over_front_table = (np.abs(xyz[:, 0] - 0.6) < 0.2) & (np.abs(xyz[:, 1]) < 0.35) & (xyz[:, 2] > 0.3)
    assert np.median(xyz[over_front_table, 2]) == pytest.approx(0.61, abs=0.002)
    # Points are kept between 0.5 and 4.5 m from the camera.
    distance = np.linalg.norm(xyz - frame.pose.position, axis=1)
    assert distance.min() >= 0.5 - 1e-4 and distance.max() <= 4.5 + 1e-4


def test_lower_resolution_keeps_the_field_of_view():
    sim = Simulator("test1", width=256, height=144, noise=False)
    frame = sim.capture()
    assert frame.rgb.shape == (144, 256, 3)
    assert frame.intrinsics.horizontal_fov == pytest.approx(1.5, abs=1e-6)
    pixel, _ = project(np.array([[0.6, 0.1, 0.61]]), frame.intrinsics, frame.pose)
    assert pixel[0] == pytest.approx(reference_pixel((0.6, 0.1, 0.61), 256, 144), abs=0.5)
    sim.close()


def test_intrinsics_from_fovy():
    fovy = math.degrees(2 * math.atan(math.tan(0.75) * 576 / 1024))
    k = Intrinsics.from_fovy(1024, 576, fovy)
    assert k.fx == pytest.approx(512 / math.tan(0.75)) and k.fx == k.fy
    assert (k.cx, k.cy) == (511.5, 287.5)


def synthetic_cloud(rng, n=40000):
    xyz = np.concatenate([rng.uniform([0.3, -0.4, 0.61], [0.9, 0.4, 0.61], (n, 3)),
                          rng.uniform([0.5, 0.0, 0.61], [0.6, 0.1, 0.75], (n // 4, 3))])
    return Cloud(xyz.astype(np.float32), rng.integers(0, 256, (len(xyz), 3)).astype(np.uint8))


def test_noise_model_density_and_spread():
    cloud = synthetic_cloud(np.random.default_rng(1))
    haze = reference_noise(cloud, np.random.default_rng(2))
    occupied = len(np.unique(np.floor(cloud.xyz / 0.02).astype(np.int64), axis=0))
    assert len(haze) == occupied
    voxels = voxel_downsample(cloud, 0.02)
    centroids, colours = voxels.xyz, voxels.rgb
    displacement = haze.xyz - centroids
    assert displacement.mean(axis=0) == pytest.approx([0, 0, 0], abs=0.002)
    assert displacement.std(axis=0) == pytest.approx([0.025] * 3, rel=0.05)
    assert np.array_equal(haze.rgb, colours)  # colours kept


def straightforward_voxels(cloud, voxel=0.02):
    """The haze's voxel copy the plain way: cells of the world-aligned grid, voxels ordered
    by cell (z, then y, then x), per voxel the float64 sum of its points in point order
    divided by their count, colours rounded."""
    cell = np.floor(cloud.xyz * np.float32(1 / voxel)).astype(np.int64)
    _, inverse, counts = np.unique(cell[:, ::-1], axis=0, return_inverse=True, return_counts=True)
    sums = np.zeros((len(counts), 6))
    np.add.at(sums, inverse.reshape(-1), np.hstack([cloud.xyz, cloud.rgb]).astype(np.float64))
    means = sums / counts[:, None]
    return means[:, :3].astype(np.float32), np.rint(means[:, 3:]).astype(np.uint8)


def clouds_for_the_voxel_copy(rng, camera_cloud):
    synthetic = synthetic_cloud(rng, 4000)
    # Points on and around the planes through the origin and on cell boundaries, where
    # float sums are least forgiving: +-0, tiny coordinates, exact multiples of the voxel.
    n = 3000
    xyz = rng.choice(np.array([0.0, -0.0, 1e-12, -1e-12, 3e-8, -3e-8, 0.02, -0.02, 0.04, 0.019999],
                              np.float32), (n, 3))
    xyz += rng.normal(0, 0.01, (n, 3)).astype(np.float32) * (rng.random((n, 1)) < 0.5)
    origin = Cloud(xyz, rng.integers(0, 256, (n, 3)).astype(np.uint8))
    return {"synthetic": synthetic,
            "synthetic, shuffled": synthetic.select(rng.permutation(len(synthetic))),
            "around the origin": origin,
            "camera, pixel order": camera_cloud,
            "camera, shuffled": camera_cloud.select(rng.permutation(len(camera_cloud))),
            "one point": synthetic.select(slice(0, 1))}


def test_voxel_copy_is_the_perception_voxel_grid_bit_for_bit(small_scene):
    camera = small_scene.capture(noise=False).camera_cloud
    for name, cloud in clouds_for_the_voxel_copy(np.random.default_rng(5), camera).items():
        copy = voxel_copy(cloud)
        core = voxel_downsample(cloud, 0.02)
        assert np.array_equal(copy.xyz, core.xyz) and np.array_equal(copy.rgb, core.rgb), name
        xyz, rgb = straightforward_voxels(cloud)
        assert np.array_equal(copy.xyz, xyz) and np.array_equal(copy.rgb, rgb), name
        assert copy.weight is None, name  # haze points are single raw points
    assert len(voxel_copy(Cloud.empty())) == 0
    with pytest.raises(ValueError, match="no weights"):
        voxel_copy(Cloud(camera.xyz, camera.rgb, np.ones(len(camera), np.float32)))


def test_frames_carry_the_reference_haze_and_are_seeded():
    first = Simulator("test1", width=256, height=144, seed=7)
    second = Simulator("test1", width=256, height=144, seed=7)
    a, b = first.capture(), second.capture()
    assert np.array_equal(a.cloud.xyz, b.cloud.xyz)
    camera = a.camera_cloud
    occupied = len(np.unique(np.floor(camera.xyz / 0.02).astype(np.int64), axis=0))
    assert len(a.cloud) - a.n_camera_points == occupied
    assert (a.object_ids[a.n_camera_points:] == HAZE).all()
    assert len(first.capture(noise=False).cloud) == a.n_camera_points
    first.close()
    second.close()


def test_ground_truth_centroids_from_segmentation():
    sim = Simulator("test3", width=512, height=288, noise=False)
    truth = {g.name: g for g in sim.ground_truth()}
    assert set(truth) == set(sim.object_names)
    for name, g in truth.items():
        assert g.n_points > 0, name
        # The visible points' centroid lies within the object's bounding box (plus a margin).
        assert np.linalg.norm(g.centroid[:2] - sim.object_centre(name)[:2]) < 0.08, name
        assert 0.61 < g.centroid[2] < 0.61 + sim.catalogue[name].top_z + 0.01, name
    assert truth["snacks"].n_points > truth["glue"].n_points * 5  # glue is small and hidden
    assert set(truth["snacks"].to_dict()) == {"name", "n_points", "centroid", "position"}
    sim.close()


# --------------------------------------------------------------------------- head pan

def rotate_about_vertical(points, angle, axis_xy):
    c, s = math.cos(angle), math.sin(angle)
    p = np.atleast_2d(np.asarray(points, float)).copy()
    dx, dy = p[:, 0] - axis_xy[0], p[:, 1] - axis_xy[1]
    p[:, 0], p[:, 1] = axis_xy[0] + c * dx - s * dy, axis_xy[1] + s * dx + c * dy
    return p


def test_head_pan_turns_the_camera_about_the_pan_axis(empty_room):
    sim = empty_room
    joint = sim.model.joint("head_pan_joint").id
    axis_xy = sim.data.xanchor[joint][:2].copy()
    home = sim.capture().pose
    table_point = np.array([0.6, 0.1, 0.61])  # on the front table top
    home_pixel, _ = project(table_point[None], sim.camera.intrinsics, home)
    try:
        for angle in (0.3, 1.57, -1.2):
            sim.set_head_pan(angle)
            pose = sim.capture().pose
            assert pose.position == pytest.approx(
                rotate_about_vertical(home.position, angle, axis_xy)[0], abs=1e-6)
            expected_axes = rotate_about_vertical(home.rotation.T, angle, (0.0, 0.0)).T
            assert pose.rotation == pytest.approx(expected_axes, abs=1e-6)
            # A world point turned with the head appears where the point did before.
            turned = rotate_about_vertical(table_point, angle, axis_xy)
            pixel, depth = project(turned, sim.camera.intrinsics, pose)
            assert pixel[0] == pytest.approx(home_pixel[0], abs=1e-3) and depth[0] > 0
    finally:
        sim.set_head_pan(0.0)
    assert sim.capture().pose.position == pytest.approx(MOUNT, abs=1e-3)


def test_panned_frame_sees_the_world_where_the_pose_says(empty_room):
    sim = empty_room
    axis_xy = sim.data.xanchor[sim.model.joint("head_pan_joint").id][:2].copy()
    point = np.array([0.6, 0.1, 0.61])
    angle = 0.2
    try:
        sim.set_head_pan(angle)  # turn left: the table point moves right in the image
        frame = sim.capture()
    finally:
        sim.set_head_pan(0.0)
    (u, v), = project(point[None], frame.intrinsics, frame.pose)[0]
    # Turning the head by +angle shows the point where the reference camera (the facts'
    # mount) sees the point turned by -angle about the pan axis.
    expected = reference_pixel(rotate_about_vertical(point, -angle, axis_xy)[0])
    assert (u, v) == pytest.approx(expected, abs=1.0)
    assert u - reference_pixel(point)[0] > 50
    # The rendered, back-projected cloud has the same world point at that pixel.
    u, v = int(round(u)), int(round(v))
    index = np.searchsorted(frame.pixels, v * frame.intrinsics.width + u)
    assert frame.pixels[index] == v * frame.intrinsics.width + u
    assert frame.cloud.xyz[index] == pytest.approx(point, abs=0.01)
    # The table top stays at its height in the world-frame cloud.
    xyz = frame.cloud.xyz
    over_table = (np.abs(xyz[:, 0] - 0.6) < 0.2) & (np.abs(xyz[:, 1]) < 0.35) & (xyz[:, 2] > 0.3)
    assert np.median(xyz[over_table, 2]) == pytest.approx(0.61, abs=0.002)


def test_head_pan_is_kept_by_reset_and_checked():
    from pr2_sim.sim_node import HEAD_PAN_LIMIT

    sim = Simulator(Scene("empty", "tabletop", ()), width=64, height=36, noise=False, head_pan=0.5)
    try:
        assert sim.head_pan_range == pytest.approx(HEAD_PAN_LIMIT)
        assert sim.head_pan == 0.5
        sim.reset()
        axis = sim.capture().pose.rotation[:, 2]
        assert math.atan2(axis[1], axis[0]) == pytest.approx(0.5, abs=1e-6)
        with pytest.raises(ValueError, match="outside the joint's range"):
            sim.set_head_pan(3.2)
        assert sim.head_pan == 0.5
    finally:
        sim.close()


# --------------------------------------------------------------------------- re-rendering only on motion

@pytest.fixture(scope="module")
def small_scene():
    sim = Simulator("test1", width=256, height=144, seed=11)
    yield sim
    sim.close()


def test_still_scene_keeps_its_geometry_and_draws_fresh_haze(small_scene):
    sim = small_scene
    first, second = sim.capture(), sim.capture()
    n = first.n_camera_points
    assert second.n_camera_points == n and len(second.cloud) == len(first.cloud)
    assert np.array_equal(first.cloud.xyz[:n], second.cloud.xyz[:n])
    assert np.array_equal(first.cloud.rgb, second.cloud.rgb)  # haze colours are the voxels'
    assert np.array_equal(first.object_ids, second.object_ids)
    # Fresh noise: every haze point moved, by the noise model's spread.
    difference = second.cloud.xyz[n:] - first.cloud.xyz[n:]
    assert (np.abs(difference).max(axis=1) > 0).all()
    assert difference.std(axis=0) == pytest.approx([NOISE_SIGMA * math.sqrt(2)] * 3, rel=0.15)
    # The reused geometry is what rendering the scene again gives.
    rendered = sim.camera.frame(sim.data, sim.geom_to_object, sim.object_names, None)
    assert np.array_equal(rendered.pixels, second.pixels)
    assert np.array_equal(rendered.cloud.xyz, second.cloud.xyz[:n])
    assert np.array_equal(rendered.cloud.rgb, second.cloud.rgb[:n])
    assert np.array_equal(rendered.object_ids, second.object_ids[:n])


def test_a_moved_object_is_seen_in_the_next_frame(small_scene):
    sim = small_scene
    name = "biscuits"
    index = sim.object_names.index(name)
    before = sim.capture(noise=False)
    truth_before = {t.name: t for t in sim.ground_truth(before)}[name]
    position = sim.object_position(name)
    quaternion = sim.data.xquat[sim.model.body(world.body_name(name)).id].copy()
    shift = np.array([0.0, 0.08, 0.0])
    try:
        sim.move_object(name, position + shift, quaternion)
        after = sim.capture(noise=False)
        seen = after.cloud.xyz[after.object_ids == index].mean(axis=0)
        was = before.cloud.xyz[before.object_ids == index].mean(axis=0)
        assert seen[1] - was[1] == pytest.approx(shift[1], abs=0.02)
        truth_after = {t.name: t for t in sim.ground_truth(after)}[name]
        assert truth_after.centroid == pytest.approx(seen, abs=1e-6)
        assert truth_after.position == pytest.approx(truth_before.position + shift, abs=1e-6)
    finally:
        sim.move_object(name, position, quaternion)
    back = sim.capture(noise=False)
    assert np.array_equal(back.cloud.xyz, before.cloud.xyz)


def test_a_render_built_after_the_next_is_drawn_is_the_frame_it_drew(small_scene):
    # tabletop_sim draws frame n + 1 while it builds frame n (pr2_sim.frame_stages).
    sim = small_scene
    name = "biscuits"
    index = sim.object_names.index(name)
    before, time_before = sim.draw()
    assert sim.draw()[0] is before  # nothing moved: the same render
    position = sim.object_position(name)
    quaternion = sim.data.xquat[sim.model.body(world.body_name(name)).id].copy()
    try:
        sim.move_object(name, position + np.array([0.0, 0.08, 0.0]), quaternion)
        after, _ = sim.draw()
        assert after is not before
        late = sim.frame(before, time_before, noise=False)  # built after the next draw
        assert late.view is before.view and late.time == time_before
        seen = late.cloud.xyz[late.object_ids == index].mean(axis=0)
        moved = sim.frame(after, 0.0, noise=False)
        assert moved.cloud.xyz[moved.object_ids == index].mean(axis=0)[1] == pytest.approx(
            seen[1] + 0.08, abs=0.02)
    finally:
        sim.move_object(name, position, quaternion)
    assert np.array_equal(sim.capture(noise=False).cloud.xyz, late.cloud.xyz)


def test_ground_truth_follows_a_grasp_before_anything_moves(small_scene):
    sim = small_scene
    frame = sim.capture()
    assert "soap2" in [t.name for t in sim.ground_truth(frame)]
    sim.attach("left", "soap2")
    try:
        assert "soap2" not in [t.name for t in sim.ground_truth(frame)]
    finally:
        sim.detach("left", "soap2")
    assert "soap2" in [t.name for t in sim.ground_truth(frame)]


def test_back_projection_is_the_pinhole_model(small_scene):
    sim = small_scene
    camera = sim.camera
    pose, _ = camera.update(sim.data)
    rgb, depth, geoms = camera.draw()
    view = camera.view(pose, rgb, depth, geoms, sim.geom_to_object)
    k = camera.intrinsics
    u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
    slope = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(u.shape)], axis=-1)
    optical = slope * depth[..., None].astype(float)
    distance = np.linalg.norm(optical, axis=-1).reshape(-1)
    kept = np.flatnonzero((distance >= camera.min_range) & (distance <= camera.max_range))
    assert abs(len(view.pixels) - len(kept)) <= 2  # float32 range test vs float64
    common = np.intersect1d(view.pixels, kept)
    assert len(common) >= len(kept) - 2
    rows = np.searchsorted(view.pixels, common)
    world = optical.reshape(-1, 3)[common] @ pose.rotation.T + pose.position
    assert np.abs(view.cloud.xyz[rows] - world).max() < 1e-5
    assert np.array_equal(view.cloud.rgb, rgb.reshape(-1, 3)[view.pixels])
    flat = geoms.reshape(-1)[view.pixels]
    expected = np.where(flat >= 0, sim.geom_to_object[np.maximum(flat, 0)], NOT_AN_OBJECT)
    assert np.array_equal(view.object_ids, expected)
    assert (view.object_ids >= 0).any() and (view.object_ids == NOT_AN_OBJECT).any()


def test_a_frame_s_camera_image_holds_its_points_half_a_pixel_in_from_its_edges(small_scene):
    # Where the classifier is told the image lies (CameraInfo and tf): every camera point
    # inside, and the outermost ones at the border pixels' centres, half a pixel in.
    frame = small_scene.capture(noise=False)
    image = frame.camera_image
    xyz = frame.camera_cloud.xyz
    depth = (xyz - image.origin) @ image.pose[:3, 2]
    in_pixels = image.border_distances(xyz) * image.fx / depth
    assert abs(in_pixels.min() - 0.5) < 1e-3
    assert np.allclose(image.pose[:3, :3], frame.pose.rotation)
    assert (image.width, image.height) == (256, 144)


def test_the_compiled_back_projection_is_numpys_bit_for_bit():
    rng = np.random.default_rng(16)
    k = Intrinsics.from_fovy(96, 54, 58.0)
    n = k.width * k.height
    # Depths on both sides of the range limits, background pixels (geom -1) among the geoms.
    depth = rng.uniform(0.2, 5.0, n).astype(np.float32)
    geoms = rng.integers(-1, 12, n).astype(np.int32)
    geom_objects = np.append(rng.integers(-1, 4, 12), NOT_AN_OBJECT).astype(np.int32)
    rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0].astype(np.float32)
    args = (depth, ray_length_factor(k).reshape(-1), *pixel_rays(k),
            rng.integers(0, 256, (n, 3)).astype(np.uint8), geoms, geom_objects, rotation,
            rng.normal(size=3).astype(np.float32), np.float32(0.5), np.float32(4.5))
    found = _back_project(*args)
    for got, want in zip(found, reference.back_project(*args)):
        assert got.dtype == want.dtype and np.array_equal(got, want)
    assert n / 2 < len(found[0]) < n


def test_segmentation_pass_on_a_single_sample_buffer_is_the_multisampled_one():
    """The segmentation pass renders on its own context without multisampling (half the
    cost); its ids and depth must be those the lit pass's multisampled buffer gives."""
    sim = Simulator("test3", width=320, height=180, noise=False)
    camera = sim.camera
    try:
        assert camera._context.offSamples > 0 and camera._segment_context.offSamples == 0
        # The lit context never reads depth; read it back the same way for the comparison.
        camera._context.readDepthMap = camera._segment_context.readDepthMap
        home = sim.arm_joints("right")
        for pan, swing in ((0.0, 0.0), (0.0, 0.3), (0.4, -0.3)):
            sim.set_head_pan(pan)
            sim.set_arm_target("right", home + swing)
            sim.step(0.2)
            camera.update(sim.data)
            with camera._gl.as_current():
                camera._segment(camera._context)
                ids, zbuffer = camera._ids.copy(), camera._zbuffer.copy()
                camera._segment(camera._segment_context)
            assert np.array_equal(camera._ids, ids) and np.array_equal(camera._zbuffer, zbuffer)
            assert len(np.unique(ids.reshape(-1, 3), axis=0)) > 10  # many geoms in view
    finally:
        sim.close()


def test_a_camera_without_an_opengl_context_says_how_to_get_one():
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["MUJOCO_GL"] = "glfw"  # needs a display: there is none
    code = ("import warnings; warnings.simplefilter('ignore')\n"
            "from pr2_sim.simulator import Simulator\nSimulator('test1', width=64, height=36)")
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode != 0
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("RuntimeError: cannot render the camera with a glfw OpenGL context")
    assert "set MUJOCO_GL=egl" in last
