"""save_cloud: write ONE message of a live PointCloud2 topic to a PCD file, to capture your own scans.

    save_cloud scan.pcd [--topic /camera/depth/points] [--timeout 10] [--ascii] [--ros-args ...]

The file is binary PCD (x y z rgb) as PCL writes it, written atomically (a reader never
sees half a file), with the message's frame_id and stamp in a comment line
(``# frame_id: camera_rgb_optical_frame``), which PCD readers skip. Points with a NaN
coordinate (an organised cloud's holes) are dropped. Reliable and best-effort publishers
are both received. Then: ``detect_cloud scan.pcd``.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_TOPIC = "pr2/world/points"  # relative: `--ros-args -r __ns:=/robot1` reads that robot's


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="save_cloud", description=__doc__.split("\n\n")[0])
    parser.add_argument("output", type=Path, help="the PCD file to write")
    parser.add_argument("--topic", default=DEFAULT_TOPIC, help=f"PointCloud2 topic (default {DEFAULT_TOPIC})")
    parser.add_argument("--timeout", type=float, default=10.0,
                        help="seconds to wait for a message (default 10)")
    parser.add_argument("--ascii", action="store_true", help="write ascii PCD instead of binary")
    return parser.parse_args(argv)


def receive_one(topic: str, timeout_s: float):
    """The first PointCloud2 on ``topic`` within ``timeout_s``, or None (rclpy initialised)."""
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2

    import rclpy
    from pr2_perception.ros.qos import AnyReliabilitySubscription

    node = Node("save_cloud")
    received = []
    AnyReliabilitySubscription(node, PointCloud2, topic, received.append)
    deadline = time.monotonic() + timeout_s
    try:
        while not received and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
    return received[0] if received else None


def pcd_bytes(cloud, frame_id: str, stamp, binary: bool) -> bytes:
    """The PCD file content: cloud_io's writer, with the frame line after its first comment."""
    from pr2_perception.cloud_io import write_pcd

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder, "cloud.pcd")
        write_pcd(path, cloud, binary=binary)
        data = path.read_bytes()
    first_line = data.index(b"\n") + 1
    note = f"# frame_id: {frame_id} stamp: {stamp.sec}.{stamp.nanosec:09d}\n".encode("ascii", "replace")
    return data[:first_line] + note + data[first_line:]


def main(argv=None) -> int:
    from rclpy.utilities import remove_ros_args

    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(remove_ros_args(args=["save_cloud"] + list(argv))[1:])
    from pr2_perception.atomic import write_bytes_atomic
    from pr2_perception.ros.pointcloud2 import has_colour, msg_to_cloud
    from pr2_perception.ros.process import configure_process, init_ros

    import rclpy

    configure_process()
    if not init_ros(["save_cloud"] + list(argv)):
        return 1
    try:
        msg = receive_one(args.topic, args.timeout)
    except KeyboardInterrupt:
        return 1
    finally:
        rclpy.try_shutdown()
    if msg is None:
        print(f"save_cloud: no PointCloud2 on {args.topic} within {args.timeout:g} s; check the "
              f"topic (`ros2 topic list`) and that its publisher runs", file=sys.stderr)
        return 1
    try:
        cloud = msg_to_cloud(msg)
    except ValueError as error:
        print(f"save_cloud: the message on {args.topic} is malformed: {error}", file=sys.stderr)
        return 1
    write_bytes_atomic(args.output, pcd_bytes(cloud, msg.header.frame_id, msg.header.stamp, not args.ascii))
    colour = "" if has_colour(msg) else " (no colour fields: recognition needs colour)"
    print(f"save_cloud: {len(cloud)} of {msg.width * msg.height} points (frame "
          f"'{msg.header.frame_id}') -> {args.output}{colour}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
