"""Two hosts on one machine, for test/test_two_hosts.py and bench/bench_two_hosts.py.

Each host is a Linux network namespace with a /dev/shm and a machine id of its own (so Fast
DDS shared memory cannot carry anything between the hosts, as between two computers),
joined to the other by a veth pair: 10.231.0.1 for the camera's host, 10.231.0.2 for the
perception host, optionally shaped with a token bucket (tc tbf). Every process of a host
joins its namespaces (nsenter into an anchor process that holds them). Needs root.

    python two_hosts_lab.py camera|perception
runs one host's listener: a JSON line on stdout per frame (the stamp of each
/camera/rgb/camera_info, published with each cloud) and pick report (camera), per
detections message with its arrival time and the mover's reports (perception), until
SIGINT or SIGTERM.
"""
from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from pr2_tools.bringup import Graph

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
ADDRESSES = {"camera": "10.231.0.1", "perception": "10.231.0.2"}
PREFIX = 24
SHM_SIZE = "1g"  # each host's /dev/shm: the perception nodes' 64 MB segments and Fast DDS's own
CLOUD_BYTES = 1024 * 576 * 16  # a full simulator cloud as PointCloud2 (xyz + rgb, 16 B a point)


def lab_missing() -> str:
    """Why two hosts cannot be made here ('' when they can)."""
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add); run as root"
    for tool in ("ip", "nsenter"):
        if shutil.which(tool) is None:
            return f"'{tool}' is missing (apt-get install iproute2 util-linux)"
    return ""


def run_checked(*command: str) -> str:
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {result.stderr.strip()}")
    return result.stdout


@dataclass
class Host:
    """One side: a network namespace, and an anchor process holding a private /dev/shm that
    every process of the host joins (nsenter into its mount and network namespaces)."""

    role: str
    netns: str
    device: str
    anchor: subprocess.Popen | None = None
    processes: Graph = field(default_factory=Graph)

    def start_anchor(self, folder: Path) -> None:
        # A machine id of its own too, as another computer has (it names the host to DDS).
        machine_id = folder / f"{self.role}-machine-id"
        machine_id.write_text(secrets.token_hex(16) + "\n")
        self.anchor = subprocess.Popen(
            ["ip", "netns", "exec", self.netns, "sh", "-c",
             f"mount -t tmpfs -o size={SHM_SIZE} pr2_shm /dev/shm && mount --bind {machine_id} /etc/machine-id"
             " && echo ready && exec sleep infinity"],
            stdout=subprocess.PIPE, text=True)
        if self.anchor.stdout.readline().strip() != "ready":
            raise RuntimeError(f"cannot give host {self.role} a /dev/shm of its own")

    def start(self, command: list[str], env: dict, log: Path) -> subprocess.Popen:
        """Start ``command`` on this host, its output to ``log``."""
        with open(log, "w") as out:
            self.processes.add(["nsenter", "-t", str(self.anchor.pid), "-m", "-n", "--", *command],
                               stdout=out, stderr=subprocess.STDOUT, env=env, cwd=ROOT)
        return self.processes.processes[-1]

    def counters(self) -> tuple[int, int]:
        """(received, sent) bytes of the host's end of the link."""
        stats = json.loads(run_checked("ip", "-n", self.netns, "-j", "-s", "link", "show", "dev", self.device))
        return stats[0]["stats64"]["rx"]["bytes"], stats[0]["stats64"]["tx"]["bytes"]

    def receive_drops(self) -> int:
        """UDP datagrams this host dropped because a socket's receive buffer was full."""
        lines = [line.split() for line in run_checked("ip", "netns", "exec", self.netns, "cat",
                                                      "/proc/net/snmp").splitlines() if line.startswith("Udp:")]
        return int(dict(zip(lines[0], lines[1]))["RcvbufErrors"])

    def queue_drops(self) -> int:
        """Packets the host's end of the link dropped because its queue (the shaper's) was full."""
        qdiscs = json.loads(run_checked("tc", "-n", self.netns, "-s", "-j", "qdisc", "show", "dev", self.device))
        return sum(qdisc.get("drops", 0) for qdisc in qdiscs)

    def stop(self) -> None:
        """Stop the host's processes as bringup stops its own (SIGINT, then kill)."""
        self.processes.stop(timeout_s=20.0)
        self.processes = Graph()


class Link:
    """Two hosts joined by a veth pair, names unique to this run; close() removes it all."""

    def __init__(self, shape: str | None = "1gbit"):
        token = secrets.token_hex(4)
        self.hosts = {role: Host(role, f"pr2_{role}_{token}", f"v{role[0]}{token}") for role in ADDRESSES}
        self.shape = shape
        self._made: list[str] = []
        self._files = tempfile.TemporaryDirectory(prefix="two_hosts_")
        try:
            self._make()
        except BaseException:
            self.close()
            raise

    def _make(self) -> None:
        camera, perception = self.hosts["camera"], self.hosts["perception"]
        for host in self.hosts.values():
            run_checked("ip", "netns", "add", host.netns)
            self._made.append(host.netns)
        run_checked("ip", "link", "add", camera.device, "netns", camera.netns, "type", "veth",
                    "peer", "name", perception.device, "netns", perception.netns)
        for role, host in self.hosts.items():
            ns = ["ip", "-n", host.netns]
            run_checked(*ns, "addr", "add", f"{ADDRESSES[role]}/{PREFIX}", "dev", host.device)
            run_checked(*ns, "link", "set", "lo", "up")
            run_checked(*ns, "link", "set", host.device, "up")
            if self.shape:
                # A queue of 100 ms at the rate holds a whole cloud: the link is slow, not lossy.
                run_checked("tc", "-n", host.netns, "qdisc", "add", "dev", host.device, "root", "tbf",
                            "rate", self.shape, "burst", "512kb", "latency", "100ms")
            host.start_anchor(Path(self._files.name))

    def env(self, **extra) -> dict:
        """Every process's environment on either host: this run's domain, subnet discovery."""
        variables = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", PYTHONUNBUFFERED="1")
        variables.pop("ROS_STATIC_PEERS", None)
        variables.update(extra)
        return variables

    def counters(self) -> dict[str, int]:
        """Bytes that crossed so far, each way (as the receiving end counted them)."""
        return {"camera->perception": self.hosts["perception"].counters()[0],
                "perception->camera": self.hosts["camera"].counters()[0],
                "drops": sum(host.receive_drops() for host in self.hosts.values()),
                "queue drops": sum(host.queue_drops() for host in self.hosts.values())}

    def close(self) -> None:
        for host in self.hosts.values():
            host.stop()
            if host.anchor is not None and host.anchor.poll() is None:
                host.anchor.kill()
                host.anchor.wait()
        for netns in self._made:  # the veth pair goes with its namespaces
            subprocess.run(["ip", "netns", "delete", netns], capture_output=True)
        self._made.clear()
        self._files.cleanup()


def observer_command(role: str) -> list[str]:
    """The command of one host's listener (this file run as a script)."""
    return [sys.executable, str(Path(__file__).resolve()), role]


# -- what a host's listener recorded --------------------------------------------------
@dataclass
class Recording:
    """Everything one run's listeners wrote: frames (camera host), detections, pick reports
    and the mover's reports (perception host)."""

    frames: list[int] = field(default_factory=list)  # stamps, ns
    detections: dict[int, tuple[int, list[str]]] = field(default_factory=dict)  # stamp -> (arrival, labels)
    picks: list[dict] = field(default_factory=list)
    mover: dict | None = None

    @classmethod
    def read(cls, *paths: Path) -> "Recording":
        recording = cls()
        for path in paths:
            for line in Path(path).read_text().splitlines():
                if not line.startswith("{"):
                    continue
                try:
                    item = json.loads(line)
                except json.JSONDecodeError:  # the last line while still being written
                    continue
                if item["kind"] == "frame":
                    recording.frames.append(item["stamp"])
                elif item["kind"] == "detections":
                    recording.detections[item["stamp"]] = (item["arrival"], item["labels"])
                elif item["kind"] == "pick":
                    recording.picks.append(item)
                elif item["kind"] == "mover":
                    recording.mover = item["report"]
        return recording

    def first_detection(self) -> int | None:
        """Arrival (ns) of the first detections, None before any."""
        return min((arrival for arrival, _ in self.detections.values()), default=None)

    def window(self, start_ns: int, end_ns: int) -> tuple[list[int], list[float]]:
        """The frames stamped in [start, end) and the latencies (ms) of those answered."""
        frames = [s for s in self.frames if start_ns <= s < end_ns]
        latencies = [(self.detections[s][0] - s) / 1e6 for s in frames if s in self.detections]
        return frames, latencies


def observe(role: str) -> int:
    """One host's listener: JSON lines on stdout until SIGINT or SIGTERM."""
    import rclpy
    import yaml
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import CameraInfo
    from std_msgs.msg import String

    from pr2_perception.ros import qos
    from pr2_perception_interfaces.msg import DetectedObjectArray, PickReport

    def emit(**item) -> None:
        print(json.dumps(item), flush=True)

    def nanoseconds(header) -> int:
        return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec

    signal.signal(signal.SIGTERM, signal.default_int_handler)
    rclpy.init()
    node = rclpy.create_node(f"two_hosts_{role}_listener")
    if role == "camera":
        node.create_subscription(CameraInfo, "/camera/rgb/camera_info",
                                 lambda m: emit(kind="frame", stamp=nanoseconds(m.header)), qos.LATCHED)
        node.create_subscription(PickReport, "/pr2/sim/pick_report",
                                 lambda m: emit(kind="pick", object=m.object_name, arm=m.arm_name,
                                                success=m.success, message=m.message), qos.DETECTIONS)
    else:
        node.create_subscription(
            DetectedObjectArray, "/pr2/detected_objects",
            lambda m: emit(kind="detections", stamp=nanoseconds(m.header), arrival=time.time_ns(),
                           labels=sorted(o.label for o in m.objects)), qos.CLOUD)
        node.create_subscription(String, "/pr2/mover/report",
                                 lambda m: emit(kind="mover", report=yaml.safe_load(m.data)), qos.LATCHED)
    emit(kind="ready")
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def wait_for(probe, timeout_s: float, period_s: float = 0.5):
    deadline = time.monotonic() + timeout_s
    while not (result := probe()) and time.monotonic() < deadline:
        time.sleep(period_s)
    return result


if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] not in ADDRESSES:
        sys.exit(f"usage: {Path(__file__).name} {'|'.join(ADDRESSES)}")
    sys.exit(observe(sys.argv[1]))
