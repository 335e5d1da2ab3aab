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
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from pr2_perception.ros import qos
from pr2_perception.ros.params import ParamSpec, declare_parameters, file_defaults, parameter_values
from pr2_perception.ros.process import spin_node
from pr2_perception.pick_plan import (
    Detection, StableLabels, check_pick_list, make_dropboxes, make_pick_list, plan_picks, write_output,
)
from pr2_perception_interfaces.msg import DetectedObjectArray
from pr2_perception_interfaces.srv import PickPlace

SPECS = [
    ParamSpec("stable_frames", "consecutive frames with the same label set before acting", 1, 100),
    ParamSpec("output_dir", "folder for output_<test_scene_num>.yaml"),
    ParamSpec("execute_picks", "call /pick_place_routine after writing the file"),
    ParamSpec("service_wait", "seconds to wait for /pick_place_routine to appear", 0.0, 600.0),
    ParamSpec("pick_timeout", "seconds to wait for each pick-place answer", 0.1, 3600.0),
    ParamSpec("model", "classifier model whose labels the pick list must use ('' skips the check)"),
]
DROPBOX_SPECS = [
    ParamSpec("dropbox.arms", "arm serving each dropbox: left or right"),
    ParamSpec("dropbox.groups", "group (colour) of each dropbox"),
    ParamSpec("dropbox.positions", "x, y, z of each dropbox, flattened in the order of dropbox.arms"),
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
        declare_parameters(self, SPECS, file_defaults("mover_node", "mover.yaml"))
        declare_parameters(self, DROPBOX_SPECS, {
            f"dropbox.{k}": v for k, v in file_defaults("mover_node", "dropbox.yaml")["dropbox"].items()})
        self.declare_parameter("test_scene_num", 0, ParameterDescriptor(
            description="scene number written to output_N.yaml and sent with each request"))
        for name in ("pick_list.objects", "pick_list.groups"):
            self.declare_parameter(name, [""], ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING_ARRAY,
                description="the pick list, from --params-file config/pick_list_N.yaml"))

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
            values = parameter_values(self, SPECS + DROPBOX_SPECS)
            self.settings = values
            self.scene = int(self.get_parameter("test_scene_num").value)
            objects = [o for o in self.get_parameter("pick_list.objects").value if o]
            groups = [g for g in self.get_parameter("pick_list.groups").value if g]
            if self.scene < 1:
                raise ValueError("test_scene_num is not set: pass --params-file config/pick_list_N.yaml")
            self.pick_list = make_pick_list(objects, groups)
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
