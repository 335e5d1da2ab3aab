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
and waits up to `map_wait` s for a pr2/collision_map/points stamped after it, then asks
(with no map node listening, it asks at once). The simulator's pick reports
(pr2/sim/pick_report, YAML, when there is one) give each pick's arm contacts for the report.

Each pick's answer is journaled (output_N.picks.yaml beside output_N.yaml, written
atomically): a mover killed mid-run and started again resumes, neither asking again for
an object already placed nor writing an output with fewer entries. A finished run (or
`~/run`) removes the journal.
"""
from __future__ import annotations

import math
import time
from collections import deque
from pathlib import Path

import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from pr2_perception.checks import check_interval
from pr2_perception.ros import qos
from pr2_perception.ros.diagnostics import ERROR, OK, NodeDiagnostics, ThrottledWarning
from pr2_perception.ros.params import Param, declare_all, on_set, parameter_values
from pr2_perception.ros.process import spin_node
from pr2_pick_place.look_around import LookAround
from pr2_pick_place.pick_plan import (
    Detection, PickJournal, StableLabels, check_pick_list, implausible, make_dropboxes, make_pick_list,
    merge_requests, plan_picks, read_output, write_output,
)
from pr2_perception_interfaces.msg import DetectedObjectArray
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
    Param("pick_timeout", 120.0, "seconds to wait for each pick-place answer", 0.1, 3600.0),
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
    # empty, and the node reports what is missing (see configure).
    Param("test_scene_num", 0, "scene number written to output_N.yaml and sent with each request "
                               "(from --params-file config/pick_list_N.yaml; 0: not set)", 0, 2**31 - 1),
    Param("pick_list.objects", [], "objects to pick, in order (from --params-file "
                                   "config/pick_list_N.yaml)", type=STRINGS),
    Param("pick_list.groups", [], "group (dropbox colour) of each pick-list object", type=STRINGS),
    Param("dropbox.arms", [], "arm serving each dropbox: left or right (from --params-file "
                              "config/dropbox.yaml)", type=STRINGS),
    Param("dropbox.groups", [], "group (colour) of each dropbox", type=STRINGS),
    Param("dropbox.positions", [], "x, y, z of each dropbox in the world frame, m, flattened in the "
                                   "order of dropbox.arms", -100.0, 100.0, type=NUMBERS),
]


def known_labels(model_setting: str):
    """The labels of the configured classifier, or None when the check is off or impossible."""
    if not model_setting:
        return None
    from pr2_perception.classifier import load_model
    from pr2_perception.paths import resolve_data_path
    from pr2_perception.pipeline import ClassifierParams

    path = ClassifierParams().model_path if model_setting == "default" else model_setting
    return load_model(resolve_data_path(path)).labels


class MoverNode(Node):
    def __init__(self, **kwargs):
        super().__init__("mover_node", **kwargs)
        declare_all(self, PARAMETERS, check_settings)
        # configure() reads the values again on every ~/run: a change needs checking only.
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
        self.look: LookAround | None = None
        self.turned_at = 0.0
        # The collision map: the target's cluster out before each pick (see the docstring).
        self.exclude_pub = self.create_publisher(PointCloud2, "pr2/collision_map/exclude", 10)
        self.create_subscription(PointCloud2, "pr2/collision_map/points", self.on_map, qos.LATCHED)
        self.create_subscription(String, "pr2/sim/pick_report", self.on_pick_report, qos.DETECTIONS)
        self.map_stamp: int | None = None
        # The clouds of the detections the closed views kept (Detection -> cloud msg), and
        # label -> [(Detection, cloud msg)] of the detections the picks were planned from.
        self.view_clouds: dict = {}
        self.target_clouds: dict[str, list] = {}
        self.excluding: tuple[int, float] | None = None  # (stamp ns, monotonic) of the exclusion sent
        self.arm_contacts: dict[str, int] = {}
        self.create_service(Trigger, "~/run", self.on_run)
        self.create_timer(0.1, self.tick)

        self.results: list[tuple[str, str, bool | None]] = []  # (object, arm, success; None = not answered)
        self.output_path: Path | None = None
        self.missing: list[str] = []
        self.error: str | None = None
        self.state = "idle"
        self.journal: PickJournal | None = None
        self.configure(resume=True)

    # --- configuration -------------------------------------------------------
    def configure(self, resume: bool = False) -> None:
        """Validate the pick list and dropboxes; on error, report it and do nothing else.

        ``resume``: continue an unfinished run's journal (at start); otherwise remove it.
        """
        self.error = None
        try:
            values = parameter_values(self, PARAMETERS)
            self.settings = values
            self.scene = values["test_scene_num"]
            if self.scene < 1:
                raise ValueError("test_scene_num is not set: pass --params-file config/pick_list_N.yaml")
            self.pick_list = make_pick_list(values["pick_list.objects"], values["pick_list.groups"])
            if not values["dropbox.arms"]:
                raise ValueError("no dropboxes: pass --params-file config/dropbox.yaml")
            self.dropboxes = make_dropboxes(values["dropbox.arms"], values["dropbox.groups"],
                                            values["dropbox.positions"])
            check_pick_list(self.pick_list, self.dropboxes, known_labels(values["model"]))
            self.stability = StableLabels(values["stable_frames"])
            self.view_clouds, self.target_clouds = {}, {}  # a run's sightings are its own
            self.look = (LookAround(values["turn_to_look"], values["stable_frames"], values["look_frames"],
                                    values["merge_distance"]) if values["turn_to_look"] else None)
            self.workspace = tuple(values[f"workspace_{axis}"] for axis in "xyz")
            self.path = Path(values["output_dir"]) / f"output_{self.scene}.yaml"
            self.journal = PickJournal.for_output(self.path, self.scene)
            if not resume:
                self.journal.remove()
            elif self.journal.load():
                self.get_logger().warning(
                    f"resuming the unfinished run in {self.journal.path}: already placed "
                    f"{', '.join(sorted(self.journal.placed())) or 'nothing'} (delete the file, or "
                    f"call ~/run, to start afresh)")
        except (ValueError, FileNotFoundError, OSError) as error:
            self.fail(str(error))
            return
        self.state = "waiting"
        self.get_logger().info(
            f"scene {self.scene}: waiting for {values['stable_frames']} stable frames to pick "
            + ", ".join(item.name for item in self.pick_list)
            + (f", turning to look at yaws {list(values['turn_to_look'])} first" if self.look else ""))
        if self.look is not None:
            self.turn()

    def fail(self, reason: str) -> None:
        self.error = reason
        self.state = "error"
        self.get_logger().error(reason)
        self.report_pub.publish(String(data=self.report_yaml()))

    def on_run(self, request, response):
        self.results, self.missing, self.output_path = [], [], None
        self.arm_contacts, self.excluding = {}, None
        self.configure(resume=False)
        response.success = self.state == "waiting"
        response.message = self.error or "waiting for stable detections"
        return response

    # --- detections ----------------------------------------------------------
    def on_detections(self, msg: DetectedObjectArray) -> None:
        self.diagnostics.frame()
        if self.state != "waiting":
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
        detections, frame_clouds = [], {}
        for o in msg.objects:
            if not o.label:
                continue
            detection = Detection(o.label, o.confidence, (o.centroid.x, o.centroid.y, o.centroid.z),
                                  points=int(o.cloud.width) * int(o.cloud.height))
            problem = implausible(detection, self.workspace)
            if problem:
                self.warn("implausible", f"dropping an implausible detection: {problem}", dropped=True)
            else:
                detections.append(detection)
                frame_clouds[detection] = o.cloud
        clouds = frame_clouds
        if self.look is not None:
            if self.look.frame(detections, stamp_ns(msg.header.stamp)):
                view = self.look.views[-1]
                self.view_clouds.update({d: frame_clouds[d] for d in view.detections})
                self.get_logger().info(f"looked at yaw {view.yaw:g}: "
                                       f"{', '.join(sorted(d.label for d in view.detections)) or 'nothing'}")
                self.turn()
            if not self.look.done:
                return
            detections, clouds = self.look.merged(), self.view_clouds
        elif not self.stability.update(d.label for d in detections):
            return
        self.target_clouds = {}
        for detection in detections:
            self.target_clouds.setdefault(detection.label, []).append((detection, clouds[detection]))
        requests, _ = plan_picks(self.scene, self.pick_list, self.dropboxes, detections)
        path, placed = self.path, self.journal.placed()
        try:
            previous = read_output(path) if self.journal.picks else []
            written = merge_requests(self.pick_list, requests, previous, placed)
            self.output_path = write_output(path, written)
        except (OSError, ValueError) as error:
            self.fail(f"could not write {path}: {error}")
            return
        self.missing = [item.name for item in self.pick_list
                        if item.name not in {r.object_name for r in written}]
        for name in self.missing:
            self.get_logger().warning(f"pick-list object '{name}' was not recognised in the scene")
        self.get_logger().info(f"wrote {path} with {len(written)} of {len(self.pick_list)} objects")
        self.results = [entry for entry in self.journal.picks if entry[0] in placed]
        if not self.settings["execute_picks"]:
            self.finish()
            return
        self.queue = deque(r for r in requests if r.object_name not in placed)
        self.state = "picking"
        self.current = None
        self.wait_started = time.monotonic()

    # --- turning to look -----------------------------------------------------
    def turn(self) -> None:
        """Command the world joint to the view's yaw (nothing once every view is taken)."""
        if self.look is not None and not self.look.done:
            self.turn_pub.publish(Float64(data=float(self.look.yaw)))
            self.turned_at = time.monotonic()

    def on_joint_states(self, msg: JointState) -> None:
        if self.state != "waiting" or self.look is None or WORLD_JOINT not in msg.name:
            return
        self.look.joint_state(msg.position[list(msg.name).index(WORLD_JOINT)], stamp_ns(msg.header.stamp))

    # --- pick-place requests, one at a time ---------------------------------
    def tick(self) -> None:
        if self.state == "waiting" and self.look is not None and not self.look.arrived \
                and time.monotonic() - self.turned_at > 1.0:
            self.turn()  # again: a command sent before the controller subscribed is lost
        if self.state != "picking":
            return
        if self.current is None:
            if not self.queue:
                self.finish()
                return
            if not self.client.service_is_ready():
                if time.monotonic() - self.wait_started > self.settings["service_wait"]:
                    for request in self.queue:
                        self.results.append((request.object_name, request.arm_name, None))
                    self.fail(f"service {self.service_name} is not available (is tabletop_sim running?); "
                              f"{len(self.queue)} picks not sent, {self.output_path} was written")
                return
            if self.excluding is None and self.exclude(self.queue[0]):
                return
            if self.excluding is not None:
                stamp, sent = self.excluding
                if (self.map_stamp is None or self.map_stamp < stamp) \
                        and time.monotonic() - sent < self.settings["map_wait"]:
                    return
                if self.map_stamp is None or self.map_stamp < stamp:
                    self.get_logger().warning(f"no collision map without {self.queue[0].object_name} "
                                              f"within map_wait {self.settings['map_wait']} s; asking anyway")
                self.excluding = None
            request = self.queue.popleft()
            self.current = (request, self.client.call_async(to_service_request(request)), time.monotonic())
            self.get_logger().info(f"picking {request.object_name} with the {request.arm_name} arm")
            return
        request, future, started = self.current
        if future.done():
            success = bool(future.result().success) if future.result() is not None else False
            self.answered(request, success)
            if success:
                self.get_logger().info(f"pick-place of {request.object_name}: success")
            else:
                self.get_logger().warning(f"pick-place of {request.object_name}: FAILED")
            self.current = None
            self.wait_started = time.monotonic()
        elif time.monotonic() - started > self.settings["pick_timeout"]:
            self.client.remove_pending_request(future)
            self.answered(request, None)
            self.get_logger().error(f"pick-place of {request.object_name}: no answer within "
                                    f"{self.settings['pick_timeout']} s")
            self.current = None
            self.wait_started = time.monotonic()

    # --- the collision map -------------------------------------------------
    def on_map(self, msg: PointCloud2) -> None:
        self.map_stamp = stamp_ns(msg.header.stamp)

    def exclude(self, request) -> bool:
        """Ask the map to drop the request's target: the cluster of the detection its pick
        pose came from (after turning to look, the view that saw it most completely; a view
        that caught it at the image's edge holds a part of it, and the map would keep the
        rest in the arm's way). False when there is nothing to wait for (no collision map
        node listening, map_wait 0, no cloud). A map node that has not yet published counts:
        its map would have the target in it."""
        candidates = self.target_clouds.get(request.object_name, [])
        if not candidates or not self.settings["map_wait"] or not self.exclude_pub.get_subscription_count():
            return False
        pick = request.pick_position
        _, cloud = min(candidates, key=lambda c: math.dist(c[0].centroid, pick))
        now = self.get_clock().now()
        cloud.header.stamp = now.to_msg()
        self.exclude_pub.publish(cloud)
        self.excluding = (now.nanoseconds, time.monotonic())
        return True

    def on_pick_report(self, msg: String) -> None:
        try:
            report = yaml.safe_load(msg.data)
            self.arm_contacts[str(report["object"])] = int(report["arm_contacts"])
        except (yaml.YAMLError, KeyError, TypeError, ValueError):
            self.warn("pick report", f"ignoring a malformed pick report: {msg.data[:80]!r}", dropped=True)
            return
        if self.state == "done":  # the last pick's report came after the run's: tell again
            self.report_pub.publish(String(data=self.report_yaml()))

    def answered(self, request, success: bool | None) -> None:
        """Book an answer (None: none came), in the journal first: it is what a restart trusts."""
        self.results.append((request.object_name, request.arm_name, success))
        try:
            self.journal.record(request.object_name, request.arm_name, success)
        except OSError as error:
            self.warn("journal", f"could not journal the pick of {request.object_name} in "
                                 f"{self.journal.path}: {error}; a restart would ask for it again")

    def finish(self) -> None:
        self.state = "done"
        try:
            self.journal.remove()  # the run is complete: a restart starts afresh
        except OSError as error:
            self.warn("journal", f"could not remove {self.journal.path}: {error}")
        done = sum(1 for *_, ok in self.results if ok)
        summary = (f"scene {self.scene}: {len(self.pick_list) - len(self.missing)}/{len(self.pick_list)} "
                   f"recognised, {done} picks succeeded; output {self.output_path}")
        if self.missing:
            summary += f"; not found: {', '.join(self.missing)}"
        self.get_logger().info(summary)
        self.report_pub.publish(String(data=self.report_yaml()))

    def diagnostic_state(self):
        """(level, message) of the run for /diagnostics: ERROR with the reason it stopped."""
        if self.state == "error":
            return ERROR, self.error
        if self.state == "picking":
            return OK, f"picking: {len(self.results)} answered, {len(self.queue) + 1} to go"
        if self.state == "waiting" and self.look is not None and not self.look.done:
            return OK, (f"turned to yaw {self.look.yaw:g} to look ({len(self.look.views)} of "
                        f"{len(self.look.yaws)} views taken)")
        return OK, {"waiting": "waiting for stable detections"}.get(self.state, self.state)

    def diagnostic_values(self):
        done = sum(1 for *_, ok in self.results if ok)
        return [("state", self.state), ("test_scene_num", getattr(self, "scene", 0)),
                ("picks succeeded", done), ("picks answered", len(self.results))]

    def report_yaml(self) -> str:
        """The outcome as YAML on /pr2/mover/report, for people and for the demo's scorecard."""
        return yaml.safe_dump({
            "test_scene_num": self.scene,
            "state": self.state,
            "error": self.error,
            "output": str(self.output_path) if self.output_path else None,
            "not_found": list(self.missing),
            "picks": [{"object": name, "arm": arm, "success": ok, "arm_contacts": self.arm_contacts.get(name)}
                      for name, arm, ok in self.results],
        }, sort_keys=False)


def check_settings(values: dict) -> dict:
    """The values, once the checks a descriptor cannot make pass (ValueError naming them)."""
    for axis in "xyz":
        name = f"workspace_{axis}"
        if len(values[name]) != 2:
            raise ValueError(f"{name} must be [min, max], got {list(values[name])}")
        check_interval(*values[name], name)
    return values


def stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def to_service_request(request) -> PickPlace.Request:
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
