"""The object catalogue: the course's scanned meshes and textures with the reference collision
boxes, user-added mesh objects and catalogues spanning several folders."""
import os

import numpy as np
import pytest
from PIL import Image

from pr2_sim.objects import load_catalogue, load_object, obj_has_texcoords, read_mesh_vertices

from catalogue_fixtures import make_mesh_catalogue

REFERENCE = {  # name: (mass, collision box size, box offset, box yaw) from the facts
    "biscuits": (0.10, (0.19, 0.06, 0.15), (0.015, 0.01, 0.075), 2.2),
    "book": (0.08, (0.13, 0.02, 0.206), (0, 0, 0.103), 2.3),
    "eraser": (0.10, (0.135, 0.06, 0.05), (0.02, 0.02, 0.02), -0.95),
    "glue": (0.08, (0.054, 0.032, 0.133), (0, 0, 0.067), -0.95),
    "snacks": (0.08, (0.165, 0.06, 0.235), (0.04, 0.02, 0.117), 2.1),
    "soap": (0.08, (0.14, 0.065, 0.10), (0.02, 0.002, 0.05), -1.05),
    "soap2": (0.08, (0.065, 0.04, 0.105), (-0.002, 0.005, 0.05), -1.0),
    "sticky_notes": (0.08, (0.043, 0.055, 0.12), (0, 0, 0.06), 0.68),
}
DOMINANT = {  # name: (rgb, share) of the texture's dominant colour, from the facts
    "biscuits": ((32, 96, 224), 0.64), "book": ((160, 224, 32), 0.45),
    "eraser": ((32, 32, 96), 0.41), "glue": ((224, 224, 224), 0.79),
    "snacks": ((160, 32, 32), 0.67), "soap": ((224, 224, 224), 0.57),
    "soap2": ((96, 32, 32), 0.38), "sticky_notes": ((224, 224, 32), 0.66),
    "soda_can": ((32, 160, 224), 0.99),
}
ATLAS_BACKGROUND = (32, 32, 32)  # the scans' unused (black) atlas texels, not in the shares


@pytest.fixture(scope="module")
def catalogue():
    return load_catalogue()


def test_catalogue_holds_the_task_objects(catalogue):
    assert set(catalogue) == set(REFERENCE) | {"soda_can"}
    for name, (mass, size, offset, yaw) in REFERENCE.items():
        model = catalogue[name]
        assert model.shape == "box"
        assert model.mass == pytest.approx(mass)
        assert model.size == pytest.approx(size)
        assert model.offset == pytest.approx(offset) and model.yaw == pytest.approx(yaw)
    can = catalogue["soda_can"]
    assert can.shape == "cylinder" and can.radius == pytest.approx(0.033)
    assert can.height == pytest.approx(0.124)
    assert can.mass == pytest.approx(0.39)


def test_every_object_is_a_textured_course_scan_with_its_licence(catalogue):
    from pr2_sim.data_dirs import package_objects_dir

    licence = (package_objects_dir() / "LICENSE").read_text()
    assert "MIT License" in licence and "Copyright (c) 2017 Udacity" in licence
    for name, model in catalogue.items():
        assert model.visual_mesh == model.folder / f"{name}.obj", name
        assert obj_has_texcoords(model.visual_mesh), name
        assert len(read_mesh_vertices(model.visual_mesh)) > 1000, name  # a scan, not a box
        assert model.texture == model.folder / "texture.png", name


def test_texture_dominant_colours_match_the_facts(catalogue):
    # The facts' shares: texels rounded to the centre of 64-level bins, atlas background left out.
    for name, (rgb, share) in DOMINANT.items():
        texels = np.asarray(Image.open(catalogue[name].texture).convert("RGB")).reshape(-1, 3)
        rounded = (texels // 64) * 64 + 32
        rounded = rounded[(rounded != ATLAS_BACKGROUND).any(axis=1)]
        colours, counts = np.unique(rounded, axis=0, return_counts=True)
        assert tuple(colours[counts.argmax()]) == rgb, name
        assert counts.max() / len(rounded) == pytest.approx(share, abs=0.02), name


def test_collision_shape_encloses_the_visual_mesh(catalogue):
    # Within 8 mm everywhere (scan noise): the box is what grasps and placement aim at.
    for name, model in catalogue.items():
        vertices = read_mesh_vertices(model.visual_mesh) * model.visual_scale
        c, s = np.cos(model.yaw), np.sin(model.yaw)
        local = (vertices - model.box_centre) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        if model.shape == "box":
            outside = (np.abs(local) - np.asarray(model.size) / 2).max(axis=1)
        else:
            outside = np.maximum(np.hypot(local[:, 0], local[:, 1]) - model.radius,
                                 np.abs(local[:, 2]) - model.height / 2)
        assert outside.max() < 0.008, name
        # ... and fills it: the mesh spans the box's height to within 1.5 cm.
        assert np.ptp(vertices[:, 2]) > model.size[2] - 0.015, name


def test_visual_mesh_is_drawn_and_the_collision_shape_carries_the_mass(catalogue, tmp_path):
    import mujoco

    from pr2_sim import world

    (tmp_path / "pebble").mkdir()
    (tmp_path / "pebble" / "object.yaml").write_text(
        "mass: 0.02\nrgba: [1, 0, 0, 1]\ncollision: {type: cylinder, radius: 0.02, height: 0.02}\n")
    models = {**catalogue, **load_catalogue(tmp_path)}
    model = mujoco.MjModel.from_xml_string(world.capture_station_xml(models, 64, 36))
    visible_groups = np.nonzero(mujoco.MjvOption().geomgroup)[0]
    for name, obj in models.items():
        body = model.body(world.body_name(name))
        assert body.mass[0] == pytest.approx(obj.mass), name
        collision = model.geom(world.body_name(name))
        assert collision.contype[0] == 1, name
        if name == "pebble":  # no visual mesh: the collision shape is what is drawn
            assert model.body_geomnum[body.id] == 1 and collision.group[0] in visible_groups
            continue
        visual = model.geom(world.body_name(name) + "_visual")
        assert collision.group[0] not in visible_groups, name
        assert visual.group[0] in visible_groups and visual.contype[0] == visual.conaffinity[0] == 0
        assert model.mat_texid[visual.matid[0]][mujoco.mjtTextureRole.mjTEXROLE_RGB] >= 0, name


def test_hard_pairs_share_colours(catalogue):
    def names(obj):
        return {c.name for c in catalogue[obj].colours}
    assert {"white", "red"} <= names("soap") & names("soap2")
    assert "white" in names("glue") & names("soap2")


def test_mesh_object_folder_loads(tmp_path):
    catalogue = make_mesh_catalogue(tmp_path)
    dice = catalogue["dice"]
    assert dice.shape == "mesh" and dice.mesh_file.name == "dice.obj"
    assert dice.visual_mesh == dice.mesh_file and dice.visual_scale == 1.5
    assert dice.size == pytest.approx((0.06, 0.06, 0.06))
    assert dice.bottom_z == pytest.approx(0.0) and dice.top_z == pytest.approx(0.06)


def test_invalid_object_folder_names_the_problem(tmp_path):
    folder = tmp_path / "broken"
    folder.mkdir()
    (folder / "object.yaml").write_text("mass: 0.1\ncollision: {type: pyramid}\n")
    with pytest.raises(ValueError, match="broken.*collision.type"):
        load_object(folder)


# --------------------------------------------------------------------------- several folders

def test_catalogue_spans_folders_in_order(tmp_path):
    from pr2_sim.data_dirs import package_objects_dir

    make_mesh_catalogue(tmp_path)
    catalogue = load_catalogue([package_objects_dir(), tmp_path])
    assert list(catalogue)[-1] == "dice"  # the package's objects first
    assert set(catalogue) == set(REFERENCE) | {"soda_can", "dice"}
    assert catalogue["dice"].folder == (tmp_path / "dice").resolve()
    # The same as one search-path string; a folder named twice is read once.
    joined = os.pathsep.join([str(package_objects_dir()), str(tmp_path), str(tmp_path)])
    assert list(load_catalogue(joined)) == list(catalogue)


def test_same_name_in_two_folders_is_an_error_naming_both(tmp_path):
    from pr2_sim.data_dirs import package_objects_dir

    mine = tmp_path / "mine"
    (mine / "my_soap").mkdir(parents=True)
    (mine / "my_soap" / "object.yaml").write_text(
        "name: soap\nmass: 0.1\ncollision: {type: box, size: [0.1, 0.05, 0.05]}\n")
    with pytest.raises(ValueError) as error:
        load_catalogue([package_objects_dir(), mine])
    message = str(error.value)
    assert "'soap'" in message and str(package_objects_dir()) in message and str(mine) in message


def test_missing_catalogue_folder_is_named(tmp_path):
    with pytest.raises(ValueError, match="not found: .*nowhere"):
        load_catalogue([tmp_path, tmp_path / "nowhere"])


def test_environment_variable_adds_folders_after_the_package(tmp_path, monkeypatch):
    first, second = tmp_path / "a", tmp_path / "b"
    first.mkdir()
    second.mkdir()
    make_mesh_catalogue(first)
    (second / "pebble").mkdir()
    (second / "pebble" / "object.yaml").write_text(
        "mass: 0.02\ncollision: {type: cylinder, radius: 0.02, height: 0.02}\n")
    monkeypatch.setenv("PR2_SIM_OBJECTS_DIR", os.pathsep.join([str(first), "", str(second)]))
    catalogue = load_catalogue()
    assert list(catalogue)[-2:] == ["dice", "pebble"]
    assert "soap" in catalogue


def test_capture_features_models_dir_adds_to_the_catalogue_like_the_sim(tmp_path):
    from pr2_tools.ground_truth import select_catalogue
    from pr2_sim.sim_node import build_simulator

    make_mesh_catalogue(tmp_path)
    trained = select_catalogue([str(tmp_path)], None)
    assert set(trained) == set(REFERENCE) | {"soda_can", "dice"}
    sim = build_simulator("random", seed=1, n_objects=len(trained), width=64, height=36,
                          shadows=False, objects_dirs=[str(tmp_path)])
    try:
        assert set(sim.catalogue) == set(trained)
        assert sorted(sim.object_names) == sorted(trained)
    finally:
        sim.close()


# --------------------------------------------------------------------------- shapes and the gripper

@pytest.mark.parametrize("name, collision, code, reason", [
    # A puck lower than the fingers' reach above the table: they close over it.
    ("puck", "{type: cylinder, radius: 0.039, height: 0.012}", "GRASP_FAILED",
     "grasp failed: .* without holding puck"),
    ("crate", "{type: box, size: [0.12, 0.12, 0.08], offset: [0, 0, 0.04]}", "TOO_WIDE", "wider than the gripper"),
])
def test_a_shape_that_defeats_the_gripper_is_reported_not_faked(tmp_path, name, collision, code, reason):
    import re

    from pr2_pick_place.results import PickReason
    from pr2_sim.scenes import scene_from_dict
    from pr2_sim.simulator import Simulator

    (tmp_path / name).mkdir()
    (tmp_path / name / "object.yaml").write_text(f"mass: 0.05\ncollision: {collision}\n")
    scene = scene_from_dict({"objects": [{"name": name, "pose": [0.55, -0.2, 0.61, 0.3]}]})
    sim = Simulator(scene, catalogue=load_catalogue(tmp_path), width=64, height=36, noise=False,
                    shadows=False)
    try:
        start = sim.object_centre(name)
        result = sim.pick_place(name, "right", start, (0.0, -0.71, 0.605))
        assert result.reason is PickReason[code] and re.search(reason, result.message), result
        assert sim.object_centre(name)[:2] == pytest.approx(start[:2], abs=0.03)  # still on the table
    finally:
        sim.close()
