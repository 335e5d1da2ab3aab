"""The course's body turn: the world joint turns the robot, its camera and the camera's
transform, at the servo's speed, commanded and reported as the course's controllers do."""
import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from pr2_sim import robot  # noqa: E402
from pr2_sim.simulator import Simulator  # noqa: E402


@pytest.fixture(scope="module")
def sim():
    simulator = Simulator("challenge", width=64, height=36, noise=False, shadows=False)
    yield simulator
    simulator.close()


def optical_axis_yaw(rotation):
    axis = rotation[:, 2]  # the optical frame looks along its z
    return math.atan2(axis[1], axis[0])


def test_the_world_joint_turns_the_camera_about_the_base_at_the_servo_speed(sim):
    sim.reset()
    home = sim.camera.pose(sim.data)
    assert sim.world_joint == 0.0 and optical_axis_yaw(home.rotation) == pytest.approx(0.0, abs=1e-6)
    sim.command_world_joint(1.57)
    assert sim.world_joint == 0.0  # a command alone moves nothing
    steps = 0
    while not sim.advance_world_joint(0.1):
        steps += 1
        assert sim.world_joint == pytest.approx(0.1 * robot.WORLD_JOINT_SPEED * steps)
    assert steps == math.ceil(1.57 / (0.1 * robot.WORLD_JOINT_SPEED)) - 1
    assert 0.5 <= robot.WORLD_JOINT_SPEED <= 1.0  # a PR2's base, not a teleport
    turned = sim.camera.pose(sim.data)
    assert optical_axis_yaw(turned.rotation) == pytest.approx(1.57, abs=1e-6)
    # The camera swings round the base's vertical axis with the rest of the robot.
    c, s = math.cos(1.57), math.sin(1.57)
    np.testing.assert_allclose(turned.position, [c * home.position[0] - s * home.position[1],
                                                 s * home.position[0] + c * home.position[1],
                                                 home.position[2]], atol=1e-6)
    sim.command_world_joint(-1.57)
    for _ in range(100):
        if sim.advance_world_joint(0.25):
            break
    assert sim.world_joint == -1.57
    with pytest.raises(ValueError, match="outside the joint's range"):
        sim.command_world_joint(4.0)
    sim.reset()
    assert sim.world_joint == 0.0 and sim.world_joint_target == 0.0


def test_the_joint_state_has_every_robot_joint_and_the_turn(sim):
    sim.reset()
    sim.command_world_joint(0.5)
    sim.advance_world_joint(0.25)
    names, positions, velocities = sim.joint_state()
    assert len(names) == len(set(names)) == len(positions) == len(velocities)
    assert {robot.WORLD_JOINT, robot.HEAD_PAN_JOINT, "torso_lift_joint", "r_gripper_l_finger_joint"} <= set(names)
    assert set(robot.ARMS["left"].joints) | set(robot.ARMS["right"].joints) <= set(names)
    assert not any(name.endswith("_free") for name in names)  # the objects' joints are no robot's
    index = names.index(robot.WORLD_JOINT)
    assert positions[index] == pytest.approx(0.25 * robot.WORLD_JOINT_SPEED)
    assert velocities[index] == pytest.approx(robot.WORLD_JOINT_SPEED)
    assert positions[names.index("torso_lift_joint")] == pytest.approx(0.2)
    sim.reset()


def test_turned_to_a_wing_the_camera_sees_its_objects(sim):
    sim.reset()
    assert {t.name for t in sim.ground_truth() if t.n_points} == set()  # facing +x: none
    for yaw, wing in ((1.57, {"biscuits", "book", "eraser", "glue"}),
                      (-1.57, {"snacks", "soap", "soap2", "sticky_notes"})):
        sim.command_world_joint(yaw)
        while not sim.advance_world_joint(1.0):
            pass
        assert {t.name for t in sim.ground_truth() if t.n_points} == wing
    sim.reset()


@pytest.mark.dds
def test_the_command_topic_turns_the_published_camera_and_its_transform(ros):
    from geometry_msgs.msg import PoseStamped
    from rclpy.node import Node
    from scipy.spatial.transform import Rotation
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from tf2_msgs.msg import TFMessage

    from pr2_perception.ros import qos
    from pr2_sim.sim_node import TabletopSimNode
    from rosutil import overrides

    ros.add(TabletopSimNode(context=ros.context, parameter_overrides=overrides(
        scene="challenge", width=128, height=72, shadows=False, rate=15.0, noise=False)))
    probe = ros.add(Node("probe", context=ros.context))
    poses, transforms, states = [], [], []
    probe.create_subscription(PoseStamped, "/camera/pose", poses.append, qos.LATCHED)
    probe.create_subscription(TFMessage, "/tf", transforms.append, qos.TF)
    probe.create_subscription(JointState, "/joint_states", states.append, 10)
    command = probe.create_publisher(Float64, "/pr2/world_joint_controller/command", 10)

    def yaw_of(q):
        return Rotation.from_quat([q.x, q.y, q.z, q.w]).as_euler("zyx")[0]

    def world_joint(state):
        return state.position[list(state.name).index("world_joint")]

    assert ros.spin_until(lambda: poses and transforms and states, timeout_s=20)
    assert world_joint(states[-1]) == 0.0
    assert len(states[-1].name) == len(states[-1].position) == len(states[-1].velocity) >= 24
    assert yaw_of(transforms[-1].transforms[0].transform.rotation) == pytest.approx(0.0, abs=1e-3)
    command.publish(Float64(data=1.57))
    assert ros.spin_until(lambda: states and world_joint(states[-1]) == pytest.approx(1.57), timeout_s=20)
    # On its way it went through intermediate angles: a turn, not a jump.
    seen = [world_joint(s) for s in states]
    assert any(0.1 < angle < 1.47 for angle in seen)
    stamp = states[-1].header.stamp
    assert ros.spin_until(lambda: [t for t in transforms if t.transforms[0].header.stamp == stamp]
                          and [p for p in poses if p.header.stamp == stamp], timeout_s=10)
    tf = next(t for t in transforms if t.transforms[0].header.stamp == stamp).transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id) == ("world", "head_pan_link")
    assert yaw_of(tf.transform.rotation) == pytest.approx(1.57, abs=1e-3)  # includes the base's yaw
    # The pan link is 6.7 cm behind the base centre: turned left it is on -y.
    assert tf.transform.translation.y == pytest.approx(-0.067, abs=0.003)
    pose = next(p for p in poses if p.header.stamp == stamp).pose
    axis = Rotation.from_quat([pose.orientation.x, pose.orientation.y, pose.orientation.z,
                               pose.orientation.w]).as_matrix()[:, 2]
    assert math.atan2(axis[1], axis[0]) == pytest.approx(1.57, abs=1e-3)
