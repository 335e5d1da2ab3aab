"""classifier_node: clusters -> labelled objects.

pr2/clusters -> colour + surface-normal histograms -> SVM ->
  pr2/detected_objects (DetectedObjectArray: label, confidence, centroid, cloud),
  pr2/detections_3d (vision_msgs Detection3DArray: the same objects with their boxes),
  pr2/object_markers (MarkerArray: a box and a text label for each object)
    (these two for viewers: built, boxes included, only while someone subscribes),
  pr2/classifier/timing (StageTimes)
Names are relative (they resolve under the node's namespace); status on /diagnostics
(ERROR while there is no usable model).

The camera position that surface normals face and the occlusion test looks from (the
viewpoint) is the origin of `camera_frame` in the clusters' frame, looked up on tf at each
frame's stamp, so it follows a robot that turns or drives; with `camera_frame` empty, or
while tf has no such transform (a throttled warning says why), it is the fixed `viewpoint`.

With `camera_info_topic` set, the camera's CameraInfo and the pose of its optical frame
(the CameraInfo's frame_id, on tf at the clusters' stamp) say where the image's edges lie:
a cluster at an edge may be only part of its object, and its size counts only as a lower
bound (`occlusion.cut_by_image_edge`). Until both are known, or with the topic empty, no
cluster is taken as cut.

Without a usable model (none trained yet, a damaged file, features that do
not match) every object is published as 'unknown' with confidence 0, with a
warning repeated every few seconds. A malformed or colourless cluster cloud
is left out of the output with a warning; the rest of the frame goes on.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

from rclpy.node import Node
from sensor_msgs.msg import CameraInfo
from vision_msgs.msg import Detection3DArray
from visualization_msgs.msg import MarkerArray

from pr2_perception.ros import intra_process, qos
from pr2_perception.boxes import oriented_box
from pr2_perception.classifier import UNKNOWN_LABEL, ModelError, ModelNotFoundError, load_model
from pr2_perception.occlusion import CameraImage
from pr2_perception.ros.detections import box_quaternion, detections_3d
from pr2_perception.ros.markers import object_markers
from pr2_perception.ros.diagnostics import ERROR, NodeDiagnostics, StageClock, ThrottledWarning, guarded
from pr2_perception.ros.params import Param, declare_pipeline_parameters
from pr2_perception.ros.process import spin_node
from pr2_perception.ros.tf_listener import TransformListener, frame_name, stamp_seconds
from pr2_perception.transforms import TransformBuffer, TransformError
from pr2_perception.paths import resolve_data_path
from pr2_perception.pipeline import ClassifierParams, recognise, warm_up
from pr2_perception.ros.pointcloud2 import has_colour, msg_to_cloud
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray, StageTimes

INPUT_TOPIC = "pr2/clusters"

# The node's own parameter; the pipeline's are ClassifierParams' fields (pipeline.py).
CAMERA_FRAME = Param("camera_frame", "", "the camera's tf frame: its origin, looked up at each "
                                         "frame's stamp, is the viewpoint; '' = the fixed viewpoint")

# A camera's CameraInfo comes with each of its frames; a clusters frame this long after the
# subscription with none yet received gets a warning (the topic is likely misnamed).
CAMERA_INFO_GRACE_S = 5.0
CAMERA_INFO_TOPIC = Param("camera_info_topic", "", "the camera's CameraInfo topic: clusters at the "
                                                   "image's edge are partial views; '' = not known")


@dataclass(frozen=True)
class ClassifierSettings:
    core: ClassifierParams
    camera_frame: str  # '' for the fixed viewpoint
    camera_info_topic: str  # '' when the image's edges are not known


class ClassifierNode(Node):
    def __init__(self, **kwargs):
        super().__init__("classifier_node", **kwargs)
        settings = declare_pipeline_parameters(
            self, "classifier_node", self.set_params, own=[CAMERA_FRAME, CAMERA_INFO_TOPIC],
            settings=lambda core, values: ClassifierSettings(
                core, frame_name(values[CAMERA_FRAME.name]), values[CAMERA_INFO_TOPIC.name].strip()))
        warm_up()
        # Without a model the node runs but recognises nothing: that is an ERROR, not bad input.
        self.diagnostics = NodeDiagnostics(
            self, "recognition", input_topic=INPUT_TOPIC,
            state=lambda: (ERROR, self.model_problem) if self.model is None else None)
        self.warn = ThrottledWarning(self, report=self.diagnostics.problem)
        self.model = None
        self.model_problem = ""
        self.transforms = TransformBuffer()
        self.tf_listener: TransformListener | None = None  # started when a camera needs tf
        self.camera_info: CameraInfo | None = None  # the newest, while camera_info_topic is set
        self.camera_info_subscription: qos.AnyReliabilitySubscription | None = None
        self.camera_info_since = 0.0  # when it was subscribed
        self.set_params(settings)
        self.objects_pub = self.create_publisher(DetectedObjectArray, "pr2/detected_objects", qos.CLOUD)
        self.markers_pub = self.create_publisher(MarkerArray, "pr2/object_markers", qos.DETECTIONS)
        self.detections_pub = self.create_publisher(Detection3DArray, "pr2/detections_3d", qos.DETECTIONS)
        self.timing_pub = self.create_publisher(StageTimes, "pr2/classifier/timing", qos.DETECTIONS)
        # Messages name topics as resolved (under the namespace, after remapping).
        # In a container, the clusters come from cluster_node with their clouds decoded.
        self.input_topic = intra_process.Subscription(
            self, DetectedObjectArray, INPUT_TOPIC, self.on_clusters, qos.CLOUD,
            on_payload=self.on_clusters_frame).topic_name

    def destroy_node(self):
        intra_process.release(self)
        if self.tf_listener is not None:
            self.tf_listener.close()
        return super().destroy_node()

    def with_viewpoint(self, params, header):
        """``params`` with the camera's position at ``header``'s stamp as the viewpoint, in
        the clusters' frame (``header.frame_id``); ``params`` unchanged without a camera_frame
        or while tf has no transform for it."""
        camera = self.camera_frame
        if not camera:
            return params
        try:
            pose = self.transforms.lookup(frame_name(header.frame_id), camera, stamp_seconds(header.stamp))
        except TransformError as error:
            self.warn("viewpoint", f"no pose of the camera frame '{camera}' for the clusters on "
                                   f"{self.input_topic} ({error}): normals face the fixed viewpoint "
                                   f"{list(params.viewpoint)}; publish the camera on /tf or set "
                                   f"camera_frame to ''")
            return params
        return dataclasses.replace(params, viewpoint=[float(v) for v in pose[:3, 3]])

    def camera_image(self, header) -> CameraImage | None:
        """Where the newest CameraInfo's image lies in the clusters' frame at ``header``'s
        stamp; None without one, or while tf has no pose for its frame (a throttled warning)."""
        if self.camera_info_subscription is None:  # camera_info_topic ''
            return None
        info = self.camera_info
        if info is None:
            if time.monotonic() - self.camera_info_since > CAMERA_INFO_GRACE_S:
                self.warn("camera info", f"no CameraInfo on {self.camera_info_subscription.topic} "
                                          f"since it was subscribed: no cluster is taken as cut by "
                                          f"the image's edge; check camera_info_topic, or set it to ''")
            return None
        try:
            pose = self.transforms.lookup(frame_name(header.frame_id), frame_name(info.header.frame_id),
                                          stamp_seconds(header.stamp))
            return CameraImage.from_k(info.width, info.height, info.k, pose)
        except (TransformError, ValueError) as error:
            self.warn("camera image", f"no image edges for the clusters on {self.input_topic} "
                                      f"({error}): no cluster is taken as cut by the image's edge; "
                                      f"publish the camera's optical frame on /tf and a valid "
                                      f"CameraInfo, or set camera_info_topic to ''")
            return None

    def set_camera_info_topic(self, topic: str) -> None:
        if self.camera_info_subscription is not None:
            if self.camera_info_subscription.topic == topic:
                return
            self.destroy_subscription(self.camera_info_subscription.subscription)
            self.camera_info_subscription, self.camera_info = None, None
        if topic:
            # A camera driver publishes it best effort (sensor QoS), a simulator maybe reliable.
            self.camera_info_subscription = qos.AnyReliabilitySubscription(
                self, CameraInfo, topic, self.on_camera_info)
            self.camera_info_since = time.monotonic()

    def on_camera_info(self, msg: CameraInfo) -> None:
        self.camera_info = msg

    def set_params(self, settings: ClassifierSettings) -> None:
        """Install new settings; (re)load the model when its path or the features changed."""
        old = getattr(self, "params", None)
        self.params, self.camera_frame = settings.core, settings.camera_frame
        params = settings.core
        # A fixed viewpoint without image edges needs no tf.
        if (self.camera_frame or settings.camera_info_topic) and self.tf_listener is None:
            self.tf_listener = TransformListener(self, self.transforms, self.warn)
        self.set_camera_info_topic(settings.camera_info_topic)
        if old is None or old.model_path != params.model_path or old.feature_config != params.feature_config:
            self.load(params)

    def load(self, params) -> None:
        path = resolve_data_path(params.model_path)
        try:
            self.model = load_model(path, params.feature_config)
        except (ModelNotFoundError, ModelError) as error:
            self.model = None
            self.model_problem = f"{error}; objects are labelled '{UNKNOWN_LABEL}'"
            self.warn.reset("model")  # a new problem is reported at once
            self.warn("model", self.model_problem)
            return
        self.model_problem = ""
        self.get_logger().info(f"loaded {path}: {len(self.model.labels)} labels ({', '.join(self.model.labels)})")

    @guarded(INPUT_TOPIC)
    def on_clusters_frame(self, frame: intra_process.ClustersFrame) -> None:
        """Clusters handed over in this process: their clouds are already decoded."""
        kept = [(obj, cluster) for obj, cluster in zip(frame.msg.objects, frame.clusters) if len(cluster)]
        self.classify(frame.msg, [c for _, c in kept], [o for o, _ in kept], StageClock())

    @guarded(INPUT_TOPIC)
    def on_clusters(self, msg: DetectedObjectArray) -> None:
        clock = StageClock()
        clusters, kept = [], []
        with clock("decode"):
            for index, obj in enumerate(msg.objects):
                if not has_colour(obj.cloud):
                    self.warn("colour", f"leaving out object {index} of a frame on {self.input_topic}: "
                                        f"its cloud has no colour, which recognition needs", dropped=True)
                    continue
                try:
                    cluster = msg_to_cloud(obj.cloud)
                except ValueError as error:
                    self.warn("malformed", f"leaving out object {index} of a frame on "
                                           f"{self.input_topic}: {error}", dropped=True)
                    continue
                if len(cluster):
                    clusters.append(cluster)
                    kept.append(obj)
        self.classify(msg, clusters, kept, clock)

    def classify(self, msg: DetectedObjectArray, clusters, kept, clock: StageClock) -> None:
        params, model = self.with_viewpoint(self.params, msg.header), self.model
        if model is None and clusters:
            self.warn("model", self.model_problem)
        image = self.camera_image(msg.header) if model is not None and clusters else None
        labels, confidences, core_times = recognise(clusters, model, params, image)
        clock.add({name: seconds * 1000.0 for name, seconds in core_times.items()})
        out = DetectedObjectArray(header=msg.header)
        for obj, label, confidence in zip(kept, labels, confidences):
            # The cluster's cloud goes out as it came in: no re-encoding.
            out.objects.append(DetectedObject(label=label, confidence=float(confidence),
                                              centroid=obj.centroid, cloud=obj.cloud))
        # The boxes are for the viewers' topics only: fitted while someone listens to one
        # (both are volatile, so a new listener just gets the next frame).
        with_3d = self.detections_pub.get_subscription_count() > 0
        with_markers = self.markers_pub.get_subscription_count() > 0
        boxes = quaternions = None
        if with_3d or with_markers:
            with clock("boxes"):
                # About the working frame's z, the support surface's normal. One box per
                # published object: `clusters` and `out.objects` go in step.
                boxes = [oriented_box(cluster.xyz) for cluster in clusters]
                quaternions = [box_quaternion(box) for box in boxes]  # once for both topics
        with clock("publish"):
            self.objects_pub.publish(out)
            if with_3d:
                self.detections_pub.publish(detections_3d(out, boxes, quaternions))
            if with_markers:
                self.markers_pub.publish(object_markers(out, boxes, quaternions))
        self.timing_pub.publish(clock.message(msg.header, self.get_name(), len(msg.objects), len(out.objects)))
        self.diagnostics.frame(clock)
        self.get_logger().debug(f"{', '.join(labels) or 'nothing'} in {clock.summary()}")


def main(args=None) -> int:
    return spin_node(ClassifierNode, args)
