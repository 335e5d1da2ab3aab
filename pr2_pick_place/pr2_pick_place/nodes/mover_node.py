"""mover_node: detections + pick list -> output_N.yaml and one pick-place request per object.

Subscribes pr2/detected_objects. Once the label set has been the same for
`stable_frames` frames it matches detections to the pick list, writes
output_<scene>.yaml (atomically), then calls pick_place_routine for each
object in pick-list order, one at a time. `~/run` (std_srvs/Trigger) runs the
whole sequence again, afresh. Names are relative: they resolve under the node's
namespace (/pr2/detected_objects, /pick_place_routine at the root). Its state
(ERROR with the reason when it cannot go on) and the picks go to /diagnostics.

Detections are checked before they are trusted: a frame in another frame_id than
`frame_id` is refused (warned about once per frame id), a detection with a non-finite
centroid or one outside the workspace box is dropped (throttled warning), and a frame
with nothing in it never counts towards "stable".

With `turn_to_look` (a list of yaws, rad; the course's challenge turns [1.57, -1.57, 0.0])
the mover first turns the robot, as the course's does, to see the side tables: for each yaw
it publishes pr2/world_joint_controller/command (std_msgs/Float64), waits until
joint_states shows the world joint there, takes the detections of frames captured after
that until they are stable (or `look_frames` frames showed nothing stable: a view of an
empty table), and once back it merges every view's detections in the world frame (one
object seen twice within `merge_distance` is one; see pr2_pick_place.look_around) and
plans from them.

Before each pick the target is taken out of the collision map (collision_map_node): the
mover publishes the target's perceived cluster on pr2/collision_map/exclude (PointCloud2)
and waits up to `map_wait` s for the pr2/collision_map/points that echoes its stamp, then asks
(with no map node listening, it asks at once). The simulator's pick reports
(pr2/sim/pick_report, pr2_perception_interfaces/PickReport, when there is one) give each
pick's arm contacts for the report.

Each pick's answer is journaled (output_N.picks.yaml beside output_N.yaml, written
atomically): a mover killed mid-run and started again resumes, neither asking again for
an object already placed nor writing an output with fewer entries. A finished run (or
`~/run`) removes the journal.

The run itself is a pr2_pick_place.pick_sequence.PickSequence; this node is its I/O.
"""
from __future__ import annotations

import time

import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rclpy.time import Time
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from pr2_perception.checks import check_interval
from pr2_perception.ros import qos
from pr2_perception.ros.diagnostics import ERROR, OK, NodeDiagnostics, ThrottledWarning
from pr2_perception.ros.params import Param, declare_all, on_set, parameter_values
from pr2_perception.ros.process import spin_node
from pr2_perception.ros.tf_listener import stamp_ns
from pr2_pick_place.pick_plan import Detection, PickRequest, implausible
from pr2_pick_place.pick_sequence import (
    Action, CommandYaw, ExcludeFromMap, Log, LogLevel, Phase, PickSequence, PublishReport,
    ReportProblem, RunSettings, SendPick,
)
from pr2_pick_place.results import PickReason, PickResult
from pr2_perception_interfaces.msg import DetectedObjectArray, PickReport
from pr2_perception_interfaces.srv import PickPlace

STRINGS, NUMBERS = Parameter.Type.STRING_ARRAY, Parameter.Type.DOUBLE_ARRAY
WORLD_JOINT = "world_joint"  # the course's name of the joint that turns the whole robot
PARAMETERS = [
    Param("stable_frames", 3, "consecutive frames with the same label set before acting", 1, 100),
    # Read-only: `~/run` must not write wherever a peer on the network sets it to.
    Param("output_dir", "outputs", "folder for output_<test_scene_num>.yaml (relative: to the "
                                   "working directory); fixed at start", read_only=True),
    Param("execute_picks", True, "call pick_place_routine after writing the file (false: only write it)"),
    Param("service_wait", 10.0, "seconds to wait for pick_place_routine to appear", 0.0, 600.0),
    Param("pick_timeout", 120.0, "seconds after which a pick-place answer is reported overdue (it is "
                                 "still awaited), and a resumed run waits before looking", 0.1, 3600.0),
    Param("frame_id", "world", "frame the detections must be in (their header.frame_id); "
                               "frames in another are refused"),
    Param("workspace_x", [-1.0, 2.0], "[min, max] x of a plausible detection centroid, m "
                                      "(others are dropped)", -100.0, 100.0),
    Param("workspace_y", [-2.0, 2.0], "[min, max] y of a plausible detection centroid, m", -100.0, 100.0),
    Param("workspace_z", [0.0, 2.0], "[min, max] z of a plausible detection centroid, m", -100.0, 100.0),
    Param("turn_to_look", [], "yaws (rad, + turns left) to turn the robot to and look from before "
                              "planning, in order, e.g. [1.57, -1.57, 0.0]; [] looks without turning",
          -3.1416, 3.1416, type=NUMBERS),
    Param("look_frames", 15, "frames after arriving at a yaw after which its view counts as empty "
                             "(no stable label set)", 1, 1000),
    Param("map_wait", 3.0, "seconds to wait, after excluding a pick's target from the collision map, "
                           "for the map without it (0: do not exclude)", 0.0, 60.0),
    Param("merge_distance", 0.05, "detections of two views whose centroids are this close are one "
                                  "object, m", 0.0, 1.0),
    Param("model", "default", "classifier model whose labels the pick list must use ('default': "
                              "the shipped model, '' skips the check)"),
    # The task's data, not settings: they come from params files, so the code's values are
    # empty, and the node reports what is missing (see PickSequence.start).
    Param("test_scene_num", 0, "scene number written to output_N.yaml and sent with each request "
                               "(from --params-file config/pick_list_N.yaml; 0: not set)", 0, 2**31 - 1),
    Param("pick_list.objects", [], "objects to pick, in order (from --params-file "
                                   "config/pick_list_N.yaml)", type=STRINGS),
    Param("pick_list.groups", [], "group (dropbox colour) of each pick-list object", type=STRINGS),
    Param("dropbox.arms", [], "arm serving each dropbox: left or right (from --params-file "
                              "config/dropbox.yaml)", type=STRINGS),
    Param("dropbox.groups", [], "group (colour) of each dropbox", type=STRINGS),
    Param("dropbox.positions", [], "x, y, z of each dropbox in frame_id, m, flattened in the "
                                   "order of dropbox.arms", -100.0, 100.0, type=NUMBERS),
]


class MoverNode(Node):
    """The I/O of a PickSequence: it turns messages, answers and timer ticks into the
    sequence's events and carries out the actions they return."""

    def __init__(self, **kwargs):
        super().__init__("mover_node", **kwargs)
        declare_all(self, PARAMETERS, check_settings)
        # A run reads the values again on every ~/run: a change needs checking only.
        on_set(self, PARAMETERS, check_settings, lambda values: None)
        self.diagnostics = NodeDiagnostics(self, "pick and place", input_topic="pr2/detected_objects",
                                           state=self.diagnostic_state, values=self.diagnostic_values)
        self.warn = ThrottledWarning(self, report=self.diagnostics.problem)
        self.refused_frames: set[str] = set()

        self.client = self.create_client(PickPlace, "pick_place_routine")
        self.service_name = self.resolve_service_name("pick_place_routine")  # as messages name it
        self.report_pub = self.create_publisher(String, "pr2/mover/report", qos.LATCHED)
        self.create_subscription(DetectedObjectArray, "pr2/detected_objects", self.on_detections, qos.DETECTIONS)
        # The course's world_joint_controller and joint_state_broadcaster (default QoS).
        self.turn_pub = self.create_publisher(Float64, "pr2/world_joint_controller/command", 10)
        self.create_subscription(JointState, "joint_states", self.on_joint_states, 10)
        # The collision map: the target's cluster out before each pick (see the docstring).
        self.exclude_pub = self.create_publisher(PointCloud2, "pr2/collision_map/exclude", 10)
        self.create_subscription(PointCloud2, "pr2/collision_map/points", self.on_map, qos.LATCHED)
        self.create_subscription(PickReport, "pr2/sim/pick_report", self.on_pick_report, qos.DETECTIONS)
        self.create_service(Trigger, "~/run", self.on_run)

        self.settings = parameter_values(self, PARAMETERS)
        self.sequence = PickSequence(run_settings(self.settings), self.service_name)
        self.act(self.sequence.start(time.monotonic(), resume=True))
        self.create_timer(0.1, self.tick)

    def on_run(self, request, response):
        self.settings = parameter_values(self, PARAMETERS)
        self.sequence = PickSequence(run_settings(self.settings), self.service_name)
        self.act(self.sequence.start(time.monotonic(), resume=False))
        response.success = self.sequence.phase is not Phase.ERROR
        response.message = self.sequence.error or "waiting for stable detections"
        return response

    # --- events ----------------------------------------------------------------
    def on_detections(self, msg: DetectedObjectArray) -> None:
        self.diagnostics.frame()
        if not self.sequence.wants_detections:
            return
        frame = msg.header.frame_id
        if frame != self.settings["frame_id"]:
            refusal = (f"refusing detections in frame '{frame}': poses in it are not in the "
                       f"'{self.settings['frame_id']}' frame the pick-place service takes (set "
                       f"frame_id if that is intended)")
            # Logged once per frame id (it will not change by itself); on /diagnostics every time.
            self.diagnostics.problem("frame", refusal, dropped=True)
            if frame not in self.refused_frames:
                self.refused_frames.add(frame)
                self.get_logger().warning(f"{refusal}; this is not repeated for '{frame}'")
            return
        workspace = tuple(self.settings[f"workspace_{axis}"] for axis in "xyz")
        detections, clouds = [], {}
        for o in msg.objects:
            if not o.label:
                continue
            detection = Detection(o.label, o.confidence, (o.centroid.x, o.centroid.y, o.centroid.z),
                                  points=int(o.cloud.width) * int(o.cloud.height))
            problem = implausible(detection, workspace)
            if problem:
                self.warn("implausible", f"dropping an implausible detection: {problem}", dropped=True)
            else:
                detections.append(detection)
                clouds[detection] = o.cloud
        self.act(self.sequence.detections(detections, clouds, stamp_ns(msg.header.stamp), time.monotonic()))

    def on_joint_states(self, msg: JointState) -> None:
        if WORLD_JOINT in msg.name:
            self.sequence.joint_state(msg.position[list(msg.name).index(WORLD_JOINT)], stamp_ns(msg.header.stamp))

    def on_map(self, msg: PointCloud2) -> None:
        self.act(self.sequence.collision_map(stamp_ns(msg.header.stamp), time.monotonic()))

    def on_pick_report(self, msg: PickReport) -> None:
        try:
            result = pick_result_from_msg(msg)
        except ValueError as error:
            self.warn("pick report", f"ignoring a malformed pick report on {msg.object_name!r}: {error}",
                      dropped=True)
            return
        self.act(self.sequence.pick_report(msg.object_name, result))

    def on_pick_answer(self, request: PickRequest, future: Future) -> None:
        answer = future.result()
        success = answer is not None and bool(answer.success)
        self.act(self.sequence.pick_answered(request, success, time.monotonic()))

    def tick(self) -> None:
        self.act(self.sequence.tick(time.monotonic(), self.get_clock().now().nanoseconds,
                                    service_ready=self.client.service_is_ready(),
                                    map_listening=self.exclude_pub.get_subscription_count() > 0))

    # --- actions -----------------------------------------------------------------
    def act(self, actions: list[Action]) -> None:
        for action in actions:
            match action:
                case CommandYaw(yaw):
                    self.turn_pub.publish(Float64(data=yaw))
                case ExcludeFromMap(cloud, stamp):
                    cloud.header.stamp = Time(nanoseconds=stamp).to_msg()
                    self.exclude_pub.publish(cloud)
                case SendPick(request):
                    # Should ~/run start another run meanwhile, that run ignores the answer.
                    future = self.client.call_async(to_service_request(request))
                    future.add_done_callback(lambda done: self.on_pick_answer(request, done))
                case PublishReport(document):
                    self.report_pub.publish(String(data=yaml.safe_dump(document, sort_keys=False)))
                # One call site per level: rclpy's logger refuses a call site whose severity changes.
                case Log(LogLevel.INFO, text):
                    self.get_logger().info(text)
                case Log(LogLevel.WARNING, text):
                    self.get_logger().warning(text)
                case Log(LogLevel.ERROR, text):
                    self.get_logger().error(text)
                case ReportProblem(kind, text):
                    self.warn(kind, text)

    # --- diagnostics -------------------------------------------------------------
    def diagnostic_state(self):
        """(level, message) of the run for /diagnostics: ERROR with the reason it stopped."""
        return (ERROR if self.sequence.phase is Phase.ERROR else OK), self.sequence.describe()

    def diagnostic_values(self):
        return [("state", self.sequence.phase.value), ("test_scene_num", self.sequence.settings.test_scene_num),
                ("picks succeeded", self.sequence.succeeded), ("picks answered", len(self.sequence.answers))]


def run_settings(values: dict) -> RunSettings:
    """A run's settings from the parameters' values."""
    return RunSettings(
        test_scene_num=values["test_scene_num"], pick_objects=tuple(values["pick_list.objects"]),
        pick_groups=tuple(values["pick_list.groups"]), dropbox_arms=tuple(values["dropbox.arms"]),
        dropbox_groups=tuple(values["dropbox.groups"]), dropbox_positions=tuple(values["dropbox.positions"]),
        model=values["model"], output_dir=values["output_dir"], stable_frames=values["stable_frames"],
        execute_picks=values["execute_picks"], service_wait=values["service_wait"],
        pick_timeout=values["pick_timeout"], map_wait=values["map_wait"],
        turn_to_look=tuple(values["turn_to_look"]), look_frames=values["look_frames"],
        merge_distance=values["merge_distance"])


def pick_result_from_msg(msg: PickReport) -> PickResult:
    """The PickResult a PickReport carries; ValueError when it is not a consistent one."""
    if len(msg.touched_arm_bodies) != len(msg.touched_other_bodies):
        raise ValueError(f"{len(msg.touched_arm_bodies)} touched arm bodies but "
                         f"{len(msg.touched_other_bodies)} other bodies")
    result = PickResult(PickReason(msg.reason), msg.message,
                        tuple(zip(msg.touched_arm_bodies, msg.touched_other_bodies)))
    if result.success != msg.success:
        raise ValueError(f"success is {msg.success} with reason {result.reason.name}")
    return result


def check_settings(values: dict) -> dict:
    """The values, once the checks a descriptor cannot make pass (ValueError naming them)."""
    for axis in "xyz":
        name = f"workspace_{axis}"
        if len(values[name]) != 2:
            raise ValueError(f"{name} must be [min, max], got {list(values[name])}")
        check_interval(*values[name], name)
    return values


def to_service_request(request: PickRequest) -> PickPlace.Request:
    msg = PickPlace.Request()
    msg.test_scene_num.data = request.test_scene_num
    msg.object_name.data = request.object_name
    msg.arm_name.data = request.arm_name
    (msg.pick_pose.position.x, msg.pick_pose.position.y, msg.pick_pose.position.z) = request.pick_position
    (msg.place_pose.position.x, msg.place_pose.position.y, msg.place_pose.position.z) = request.place_position
    return msg


def main(args=None) -> int:
    return spin_node(MoverNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
