"""collision_map_node: the tables and objects seen while the robot turns -> a collision map.

Subscribes pr2/table/points and pr2/objects/points (the filter's support surfaces and
objects, in the working frame `frame_id`) and accumulates them into a voxelised map
(pr2_pick_place.collision_map; a voxel is in it once seen in `min_hits` frames), published
latched on pr2/collision_map/points (PointCloud2, voxel centres, at most once per
`publish_period` and only when it changed): the course's /pr2/3d_map/points, which is no
valid ROS 2 name (a name token may not start with a digit). Names are relative; status on
/diagnostics.

The target of a pick is taken out before the pick: whoever is about to ask for it (the
mover) publishes its perceived cluster on pr2/collision_map/exclude (PointCloud2, the
DetectedObject's cloud), and the node removes the object voxels it falls in, and their
neighbours (the table under it stays), and publishes the map at once, stamped with the
exclusion's own stamp: the caller waits for that echo, the map without its target, before
asking (a map merely stamped later may have been published before the exclusion arrived).
From the first exclusion on the map stops growing: during picks the camera sees the moving
arm and carried objects over the table, which are no obstacles, and the targets still
standing would come back. An exclusion that comes before the map holds a table and an object (the
first frames are still on their way, or were lost on a slow link) waits for them:
answering with an empty map, frozen, would leave the arm's planner with nothing to plan on.
`~/reset` (std_srvs/Trigger) empties the map and starts accumulating afresh (a new run).
"""
from __future__ import annotations

import time

from rclpy.node import Node
from sensor_msgs.msg import PointCloud2
from std_srvs.srv import Trigger

from pr2_pick_place.collision_map import OBJECTS, SURFACES, CollisionMap
from pr2_perception.ros import qos
from pr2_perception.ros.diagnostics import NodeDiagnostics, ThrottledWarning, guarded
from pr2_perception.ros.params import Param, declare_all, on_set
from pr2_perception.ros.pointcloud2 import arrays_to_msg, msg_to_arrays
from pr2_perception.ros.process import spin_node

TABLE_TOPIC, OBJECTS_TOPIC = "pr2/table/points", "pr2/objects/points"
MAP_TOPIC, EXCLUDE_TOPIC = "pr2/collision_map/points", "pr2/collision_map/exclude"
PARAMETERS = [
    Param("voxel_size", 0.01, "edge of a map voxel, m; fixed at start", 0.001, 0.5, read_only=True),
    Param("min_hits", 3, "frames a voxel must be seen in to be in the map (haze and edge pixels "
                         "fall in a different voxel each frame); fixed at start", 1, 1000, read_only=True),
    Param("frame_id", "world", "frame the input clouds must be in (the filter's working frame, "
                               "gravity-aligned); others are dropped"),
    Param("publish_period", 0.5, "publish the map at most this often, s", 0.01, 60.0),
]


class CollisionMapNode(Node):
    def __init__(self, **kwargs):
        super().__init__("collision_map_node", **kwargs)
        self.settings = declare_all(self, PARAMETERS)
        on_set(self, PARAMETERS, dict, self.apply_settings)
        self.map = CollisionMap(self.settings["voxel_size"], self.settings["min_hits"])
        self.frozen = False
        self.excluded = 0
        self.pending: list = []  # (points, stamp) of exclusions waiting for a map
        self.changed = False
        self.published_at = 0.0
        self.diagnostics = NodeDiagnostics(
            self, "collision map", input_topic=TABLE_TOPIC,
            values=lambda: [("voxels", len(self.map)), ("objects excluded", self.excluded),
                            ("accumulating", not self.frozen)])
        self.warn = ThrottledWarning(self, report=self.diagnostics.problem)
        self.map_pub = self.create_publisher(PointCloud2, MAP_TOPIC, qos.LATCHED)
        self.create_subscription(PointCloud2, TABLE_TOPIC, self.on_table, qos.CLOUD)
        self.create_subscription(PointCloud2, OBJECTS_TOPIC, self.on_objects, qos.CLOUD)
        self.create_subscription(PointCloud2, EXCLUDE_TOPIC, self.on_exclude, 10)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.create_timer(0.05, self.publish_if_changed)

    def apply_settings(self, settings: dict) -> None:
        self.settings = settings

    def accepts(self, header, topic: str) -> bool:
        if header.frame_id != self.settings["frame_id"]:
            self.warn("frame", f"dropping a message on {topic} in frame '{header.frame_id}': the map "
                               f"is in '{self.settings['frame_id']}'", dropped=True)
            return False
        return True

    @guarded(TABLE_TOPIC)
    def on_table(self, msg: PointCloud2) -> None:
        self.diagnostics.frame()
        self.add(SURFACES, msg)

    @guarded(OBJECTS_TOPIC)
    def on_objects(self, msg: PointCloud2) -> None:
        self.add(OBJECTS, msg)

    def add(self, layer: str, msg: PointCloud2) -> None:
        if self.frozen or not self.accepts(msg.header, layer):
            return
        try:
            xyz, _ = msg_to_arrays(msg)
        except ValueError as error:
            self.warn("malformed", f"dropping a malformed cloud ({layer}): {error}", dropped=True)
            return
        self.changed |= self.map.add(layer, xyz) > 0
        if self.pending and self.has_both_layers():
            pending, self.pending = self.pending, []
            for points, stamp in pending:
                self.exclude(points, stamp)

    @guarded(EXCLUDE_TOPIC)
    def on_exclude(self, msg: PointCloud2) -> None:
        if not self.accepts(msg.header, EXCLUDE_TOPIC):
            return
        xyz, _ = msg_to_arrays(msg)
        if not self.has_both_layers():
            self.pending.append((xyz, msg.header.stamp))
            self.get_logger().warning("an object to exclude, but no voxel in the map yet: answering "
                                      f"once frames on {TABLE_TOPIC} have built one")
            return
        self.exclude(xyz, msg.header.stamp)

    def has_both_layers(self) -> bool:
        """A table and an object seen in min_hits frames: the target can be among them."""
        return all(len(self.map.keys[layer]) for layer in (SURFACES, OBJECTS))

    def exclude(self, xyz, stamp) -> None:
        if self.changed:
            # The map as it is, with the target, first: one throttled by publish_period would
            # never be sent, and the planner finds the target in the maps it was sent.
            self.publish()
        removed = self.map.remove_cluster(xyz)
        self.frozen = True
        self.excluded += 1
        self.get_logger().info(f"excluded an object of {len(xyz)} points: {removed} voxels removed, "
                               f"{len(self.map)} left")
        self.publish(stamp)  # at once, even if nothing went: the caller waits for it

    def on_reset(self, request, response):
        self.map = CollisionMap(self.settings["voxel_size"], self.settings["min_hits"])
        self.frozen, self.excluded, self.changed, self.pending = False, 0, True, []
        response.success, response.message = True, "collision map emptied; accumulating"
        return response

    def publish_if_changed(self) -> None:
        now = time.monotonic()
        if not self.changed or now - self.published_at < self.settings["publish_period"]:
            return
        self.publish()

    def publish(self, stamp=None) -> None:
        self.changed, self.published_at = False, time.monotonic()
        stamp = self.get_clock().now().to_msg() if stamp is None else stamp
        self.map_pub.publish(arrays_to_msg(self.map.points(), frame_id=self.settings["frame_id"],
                                           stamp=stamp, colour_field=None))


def main(args=None) -> int:
    return spin_node(CollisionMapNode, args)
