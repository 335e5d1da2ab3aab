"""mover_node in an executor, with a stand-in detector and pick-place service."""
import pytest
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter

from pr2_perception.ros import qos
from pr2_pick_place.nodes.mover_node import MoverNode
from pr2_pick_place.pick_plan import PickAnswer
from pr2_pick_place.pick_sequence import Phase
from pr2_perception.ros.params import ParameterError
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray, PickReport
from pr2_perception_interfaces.srv import PickPlace
from std_msgs.msg import String
from std_srvs.srv import Trigger
from rosutil import overrides, shipped

pytestmark = pytest.mark.dds


def detections(*objects, frame_id="world"):
    msg = DetectedObjectArray()
    msg.header.frame_id = frame_id  # as the perception nodes stamp it (the simulator's frame)
    for label, confidence, (x, y, z) in objects:
        obj = DetectedObject(label=label, confidence=confidence)
        obj.centroid.x, obj.centroid.y, obj.centroid.z = x, y, z
        msg.objects.append(obj)
    return msg


SCENE_1 = dict(test_scene_num=1, pick_list__objects=["biscuits", "soap", "soap2"],
               pick_list__groups=["green", "green", "red"], model="", stable_frames=3)


def start_mover(ros, **values):
    """A mover with the shipped dropboxes (config/dropbox.yaml) and `values`."""
    return ros.add(MoverNode(context=ros.context,
                             parameter_overrides=shipped("dropbox.yaml") + overrides(**values)))


def test_writes_output_then_requests_each_pick_in_order(ros, tmp_path):
    mover = start_mover(ros, output_dir=str(tmp_path), **SCENE_1)
    robot = ros.add(Node("fake_robot", context=ros.context))
    asked, reports = [], []
    # As the simulator does: each answer's reason and contacts on pr2/sim/pick_report.
    pick_reports = robot.create_publisher(PickReport, "/pr2/sim/pick_report", qos.DETECTIONS)
    robot.create_subscription(String, "/pr2/mover/report", lambda m: reports.append(yaml.safe_load(m.data)),
                              qos.LATCHED)

    def on_pick(request, response):
        name = request.object_name.data
        asked.append((name, request.arm_name.data, request.test_scene_num.data,
                      round(request.place_pose.position.y, 3)))
        response.success = name != "soap2"
        pick_reports.publish(PickReport(
            object_name=name, arm_name=request.arm_name.data, success=response.success,
            reason=PickReport.PLACED if response.success else PickReport.GRASP_FAILED,
            touched_arm_bodies=[] if response.success else ["l_gripper_r_finger_link"],
            touched_other_bodies=[] if response.success else ["obj_soap"]))
        return response

    robot.create_service(PickPlace, "/pick_place_routine", on_pick)
    publisher = robot.create_publisher(DetectedObjectArray, "/pr2/detected_objects", qos.DETECTIONS)
    frame = detections(("soap2", 0.9, (0.46, 0.22, 0.66)), ("biscuits", 0.8, (0.54, -0.24, 0.70)),
                       ("eraser", 0.7, (0.6, 0.0, 0.63)))
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0)
    for _ in range(2):
        publisher.publish(frame)
        ros.spin_for(0.1)
    assert mover.sequence.written is None  # not stable yet: 2 of 3 frames
    publisher.publish(frame)
    assert ros.spin_until(lambda: mover.sequence.phase is Phase.DONE, timeout_s=15)

    written = yaml.safe_load((tmp_path / "output_1.yaml").read_text())["object_list"]
    assert [e["object_name"] for e in written] == ["biscuits", "soap2"]
    assert written[0]["pick_pose"]["position"] == {"x": 0.54, "y": -0.24, "z": 0.70}
    assert asked == [("biscuits", "right", 1, -0.71), ("soap2", "left", 1, 0.71)]
    assert mover.sequence.answers == [PickAnswer("biscuits", "right", True), PickAnswer("soap2", "left", False)]
    assert mover.sequence.missing == ["soap"]
    # The report has each pick's arm contacts, once the simulator's report on it came.
    assert ros.spin_until(lambda: reports and all(p["arm_contacts"] is not None for p in reports[-1]["picks"]),
                          timeout_s=10)
    assert reports[-1]["state"] == "done" and reports[-1]["not_found"] == ["soap"]
    assert reports[-1]["picks"] == [
        {"object": "biscuits", "arm": "right", "success": True, "arm_contacts": 0},
        {"object": "soap2", "arm": "left", "success": False, "arm_contacts": 1}]


def test_missing_service_is_reported_and_output_kept(ros, tmp_path):
    mover = start_mover(ros, output_dir=str(tmp_path), service_wait=0.3, **dict(SCENE_1, stable_frames=1))
    source = ros.add(Node("source", context=ros.context))
    publisher = source.create_publisher(DetectedObjectArray, "/pr2/detected_objects", qos.DETECTIONS)
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0)
    publisher.publish(detections(("soap", 0.9, (0.56, 0.0, 0.66))))
    assert ros.spin_until(lambda: mover.sequence.phase is Phase.ERROR, timeout_s=10)
    assert "/pick_place_routine is not available" in mover.sequence.error
    assert (tmp_path / "output_1.yaml").exists()
    assert mover.sequence.answers == [PickAnswer("soap", "right", None)]


def test_bad_pick_list_is_an_error_not_a_crash(ros, tmp_path):
    mover = start_mover(ros, output_dir=str(tmp_path), **dict(SCENE_1, pick_list__groups=["green", "green", "purple"]))
    assert mover.sequence.phase is Phase.ERROR
    assert "purple" in mover.sequence.error
    ros.spin_for(0.2)
    assert not list(tmp_path.iterdir())


def test_missing_pick_list_says_which_file_to_pass(ros, tmp_path):
    mover = ros.add(MoverNode(context=ros.context, parameter_overrides=overrides(output_dir=str(tmp_path), model="")))
    assert mover.sequence.phase is Phase.ERROR
    assert "pick_list" in mover.sequence.error


def test_missing_dropboxes_say_which_file_to_pass(ros, tmp_path):
    mover = ros.add(MoverNode(context=ros.context, parameter_overrides=overrides(
        output_dir=str(tmp_path), **SCENE_1)))
    assert mover.sequence.phase is Phase.ERROR
    assert "dropbox.yaml" in mover.sequence.error


def test_a_pick_list_given_at_run_time_is_used_on_run(ros, tmp_path):
    """The pick-list arrays are typed string arrays even while empty, so `ros2 param set`
    can fill them in and `~/run` picks them up."""
    mover = start_mover(ros, output_dir=str(tmp_path), model="")
    assert mover.sequence.phase is Phase.ERROR
    assert mover.describe_parameter("pick_list.objects").type == Parameter.Type.STRING_ARRAY.value
    results = mover.set_parameters([Parameter(name.replace("__", "."), value=value)
                                    for name, value in SCENE_1.items()])
    assert all(result.successful for result in results), results
    response = mover.on_run(None, Trigger.Response())
    assert response.success, response.message
    assert mover.sequence.phase is Phase.WAITING_FOR_LABELS
    assert [item.name for item in mover.sequence.pick_list] == ["biscuits", "soap", "soap2"]
    # Each element of a number list is range-checked at run time too.
    refused = mover.set_parameters([Parameter("dropbox.positions", value=[0.0, 0.71, 0.605, 0.0, -710.0, 0.605])])[0]
    assert not refused.successful and "each from -100.0 to 100.0" in refused.reason
    assert mover.get_parameter("dropbox.positions").value[4] == -0.71


def test_a_value_out_of_range_is_refused_naming_it(ros):
    with pytest.raises(ParameterError, match=r"mover_node: parameter stable_frames = 0 is not allowed: "
                                             r"it must be an integer from 1 to 100"):
        MoverNode(context=ros.context, parameter_overrides=overrides(stable_frames=0))
    with pytest.raises(ParameterError, match=r"parameter dropbox.positions = \[0, 1, 2\] is not allowed: "
                                             r"it must be a list of numbers with a decimal point"):
        MoverNode(context=ros.context, parameter_overrides=overrides(dropbox__positions=[0, 1, 2]))


@pytest.mark.parametrize("content", [None, "mover_node:\n  ros__parameters:\n    pick_list: [unclosed\n"],
                         ids=["missing_file", "malformed_yaml"])
def test_a_bad_params_file_stops_the_node_with_one_clear_line(tmp_path, content):
    import subprocess
    import sys

    path = tmp_path / "pick_list.yaml"
    if content is not None:
        path.write_text(content)
    run = subprocess.run([sys.executable, "-m", "pr2_pick_place.nodes.mover_node", "--ros-args",
                          "--params-file", str(path), "-p", f"output_dir:={tmp_path}"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 1
    assert "cannot start" in run.stderr and str(path) in run.stderr
    assert "Traceback" not in run.stderr
    assert not list(tmp_path.glob("output_*.yaml"))


def test_a_bad_parameter_value_stops_the_node_with_one_clear_line(tmp_path):
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "pr2_pick_place.nodes.mover_node", "--ros-args",
                          "-p", "pick_timeout:=0.0", "-p", f"output_dir:={tmp_path}"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 1
    assert run.stderr.strip().splitlines()[-1] == (
        "[ERROR] mover_node: parameter pick_timeout = 0.0 is not allowed: "
        "it must be a number with a decimal point from 0.1 to 3600.0")
    assert "Traceback" not in run.stderr


def pick_robot(ros, answer=lambda name: True):
    """A stand-in pick-place service recording the names asked for, and a detections publisher."""
    robot = ros.add(Node("fake_robot", context=ros.context))
    asked = []

    def on_pick(request, response):
        asked.append(request.object_name.data)
        response.success = answer(request.object_name.data)
        return response

    robot.create_service(PickPlace, "/pick_place_routine", on_pick)
    publisher = robot.create_publisher(DetectedObjectArray, "/pr2/detected_objects", qos.DETECTIONS)
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0)
    return publisher, asked


def test_implausible_detections_wrong_frames_and_empty_frames_are_not_trusted(ros, tmp_path, capfd):
    mover = start_mover(ros, output_dir=str(tmp_path), **dict(SCENE_1, stable_frames=2))
    publisher, asked = pick_robot(ros)
    for _ in range(4):  # empty tables: never "stable"
        publisher.publish(detections())
        ros.spin_for(0.1)
    for _ in range(3):  # the right objects, in another frame: refused, warned about once
        publisher.publish(detections(("soap", 0.9, (0.56, 0.0, 0.66)), frame_id="camera_link"))
        ros.spin_for(0.1)
    assert mover.sequence.phase is Phase.WAITING_FOR_LABELS and mover.sequence.written is None
    frame = detections(("soap", 0.9, (0.56, 0.0, 0.66)), ("biscuits", 0.9, (float("nan"), 0.0, 0.7)),
                       ("soap2", 0.8, (0.5, 0.2, 1e6)))
    for _ in range(2):
        publisher.publish(frame)
        ros.spin_for(0.1)
    assert ros.spin_until(lambda: mover.sequence.phase is Phase.DONE, timeout_s=10)
    written = yaml.safe_load((tmp_path / "output_1.yaml").read_text())["object_list"]
    assert [e["object_name"] for e in written] == ["soap"] and asked == ["soap"]
    assert mover.sequence.missing == ["biscuits", "soap2"]
    err = capfd.readouterr().err
    assert err.count("refusing detections in frame 'camera_link'") == 1
    assert err.count("dropping an implausible detection") == 1  # throttled: one line, not four
    assert "'biscuits' at (nan, 0.0, 0.7) is not finite" in err


def test_a_restarted_mover_resumes_without_repeating_a_pick_or_shrinking_the_output(ros, tmp_path):
    everything = detections(("biscuits", 0.8, (0.54, -0.24, 0.70)), ("soap", 0.9, (0.56, 0.0, 0.66)),
                            ("soap2", 0.9, (0.46, 0.22, 0.66)))
    mover = start_mover(ros, output_dir=str(tmp_path), **dict(SCENE_1, stable_frames=1))
    publisher, asked = pick_robot(ros, answer=lambda name: name != "soap")
    publisher.publish(everything)
    # Killed once the first answer is journaled: biscuits is in its box, soap and soap2 are not.
    assert ros.spin_until(lambda: len(mover.sequence.answers) == 1, timeout_s=10)
    mover.destroy_node()
    ros.executor.remove_node(mover)
    ros.nodes.remove(mover)
    journal = tmp_path / "output_1.picks.yaml"
    assert yaml.safe_load(journal.read_text())["picks"] == [
        {"object": "biscuits", "arm": "right", "success": None, "in_flight": True},
        {"object": "biscuits", "arm": "right", "success": True}]

    restarted = start_mover(ros, output_dir=str(tmp_path), **dict(SCENE_1, stable_frames=1))
    ros.spin_for(0.3)
    # Biscuits left the table; a stray detection labels something else 'biscuits'.
    publisher.publish(detections(("biscuits", 0.6, (0.7, 0.3, 0.7)), ("soap", 0.9, (0.56, 0.0, 0.66)),
                                 ("soap2", 0.9, (0.46, 0.22, 0.66))))
    assert ros.spin_until(lambda: restarted.sequence.phase is Phase.DONE, timeout_s=10)
    assert asked == ["biscuits", "soap", "soap2"]  # biscuits once only
    written = yaml.safe_load((tmp_path / "output_1.yaml").read_text())["object_list"]
    assert [e["object_name"] for e in written] == ["biscuits", "soap", "soap2"]
    assert written[0]["pick_pose"]["position"] == {"x": 0.54, "y": -0.24, "z": 0.70}
    assert restarted.sequence.answers == [PickAnswer("biscuits", "right", True), PickAnswer("soap", "right", False),
                                          PickAnswer("soap2", "left", True)]
    assert not journal.exists()  # a finished run: the next start is a fresh one


def test_output_dir_cannot_be_changed_after_start(ros, tmp_path):
    mover = start_mover(ros, output_dir=str(tmp_path), **SCENE_1)
    result = mover.set_parameters([Parameter("output_dir", value="/tmp/elsewhere")])[0]
    assert not result.successful and "read-only" in result.reason
    assert mover.get_parameter("output_dir").value == str(tmp_path)
