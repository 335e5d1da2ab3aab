"""The course's challenge world (reference/tabletop-facts.md, "The challenge scene"): the twin
table's surfaces, the objects' poses, the floor clutter, and objects resting where placed."""
import math

import numpy as np
import pytest

from pr2_sim import furniture
from pr2_sim.objects import load_catalogue
from pr2_sim.scenes import footprints_overlap, load_scene

# The facts' surfaces: (top z, world x range, world y range).
FACT_SURFACES = [
    (0.825, (0.60, 1.10), (-0.50, 0.50)),
    (0.556, (0.35, 0.85), (-0.50, 0.50)),
    (0.55, (-0.65, 0.35), (0.50, 1.00)),
    (0.825, (-0.65, 0.35), (0.75, 1.25)),
    (0.55, (-0.65, 0.35), (-1.00, -0.50)),
    (0.825, (-0.65, 0.35), (-1.25, -0.75)),
]
# The facts' objects: x, y, z, roll, pitch, yaw.
FACT_OBJECTS = {
    "biscuits": (-0.3545, 0.7790, 0.550, 0, 0, 0), "book": (-0.0317, 0.7093, 0.550, 0, 0, -0.0001),
    "eraser": (-0.2115, 0.5583, 0.555, 0, 0, 0), "glue": (-0.2863, 0.8758, 0.8245, 0, 0, 0),
    "snacks": (-0.0958, -0.6658, 0.5485, 0.0702, -0.1193, -0.0179),
    "soap": (0.1084, -0.9482, 0.825, 0, 0, 0), "soap2": (-0.2932, -0.6278, 0.5525, 0, 0, -0.0008),
    "sticky_notes": (-0.2216, -0.9734, 0.825, 0, 0, 0),
}
# Moved towards the robot along y only, out of the riser their boxes would stand in (the
# scene file says why).
MOVED = {"biscuits": 0.6405, "book": 0.6899}
# yaw 3.14 (not pi) turns the tops by 1.6 mrad: up to 2 mm at the wings' far ends.
TURN = 0.0025


def world_rectangle(table, top):
    x0, x1, y0, y1 = top
    corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
    c, s = math.cos(table.yaw), math.sin(table.yaw)
    world = corners @ np.array([[c, s], [-s, c]]) + (table.x, table.y)
    return world.min(axis=0), world.max(axis=0)


def test_twin_table_has_the_six_surfaces_of_the_facts():
    table = furniture.TWIN_TABLE.table("twin_table")
    assert (table.x, table.y, table.yaw) == (0.6, 0.0, 3.14) and table.solid
    found = sorted(((h, *world_rectangle(table, top)) for top, h in zip(table.tops, table.heights)),
                   key=lambda s: (s[0], *np.round(s[1], 2)))
    expected = sorted(((h, np.array([x[0], y[0]]), np.array([x[1], y[1]])) for h, x, y in FACT_SURFACES),
                      key=lambda s: (s[0], *np.round(s[1], 2)))
    assert len(found) == 6
    for (h, low, high), (fh, flow, fhigh) in zip(found, expected):
        assert h == fh
        np.testing.assert_allclose(low, flow, atol=TURN)
        np.testing.assert_allclose(high, fhigh, atol=TURN)
    assert {round(h, 3) for h in table.heights} == {0.55, 0.556, 0.825}  # three heights


def test_the_surface_under_a_point_is_the_highest_top():
    table = furniture.TWIN_TABLE.table("twin_table")
    points = np.array([[0.0, 0.6], [0.0, 0.9], [0.0, -0.6], [0.0, -1.1], [0.45, 0.0], [0.8, 0.0],
                       [0.0, 0.0], [0.0, 1.3], [2.0, 0.0]])
    np.testing.assert_allclose(table.height_at(points),
                               [0.55, 0.825, 0.55, 0.825, 0.556, 0.825, np.nan, np.nan, np.nan])
    # The robot's base (0.66 m square at the origin) stands in the table's opening; facing a
    # wing it covers the same square.
    base = np.stack(np.meshgrid(np.linspace(-0.33, 0.33, 9), np.linspace(-0.33, 0.33, 9)), -1).reshape(-1, 2)
    assert not table.covers(base).any()


def test_challenge_objects_stand_at_the_course_poses():
    scene = load_scene("challenge")
    assert scene.layout == "twin_table" and sorted(scene.object_names) == sorted(FACT_OBJECTS)
    for placed in scene.objects:
        x, y, z, roll, pitch, yaw = FACT_OBJECTS[placed.name]
        assert (placed.x, placed.y, placed.z) == (x, MOVED.get(placed.name, y), z), placed.name
        assert (placed.roll, placed.pitch, placed.yaw) == (roll, pitch, yaw), placed.name
    assert all(abs(FACT_OBJECTS[n][1] - y) < 0.14 for n, y in MOVED.items())


def test_challenge_objects_stand_on_one_surface_each_and_apart():
    scene = load_scene("challenge")
    table = scene.furniture.table("twin_table")
    catalogue = load_catalogue()
    footprints = []
    for placed in scene.objects:
        model = catalogue[placed.name]
        footprint = model.footprint(placed.x, placed.y, placed.yaw)
        heights = table.height_at(footprint)
        assert np.ptp(heights) == 0, placed.name  # not across a riser
        # On the surface it stands on (the tilted snacks box within its tilt).
        assert placed.z + model.bottom_z == pytest.approx(heights[0], abs=0.003), placed.name
        footprints.append(footprint)
    for i in range(len(footprints)):
        for j in range(i + 1, len(footprints)):
            assert not footprints_overlap(footprints[i], footprints[j])


def test_three_robot_bases_stand_on_the_floor_far_away():
    clutter = furniture.TWIN_TABLE.clutter
    np.testing.assert_allclose([(c.x, c.y) for c in clutter], [(1.52, 3.26), (-1.42, 2.22), (3.03, -3.44)])
    assert all(c.height < 0.1 and c.radius == pytest.approx(0.165) for c in clutter)
    assert furniture.TABLETOP.clutter == ()


def test_challenge_objects_rest_where_they_are_placed():
    pytest.importorskip("mujoco")
    from pr2_sim.simulator import Simulator

    sim = Simulator("challenge", width=64, height=36, noise=False, shadows=False)
    try:
        assert {"create_0", "create_1", "create_2"} <= {sim.model.geom(i).name for i in range(sim.model.ngeom)}
        start = {name: sim.object_position(name) for name in sim.object_names}
        sim.step(1.0)
        for name in sim.object_names:
            assert np.linalg.norm(sim.object_position(name) - start[name]) < 0.005, name
            assert sim.is_on_table(name), name
    finally:
        sim.close()


def test_perception_finds_all_eight_objects_turned_to_each_wing():
    """Both wings, both heights, nothing from the floor: the robot turned to +-1.57, one noisy
    full-resolution frame each, the runtime path with config/perception_challenge.yaml."""
    pytest.importorskip("mujoco")
    from pr2_perception.classifier import load_model
    from pr2_perception.frames import IDENTITY
    from pr2_perception.pipeline import cluster_objects, filter_scene, load_params, recognise
    from pr2_perception.paths import resolve_data_path
    from pr2_sim.simulator import Simulator
    from pr2_tools import defaults
    from pr2_tools.scene_check import cluster_truth

    params = load_params(resolve_data_path("config/perception_challenge.yaml"))
    model = load_model(defaults.model_path(params), params.classifier.feature_config)
    sim = Simulator("challenge", noise=True, seed=0)
    try:
        for yaw, wing in ((1.57, {"biscuits", "book", "eraser", "glue"}),
                          (-1.57, {"snacks", "soap", "soap2", "sticky_notes"})):
            sim.command_world_joint(yaw)
            while not sim.advance_world_joint(1.0):
                pass
            frame = sim.capture()
            objects, _, _ = filter_scene(frame.cloud, params, to_working=IDENTITY)
            clusters, _ = cluster_objects(objects, params)
            labels, _, _ = recognise(clusters, model, params)
            truths = cluster_truth(clusters, frame)
            assert sorted(truths) == sorted(wing)  # one cluster per object, none of the floor
            assert list(labels) == truths
            centroids = {g.name: g.centroid for g in sim.ground_truth(frame)}
            for truth, cluster in zip(truths, clusters):
                assert np.linalg.norm(cluster.xyz.mean(axis=0) - centroids[truth]) < 0.02, truth
    finally:
        sim.close()


def entries_names(entries):
    return [entry["object_name"] for entry in entries]


@pytest.mark.dds
@pytest.mark.slow
def test_scene_4_end_to_end(tmp_path):
    """`demo --scenes 4`: the robot turns to each wing and back, recognises all eight objects,
    writes output_4.yaml in the course's format, and picks what its arms reach."""
    import subprocess
    import sys

    import yaml

    demo = subprocess.run(
        [sys.executable, "-m", "pr2_tools.demo", "--scenes", "4", "--output-dir", str(tmp_path),
         "--timeout", "150"],
        capture_output=True, text=True, timeout=300,
    )
    assert demo.returncode == 0, demo.stdout[-3000:] + demo.stderr[-3000:]
    entries = yaml.safe_load((tmp_path / "output_4.yaml").read_text())["object_list"]
    assert [e["object_name"] for e in entries] == [
        "biscuits", "book", "eraser", "glue", "snacks", "soap", "soap2", "sticky_notes"]  # pick-list order
    for entry in entries:
        assert list(entry) == ["test_scene_num", "arm_name", "object_name", "pick_pose", "place_pose"]
        assert entry["test_scene_num"] == 4
        left = entry["pick_pose"]["position"]["y"] > 0
        assert entry["arm_name"] == ("left" if left else "right")
        assert entry["place_pose"]["position"] == {"x": 0.475, "y": 0.25 if left else -0.25, "z": 0.556}
    card = (tmp_path / "scorecard.md").read_text()
    row = next(line for line in card.splitlines() if line.startswith("| 4 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "8/8" and cells[2].startswith("PASS"), card
    mean_error, max_error = (float(v) for v in cells[3].split("/"))
    assert max_error < 2.0, card
    numbers = yaml.safe_load((tmp_path / "scorecard_4.yaml").read_text())
    assert (numbers["recognised"], numbers["passed"]) == (8, True), numbers
    # Every pick either lands or is refused with its reason, and the scorecard counts exactly the
    # landed ones. Glue and soap stand free in the arms' top-down reach and always land; four
    # objects (behind the shoulders or at the upper steps' far side) are out of reach, and the
    # two against a riser may be refused by the collision map on the way down or missed by a
    # grasp planned from what the camera saw of them (the tilted snacks box).
    log = (tmp_path / "logs" / "scene_4.log").read_text()
    landed = {name for name in entries_names(entries) if f"pick-place of {name}: success" in log}
    assert {"glue", "soap"} <= landed, log[-3000:]
    for name in set(entries_names(entries)) - landed:
        reason = next(line for line in log.splitlines() if f"pick-place of {name} refused or failed:" in line)
        assert any(kind in reason for kind in ("unreachable", "refused:", "grasp failed:")), reason
    assert cells[4] == f"{len(landed)}/8", card
    turns = [line.split("looked at yaw ")[1].split(":")[0] for line in log.splitlines() if "looked at yaw" in line]
    assert turns == ["1.57", "-1.57", "0"]
