"""What one camera cloud costs on its way between two processes (a benchmark, not a test).

    python bench/bench_transport.py [--points 577000] [--frames 150] [--rate 15]

This process publishes an XYZRGB PointCloud2 of --points points (the
simulator's 1024 x 576 frame: ~577k points, 9.2 MB) at --rate Hz, stamped
just before each publish(), as tabletop_sim stamps its clouds; a subscriber
in a second process notes each message's arrival at the start of its
callback, on the same QoS (sensor-data clouds, config/fastdds_large_data.xml
for both, as the nodes run). Alternate blocks of frames are published as a
message and as bytes serialised beforehand (rclpy's publish of a serialised
message), which tells rclpy's own conversion apart from the middleware's part.
Each message's frame_id names its way.

Reported: publish() wall time per way, publication -> callback median / p90
of the messages published as messages (the nodes' way), and this process's
CPU per published frame. No node code is involved: this
is the floor under every cloud hop of the perception pipeline (the
stamp -> filter callback part of bench_latency's end-to-end numbers).
Then, in this process alone: publish() of the same message on a topic nobody
subscribes to (what rclpy and DDS cost with no reader), and the in-process
hand-off's publish() to a subscription of this process (ros/intra_process.py,
which skips DDS when no other process listens).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import summary
from pr2_perception.machine import describe as describe_machine
from pr2_perception.ros.process import isolate_graph, keep_freed_memory

ROOT = Path(__file__).resolve().parents[1]
TOPIC = "bench_transport/cloud"
BLOCK = 10  # frames per block of one publishing way


def subscribe(seconds: float) -> None:
    """The second process: (frame_id, arrival delay s) of every cloud within ``seconds``,
    as JSON."""
    import rclpy
    from sensor_msgs.msg import PointCloud2

    from pr2_perception.ros import qos

    rclpy.init()
    node = rclpy.create_node("bench_transport_subscriber")
    delays = []

    def arrived(msg):
        stamp = msg.header.stamp
        delays.append((msg.header.frame_id, time.time() - (stamp.sec + stamp.nanosec * 1e-9)))

    node.create_subscription(PointCloud2, TOPIC, arrived, qos.CLOUD)
    print("ready", flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(json.dumps(delays), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def stamp_now(msg) -> None:
    """The wall clock, as the simulator stamps its clouds (the subscriber compares with it)."""
    now = time.time()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(now), int((now % 1.0) * 1e9)


def publish(points: int, frames: int, rate: float) -> dict:
    import rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import PointCloud2

    from pr2_perception.cloud import Cloud
    from pr2_perception.ros import qos
    from pr2_perception.ros.pointcloud2 import cloud_to_msg

    rclpy.init()
    node = rclpy.create_node("bench_transport_publisher")
    publisher = node.create_publisher(PointCloud2, TOPIC, qos.CLOUD)
    rng = np.random.default_rng(0)
    msg = cloud_to_msg(Cloud(rng.uniform(-2.0, 2.0, (points, 3)).astype(np.float32),
                             rng.integers(0, 256, (points, 3)).astype(np.uint8)))
    deadline = time.monotonic() + 10.0
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    time.sleep(1.0)  # discovery settled both ways
    seconds = {"message": [], "serialised": []}
    cpu_start = time.process_time()
    for index in range(frames):
        way = "message" if (index // BLOCK) % 2 == 0 else "serialised"
        msg.header.frame_id = way
        stamp_now(msg)
        if way == "serialised":
            data = serialize_message(msg)  # what rclpy's conversion would make, made beforehand
            start = time.perf_counter()
            publisher.publish(data)
        else:
            start = time.perf_counter()
            publisher.publish(msg)
        seconds[way].append(time.perf_counter() - start)
        time.sleep(max(0.0, 1.0 / rate - (time.perf_counter() - start)))
    cpu = time.process_time() - cpu_start
    alone = unheard_publish(node, msg, 30)
    node.destroy_node()
    rclpy.shutdown()
    return {"publish": seconds, "cpu_per_frame": cpu / frames, "bytes": len(msg.data), **alone}


def unheard_publish(node, msg, frames: int) -> dict:
    """publish() wall times (s) of ``msg`` with no subscriber, and through the in-process
    hand-off to a subscription of this process only."""
    import rclpy
    from sensor_msgs.msg import PointCloud2

    from pr2_perception.ros import intra_process, qos

    plain = node.create_publisher(PointCloud2, TOPIC + "_unheard", qos.CLOUD)
    local = intra_process.Publisher(node, PointCloud2, TOPIC + "_local", qos.CLOUD)
    got = []
    intra_process.Subscription(node, PointCloud2, TOPIC + "_local", got.append, qos.CLOUD)
    times = {"no subscriber": [], "hand-off, no remote": []}
    for _ in range(frames):
        for way, publisher in (("no subscriber", plain), ("hand-off, no remote", local)):
            start = time.perf_counter()
            publisher.publish(msg)
            times[way].append(time.perf_counter() - start)
        rclpy.spin_once(node, timeout_sec=0.0)
    return {"alone": times}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=577_000)
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--rate", type=float, default=15.0)
    parser.add_argument("--subscribe", type=float, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(ROOT / "pr2_perception" / "config" / "fastdds_large_data.xml")
    keep_freed_memory()  # as every node does
    if args.subscribe is not None:
        subscribe(args.subscribe)
        return 0
    isolate_graph(private=True)
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    print(f"{describe_machine()}; RMW {os.environ['RMW_IMPLEMENTATION']}; "
          f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}")
    listen = args.frames / args.rate + 15.0
    subscriber = subprocess.Popen([sys.executable, __file__, "--subscribe", str(listen)],
                                  stdout=subprocess.PIPE, text=True)
    try:
        if subscriber.stdout.readline().strip() != "ready":
            print("the subscriber did not start", file=sys.stderr)
            return 1
        result = publish(args.points, args.frames, args.rate)
        arrivals = json.loads(subscriber.communicate(timeout=listen + 30)[0])
    finally:
        if subscriber.poll() is None:
            subscriber.kill()
    megabytes = result["bytes"] / 1e6
    print(f"\n== one {args.points // 1000}k-point cloud ({megabytes:.1f} MB) at {args.rate:g} Hz, "
          f"two processes, large-data profile ==")
    for way, values in {**result["publish"], **result["alone"]}.items():
        ms = np.array(values) * 1e3
        print(f"  publish() {way:21s} median {np.median(ms):6.2f} ms  p90 "
              f"{np.percentile(ms, 90):6.2f}  ({len(ms)} frames)")
    print(f"  publisher CPU per frame     {result['cpu_per_frame'] * 1e3:6.2f} ms (serialising "
          f"the second way's frames included)")
    # The first block left out: it also waits for the subscriber's first wake-ups.
    steady = np.array([delay for way, delay in arrivals[BLOCK:] if way == "message"]) * 1e3
    print(f"  publication -> callback     median {np.median(steady):6.2f} ms  p90 "
          f"{np.percentile(steady, 90):6.2f}  max {steady.max():6.2f}  (published as "
          f"messages; {len(arrivals)}/{args.frames} frames arrived)")
    summary.record("transport", f"one {megabytes:.1f} MB PointCloud2 between two processes "
                                f"(no node code), {args.rate:g} Hz",
                   f"publish() {np.median(np.array(result['publish']['message']) * 1e3):.1f} ms; "
                   f"publication -> callback median {np.median(steady):.1f} ms, p90 "
                   f"{np.percentile(steady, 90):.1f} ms",
                   recognition=f"{len(arrivals)}/{args.frames} clouds arrived")
    return 0


if __name__ == "__main__":
    sys.exit(main())
