"""The second renderer (pr2_sim.raycast: Open3D ray casting of the textured meshes) and
recognition of what it draws (pr2_tools.render_check)."""
import dataclasses

import numpy as np
import pytest

from pr2_perception.classifier import load_model
from pr2_perception.pipeline import load_params
from pr2_sim.camera import HAZE, NOT_AN_OBJECT
from pr2_sim.objects import load_catalogue
from pr2_sim.raycast import RayCamera, RayLight, render
from pr2_sim.scenes import PlacedObject, Scene, load_scene
from pr2_tools import defaults, render_check, scene_check


def _textured_card(tmp_path, catalogue):
    """A copy of the soap whose visual is a 0.2 m square card standing upright, facing -x
    (towards the robot), its texture red on the left half and blue on the right."""
    import open3d as o3d

    (tmp_path / "card.obj").write_text(
        "v 0 0.1 0\nv 0 -0.1 0\nv 0 -0.1 0.2\nv 0 0.1 0.2\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
        "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    texture = np.zeros((8, 8, 3), np.uint8)
    texture[:, :4] = (200, 30, 30)
    texture[:, 4:] = (30, 30, 200)
    o3d.io.write_image(str(tmp_path / "card.png"), o3d.geometry.Image(texture))
    return dataclasses.replace(catalogue["soap"], name="card", visual_mesh=tmp_path / "card.obj",
                               texture=tmp_path / "card.png", visual_scale=1.0,
                               visual_offset=(0.0, 0.0, 0.0), visual_yaw=0.0)


def test_a_texture_lands_where_its_coordinates_put_it(tmp_path):
    catalogue = load_catalogue()
    card = _textured_card(tmp_path, catalogue)
    scene = Scene("card", "tabletop", (PlacedObject("card", 0.6, 0.0, 0.61),))
    frame = render(scene, {"card": card}, RayCamera(depth_noise=0.0, colour_noise=0.0),
                   RayLight(direction=(1.0, 0.0, -0.2), ambient=(0.3, 0.3, 0.3)), haze=False)
    on_card = frame.object_index == 0
    xyz, rgb = frame.cloud.xyz[on_card], frame.cloud.rgb[on_card].astype(int)
    assert on_card.sum() > 1000
    # The card's plane, its extent: ray-cast points on the mesh itself.
    assert np.abs(xyz[:, 0] - 0.6).max() < 1e-4
    assert xyz[:, 1].min() > -0.1 - 1e-4 and xyz[:, 1].max() < 0.1 + 1e-4
    # Texture u runs from the card's +y edge (its first vertex) to -y: red at +y, blue at -y,
    # lit by the light facing the card.
    left, right = rgb[xyz[:, 1] > 0.01], rgb[xyz[:, 1] < -0.01]
    assert (left[:, 0] > 2 * left[:, 2]).all() and (right[:, 2] > 2 * right[:, 0]).all()
    assert np.array_equal(frame.object_index[~on_card], np.full((~on_card).sum(), NOT_AN_OBJECT))


def test_the_ray_caster_draws_each_object_on_its_collision_box_with_the_courses_haze():
    catalogue = load_catalogue()
    scene = load_scene("test1")
    frame = render(scene, catalogue, RayCamera(depth_noise=0.0), RayLight(), seed=3)
    assert frame.names == scene.object_names
    assert frame.image.shape == (480, 640, 3)
    for index, placed in enumerate(scene.objects):
        model = catalogue[placed.name]
        points = frame.cloud.xyz[frame.object_index == index].astype(np.float64)
        assert len(points) > 500, placed.name
        # In the object's frame, inside its collision box grown by 1.5 cm (the scans are a
        # little larger than the course's boxes).
        from scipy.spatial.transform import Rotation

        pose = Rotation.from_quat(placed.quaternion, scalar_first=True).as_matrix()
        local = (points - placed.position) @ pose
        corners = model.box_corners()
        assert (local >= corners.min(axis=0) - 0.015).all() and (local <= corners.max(axis=0) + 0.015).all()
    haze = frame.object_index == HAZE
    camera_points = (~haze).sum()
    # The course's haze: a 2 cm voxel copy of the camera points, as many as it has voxels.
    assert 0.02 * camera_points < haze.sum() < 0.3 * camera_points
    again = render(scene, catalogue, RayCamera(depth_noise=0.0), RayLight(), seed=3)
    assert np.array_equal(again.cloud.xyz, frame.cloud.xyz) and np.array_equal(again.cloud.rgb, frame.cloud.rgb)


@pytest.fixture(scope="module")
def shipped():
    params = load_params(defaults.params_file())
    return params, load_model(defaults.model_path(params), params.classifier.feature_config)


@pytest.mark.parametrize("light, gamma", [("white", 1.0), ("warm", 1.5), ("dim", 1.25)])
def test_scene_1_drawn_by_the_ray_caster_is_recognised(shipped, light, gamma):
    params, model = shipped
    direction, colour, ambient = render_check.LIGHTS[light]
    camera = RayCamera(**render_check.CAMERAS["kinect"], gamma=gamma)
    result, _ = render_check.check_frame(load_scene("test1"), load_catalogue(), camera,
                                         RayLight(direction, colour, ambient), model, params, seed=0)
    assert sorted((truth, label) for truth, label, _, _ in result.detections) == [
        ("biscuits", "biscuits"), ("soap", "soap"), ("soap2", "soap2")]


def test_the_challenge_s_right_wing_drawn_by_the_ray_caster_is_recognised():
    # The robot turned to the right wing (its pick list's turn): the snacks box leaning
    # against the upper slab is seen from the robot's side, as no capture saw it.
    from pr2_perception.paths import config_dir

    params = load_params(config_dir() / defaults.SCENE_CONFIG["challenge"]["perception"])
    model = load_model(defaults.model_path(params), params.classifier.feature_config)
    direction, colour, ambient = render_check.LIGHTS["white"]
    camera = RayCamera(**render_check.CAMERAS["course"], yaw=-1.57)
    result, _ = render_check.check_frame(load_scene("challenge"), load_catalogue(), camera,
                                         RayLight(direction, colour, ambient), model, params, seed=0)
    assert result.scene == "challenge (yaw -1.57)"
    assert sorted((truth, label) for truth, label, _, _ in result.detections) == [
        ("snacks", "snacks"), ("soap", "soap"), ("soap2", "soap2"), ("sticky_notes", "sticky_notes")]


def test_seen_from_straight_above_scene_1_s_objects_are_unknown_never_another_object(shipped):
    # The overhead mount, 1 m over the table looking down, with its position as the
    # classifier's viewpoint. The normals' histograms describe an object as the captures
    # saw it, from the PR2's head: from above, the SVC takes each of the three for another
    # object and the open set's size test refuses its guess.
    params, model = shipped
    position, pitch = render_check.MOUNTS["overhead"]
    camera = RayCamera(**render_check.CAMERAS["kinect"], position=position, pitch=pitch)
    assert camera.origin.tolist() == [0.6, 0.0, 1.6]
    turned = RayCamera(position=(0.6, 0.0, 1.6), yaw=np.pi / 2)
    assert np.allclose(turned.origin, (0.0, 0.6, 1.6))
    result, _ = render_check.check_frame(load_scene("test1"), load_catalogue(), camera,
                                         RayLight(), model,
                                         params.with_viewpoint(camera.origin), seed=0)
    assert [(truth, label) for truth, label, _, _ in result.detections] == [
        ("biscuits", "unknown"), ("soap", "unknown"), ("soap2", "unknown")]
    assert [note.split(",")[0] for note in result.notes] == [
        "guess eraser", "guess glue", "guess soda_can"]


def test_the_ray_caster_s_camera_image_is_the_one_its_rays_go_through():
    from pr2_sim.analytic import camera_rays, yaw_rotation

    camera = RayCamera(width=64, height=48, position=(0.1, 0.2, 1.2), pitch=0.6, yaw=0.4)
    image = camera.image
    rays = camera_rays(64, 48, camera.origin, camera.pitch, camera.hfov) @ yaw_rotation(0.4).T
    points = camera.origin + 2.0 * rays
    depth = (points - image.origin) @ image.pose[:3, 2]
    in_pixels = image.border_distances(points) * image.fx / depth
    # Every ray's point half a pixel or more in, the border pixels' exactly half a pixel.
    assert abs(in_pixels.min() - 0.5) < 1e-9
    grid = in_pixels.reshape(48, 64)
    assert np.allclose(grid[[0, -1]], 0.5) and np.allclose(grid[:, [0, -1]], 0.5)


def test_an_object_the_image_s_edge_cuts_is_recognised_once_the_image_is_known(shipped):
    # The low mount's Kinect-type camera sees scene 3's snacks box only in part: the view's
    # side runs through it. Too small for a whole box, the SVC's right guess fails the size
    # test; with the camera's image (as the classifier node gets it from a CameraInfo and
    # tf) the box is a partial view, and its size only a lower bound.
    from pr2_perception.occlusion import cut_by_image_edge
    from pr2_perception.pipeline import classify_clusters, cluster_objects, filter_scene

    params, model = shipped
    position, pitch = render_check.MOUNTS["low"]
    camera = RayCamera(**render_check.CAMERAS["kinect"], position=position, pitch=pitch)
    params = params.with_viewpoint(camera.origin)
    frame = render(load_scene("test3"), load_catalogue(), camera, RayLight(), seed=0)
    in_view = scene_check.objects_in_view(frame.object_index, frame.names,
                                          params.cluster.cluster_min_size)
    truth = ["biscuits", "book", "soap", "eraser", "snacks", "sticky_notes", "soap2", "glue"]
    objects, _, _ = filter_scene(frame.cloud, params, to_working=np.eye(4))
    clusters, _ = cluster_objects(objects, params)
    assert scene_check.owners(clusters, frame.cloud.xyz, frame.object_index, frame.names) == truth
    cut = cut_by_image_edge([c.xyz for c in clusters], camera.image)
    assert [name for name, flag in zip(truth, cut) if flag] == ["snacks"]
    unknown_image = scene_check.recognise_view("test3", frame.cloud, frame.cloud.xyz,
                                               frame.object_index, frame.names, in_view, model,
                                               params)
    assert [label for _, label, _, _ in unknown_image.detections] == \
        [name if name != "snacks" else "unknown" for name in truth]
    assert unknown_image.notes[4].startswith("guess snacks")
    # Told the image afterwards, the note says why the box was a partial view.
    recognition = classify_clusters(clusters, model, params)
    notes = scene_check.unknown_notes(clusters, recognition, model, params, camera.image)
    assert notes[4].startswith("guess snacks") and notes[4].endswith(", cut by the image's edge")
    known_image = scene_check.recognise_view("test3", frame.cloud, frame.cloud.xyz,
                                             frame.object_index, frame.names, in_view, model,
                                             params, camera.image)
    assert [label for _, label, _, _ in known_image.detections] == truth


def test_render_check_refuses_unknown_cameras_lights_and_gammas_in_one_line(capsys):
    assert render_check.main(["--cameras", "kinect,pinhole"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "render_check: no camera, light or mount 'pinhole': choose from cameras kinect, course, "
        "hd, lights white, warm, cold, bright, dim, low side and mounts pr2, low, high, overhead"]
    assert render_check.main(["--mounts", "pr2,ceiling"]) == 2
    assert "no camera, light or mount 'ceiling'" in capsys.readouterr().err
    assert render_check.main(["--gammas", "1,bright"]) == 2
    assert "--gammas '1,bright': give numbers" in capsys.readouterr().err
    assert render_check.main(["--gammas", "0"]) == 2
    assert capsys.readouterr().err.strip() == "render_check: every gamma must be > 0"
