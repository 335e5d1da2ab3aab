"""Turning to look (pr2_pick_place.look_around): views taken only after arriving, closed when
stable or after look_frames, merged in the world frame."""
import pytest

from pr2_pick_place.look_around import LookAround, View, merge_views
from pr2_pick_place.pick_plan import Detection


def det(label, x, y=0.0, confidence=0.6):
    return Detection(label, confidence, (x, y, 0.6))


def test_views_start_only_with_frames_captured_after_arriving():
    look = LookAround([1.57, -1.57, 0.0], stable_frames=2, look_frames=5)
    left = [det("glue", -0.3, 0.9), det("book", 0.0, 0.7)]
    assert look.yaw == 1.57 and not look.arrived
    assert not look.frame(left, stamp=10)       # not there yet: ignored
    look.joint_state(0.8, stamp=20)             # on its way
    assert not look.arrived
    look.joint_state(1.565, stamp=30)           # within ARRIVED_WITHIN
    assert look.arrived
    assert not look.frame(left, stamp=25)       # captured before arriving: ignored
    assert not look.frame(left, stamp=30)
    assert look.frame(left, stamp=40)           # two stable frames close the view
    assert look.yaw == -1.57 and not look.arrived
    look.joint_state(-1.57, stamp=50)
    right = [det("soap", 0.1, -0.95)]
    assert not look.frame(right, 60) and look.frame(right, 70)
    look.joint_state(0.0, stamp=80)
    for stamp in range(90, 130, 10):            # facing the front: nothing there
        assert not look.frame([], stamp)
    assert look.frame([], 130)                  # the fifth empty frame closes the view
    assert look.done and look.yaw is None
    assert [v.detections for v in look.views] == [tuple(left), tuple(right), ()]
    assert sorted(d.label for d in look.merged()) == ["book", "glue", "soap"]
    assert not look.frame(left, 140)            # done: nothing more is taken


def test_an_unstable_view_keeps_looking_until_stable():
    look = LookAround([0.5], stable_frames=2, look_frames=10)
    look.joint_state(0.5, 0)
    assert not look.frame([det("soap", 0.5)], 1)
    assert not look.frame([det("soap2", 0.5)], 2)  # the label changed: not stable yet
    assert look.frame([det("soap2", 0.5)], 3)
    assert look.views[0].detections == (det("soap2", 0.5),)


def test_merging_keeps_one_detection_per_object_the_most_confident():
    seen_twice = [View(1.57, (det("book", 0.0, 0.70, 0.6), det("glue", -0.3, 0.9))),
                  View(0.0, (det("book", 0.02, 0.71, 0.8),)),
                  View(-1.57, (det("book", 0.0, -0.7, 0.5),))]  # another book-labelled object
    merged = merge_views(seen_twice, merge_distance=0.05)
    assert sorted((d.label, d.centroid[1], d.confidence) for d in merged) == [
        ("book", -0.7, 0.5), ("book", 0.71, 0.8), ("glue", 0.9, 0.6)]
    assert merge_views([], 0.05) == []
    assert len(merge_views(seen_twice, merge_distance=0.0)) == 4


def test_merging_keeps_the_object_seen_most_completely():
    # At the edge of one view soap is a sliver (and happens to score higher); the other
    # view saw all of it: its centroid is the pick pose.
    sliver = Detection("soap", 0.9, (0.11, -0.95, 0.86), points=155)
    whole = Detection("soap", 0.7, (0.10, -0.94, 0.87), points=1168)
    merged = merge_views([View(-1.57, (whole,)), View(0.0, (sliver,))], merge_distance=0.05)
    assert merged == [whole]
    # Without point counts (0, unknown) the more confident one is kept, as before.
    unknown = [Detection("soap", 0.9, (0.11, -0.95, 0.86)), Detection("soap", 0.7, (0.10, -0.94, 0.87))]
    assert merge_views([View(0.0, tuple(unknown))], 0.05) == [unknown[0]]


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="yaw"):
        LookAround([4.0], 3, 15)
    with pytest.raises(ValueError, match="look_frames"):
        LookAround([1.57], stable_frames=3, look_frames=2)


@pytest.mark.dds
def test_the_mover_turns_left_right_and_back_then_picks_what_it_saw(ros, tmp_path):
    import yaml
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from pr2_pick_place.nodes.mover_node import MoverNode
    from pr2_pick_place.pick_sequence import Phase
    from pr2_perception.ros import qos
    from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray
    from pr2_perception_interfaces.srv import PickPlace
    from rosutil import overrides, shipped

    mover = ros.add(MoverNode(context=ros.context, parameter_overrides=shipped("pick_list_4.yaml") + shipped(
        "dropbox_challenge.yaml") + overrides(output_dir=str(tmp_path), model="", stable_frames=2, look_frames=4)))
    robot = ros.add(Node("fake_robot", context=ros.context))
    commands, asked = [], []
    robot.create_subscription(Float64, "/pr2/world_joint_controller/command", lambda m: commands.append(m.data), 10)
    states = robot.create_publisher(JointState, "/joint_states", 10)
    seen = robot.create_publisher(DetectedObjectArray, "/pr2/detected_objects", qos.DETECTIONS)

    def on_pick(request, response):
        asked.append((request.object_name.data, request.arm_name.data))
        response.success = True
        return response

    robot.create_service(PickPlace, "/pick_place_routine", on_pick)
    # What a robot turned to each yaw sees (world frame): the left wing, the right, nothing
    # in front; glue is seen from both sides (merged: once).
    views = {1.57: [("glue", (-0.29, 0.88, 0.87)), ("book", (-0.03, 0.69, 0.65))],
             -1.57: [("soap", (0.11, -0.95, 0.87)), ("glue", (-0.28, 0.87, 0.87))], 0.0: []}
    yaw, clock = 0.0, 0

    def frame():
        nonlocal clock
        clock += 50_000_000  # 20 Hz
        stamp = robot.get_clock().now().to_msg()
        stamp.sec, stamp.nanosec = divmod(clock, 1_000_000_000)
        target = commands[-1] if commands else yaw
        state = JointState(name=["torso_lift_joint", "world_joint"], position=[0.2, turned(target)])
        state.header.stamp = stamp
        states.publish(state)
        msg = DetectedObjectArray()
        msg.header.frame_id, msg.header.stamp = "world", stamp
        for label, (x, y, z) in views.get(round(yaw, 2), []):
            obj = DetectedObject(label=label, confidence=0.7)
            obj.centroid.x, obj.centroid.y, obj.centroid.z = x, y, z
            msg.objects.append(obj)
        seen.publish(msg)

    def turned(target):  # 0.8 rad/s at 20 Hz
        nonlocal yaw
        yaw += max(-0.04, min(0.04, target - yaw))
        return yaw

    assert ros.spin_until(lambda: seen.get_subscription_count() > 0 and states.get_subscription_count() > 0)
    turns = []
    for _ in range(600):
        frame()
        ros.spin_for(0.02)
        if commands and (not turns or turns[-1] != commands[-1]):
            turns.append(commands[-1])
        if mover.sequence.phase is Phase.DONE:
            break
    assert mover.sequence.phase is Phase.DONE
    assert turns == [1.57, -1.57, 0.0] and yaw == pytest.approx(0.0)
    written = yaml.safe_load((tmp_path / "output_4.yaml").read_text())["object_list"]
    assert [(e["object_name"], e["arm_name"]) for e in written] == [("book", "left"), ("glue", "left"),
                                                                     ("soap", "right")]
    assert written[1]["pick_pose"]["position"] == {"x": -0.29, "y": 0.88, "z": 0.87}  # the first view's
    assert written[1]["place_pose"]["position"] == {"x": 0.475, "y": 0.25, "z": 0.556}
    assert asked == [("book", "left"), ("glue", "left"), ("soap", "right")]
    assert sorted(mover.sequence.missing) == ["biscuits", "eraser", "snacks", "soap2", "sticky_notes"]
