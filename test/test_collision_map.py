"""The collision map: accumulated from perception, the pick target taken out, planned around."""
import numpy as np
import pytest
import yaml

from pr2_pick_place.collision_map import OBJECTS, SURFACES, CollisionMap
from pr2_pick_place.grasp_space import clear_grasp
from pr2_pick_place.results import PickReason
from pr2_perception.pipeline import cluster_objects, filter_scene
from pr2_sim.simulator import Simulator

LEFT_BIN = (0.0, 0.71, 0.605)


def box_points(low, high, step=0.005):
    axes = [np.arange(lo, hi + 1e-9, step) for lo, hi in zip(low, high)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def near(points, centre, radius):
    return int((np.linalg.norm(np.asarray(points) - centre, axis=1) <= radius).sum())


# ---------------------------------------------------------------- the ROS-free core
def test_voxels_are_a_set_accumulated_over_frames():
    cmap = CollisionMap(0.01)
    table = box_points((0.3, -0.3, 0.61), (0.9, 0.3, 0.612))
    assert cmap.add(SURFACES, table) > 0
    assert cmap.add(SURFACES, table + 0.001) == 0  # the same surface seen again adds nothing
    assert cmap.add(SURFACES, box_points((0.9, -0.3, 0.61), (1.0, 0.3, 0.612))) > 0  # a new part does
    assert len(cmap.points(SURFACES)) == len(cmap)
    centres = cmap.points()
    cells = centres / 0.01 - 0.5
    assert np.abs(cells - np.round(cells)).max() < 1e-3  # voxel centres


def test_a_voxel_counts_once_seen_in_min_hits_frames():
    cmap = CollisionMap(0.01, min_hits=3)
    surface = box_points((0.3, -0.3, 0.61), (0.9, 0.3, 0.612))
    haze = np.random.default_rng(1).uniform((0.3, -0.3, 0.62), (0.9, 0.3, 1.0), (200, 3))
    added = [cmap.add(SURFACES, np.concatenate([surface, haze + 0.05 * i])) for i in range(3)]
    assert added[:2] == [0, 0] and added[2] > 0 and len(cmap) == added[2]
    assert (cmap.points()[:, 2] < 0.62).all()  # the surface, not the haze of single frames


def test_removing_a_cluster_keeps_the_table_and_the_neighbour():
    cmap = CollisionMap(0.01)
    cmap.add(SURFACES, box_points((0.3, -0.3, 0.61), (0.9, 0.3, 0.612)))
    target = box_points((0.48, -0.03, 0.62), (0.54, 0.03, 0.72))
    neighbour = box_points((0.48, 0.07, 0.62), (0.54, 0.13, 0.80))  # 4 cm away
    cmap.add(OBJECTS, np.concatenate([target, neighbour]))
    tables = len(cmap.keys[SURFACES])
    # A sparse view of part of it is enough (its -y side unseen, as from another view).
    seen = target[(np.random.default_rng(0).random(len(target)) < 0.3) & (target[:, 1] > -0.02)]
    assert cmap.remove_cluster(seen) > 0
    left = cmap.points(OBJECTS)
    assert near(left, (0.51, 0.0, 0.67), 0.04) == 0
    assert near(left, (0.51, 0.10, 0.71), 0.03) > 0
    assert len(cmap.keys[SURFACES]) == tables


def test_a_planner_clears_the_support_under_the_grasp_and_the_target_between_the_fingers():
    cmap = CollisionMap(0.01)
    cmap.add(SURFACES, box_points((0.3, -0.3, 0.61), (0.9, 0.3, 0.612)))
    cmap.add(OBJECTS, box_points((0.48, -0.03, 0.62), (0.54, 0.03, 0.72)))       # the target
    cmap.add(OBJECTS, box_points((0.48, 0.07, 0.62), (0.54, 0.13, 0.80)))        # a neighbour
    left = clear_grasp(cmap.points(), (0.51, 0.0, 0.67), 0.01, object_radius=0.045, support_radius=0.09)
    assert near(left, (0.51, 0.0, 0.67), 0.045) == 0
    assert near(left[left[:, 2] < 0.62], (0.51, 0.0, 0.615), 0.085) == 0      # table under the hand
    assert near(left[left[:, 2] < 0.62], (0.51, 0.0, 0.615), 0.2) > 0         # the rest of it stays
    assert near(left, (0.51, 0.10, 0.71), 0.03) > 0                           # the neighbour stays


# ---------------------------------------------------------------- from the simulated camera
def perceived_map(sim, voxel_size=0.01):
    """The map perception builds from one frame (the filter's surfaces and objects), and the
    clusters of the objects."""
    result = filter_scene(sim.capture().cloud, to_working=np.eye(4))
    cmap = CollisionMap(voxel_size)
    cmap.add(SURFACES, result.surfaces.xyz)
    cmap.add(OBJECTS, result.objects.xyz)
    clusters, _ = cluster_objects(result.objects)
    return cmap, clusters


def cluster_of(clusters, centre):
    return min(clusters, key=lambda c: np.linalg.norm(c.centroid() - centre))


@pytest.fixture(scope="module")
def scene_1():
    sim = Simulator("test1", width=640, height=360, noise=True, shadows=False)
    yield sim
    sim.close()


def test_the_map_holds_the_table_and_the_other_objects_but_not_the_target(scene_1):
    sim = scene_1
    cmap, clusters = perceived_map(sim)
    target = sim.object_centre("soap")
    assert cmap.remove_cluster(cluster_of(clusters, target).xyz) > 0
    points = cmap.points()
    table = sim.layout.tables[0]
    on_top = points[np.abs(points[:, 2] - table.height) < 0.015]
    # The table top, across its width (what the camera sees of it).
    assert len(on_top) > 1000
    assert np.ptp(on_top[:, 1]) > 0.6
    for other in ("biscuits", "soap2"):
        assert near(points, sim.object_centre(other), 0.05) > 20, other
    above_table = points[points[:, 2] > table.height + 0.02]
    assert near(above_table, target, 0.05) == 0


@pytest.fixture
def tall_neighbour(tmp_path):
    """A soda can with the tall snacks box diagonally in front of it, its corner 2 cm from
    where the open fingers come down across the can's first grasp."""
    scene = {"name": "tall_neighbour", "number": 9, "layout": "tabletop", "objects": [
        {"name": "soda_can", "pose": [0.5, 0.12, 0.61, 0.0]},
        {"name": "snacks", "pose": [0.578, 0.042, 0.61, 0.0]}]}
    path = tmp_path / "tall_neighbour.yaml"
    path.write_text(yaml.safe_dump(scene))
    sims = []

    def make():
        sims.append(Simulator(str(path), width=640, height=360, noise=False, shadows=False))
        return sims[-1]

    yield make
    for sim in sims:
        sim.close()


def test_without_a_map_the_fingers_touch_the_tall_neighbour(tall_neighbour):
    # The scenario is real: planning that knows nothing of the neighbour hits it.
    sim = tall_neighbour()
    result = sim.pick_place("soda_can", "left", sim.object_centre("soda_can"), LEFT_BIN)
    assert result.arm_contacts > 0 and "obj_snacks" in {other for _, other in result.touched}, result
    assert "obj_snacks" in str(result)


def test_with_the_perceived_map_a_pick_beside_a_tall_neighbour_does_not_touch_it(tall_neighbour):
    sim = tall_neighbour()
    cmap, clusters = perceived_map(sim)
    target = cluster_of(clusters, sim.object_centre("soda_can"))
    sim.set_collision_map(cmap.points())  # as the node does: the map, then without the target
    cmap.remove_cluster(target.xyz)
    sim.set_collision_map(cmap.points())
    result = sim.pick_place("soda_can", "left", target.centroid(), LEFT_BIN)
    assert result.success, result
    assert result.arm_contacts == 0, result
    assert sim.is_on_table("snacks")


def test_a_map_with_the_target_still_in_it_plans_the_grasp_between_its_voxels(scene_1):
    # A caller that did not exclude the target (a hand-made request) is not blocked by it.
    sim = Simulator("test1", width=640, height=360, noise=False, shadows=False)
    try:
        cmap, clusters = perceived_map(sim)
        sim.set_collision_map(cmap.points())
        target = cluster_of(clusters, sim.object_centre("soap2"))
        result = sim.pick_place("soap2", "left", target.centroid(), LEFT_BIN)
        assert result.success, result
        assert result.arm_contacts == 0, result
    finally:
        sim.close()


def test_a_blocked_descent_is_refused_with_a_reason_before_the_arm_moves():
    sim = Simulator("test1", width=640, height=360, noise=False, shadows=False)
    try:
        soap2 = sim.object_centre("soap2")
        # What the camera saw, and a wall of voxels right beside the object, up to well above it.
        cmap, _ = perceived_map(sim)
        wall = box_points(soap2 + (-0.05, 0.06, -0.05), soap2 + (0.05, 0.07, 0.4), 0.01)
        cmap.add(OBJECTS, wall)
        sim.set_collision_map(cmap.points())
        home = sim.arm_joints("left")
        result = sim.pick_place("soap2", "left", soap2, LEFT_BIN)
        assert result.reason is PickReason.BLOCKED_BY_MAP, result
        assert result.message.startswith("refused:") and "collision map" in result.message, result
        assert np.allclose(sim.arm_joints("left"), home)
        assert sim.is_on_table("soap2")
    finally:
        sim.close()


def grasp_scene(name):
    """A fresh scene 1 whose simulator has the perceived map, then the map without ``name``
    (as the mover's exclusion leaves it before it asks), and ``name``'s long horizontal axis."""
    sim = Simulator("test1", width=640, height=360, noise=True, shadows=False)
    cmap, clusters = perceived_map(sim)
    sim.set_collision_map(cmap.points())
    cmap.remove_cluster(cluster_of(clusters, sim.object_centre(name)).xyz)
    sim.set_collision_map(cmap.points())
    model = sim.catalogue[name]
    _, rotation = sim.object_pose(name)
    axes = rotation @ np.array([[np.cos(model.yaw), -np.sin(model.yaw), 0],
                                [np.sin(model.yaw), np.cos(model.yaw), 0], [0, 0, 1.0]])
    horizontal = [i for i in range(3) if i != int(np.argmax(np.abs(axes[2])))]
    long_axis = axes[:, max(horizontal, key=lambda i: model.size[i])]
    long_axis[2] = 0.0
    return sim, long_axis / np.linalg.norm(long_axis)


@pytest.mark.parametrize("name", ["soap2", "biscuits"])
def test_a_grasp_from_the_perceived_voxels_at_the_true_centroid_succeeds(name):
    sim, _ = grasp_scene(name)
    try:
        result = sim.pick_place(name, "left", sim.object_centre(name), LEFT_BIN)
        assert result.success, result
        assert result.arm_contacts == 0, result
    finally:
        sim.close()


def test_a_pick_4_cm_off_the_object_fails_honestly():
    # The grasp is planned at the request's pose: 4 cm across the 4 cm soap (the way the
    # fingers close) one finger comes down on its edge, and the simulator only judges that.
    # (4 cm along its 6.5 cm length the wide pads still catch its end: a fair grasp.)
    sim, long_axis = grasp_scene("soap2")
    try:
        across = np.array([-long_axis[1], long_axis[0], 0.0])
        result = sim.pick_place("soap2", "left", sim.object_centre("soap2") + 0.04 * across, LEFT_BIN)
        # Refused before the arm moves: the pose lies outside what the map shows of soap2.
        assert result.reason is PickReason.POSE_OFF_OBJECT, result
        assert result.message.startswith("grasp failed: the pick position"), result
        assert sim.is_on_table("soap2")
    finally:
        sim.close()


def test_a_pick_where_the_map_saw_nothing_is_refused():
    sim, _ = grasp_scene("soap2")
    try:
        home = sim.arm_joints("left")
        result = sim.pick_place("soap2", "left", sim.object_centre("soap2") + (0.0, -0.12, 0.0), LEFT_BIN)
        assert result.reason is PickReason.NO_OBJECT_IN_MAP, result
        assert result.message.startswith("refused:") and "no object" in result.message, result
        assert np.allclose(sim.arm_joints("left"), home)
    finally:
        sim.close()


# ---------------------------------------------------------------- the node
@pytest.mark.dds
def test_the_node_publishes_the_accumulated_map_latched_and_excludes_a_target(ros):
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2

    from pr2_pick_place.nodes.collision_map_node import CollisionMapNode
    from pr2_perception.ros import qos
    from pr2_perception.ros.pointcloud2 import arrays_to_msg, msg_to_arrays

    node = ros.add(CollisionMapNode(context=ros.context))
    feeder = ros.add(Node("feeder", context=ros.context))
    table_pub = feeder.create_publisher(PointCloud2, "/pr2/table/points", qos.CLOUD)
    objects_pub = feeder.create_publisher(PointCloud2, "/pr2/objects/points", qos.CLOUD)
    exclude_pub = feeder.create_publisher(PointCloud2, "/pr2/collision_map/exclude", 10)
    assert ros.spin_until(lambda: table_pub.get_subscription_count() and objects_pub.get_subscription_count()
                          and exclude_pub.get_subscription_count())
    table = box_points((0.3, -0.3, 0.61), (0.9, 0.3, 0.612))
    target = box_points((0.48, -0.03, 0.62), (0.54, 0.03, 0.72))
    neighbour = box_points((0.48, 0.07, 0.62), (0.54, 0.13, 0.80))
    for _ in range(3):  # a voxel is in the map once seen in min_hits (3) frames
        table_pub.publish(arrays_to_msg(table))
        ros.spin_for(0.1)
    assert ros.spin_until(lambda: len(node.map.keys[SURFACES]) > 0)
    objects_pub.publish(arrays_to_msg(box_points((0.7, 0.2, 0.7), (0.75, 0.25, 0.75)), frame_id="camera"))
    ros.spin_for(0.3)
    assert len(node.map.keys[OBJECTS]) == 0  # not the map's frame: dropped
    for _ in range(3):
        objects_pub.publish(arrays_to_msg(np.concatenate([target, neighbour])))
        ros.spin_for(0.1)
    assert ros.spin_until(lambda: len(node.map.keys[OBJECTS]) > 0)
    assert ros.spin_until(lambda: not node.changed)

    maps = []
    listener = ros.add(Node("listener", context=ros.context))  # joins late: the map is latched
    listener.create_subscription(PointCloud2, "/pr2/collision_map/points", lambda m: maps.append(m), qos.LATCHED)
    assert ros.spin_until(lambda: maps)
    first, _ = msg_to_arrays(maps[-1])
    assert maps[-1].header.frame_id == "world"
    assert near(first, (0.51, 0.0, 0.67), 0.04) > 0 and near(first, (0.51, 0.10, 0.71), 0.03) > 0

    exclusion = arrays_to_msg(target[::3])
    exclusion.header.stamp.sec, exclusion.header.stamp.nanosec = 4242, 17
    exclude_pub.publish(exclusion)
    assert ros.spin_until(lambda: len(maps) > 1 and node.excluded == 1)
    # The answer echoes the exclusion's stamp: that is how the mover tells it from older maps.
    assert (maps[-1].header.stamp.sec, maps[-1].header.stamp.nanosec) == (4242, 17)
    after, _ = msg_to_arrays(maps[-1])
    assert near(after, (0.51, 0.0, 0.67), 0.04) == 0
    assert near(after, (0.51, 0.10, 0.71), 0.03) > 0
    assert near(after, (0.6, -0.2, 0.615), 0.02) > 0  # the table
    # Picking has begun: what the camera sees now (arms, carried objects) is not added.
    for _ in range(3):
        objects_pub.publish(arrays_to_msg(box_points((0.7, -0.2, 0.7), (0.75, -0.15, 0.75))))
        ros.spin_for(0.3)
    final, _ = msg_to_arrays(maps[-1])
    assert near(final, (0.725, -0.175, 0.725), 0.03) == 0 and node.frozen


@pytest.mark.dds
def test_the_mover_takes_the_target_out_of_the_map_before_it_asks(ros, tmp_path):
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2

    from pr2_pick_place.nodes.collision_map_node import CollisionMapNode
    from pr2_pick_place.nodes.mover_node import MoverNode
    from pr2_pick_place.pick_sequence import Phase
    from pr2_perception.ros import qos
    from pr2_perception.ros.pointcloud2 import arrays_to_msg, msg_to_arrays
    from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray
    from pr2_perception_interfaces.srv import PickPlace
    from rosutil import overrides, shipped

    map_node = ros.add(CollisionMapNode(context=ros.context))
    mover = ros.add(MoverNode(context=ros.context, parameter_overrides=shipped("dropbox.yaml") + overrides(
        test_scene_num=1, pick_list__objects=["soap2"], pick_list__groups=["red"], model="",
        stable_frames=1, output_dir=str(tmp_path))))
    robot = ros.add(Node("fake_robot", context=ros.context))
    latest, asked = {}, []
    robot.create_subscription(PointCloud2, "/pr2/collision_map/points",
                              lambda m: latest.update(xyz=msg_to_arrays(m)[0]), qos.LATCHED)

    soap2 = box_points((0.44, 0.20, 0.62), (0.48, 0.24, 0.72))
    centre = soap2.mean(axis=0)

    def on_pick(request, response):
        asked.append((request.object_name.data, near(latest["xyz"], centre, 0.03)))
        response.success = True
        return response

    robot.create_service(PickPlace, "/pick_place_routine", on_pick)
    table_pub = robot.create_publisher(PointCloud2, "/pr2/table/points", qos.CLOUD)
    objects_pub = robot.create_publisher(PointCloud2, "/pr2/objects/points", qos.CLOUD)
    detections_pub = robot.create_publisher(DetectedObjectArray, "/pr2/detected_objects", qos.DETECTIONS)
    assert ros.spin_until(lambda: table_pub.get_subscription_count() and objects_pub.get_subscription_count()
                          and detections_pub.get_subscription_count())
    for _ in range(3):
        table_pub.publish(arrays_to_msg(box_points((0.3, -0.3, 0.61), (0.9, 0.3, 0.612))))
        objects_pub.publish(arrays_to_msg(soap2))
        ros.spin_for(0.1)
    assert ros.spin_until(lambda: "xyz" in latest and near(latest["xyz"], centre, 0.03) > 0)

    frame = DetectedObjectArray()
    frame.header.frame_id = "world"
    obj = DetectedObject(label="soap2", confidence=0.9, cloud=arrays_to_msg(soap2[::2]))
    obj.centroid.x, obj.centroid.y, obj.centroid.z = (float(v) for v in centre)
    frame.objects.append(obj)
    detections_pub.publish(frame)
    assert ros.spin_until(lambda: mover.sequence.phase is Phase.DONE, timeout_s=15)
    assert asked == [("soap2", 0)]
    assert map_node.excluded == 1


@pytest.mark.dds
def test_an_exclusion_before_any_map_is_answered_once_the_first_voxels_are_in(ros):
    """An exclusion that beats the first frames to the node: no empty map is frozen and sent;
    the map of the table and the objects built from the frames that follow is sent, then the
    answer with the exclusion's stamp: that map without the target."""
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2

    from pr2_pick_place.nodes.collision_map_node import CollisionMapNode
    from pr2_perception.ros import qos
    from pr2_perception.ros.pointcloud2 import arrays_to_msg, msg_to_arrays

    node = ros.add(CollisionMapNode(context=ros.context))
    feeder = ros.add(Node("feeder", context=ros.context))
    table_pub = feeder.create_publisher(PointCloud2, "/pr2/table/points", qos.CLOUD)
    objects_pub = feeder.create_publisher(PointCloud2, "/pr2/objects/points", qos.CLOUD)
    exclude_pub = feeder.create_publisher(PointCloud2, "/pr2/collision_map/exclude", 10)
    maps = []
    feeder.create_subscription(PointCloud2, "/pr2/collision_map/points", maps.append,
                             qos.keep_last(10, durability=qos.DurabilityPolicy.TRANSIENT_LOCAL))
    assert ros.spin_until(lambda: table_pub.get_subscription_count() and objects_pub.get_subscription_count()
                          and exclude_pub.get_subscription_count())
    table = box_points((0.3, -0.3, 0.61), (0.9, 0.3, 0.612))
    target = box_points((0.48, -0.03, 0.62), (0.54, 0.03, 0.72))
    neighbour = box_points((0.48, 0.07, 0.62), (0.54, 0.13, 0.80))
    exclusion = arrays_to_msg(target[::3])
    exclusion.header.stamp.sec, exclusion.header.stamp.nanosec = 77, 5
    exclude_pub.publish(exclusion)
    ros.spin_for(0.5)
    assert not node.frozen and node.excluded == 0
    assert not [m for m in maps if (m.header.stamp.sec, m.header.stamp.nanosec) == (77, 5)]
    for _ in range(3):  # min_hits frames: the first voxels
        table_pub.publish(arrays_to_msg(table))
        objects_pub.publish(arrays_to_msg(np.concatenate([target, neighbour])))
        ros.spin_for(0.1)
    assert ros.spin_until(lambda: node.excluded == 1 and any(
        (m.header.stamp.sec, m.header.stamp.nanosec) == (77, 5) for m in maps))
    answer = next(i for i, m in enumerate(maps) if (m.header.stamp.sec, m.header.stamp.nanosec) == (77, 5))
    # Before the answer, the map with the target in it, though publish_period had not passed:
    # the planner finds its target in the maps it was sent.
    assert any(near(msg_to_arrays(m)[0], (0.51, 0.0, 0.67), 0.04) > 0 for m in maps[:answer])
    points, _ = msg_to_arrays(maps[answer])
    assert near(points, (0.6, -0.2, 0.615), 0.02) > 0  # the table
    assert near(points, (0.51, 0.0, 0.67), 0.04) == 0  # not the target
    assert near(points, (0.51, 0.10, 0.71), 0.03) > 0  # its neighbour
    assert node.frozen


def test_packed_unique_cells_are_numpys_unique_rows():
    """The map's cells are made unique as packed int64 keys: the same cells, in the same
    order, with the same inverse as NumPy's unique rows, at both ends of the packable range."""
    from pr2_pick_place.collision_map import unique_cells

    rng = np.random.default_rng(3)
    cells = rng.integers(-2**20, 2**20, (20000, 3))
    cells[:8000] = cells[12000:]  # repeats
    cells[0], cells[1] = (-2**20, -2**20, -2**20), (2**20 - 1, 2**20 - 1, 2**20 - 1)
    unique, inverse = unique_cells(cells, return_inverse=True)
    expected, expected_inverse = np.unique(cells, axis=0, return_inverse=True)
    assert np.array_equal(unique, expected)
    assert np.array_equal(inverse.ravel(), expected_inverse.ravel())
