"""A second process for the cross-process DDS tests.

Serves /pick_place_routine (success only for object "soap" with the right
arm) and publishes a DetectedObjectArray with an N-point cloud at 5 Hz.
Usage: python dds_peer.py N_POINTS
"""
import sys

import numpy as np
import rclpy
from rclpy.node import Node

from pr2_perception.ros import qos
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray
from pr2_perception_interfaces.srv import PickPlace
from sensor_msgs.msg import PointCloud2, PointField


def xyz_cloud(n_points: int) -> PointCloud2:
    xyz = np.arange(n_points * 3, dtype=np.float32).reshape(-1, 3)
    msg = PointCloud2(height=1, width=n_points, point_step=12, row_step=12 * n_points)
    msg.fields = [PointField(name=a, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                  for i, a in enumerate("xyz")]
    msg.is_dense = True
    msg.data = xyz.tobytes()
    return msg


class Peer(Node):
    def __init__(self, n_points: int):
        super().__init__("dds_peer")
        self.create_service(PickPlace, "/pick_place_routine", self.on_pick)
        self.pub = self.create_publisher(DetectedObjectArray, "/peer/objects", qos.CLOUD)
        self.cloud = xyz_cloud(n_points)
        self.seq = 0
        self.create_timer(0.2, self.publish)

    def on_pick(self, request, response):
        response.success = request.object_name.data == "soap" and request.arm_name.data == "right"
        return response

    def publish(self):
        self.seq += 1
        array = DetectedObjectArray()
        array.header.frame_id = "world"
        array.header.stamp = self.get_clock().now().to_msg()
        array.objects = [DetectedObject(label=f"peer_{self.seq}", confidence=0.5, cloud=self.cloud)]
        self.pub.publish(array)


def main():
    rclpy.init()
    node = Peer(int(sys.argv[1]))
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
