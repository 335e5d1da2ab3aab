"""Scenes and furniture match the reference facts; the random generator is seeded and clean."""
import math

import numpy as np
import pytest

from pr2_sim import furniture
from pr2_sim.objects import load_catalogue
from pr2_sim.scenes import footprints_overlap, list_scenes, load_scene, random_scene

# From reference/tabletop-facts.md: object origin poses (x, y, z, yaw).
REFERENCE_SCENES = {
    "test1": {"biscuits": (0.54, -0.24, 0.61, -0.8), "soap": (0.56, 0.0, 0.61, -1.35),
              "soap2": (0.46, 0.22, 0.6125, 0)},
    "test2": {"biscuits": (0.57, -0.246, 0.61, -0.82), "book": (0.59, 0.28, 0.61, 0),
              "glue": (0.634, 0.132, 0.6095, 0), "soap": (0.56, 0.0, 0.61, 0),
              "soap2": (0.46, 0.225, 0.6125, 0)},
    "test3": {"biscuits": (0.59, -0.23, 0.61, 0), "book": (0.5, 0.08, 0.61, -1.76),
              "eraser": (0.6, 0.2655, 0.615, 0), "glue": (0.6199, 0.1301, 0.6095, 0),
              "snacks": (0.4176, -0.3612, 0.61, 0), "soap": (0.68, 0.0, 0.61, 0.1),
              "soap2": (0.46, -0.05, 0.6125, -1.57), "sticky_notes": (0.45, 0.22, 0.61, 0)},
}


def test_scene_files_are_listed():
    assert {"test1", "test2", "test3", "challenge"} <= set(list_scenes())


@pytest.mark.parametrize("name", sorted(REFERENCE_SCENES))
def test_scene_object_poses_match_the_facts(name):
    scene = load_scene(name)
    assert scene.number == int(name[-1])
    assert scene.layout == "tabletop"
    poses = {o.name: (o.x, o.y, o.z, o.yaw) for o in scene.objects}
    assert poses.keys() == REFERENCE_SCENES[name].keys()
    for obj, expected in REFERENCE_SCENES[name].items():
        assert poses[obj] == pytest.approx(expected, abs=1e-9), obj


def test_snacks_tilt_in_scene_3():
    snacks = load_scene("test3").object("snacks")
    assert (snacks.roll, snacks.pitch) == pytest.approx((0.016, -0.028))


def test_reference_objects_rest_on_the_table_top():
    # The facts put each model's lowest point on the 0.61 m top (snacks: 0.5 mm into it).
    catalogue = load_catalogue()
    for name in REFERENCE_SCENES:
        for placed in load_scene(name).objects:
            assert placed.z + catalogue[placed.name].bottom_z == pytest.approx(0.61, abs=1e-3)


def test_unknown_scene_lists_the_available_ones():
    with pytest.raises(ValueError, match="test1.*test2|available"):
        load_scene("no_such_scene")


def test_furniture_matches_the_facts():
    layout = furniture.TABLETOP
    front = layout.table("front_table")
    assert front.height == 0.61 and (front.x, front.y, front.yaw) == (0.6, 0.0, 0.0)
    assert front.tops[0] == pytest.approx((-0.27, 0.27, -0.457, 0.457))
    left, right = layout.table("left_table"), layout.table("right_table")
    assert (left.x, left.y, left.yaw) == (0.0, 0.7, 1.57)
    assert (right.x, right.y, right.yaw) == (0.0, -0.7, 1.57)
    boxes = {b.name: b for b in layout.dropboxes}
    assert boxes["left"].position == (0.0, 0.71, 0.605) and boxes["left"].arm == "left"
    assert boxes["right"].position == (0.0, -0.71, 0.605) and boxes["right"].group == "green"
    assert boxes["left"].size == (0.3, 0.6, 0.2)
    assert boxes["left"].contains((0.1, 0.75, 0.7)) and not boxes["left"].contains((0.1, -0.75, 0.7))


def test_challenge_scene_uses_the_twin_table():
    scene = load_scene("challenge")
    table = scene.furniture.table("twin_table")
    assert table.height == 0.825 and (table.x, round(table.yaw, 2)) == (0.6, 3.14)
    assert scene.number == 4
    sides = {"left": 0, "right": 0}
    for placed in scene.objects:
        assert table.covers(np.array([[placed.x, placed.y]]))[0], placed.name
        sides["left" if placed.y > 0.5 else "right" if placed.y < -0.5 else "centre"] += 1
    assert sides == {"left": 4, "right": 4}  # the course's: none in front of the robot


def test_random_scene_is_reproducible_and_has_no_overlaps():
    catalogue = load_catalogue()
    first, again, other = random_scene(7, 42), random_scene(7, 42), random_scene(7, 43)
    assert first == again
    assert first != other
    assert len(set(first.object_names)) == 7
    table = furniture.TABLETOP.table("front_table")
    footprints = []
    for placed in first.objects:
        model = catalogue[placed.name]
        footprint = model.footprint(placed.x, placed.y, placed.yaw)
        assert table.covers(footprint).all()
        assert placed.z + model.bottom_z == pytest.approx(0.61)
        footprints.append(footprint)
    for i in range(len(footprints)):
        for j in range(i + 1, len(footprints)):
            assert not footprints_overlap(footprints[i], footprints[j]), (i, j)


def test_random_scene_draws_from_a_catalogue_of_several_folders(tmp_path):
    from pr2_sim.data_dirs import package_objects_dir
    from pr2_sim.simulator import Simulator
    from catalogue_fixtures import make_mesh_catalogue

    make_mesh_catalogue(tmp_path)  # a 6 cm "dice" cube (OBJ mesh) in a folder of its own
    combined = load_catalogue([package_objects_dir(), tmp_path])
    scenes = [random_scene(3, seed, combined) for seed in range(20)]
    drawn = {name for scene in scenes for name in scene.object_names}
    assert "dice" in drawn and drawn - {"dice"}  # both folders' objects are drawn
    scene = next(s for s in scenes if "dice" in s.object_names)
    dice = scene.object("dice")
    assert dice.z + combined["dice"].bottom_z == pytest.approx(0.61)
    sim = Simulator(scene, catalogue=combined, width=256, height=144, noise=False, shadows=False)
    try:
        truth = {t.name: t for t in sim.ground_truth()}
        assert truth["dice"].n_points > 20
        assert truth["dice"].centroid[:2] == pytest.approx([dice.x, dice.y], abs=0.04)
    finally:
        sim.close()


def test_random_scene_rejects_impossible_requests():
    with pytest.raises(ValueError):
        random_scene(0, 1)
    with pytest.raises(ValueError):
        random_scene(99, 1)


def test_overlap_test():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert footprints_overlap(square, square + 0.5)
    assert not footprints_overlap(square, square + [1.5, 0])
    diamond = np.array([[0, -1], [1, 0], [0, 1], [-1, 0]], float) * math.sqrt(0.5) + [1.6, 1.6]
    assert not footprints_overlap(square, diamond)  # corner-to-corner, separated
