"""mover_node: detections + pick list -> output_N.yaml and one pick-place request per object.

Subscribes /pr2/detected_objects. Once the label set has been the same for
`stable_frames` frames it matches detections to the pick list, writes
output_<scene>.yaml (atomically), then calls /pick_place_routine for each
object in pick-list order, one at a time. `~/run` (std_srvs/Trigger) runs the
whole sequence again.
"""
from __future__ import annotations

import time
from collections import deque
from pathlib import Path

import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String
from std_srvs.srv import Trigger

from pr2_perception.ros import qos
from pr2_perception.ros.params import Param, declare_all, on_set, parameter_values
from pr2_perception.ros.process import spin_node
from pr2_perception.pick_plan import (
    Detection, StableLabels, check_pick_list, make_dropboxes, make_pick_list, plan_picks, write_output,
)
from pr2_perception_interfaces.msg import DetectedObjectArray
from pr2_perception_interfaces.srv import PickPlace

STRINGS, NUMBERS = Parameter.Type.STRING_ARRAY, Parameter.Type.DOUBLE_ARRAY
PARAMETERS = [
    Param("stable_frames", 3, "consecutive frames with the same label set before acting", 1, 100),
    Param("output_dir", "outputs", "folder for output_<test_scene_num>.yaml (relative: to the "
                                   "working directory)"),
    Param("execute_picks", True, "call /pick_place_routine after writing the file (false: only write it)"),
    Param("service_wait", 10.0, "seconds to wait for /pick_place_routine to appear", 0.0, 600.0),
    Param("pick_timeout", 120.0, "seconds to wait for each pick-place answer", 0.1, 3600.0),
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
        declare_all(self, PARAMETERS)
        # configure() reads the values again on every ~/run: a change needs checking only.
        on_set(self, PARAMETERS, dict, lambda values: None)

        self.client = self.create_client(PickPlace, "/pick_place_routine")
        self.report_pub = self.create_publisher(String, "/pr2/mover/report", qos.LATCHED)
        self.create_subscription(DetectedObjectArray, "/pr2/detected_objects", self.on_detections, qos.DETECTIONS)
        self.create_service(Trigger, "~/run", self.on_run)
        self.create_timer(0.1, self.tick)

        self.results: list[tuple[str, str, bool | None]] = []  # (object, arm, success; None = not answered)
        self.output_path: Path | None = None
        self.missing: list[str] = []
        self.error: str | None = None
        self.state = "idle"
        self.configure()

    # --- configuration -------------------------------------------------------
    def configure(self) -> None:
        """Validate the pick list and dropboxes; on error, report it and do nothing else."""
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
        except (ValueError, FileNotFoundError) as error:
            self.fail(str(error))
            return
        self.state = "waiting"
        self.get_logger().info(
            f"scene {self.scene}: waiting for {values['stable_frames']} stable frames to pick "
            + ", ".join(item.name for item in self.pick_list))

    def fail(self, reason: str) -> None:
        self.error = reason
        self.state = "error"
        self.get_logger().error(reason)
        self.report_pub.publish(String(data=self.report_yaml()))

    def on_run(self, request, response):
        self.results, self.missing, self.output_path = [], [], None
        self.configure()
        response.success = self.state == "waiting"
        response.message = self.error or "waiting for stable detections"
        return response

    # --- detections ----------------------------------------------------------
    def on_detections(self, msg: DetectedObjectArray) -> None:
        if self.state != "waiting":
            return
        labels = [o.label for o in msg.objects if o.label]
        if not self.stability.update(labels):
            return
        detections = [Detection(o.label, o.confidence, (o.centroid.x, o.centroid.y, o.centroid.z))
                      for o in msg.objects if o.label]
        requests, self.missing = plan_picks(self.scene, self.pick_list, self.dropboxes, detections)
        for name in self.missing:
            self.get_logger().warning(f"pick-list object '{name}' was not recognised in the scene")
        path = Path(self.settings["output_dir"]) / f"output_{self.scene}.yaml"
        try:
            self.output_path = write_output(path, requests)
        except OSError as error:
            self.fail(f"could not write {path}: {error}")
            return
        self.get_logger().info(f"wrote {path} with {len(requests)} of {len(self.pick_list)} objects")
        if not self.settings["execute_picks"]:
            self.finish()
            return
        self.queue = deque(requests)
        self.state = "picking"
        self.current = None
        self.wait_started = time.monotonic()

    # --- pick-place requests, one at a time ---------------------------------
    def tick(self) -> None:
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
                    self.fail("service /pick_place_routine is not available (is tabletop_sim running?); "
                              f"{len(self.queue)} picks not sent, {self.output_path} was written")
                return
            request = self.queue.popleft()
            self.current = (request, self.client.call_async(to_service_request(request)), time.monotonic())
            self.get_logger().info(f"picking {request.object_name} with the {request.arm_name} arm")
            return
        request, future, started = self.current
        if future.done():
            success = bool(future.result().success) if future.result() is not None else False
            self.results.append((request.object_name, request.arm_name, success))
            if success:
                self.get_logger().info(f"pick-place of {request.object_name}: success")
            else:
                self.get_logger().warning(f"pick-place of {request.object_name}: FAILED")
            self.current = None
            self.wait_started = time.monotonic()
        elif time.monotonic() - started > self.settings["pick_timeout"]:
            self.client.remove_pending_request(future)
            self.results.append((request.object_name, request.arm_name, None))
            self.get_logger().error(f"pick-place of {request.object_name}: no answer within "
                                    f"{self.settings['pick_timeout']} s")
            self.current = None
            self.wait_started = time.monotonic()

    def finish(self) -> None:
        self.state = "done"
        done = sum(1 for *_, ok in self.results if ok)
        summary = (f"scene {self.scene}: {len(self.pick_list) - len(self.missing)}/{len(self.pick_list)} "
                   f"recognised, {done} picks succeeded; output {self.output_path}")
        if self.missing:
            summary += f"; not found: {', '.join(self.missing)}"
        self.get_logger().info(summary)
        self.report_pub.publish(String(data=self.report_yaml()))

    def report_yaml(self) -> str:
        """The outcome as YAML on /pr2/mover/report, for people and for the demo's scorecard."""
        return yaml.safe_dump({
            "test_scene_num": self.scene,
            "state": self.state,
            "error": self.error,
            "output": str(self.output_path) if self.output_path else None,
            "not_found": list(self.missing),
            "picks": [{"object": name, "arm": arm, "success": ok} for name, arm, ok in self.results],
        }, sort_keys=False)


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
