"""tabletop_sim: the simulated PR2 and its scene, as a ROS node.

Publishes pr2/world/points (the noisy camera cloud, in the world frame or, with
``cloud_frame:=camera``, in the camera's optical frame), camera/rgb/image_raw
(sensor_msgs/Image, rgb8) and pr2/sim/ground_truth (DetectedObjectArray: each object on
the table, label = its name, centroid of its visible points, latched),
camera/rgb/camera_info and camera/pose (the optical frame's pose in the world, latched),
the camera's transforms on tf and tf_static, and serves pick_place_routine (PickPlace) and
``~/reset`` (std_srvs/Trigger: every object back at its scene pose, the arms home; refused
while a pick-place is queued or running).
Every name is relative, so ``--ros-args -r __ns:=/robot1`` puts a whole simulated robot
under /robot1 (at the root they are the course's /pr2/world/points, /pick_place_routine, ...).
tf too: tf2_ros's /tf and /tf_static at the root, /robot1/tf in a namespace, as multi-robot
setups remap them, because two simulators' identical frame names on one /tf would
overwrite each other's head pose. Its status (frame rate, render and publish times,
pick-place requests) goes to /diagnostics.

Transforms, as a robot's state publisher sends them: the camera is fixed to the head pan
link, so head_pan_link -> camera_rgb_optical_frame goes once on /tf_static (latched); the
pan joint moves (``head_pan`` at run time), so world -> head_pan_link goes on /tf with every
frame, stamped like the frame's cloud and sent before it, so that a listener looks the
cloud up at its own stamp and finds an exact sample rather than a stale or a future one.

Composed with filter_node in one perception_container (``bringup composed:=all``), the cloud
goes to the filter decoded, through the in-process hand-off, and is encoded as a
PointCloud2 only while a subscriber in another process listens.

The camera runs in threads of its own so frames keep coming while a pick-place
(which blocks the service callback until the object is in a bin) runs: one renders the next
frame while the other builds and publishes the last (pr2_sim.frame_stages).

The whole robot turns as the course's does: a std_msgs/Float64 (rad, + turns left) on
pr2/world_joint_controller/command turns the base's world joint there at
robot.WORLD_JOINT_SPEED, and joint_states (sensor_msgs/JointState, every robot joint) shows
it on the way, once a frame; the frame's camera, camera/pose and world -> head_pan_link
follow. The head also pans at run time (``ros2 param set /tabletop_sim head_pan 1.57``);
the camera pose and the world-frame cloud follow it. Your own
objects: ``-p objects_dirs:=[/home/me/my_objects]`` adds catalogue folders for scenes
(``scene:=random`` draws from the combined catalogue).

Motion planning knows the world only from perception: the latest pr2/collision_map/points (the
collision map, latched; collision_map_node) is what a pick-place keeps the arm, hand and
carried object clear of (pr2_sim.pick_place); without one it checks nothing. A target
excluded from the map (pr2/collision_map/exclude, seen here too) is answered by a map
carrying the exclusion's stamp; a request waits up to EXCLUSION_MAP_WAIT_S for that map,
which on another host may come after the request that followed it. Each pick's
outcome goes to pr2/sim/pick_report (pr2_perception_interfaces/PickReport: the object and
arm, the reason code and message, and the (arm body, other body) pairs that touched, the
target aside).
"""
from __future__ import annotations

import array
import collections
import threading
import time

import numpy as np
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from geometry_msgs.msg import PoseStamped, TransformStamped
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2
from std_msgs.msg import Float64, Header
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from pr2_perception.frames import transform_cloud
from pr2_perception.ros import intra_process, qos
from pr2_perception.ros.diagnostics import NodeDiagnostics, StageClock, ThrottledWarning
from pr2_perception.ros.params import Param, declare_all, on_set
from pr2_perception.ros.process import spin_node
from pr2_perception.ros.tf_listener import stamp_ns
from pr2_perception.ros.pointcloud2 import RepeatedHeadEncoder, cloud_to_msg, msg_to_arrays
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray, PickReport
from pr2_perception.transforms import invert, quaternion_from_matrix
from pr2_perception_interfaces.srv import PickPlace
from pr2_pick_place.results import PickResult
from pr2_sim import robot
from pr2_sim.frame_stages import FrameStages

FRAME_ID = "world"
OPTICAL_FRAME = "camera_rgb_optical_frame"
CAMERA_INFO_TOPIC = "camera/rgb/camera_info"
CLOUD_FRAMES = {"world": FRAME_ID, "camera": OPTICAL_FRAME}
HEAD_PAN_LIMIT = (-3.007, 3.007)  # head_pan_joint's range in models/pr2/pr2.xml
# Read-only ones shape the simulated world and are fixed at start.
PARAMETERS = [
    Param("scene", "test1", "scene to load: test1, test2, test3, challenge, random, or a path to a "
                            "scene YAML", read_only=True),
    Param("seed", 0, "seed of the noise model and of the random scene", 0, 2**31 - 1, read_only=True),
    Param("n_objects", 5, "number of objects of scene:=random", 1, 20, read_only=True),
    Param("width", 1024, "camera image width, px (16:9 with height)", 16, 4096, read_only=True),
    Param("height", 576, "camera image height, px", 9, 2304, read_only=True),
    Param("shadows", True, "render shadows (off is faster)", read_only=True),
    Param("objects_dirs", [], "object catalogue folders added after the package's models/objects "
                              "(and $PR2_SIM_OBJECTS_DIR), e.g. [/home/me/my_objects]; object names "
                              "must be unique across folders", read_only=True,
          type=Parameter.Type.STRING_ARRAY),
    Param("head_pan", 0.0, "head pan angle, rad (0 looks along +x, + turns left; 1.57 faces the "
                           "left wing of the challenge table)", *HEAD_PAN_LIMIT),
    Param("rate", 15.0, "camera frame rate to aim for, Hz (rendering caps it)", 0.1, 60.0),
    Param("noise", True, "add the reference noise haze to every cloud"),
    Param("publish_image", True, "publish /camera/rgb/image_raw"),
    Param("cloud_frame", "world", "frame of the published cloud: 'world' or 'camera' (the optical "
                                  "frame, x right, y down, z forward; its transform is on /tf)"),
    Param("max_request_age", 60.0, "refuse, as stale, a pick-place request that waited longer than "
                                   "this behind others, s (keep it below the caller's timeout, the "
                                   "mover's pick_timeout)", 0.1, 3600.0),
    Param("pick_real_time_factor", 0.0, "pace pick-place physics against the wall clock (1 = real "
                                        "time, 0 = as fast as possible)", 0.0, 100.0),
]


def check_settings(values: dict) -> dict:
    """The node's settings; ValueError for a value the descriptors cannot check."""
    if values["cloud_frame"] not in CLOUD_FRAMES:
        raise ValueError(f"cloud_frame must be one of {sorted(CLOUD_FRAMES)}, got {values['cloud_frame']!r}")
    return values


def build_simulator(scene: str, seed: int, n_objects: int, width: int, height: int, shadows: bool,
                    objects_dirs=(), head_pan: float = 0.0):
    """The Simulator for the node's parameters; ValueError (naming the choices) for a bad scene
    or catalogue."""
    from pr2_sim.objects import load_catalogue
    from pr2_sim.data_dirs import objects_dirs as catalogue_folders
    from pr2_sim.scenes import list_scenes, random_scene
    from pr2_sim.simulator import Simulator

    if scene != "random" and scene not in list_scenes() and not scene.endswith((".yaml", ".yml")):
        raise ValueError(f"unknown scene '{scene}'; choose one of {', '.join(list_scenes() + ['random'])} "
                         "or give a path to a scene YAML")
    catalogue = load_catalogue(catalogue_folders(objects_dirs))
    chosen = random_scene(n_objects, seed, catalogue) if scene == "random" else scene
    return Simulator(chosen, catalogue=catalogue, width=width, height=height, seed=seed,
                     shadows=shadows, head_pan=head_pan)


# How long a pick-place request waits for the collision map that answers the latest
# exclusion (collision_map_node publishes it at once; the mover waits for the same map on its
# own host before asking, so this covers only the map's way to this host).
EXCLUSION_MAP_WAIT_S = 3.0
# Map stamps remembered, for an exclusion that arrives after the map answering it.
RECENT_MAP_STAMPS = 16


class TabletopSimNode(Node):
    def __init__(self, **kwargs):
        super().__init__("tabletop_sim", **kwargs)
        settings = declare_all(self, PARAMETERS, check_settings)
        self.sim = build_simulator(settings["scene"], settings["seed"], settings["n_objects"],
                                   settings["width"], settings["height"], settings["shadows"],
                                   settings["objects_dirs"], settings["head_pan"])
        self.sim.settle()  # the first frame shows the scene at rest
        self.settings = settings
        # Types and ranges are the descriptors' to check; the head's joint range is the simulator's.
        on_set(self, PARAMETERS, check_settings, self.apply_settings)

        # The camera is its input: a frame is one it rendered and published.
        self.pick_counts = {"requested": 0, "succeeded": 0, "refused or failed": 0}
        self.diagnostics = NodeDiagnostics(
            self, "simulated camera and arms", input_topic="pr2/world/points",
            hardware_id=f"simulated PR2 ({settings['scene']})",
            values=lambda: [(f"pick-place requests {kind}", n) for kind, n in self.pick_counts.items()])
        self.warn = ThrottledWarning(self, report=self.diagnostics.problem)
        # Through the in-process hand-off: composed with filter_node in a perception_container,
        # the filter takes the cloud decoded, without the 9 MB PointCloud2 (ros/intra_process.py).
        self.cloud_pub = intra_process.Publisher(self, PointCloud2, "pr2/world/points", qos.CLOUD)
        self.image_pub = self.create_publisher(Image, "camera/rgb/image_raw", qos.CLOUD)
        self.truth_pub = self.create_publisher(DetectedObjectArray, "pr2/sim/ground_truth", qos.LATCHED)
        self.info_pub = self.create_publisher(CameraInfo, CAMERA_INFO_TOPIC, qos.LATCHED)
        self.pose_pub = self.create_publisher(PoseStamped, "camera/pose", qos.LATCHED)
        self.tf_pub = self.create_publisher(TFMessage, "tf", qos.TF)
        self.tf_static_pub = self.create_publisher(TFMessage, "tf_static", qos.TF_STATIC_BROADCASTER)
        self.pan_link, self.optical_in_pan = self.camera_mount()
        self.tf_static_pub.publish(TFMessage(transforms=[transform_msg(
            self.pan_link, OPTICAL_FRAME, self.optical_in_pan, self.get_clock().now().to_msg())]))
        # The course's body turn: its world_joint_controller's command topic, and the joints'
        # state as ros2_control's joint_state_broadcaster sends it (default QoS, depth 10).
        self.joint_pub = self.create_publisher(JointState, "joint_states", 10)
        self.create_subscription(Float64, "pr2/world_joint_controller/command", self.on_world_joint, 10)
        self._turned_at = time.monotonic()
        # Requests run on a worker (RequestQueue) while the executor keeps taking new ones, so
        # each one's wait is known and a stale one refused; the worker's answer wakes the
        # executor through `answered`, to resume on_pick_place.
        from pr2_sim.pick_place import RequestQueue  # with the simulator: MuJoCo loads lazily

        self.picks = RequestQueue(self.sim)
        # Its own callback group: the executor leaves a busy group's guard conditions out of
        # its wait set, and the service's group stays busy until on_pick_place returns, so in
        # the service's group the trigger would never wake a spin that has no timeout.
        self.answered = self.create_guard_condition(lambda: None,
                                                    callback_group=MutuallyExclusiveCallbackGroup())
        self.create_service(PickPlace, "pick_place_routine", self.on_pick_place)
        # Its own group too: in the pick service's, busy while a pick runs, a reset would wait
        # for the pick's end and then go ahead instead of being refused.
        self.create_service(Trigger, "~/reset", self.on_reset,
                            callback_group=MutuallyExclusiveCallbackGroup())
        # Their own group: a pick request waits (in the default group) for the map answering
        # the latest exclusion, which must be taken meanwhile.
        self.maps_group = MutuallyExclusiveCallbackGroup()
        self.create_subscription(PointCloud2, "pr2/collision_map/points", self.on_collision_map, qos.LATCHED,
                                 callback_group=self.maps_group)
        self.create_subscription(PointCloud2, "pr2/collision_map/exclude", self.on_exclusion, 10,
                                 callback_group=self.maps_group)
        self.map_stamps: collections.deque = collections.deque(maxlen=RECENT_MAP_STAMPS)
        self.exclusion_stamp: int | None = None  # the latest exclusion's, ns
        self.map_arrived: Future | None = None  # a request waiting for its map
        self.pick_report_pub = self.create_publisher(PickReport, "pr2/sim/pick_report", qos.DETECTIONS)
        self.frames = 0
        self.latest_truth: DetectedObjectArray | None = None
        # The ground truth's object messages, made again only when the view or the objects
        # on the table change: (view, what ground_truth said, the messages).
        self._truth_objects: tuple = (None, None, [])
        self.cloud_encoder = RepeatedHeadEncoder()
        self._stop = threading.Event()
        self._next_draw = time.monotonic()
        self._camera = FrameStages(self.draw_frame, self.publish_frame, self._stop).start()
        self.get_logger().info(
            f"scene {self.sim.scene.name}: {', '.join(self.sim.object_names)}; "
            f"camera {settings['width']}x{settings['height']}, head pan {self.sim.head_pan:g} rad, "
            f"noise {'on' if settings['noise'] else 'off'}")

    def apply_settings(self, settings: dict) -> None:
        """Install run-time changes (ValueError, changing nothing, for a head pan outside the
        joint's range); the camera's drawing stage reads `self.settings` once a frame."""
        if settings["head_pan"] != self.sim.head_pan:
            self.sim.set_head_pan(settings["head_pan"])
        self.settings = settings

    # --- camera ----------------------------------------------------------------
    def camera_mount(self) -> tuple[str, np.ndarray]:
        """The head pan link's name and the optical frame's fixed pose in it (4x4). Read once,
        before the camera's threads start; the link is the pan joint's body."""
        model, data = self.sim.model, self.sim.data
        body = int(model.joint(robot.HEAD_PAN_JOINT).bodyid[0])
        world_from_pan = rigid(data.xmat[body].reshape(3, 3), data.xpos[body])
        camera = self.sim.camera.pose(data)
        return model.body(body).name, invert(world_from_pan) @ rigid(camera.rotation, camera.position)

    def draw_frame(self) -> tuple | None:
        """The camera's first stage (see frame_stages): at most one frame per 1/rate s, its
        render with the settings it is made with and its stage clock; None on a failure."""
        if not self.context.ok():  # shut down without destroy_node: the camera stops too
            self._stop.set()
            return None
        delay = self._next_draw - time.monotonic()
        if delay > 0 and self._stop.wait(delay):
            return None
        settings = self.settings  # one frame, one set of settings
        self._next_draw = time.monotonic() + 1.0 / settings["rate"]
        try:
            # The base turns between frames at the servo's speed; the frame shows where it got.
            now = time.monotonic()
            self.sim.turn_between_frames(now - self._turned_at)
            self._turned_at = now
            clock = StageClock()
            with clock("render"):
                drawing, sim_time = self.sim.draw()
            return drawing, sim_time, settings, clock
        except Exception as error:  # a bad frame must not end the camera
            self.frame_failed(error)
            return None

    def publish_frame(self, drawn: tuple) -> None:
        """The camera's second stage: the frame of a render and its messages."""
        drawing, sim_time, settings, clock = drawn
        try:
            # The cloud (its haze: a voxel copy of the camera points, then its encoding,
            # together a fifth of a moving frame) is made only while someone listens; the
            # ground truth, pose and joints are published every frame regardless.
            wants_cloud = self.cloud_pub.get_subscription_count() > 0
            with clock("publish"):
                frame = self.sim.frame(drawing, sim_time, noise=settings["noise"] and wants_cloud)
                self.publish_messages(frame, settings, wants_cloud)
            self.frames += 1
            self.diagnostics.frame(clock)
        except Exception as error:
            self.frame_failed(error)

    def frame_failed(self, error: Exception) -> None:
        if self.context.ok():  # else shutting down: publishers are gone
            self.warn("frame", f"camera frame failed: {error}")

    def on_world_joint(self, msg: Float64) -> None:
        try:
            self.sim.command_world_joint(msg.data)
        except ValueError as error:  # out of range: refused, the robot keeps its course
            self.warn("world joint", str(error), dropped=True)

    def publish_messages(self, frame, settings: dict, wants_cloud: bool) -> None:
        stamp = self.get_clock().now().to_msg()
        world_from_optical = rigid(frame.pose.rotation, frame.pose.position)
        world_from_pan = world_from_optical @ invert(self.optical_in_pan)
        self.tf_pub.publish(TFMessage(transforms=[transform_msg(FRAME_ID, self.pan_link, world_from_pan,
                                                                stamp)]))
        self.joint_pub.publish(joint_state_msg(*self.sim.joint_state(), stamp))
        if wants_cloud:
            self.publish_cloud(frame, settings, world_from_optical, stamp)
        # 1.8 MB a frame: made only while someone (a viewer, a recorder) listens.
        if settings["publish_image"] and self.image_pub.get_subscription_count() > 0:
            self.image_pub.publish(image_msg(frame.rgb, stamp))
        self.info_pub.publish(camera_info_msg(frame.intrinsics, stamp))
        self.pose_pub.publish(camera_pose_msg(frame.pose, stamp))
        self.latest_truth = self.ground_truth_msg(frame, stamp)
        self.truth_pub.publish(self.latest_truth)

    def publish_cloud(self, frame, settings: dict, world_from_optical: np.ndarray, stamp) -> None:
        """The frame's cloud in ``cloud_frame``: decoded to this process's subscriptions that take
        it so (a composed filter_node), as a PointCloud2 to the others."""
        cloud_frame = CLOUD_FRAMES[settings["cloud_frame"]]

        def cloud():
            return frame.cloud if cloud_frame == FRAME_ID else \
                transform_cloud(frame.cloud, invert(world_from_optical))

        def encode() -> PointCloud2:
            if cloud_frame == FRAME_ID:  # the view's camera points encoded once, the haze each frame
                return self.cloud_encoder.encode(frame.view.cloud, frame.haze, frame_id=cloud_frame,
                                                 stamp=stamp)
            return cloud_to_msg(cloud(), frame_id=cloud_frame, stamp=stamp)

        if not self.cloud_pub.wants_payload():
            self.cloud_pub.publish(encode())
            return
        payload = intra_process.CloudFrame(Header(frame_id=cloud_frame, stamp=stamp), cloud())
        self.cloud_pub.publish(payload=payload, encode=encode)

    def ground_truth_msg(self, frame, stamp) -> DetectedObjectArray:
        truth = DetectedObjectArray()
        truth.header.frame_id, truth.header.stamp = FRAME_ID, stamp
        items = self.sim.ground_truth(frame)
        signature = [(item.name, item.n_points, None if item.centroid is None else tuple(item.centroid))
                     for item in items]
        view, cached_signature, objects = self._truth_objects
        if view is not frame.view or cached_signature != signature:
            # A new render or a grasp: the objects' clouds are cut out again (8 selections
            # of the 576k camera points and their encoding; while nothing moves they are
            # the same, only restamped).
            camera_ids, camera = frame.view.object_ids, frame.camera_cloud
            objects = []
            for item in items:
                if item.centroid is None:  # on the table but hidden
                    continue
                index = self.sim.object_names.index(item.name)
                obj = DetectedObject(label=item.name, confidence=1.0,
                                     cloud=cloud_to_msg(camera.select(camera_ids == index),
                                                        frame_id=FRAME_ID))
                obj.centroid.x, obj.centroid.y, obj.centroid.z = (float(v) for v in item.centroid)
                objects.append(obj)
            self._truth_objects = (frame.view, signature, objects)
        for obj in objects:
            obj.cloud.header.stamp = stamp
        truth.objects = list(objects)
        return truth

    # --- pick and place --------------------------------------------------------
    def on_collision_map(self, msg: PointCloud2) -> None:
        if msg.header.frame_id != FRAME_ID:
            self.warn("collision map", f"ignoring a collision map in frame '{msg.header.frame_id}': "
                                       f"picks plan in '{FRAME_ID}'", dropped=True)
            return
        try:
            xyz, _ = msg_to_arrays(msg)
        except ValueError as error:
            self.warn("collision map", f"ignoring a malformed collision map: {error}", dropped=True)
            return
        self.sim.set_collision_map(xyz)
        self.map_stamps.append(stamp_ns(msg.header.stamp))
        if self.map_arrived is not None and not self.awaiting_map():
            self.map_arrived.set_result(True)

    def on_exclusion(self, msg: PointCloud2) -> None:
        self.exclusion_stamp = stamp_ns(msg.header.stamp)

    def awaiting_map(self) -> bool:
        """Whether the map answering the latest exclusion has not come yet."""
        return self.exclusion_stamp is not None and self.exclusion_stamp not in self.map_stamps

    async def wait_for_exclusion_map(self) -> None:
        """Until the map answering the latest exclusion is here, at most EXCLUSION_MAP_WAIT_S
        (then the pick plans on the map it has, with a warning)."""
        if not self.awaiting_map():
            return
        arrived = self.map_arrived = Future()
        timer = self.create_timer(EXCLUSION_MAP_WAIT_S, lambda: arrived.done() or arrived.set_result(False),
                                  callback_group=self.maps_group)
        try:
            if not await arrived:
                self.warn("exclusion map", f"no collision map answering the exclusion stamped "
                                           f"{self.exclusion_stamp * 1e-9:.3f} s within "
                                           f"{EXCLUSION_MAP_WAIT_S:g} s: planning on the last map")
                self.exclusion_stamp = None  # waited for once: later requests do not
        finally:
            self.destroy_timer(timer)
            self.map_arrived = None

    async def on_pick_place(self, request, response):
        name, arm = request.object_name.data, request.arm_name.data
        pick = request.pick_pose.position
        place = request.place_pose.position
        await self.wait_for_exclusion_map()
        known = self.sim.collision_map
        around = "no collision map" if known is None else f"a collision map of {len(known)} voxels"
        self.get_logger().info(f"pick-place request: {name} with the {arm} arm, planning around {around}")
        self.pick_counts["requested"] += 1
        answer = Future()

        def done(result):
            answer.set_result(result)
            self.answered.trigger()

        self.picks.submit(done, name, arm, (pick.x, pick.y, pick.z), (place.x, place.y, place.z),
                          max_wait=self.settings["max_request_age"],
                          real_time_factor=self.settings["pick_real_time_factor"] or None)
        result: PickResult = await answer
        response.success = result.success
        # PickPlace answers a bool only: why, and what the arm touched, go out beside it.
        self.pick_report_pub.publish(pick_report_msg(name, arm, result, self.get_clock().now().to_msg()))
        self.pick_counts["succeeded" if result.success else "refused or failed"] += 1
        if result.success:
            self.get_logger().info(f"pick-place of {name}: {result}")
        else:
            self.get_logger().warning(f"pick-place of {name} refused or failed: {result}")
        return response

    def on_reset(self, request, response):
        pending = self.picks.pending
        if pending or not self.sim.reset():
            response.success = False
            response.message = (f"refused: a pick-place is running ({max(pending, 1)} queued or running); "
                                "call again once it has answered")
        else:
            self.sim.settle()
            self.exclusion_stamp = None  # a new run excludes its own targets
            response.success = True
            response.message = (f"scene {self.sim.scene.name} reset: {len(self.sim.object_names)} objects "
                                "at their scene poses, the arms home")
        self.get_logger().info(response.message)
        return response

    def destroy_node(self):
        self._stop.set()
        self._camera.join(timeout=5.0)
        self.picks.close()
        self.sim.close()
        return super().destroy_node()


def pick_report_msg(object_name: str, arm_name: str, result: PickResult, stamp) -> PickReport:
    msg = PickReport(object_name=object_name, arm_name=arm_name, success=result.success,
                     reason=int(result.reason), message=result.message,
                     touched_arm_bodies=[arm for arm, _ in result.touched],
                     touched_other_bodies=[other for _, other in result.touched])
    msg.header.stamp = stamp
    return msg


def rigid(rotation, translation) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = rotation, translation
    return matrix


def transform_msg(parent: str, child: str, matrix: np.ndarray, stamp) -> TransformStamped:
    """``child``'s pose in ``parent`` (4x4) as the TransformStamped /tf carries."""
    msg = TransformStamped(child_frame_id=child)
    msg.header.frame_id, msg.header.stamp = parent, stamp
    translation, quaternion = quaternion_from_matrix(matrix)
    t, q = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = (float(v) for v in translation)
    q.x, q.y, q.z, q.w = (float(v) for v in quaternion)
    return msg


def joint_state_msg(names, positions, velocities, stamp) -> JointState:
    msg = JointState(name=list(names), position=[float(v) for v in positions],
                     velocity=[float(v) for v in velocities])
    msg.header.stamp = stamp
    return msg


def camera_info_msg(intrinsics, stamp) -> CameraInfo:
    """A distortion-free pinhole model: K and P from the simulator's intrinsics."""
    msg = CameraInfo(width=intrinsics.width, height=intrinsics.height, distortion_model="plumb_bob")
    msg.header.frame_id, msg.header.stamp = OPTICAL_FRAME, stamp
    k = intrinsics.matrix()
    msg.k = [float(v) for v in k.reshape(-1)]
    msg.d = [0.0] * 5
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(v) for v in np.hstack([k, np.zeros((3, 1))]).reshape(-1)]
    return msg


def camera_pose_msg(pose, stamp) -> PoseStamped:
    """The optical frame (x right, y down, z forward) in the world frame."""
    msg = PoseStamped()
    msg.header.frame_id, msg.header.stamp = FRAME_ID, stamp
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in pose.position)
    x, y, z, w = Rotation.from_matrix(pose.rotation).as_quat()
    msg.pose.orientation.x, msg.pose.orientation.y = float(x), float(y)
    msg.pose.orientation.z, msg.pose.orientation.w = float(z), float(w)
    return msg


def image_msg(rgb: np.ndarray, stamp) -> Image:
    height, width, _ = rgb.shape
    msg = Image(height=height, width=width, encoding="rgb8", is_bigendian=0, step=3 * width)
    msg.header.frame_id, msg.header.stamp = OPTICAL_FRAME, stamp
    data = array.array("B")
    data.frombytes(np.ascontiguousarray(rgb, np.uint8).tobytes())
    msg.data = data
    return msg


def main(args=None) -> int:
    return spin_node(TabletopSimNode, args)
