"""The `ros2` subset (ros2_subset) against live nodes over Fast DDS.

A talker node in a background executor of this process publishes a String
and a DetectedObjectArray holding a PointCloud2, a listener subscribes to the
String, and the talker declares parameters; each test runs the command as a
subprocess and reads its output.
"""
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from cliutil import COMMAND_TIMEOUT, cli_env, ros2, ros2_command, wait_for_output
from pr2_perception.ros.process import claim_domain_id


REPO = Path(__file__).resolve().parents[1]
PICK_PLACE_SRV = REPO / "interfaces" / "pr2_perception_interfaces" / "srv" / "PickPlace.srv"
TALKER = "ros2cli_test_talker"
CHATTER = "/ros2cli_test/chatter"
OBJECTS = "/ros2cli_test/objects"
HEARD = "/ros2cli_test/heard"
CLOUD_POINTS = 20_000  # 320 kB of cloud data: far too long to print
RATE_HZ = 5.0

dds = pytest.mark.dds


# -- the live graph -------------------------------------------------------------
class Talker:
    """Publishes CHATTER and OBJECTS at RATE_HZ; a listener subscribes to CHATTER."""

    def __init__(self):
        import numpy as np
        import rclpy
        from rcl_interfaces.msg import SetParametersResult
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import PointCloud2, PointField
        from std_msgs.msg import String
        from std_srvs.srv import Trigger

        from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(TALKER, context=self.context)
        self.listener = rclpy.create_node("ros2cli_test_listener", context=self.context)
        node = self.node
        from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
        node.declare_parameter("leaf_size", 0.01, ParameterDescriptor(
            description="voxel edge (m)",
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=0.1)]))
        node.declare_parameter("max_points", 5)
        node.declare_parameter("frame", "world")

        def validate(parameters):
            for parameter in parameters:
                if parameter.name == "max_points" and parameter.value < 0:
                    return SetParametersResult(successful=False,
                                               reason="max_points must not be negative")
            return SetParametersResult(successful=True)

        node.add_on_set_parameters_callback(validate)

        self.chatter = node.create_publisher(String, CHATTER, 10)
        reliable = QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE)
        self.objects = node.create_publisher(DetectedObjectArray, OBJECTS, reliable)
        self.listener.create_subscription(String, CHATTER, lambda msg: None, 10)
        # What `ros2 topic pub` sends, and `ros2 service call` calls
        self.heard = []
        self.listener.create_subscription(String, HEARD, self.heard.append, 10)
        self.runs = 0
        node.create_service(Trigger, "~/run", self._run)

        cloud = PointCloud2(
            height=1, width=CLOUD_POINTS, point_step=16, row_step=16 * CLOUD_POINTS,
            is_dense=True,
            fields=[PointField(name=axis, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                    for i, axis in enumerate("xyz")])
        cloud.header.frame_id = "world"
        cloud.data = np.arange(16 * CLOUD_POINTS, dtype=np.uint32).astype(np.uint8).tobytes()
        self.array = DetectedObjectArray()
        self.array.header.frame_id = "world"
        self.array.objects = [DetectedObject(label="biscuits", confidence=0.5, cloud=cloud)]
        self.count = 0
        node.create_timer(1.0 / RATE_HZ, self._publish)

        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(node)
        self.executor.add_node(self.listener)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        from rclpy.executors import ExternalShutdownException
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            pass

    def _run(self, request, response):
        self.runs += 1
        response.success, response.message = True, f"run {self.runs}"
        return response

    def _publish(self):
        from std_msgs.msg import String
        self.count += 1
        self.chatter.publish(String(data=f"hello {self.count}"))
        self.array.header.stamp = self.node.get_clock().now().to_msg()
        self.objects.publish(self.array)

    def close(self):
        self.context.try_shutdown()
        self.thread.join(timeout=5)
        self.executor.shutdown(timeout_sec=1)
        self.listener.destroy_node()
        self.node.destroy_node()


@pytest.fixture(scope="module")
def talker():
    talker = Talker()
    yield talker
    talker.close()


def document(stdout):
    """The first YAML document `ros2 topic echo` printed."""
    first, separator, _ = stdout.partition("---\n")
    assert separator, stdout
    return yaml.safe_load(first)


# -- help -----------------------------------------------------------------------
def test_help_says_it_is_a_subset_and_lists_the_commands():
    result = ros2("--help")
    assert result.returncode == 0, result.stderr
    assert "pr2_perception subset of ros2cli" in result.stdout
    assert "takes precedence" in result.stdout
    for command in ("bag", "interface", "node", "param", "run", "service", "topic"):
        assert re.search(rf"^  {command} +\S", result.stdout, re.M), command


def test_command_help_lists_its_verbs():
    result = ros2("topic", "--help")
    assert result.returncode == 0
    for verb in ("bw", "echo", "hz", "info", "list", "pub"):
        assert re.search(rf"^  {verb} +\S", result.stdout, re.M), verb
    assert "--once" in ros2("topic", "echo", "--help").stdout


def test_installed_wrapper_runs_the_subset():
    wrapper = Path(sys.prefix) / "bin" / "ros2"
    if not wrapper.exists() or "pr2_perception" not in wrapper.read_text(errors="replace"):
        pytest.skip("the venv's ros2 is not this subset's wrapper")
    result = subprocess.run([str(wrapper), "--help"], capture_output=True, text=True,
                            env=cli_env(), timeout=COMMAND_TIMEOUT)
    assert result.returncode == 0
    assert "pr2_perception subset" in result.stdout


# -- topic ----------------------------------------------------------------------
@dds
def test_topic_list_shows_the_topics_with_types(talker):
    result = ros2("topic", "list", "-t")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert f"{CHATTER} [std_msgs/msg/String]" in lines
    assert f"{OBJECTS} [pr2_perception_interfaces/msg/DetectedObjectArray]" in lines


@dds
def test_echo_once_prints_the_message_as_yaml_with_the_cloud_data_summarised(talker):
    result = ros2("topic", "echo", "--once", OBJECTS)
    assert result.returncode == 0, result.stderr
    assert result.stdout.endswith("---\n")
    message = document(result.stdout)
    assert message["header"]["frame_id"] == "world"
    assert set(message["header"]["stamp"]) == {"sec", "nanosec"}
    (obj,) = message["objects"]
    assert obj["label"] == "biscuits"
    assert obj["confidence"] == 0.5
    assert obj["centroid"] == {"x": 0.0, "y": 0.0, "z": 0.0}
    cloud = obj["cloud"]
    assert cloud["width"] == CLOUD_POINTS
    assert [field["name"] for field in cloud["fields"]] == ["x", "y", "z"]
    assert cloud["data"] == f"<sequence type: uint8, length: {16 * CLOUD_POINTS}>"
    # nested fields are indented under their parent, in .msg order
    assert "\n  cloud:\n    header:\n      stamp:\n" in result.stdout


@dds
def test_echo_of_a_string_topic_and_of_one_field(talker):
    result = ros2("topic", "echo", CHATTER, "std_msgs/msg/String", "--once")
    assert result.returncode == 0, result.stderr
    assert re.match(r"data: hello \d+\n---\n$", result.stdout), result.stdout

    result = ros2("topic", "echo", "--once", "--field", "header.frame_id", OBJECTS)
    assert result.stdout == "world\n---\n"

    result = ros2("topic", "echo", "--once", "--no-arr", OBJECTS)
    assert document(result.stdout)["objects"] == (
        "<sequence type: pr2_perception_interfaces/msg/DetectedObject, length: 1>")


@dds
def test_echo_of_an_unknown_topic_fails_after_a_short_wait(talker):
    result = ros2("topic", "echo", "--spin-time", "1", "/ros2cli_test/nothing")
    assert result.returncode == 1
    assert "does not appear to be published yet" in result.stderr
    assert "Could not determine the type for the passed topic" in result.stderr


def rates(stdout):
    return [float(rate) for rate in re.findall(r"^average rate: ([\d.]+)$", stdout, re.M)]


@dds
def test_hz_reports_the_publishing_rate(talker):
    result = ros2("topic", "hz", CHATTER, "--count", "2")
    assert result.returncode == 0, result.stderr
    assert len(rates(result.stdout)) == 2, result.stdout
    assert 3.0 <= rates(result.stdout)[-1] <= 7.0
    assert re.search(r"^\tmin: [\d.]+s max: [\d.]+s std dev: [\d.]+s window: \d+$",
                     result.stdout, re.M), result.stdout


@dds
def test_hz_with_a_window_on_the_reliable_cloud_topic(talker):
    result = ros2("topic", "hz", "--window", "3", "-n", "2", OBJECTS)
    assert result.returncode == 0, result.stderr
    assert 3.0 <= rates(result.stdout)[-1] <= 7.0
    windows = [int(n) for n in re.findall(r"window: (\d+)$", result.stdout, re.M)]
    assert windows and max(windows) == 3


@dds
def test_topic_info_counts_publishers_and_subscriptions(talker):
    result = ros2("topic", "info", CHATTER)
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        "Type: std_msgs/msg/String", "Publisher count: 1", "Subscription count: 1"]

    verbose = ros2("topic", "info", "-v", OBJECTS).stdout
    assert "Publisher count: 1\n\n" in verbose
    assert f"Node name: {TALKER}" in verbose
    assert "Endpoint type: PUBLISHER" in verbose
    assert "  Reliability: RELIABLE" in verbose
    assert "Subscription count: 0" in verbose


@dds
def test_topic_info_of_an_unknown_topic(talker):
    result = ros2("topic", "info", "--spin-time", "1", "/ros2cli_test/nothing")
    assert result.returncode == 1
    assert "Unknown topic '/ros2cli_test/nothing'" in result.stderr


@dds
@pytest.mark.parametrize("verb, expected", [("echo", "---\n"), ("hz", "average rate")])
def test_ctrl_c_stops_streaming_verbs_without_a_traceback(talker, verb, expected):
    process = subprocess.Popen(ros2_command("topic", verb, CHATTER), env=cli_env(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        text = wait_for_output(process, expected, timeout=COMMAND_TIMEOUT)
        assert expected in text
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=COMMAND_TIMEOUT)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert "Traceback" not in stderr.decode()
    assert process.returncode == 130


# Runs `ros2 ARGS...` after making WINDOW raise SIGINT on its 3rd run: a Ctrl-C that
# lands in that window every time rather than once in a few hundred runs. The windows
# are rclpy code that swallows or rewrites an exception raised in it: Future.__del__
# (each finished message task; Python prints "Exception ignored" and carries on) and
# the message's __init__ called from take_message's C conversion (a RuntimeError).
SIGINT_IN_WINDOW = """
import signal, sys
import rclpy.task
from std_msgs.msg import String
owner, name = {"task_finalizer": (rclpy.task.Future, "__del__"),
               "message_conversion": (String, "__init__")}[sys.argv[1]]
original, calls = getattr(owner, name), []
def with_sigint(self, *args, **kwargs):
    calls.append(None)
    if len(calls) == 3:
        signal.raise_signal(signal.SIGINT)
    return original(self, *args, **kwargs)
setattr(owner, name, with_sigint)
import ros2_subset
raise SystemExit(ros2_subset.main(sys.argv[2:]))
"""


@dds
@pytest.mark.parametrize("verb, window", [("echo", "task_finalizer"), ("hz", "task_finalizer"),
                                          ("echo", "message_conversion")])
def test_ctrl_c_inside_rclpy_callbacks_is_not_lost(talker, verb, window):
    process = subprocess.Popen([sys.executable, "-c", SIGINT_IN_WINDOW, window,
                                "topic", verb, CHATTER], env=cli_env(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _, stderr = process.communicate(timeout=COMMAND_TIMEOUT)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert "Exception ignored" not in stderr.decode()
    assert "Traceback" not in stderr.decode()
    assert process.returncode == 130


# -- node -----------------------------------------------------------------------
@dds
def test_node_list_shows_the_nodes_but_not_itself(talker):
    result = ros2("node", "list")
    assert result.returncode == 0, result.stderr
    names = result.stdout.splitlines()
    assert f"/{TALKER}" in names
    assert "/ros2cli_test_listener" in names
    assert not any(name.startswith("/_ros2cli") for name in names)


# -- param ----------------------------------------------------------------------
@dds
def test_param_list(talker):
    result = ros2("param", "list", f"/{TALKER}")
    assert result.returncode == 0, result.stderr
    names = result.stdout.splitlines()
    for name in ("frame", "leaf_size", "max_points", "use_sim_time"):
        assert f"  {name}" in names
    assert names == sorted(names)

    typed = ros2("param", "list", "--param-type", TALKER).stdout
    assert "  leaf_size (type: double)" in typed.splitlines()


@dds
def test_param_get_prints_the_typed_value(talker):
    result = ros2("param", "get", f"/{TALKER}", "leaf_size")
    assert result.returncode == 0, result.stderr
    assert result.stdout == "Double value is: 0.01\n"
    assert ros2("param", "get", TALKER, "frame").stdout == "String value is: world\n"
    hidden = ros2("param", "get", "--hide-type", TALKER, "use_sim_time").stdout
    assert hidden == "False\n"


@dds
def test_param_set_changes_the_nodes_value_or_reports_the_rejection(talker):
    result = ros2("param", "set", f"/{TALKER}", "max_points", "9")
    assert result.returncode == 0, result.stderr
    assert result.stdout == "Set parameter successful\n"
    assert talker.node.get_parameter("max_points").value == 9
    assert ros2("param", "get", TALKER, "max_points").stdout == "Integer value is: 9\n"

    rejected = ros2("param", "set", f"/{TALKER}", "max_points", "-1")
    assert rejected.returncode == 1
    assert "Setting parameter failed: max_points must not be negative" in rejected.stderr
    assert talker.node.get_parameter("max_points").value == 9

    result = ros2("param", "set", f"/{TALKER}", "leaf_size", "0.02")
    assert result.returncode == 0, result.stderr
    assert talker.node.get_parameter("leaf_size").value == pytest.approx(0.02)


@dds
def test_param_of_an_unknown_node():
    result = ros2("param", "get", "--spin-time", "1", "/no_such_node", "x")
    assert result.returncode == 1
    assert "Node not found" in result.stderr


# -- interface ------------------------------------------------------------------
def test_interface_show_prints_the_srv_text_with_nested_types_expanded():
    result = ros2("interface", "show", "pr2_perception_interfaces/srv/PickPlace")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    top_level = [line for line in lines if not line.startswith("\t")]
    assert top_level == [line.rstrip() for line in PICK_PLACE_SRV.read_text().splitlines()]
    after_scene = lines[lines.index("std_msgs/Int32 test_scene_num") + 1]
    assert after_scene == "\tint32 data"
    assert "\tPoint position" in lines and "\t\tfloat64 x" in lines


def test_interface_show_of_unknown_interfaces():
    result = ros2("interface", "show", "pr2_perception_interfaces/msg/NoSuchThing")
    assert result.returncode == 1 and "Could not find the interface" in result.stderr
    result = ros2("interface", "show", "no_such_pkg/msg/Thing")
    assert result.returncode == 1 and "package 'no_such_pkg' not found" in result.stderr


# -- run ------------------------------------------------------------------------
@pytest.fixture
def fake_prefix(tmp_path):
    """An ament prefix holding package 'ros2cli_fake_pkg' with one executable."""
    index = tmp_path / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True)
    (index / "ros2cli_fake_pkg").touch()
    lib = tmp_path / "lib" / "ros2cli_fake_pkg"
    lib.mkdir(parents=True)
    exe = lib / "say_args"
    exe.write_text("#!/bin/sh\necho \"args: $*\"\nexit 3\n")
    exe.chmod(0o755)
    paths = [str(tmp_path), os.environ.get("AMENT_PREFIX_PATH", "")]
    return cli_env(AMENT_PREFIX_PATH=os.pathsep.join(p for p in paths if p))


def test_run_execs_the_packages_executable_with_its_arguments(fake_prefix):
    result = ros2("run", "ros2cli_fake_pkg", "say_args", "a", "-b", "--ros-args", "-p",
                  "x:=1", env=fake_prefix)
    assert result.stdout == "args: a -b --ros-args -p x:=1\n"
    assert result.returncode == 3  # the executable's own exit code


def test_run_of_an_unknown_package_or_executable(fake_prefix):
    result = ros2("run", "no_such_pkg", "anything", env=fake_prefix)
    assert result.returncode == 1
    assert result.stderr.strip() == "Package 'no_such_pkg' not found"
    result = ros2("run", "ros2cli_fake_pkg", "no_such_exe", env=fake_prefix)
    assert result.returncode == 1
    assert result.stderr.strip() == "No executable found"


# -- message to YAML, without DDS -----------------------------------------------
def test_yaml_summaries_follow_the_field_types():
    from rcl_interfaces.msg import ParameterDescriptor
    from sensor_msgs.msg import CameraInfo

    from ros2_subset._msgyaml import message_to_yaml, summarise_array

    info = CameraInfo(d=[0.1] * 200)
    plain = yaml.safe_load(message_to_yaml(info))
    assert plain["k"] == [0.0] * 9  # short fixed arrays are printed in full
    assert plain["d"] == "<sequence type: double, length: 200>"
    assert yaml.safe_load(message_to_yaml(info, no_arr=True))["k"] == "<array type: double[9]>"
    assert summarise_array([1], "sequence<rcl_interfaces/FloatingPointRange, 1>") == (
        "<sequence type: rcl_interfaces/msg/FloatingPointRange[1], length: 1>")
    long_text = yaml.safe_load(message_to_yaml(ParameterDescriptor(description="x" * 300)))
    assert long_text["description"] == "x" * 128 + "..."


# -- more verbs: service, pub, bw, param dump and describe, node info ------------
@dds
def test_service_list_and_type(talker):
    result = ros2("service", "list", "-t")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert f"/{TALKER}/run [std_srvs/srv/Trigger]" in lines
    assert f"/{TALKER}/get_parameters [rcl_interfaces/srv/GetParameters]" in lines
    assert lines == sorted(lines)
    assert f"/{TALKER}/run" in ros2("service", "list").stdout.splitlines()
    result = ros2("service", "type", f"/{TALKER}/run")
    assert (result.returncode, result.stdout) == (0, "std_srvs/srv/Trigger\n"), result.stderr
    unknown = ros2("service", "type", "--spin-time", "1", "/ros2cli_test/none")
    assert unknown.returncode == 1 and "Unknown service" in unknown.stderr


@dds
def test_service_call_prints_request_and_response(talker):
    before = talker.runs
    result = ros2("service", "call", f"/{TALKER}/run", "std_srvs/srv/Trigger")
    assert result.returncode == 0, result.stderr
    assert talker.runs == before + 1
    assert "requester: making request: std_srvs.srv.Trigger_Request()\n\n" in result.stdout
    assert result.stdout.endswith(
        f"response:\nstd_srvs.srv.Trigger_Response(success=True, message='run {before + 1}')\n\n")

    result = ros2("service", "call", f"/{TALKER}/get_parameters",
                  "rcl_interfaces/srv/GetParameters", "{names: [frame, max_points]}")
    assert result.returncode == 0, result.stderr
    assert "names=['frame', 'max_points']" in result.stdout
    assert "string_value='world'" in result.stdout

    bad = ros2("service", "call", f"/{TALKER}/run", "std_srvs/srv/Trigger", "{nope: 1}")
    assert bad.returncode == 1 and "Failed to populate field" in bad.stderr


@dds
def test_topic_pub_once_and_times(talker):
    talker.heard.clear()
    result = ros2("topic", "pub", "--once", HEARD, "std_msgs/msg/String", "{data: hi there}")
    assert result.returncode == 0, result.stderr
    assert "publisher: beginning loop\n" in result.stdout
    assert "publishing #1: std_msgs.msg.String(data='hi there')\n" in result.stdout
    deadline = time.monotonic() + 5
    while not talker.heard and time.monotonic() < deadline:
        time.sleep(0.05)
    assert [m.data for m in talker.heard] == ["hi there"]

    talker.heard.clear()
    result = ros2("topic", "pub", "-t", "3", "-r", "10", HEARD, "std_msgs/String", "data: x")
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("publishing #") == 3
    deadline = time.monotonic() + 5
    while len(talker.heard) < 3 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert [m.data for m in talker.heard] == ["x"] * 3


@dds
def test_topic_bw_reports_the_cloud_bandwidth(talker):
    result = ros2("topic", "bw", "-n", "2", OBJECTS)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"Subscribed to [{OBJECTS}]\n")
    reports = re.findall(r"^([\d.]+) MB/s from (\d+) messages\n\tMessage size mean: ([\d.]+) MB "
                         r"min: ([\d.]+) MB max: ([\d.]+) MB$", result.stdout, re.M)
    assert len(reports) == 2, result.stdout
    rate, _, mean, smallest, largest = map(float, reports[-1])
    assert smallest == largest == mean == 0.32  # 320 kB of cloud data + the rest, 2 decimals
    assert 0.8 < rate < 2.5  # 5 Hz of it


@dds
def test_param_dump_loads_back_with_params_file(talker, tmp_path):
    import rclpy

    talker.node.set_parameters([rclpy.parameter.Parameter("frame", value="table")])
    result = ros2("param", "dump", TALKER)
    assert result.returncode == 0, result.stderr
    dumped = yaml.safe_load(result.stdout)
    assert list(dumped) == [f"/{TALKER}"]
    values = dumped[f"/{TALKER}"]["ros__parameters"]
    assert values["frame"] == "table"
    assert values["leaf_size"] == pytest.approx(talker.node.get_parameter("leaf_size").value)
    assert isinstance(values["max_points"], int) and values["use_sim_time"] is False

    params_file = tmp_path / "dumped.yaml"
    params_file.write_text(result.stdout)
    # A node of the same name, in a context of its own on a second private domain (no DDS clash)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=claim_domain_id(),
               args=["--ros-args", "--params-file", str(params_file)])
    try:
        node = rclpy.create_node(TALKER, context=context,
                                 automatically_declare_parameters_from_overrides=True)
        loaded = {name: node.get_parameter(name).value for name in values}
        node.destroy_node()
    finally:
        context.try_shutdown()
    assert loaded == values
    talker.node.set_parameters([rclpy.parameter.Parameter("frame", value="world")])


@dds
def test_param_describe(talker):
    result = ros2("param", "describe", TALKER, "leaf_size", "frame")
    assert result.returncode == 0, result.stderr
    assert result.stdout == (
        "Parameter name: leaf_size\n  Type: double\n  Description: voxel edge (m)\n"
        "  Constraints:\n    Min value: 0.001\n    Max value: 0.1\n"
        "Parameter name: frame\n  Type: string\n  Constraints:\n")


@dds
def test_node_info_lists_the_nodes_endpoints(talker):
    result = ros2("node", "info", f"/{TALKER}")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == f"/{TALKER}"
    titles = [line for line in lines if re.match(r"^  \S.*:$", line)]
    assert titles == ["  Subscribers:", "  Publishers:", "  Service Servers:",
                      "  Service Clients:", "  Action Servers:", "  Action Clients:"]
    publishers = lines[lines.index("  Publishers:") + 1:lines.index("  Service Servers:")]
    assert f"    {CHATTER}: std_msgs/msg/String" in publishers
    assert f"    {OBJECTS}: pr2_perception_interfaces/msg/DetectedObjectArray" in publishers
    servers = lines[lines.index("  Service Servers:") + 1:lines.index("  Service Clients:")]
    assert f"    /{TALKER}/run: std_srvs/srv/Trigger" in servers
    missing = ros2("node", "info", "--spin-time", "1", "/no_such_node")
    assert missing.returncode == 1 and "Unable to find node '/no_such_node'" in missing.stderr


@dds
def test_echo_full_length_prints_every_element(talker):
    result = ros2("topic", "echo", "--once", "--full-length", "--field", "objects", OBJECTS,
                  timeout=120)
    assert result.returncode == 0, result.stderr
    (obj,) = document(result.stdout)
    assert obj["label"] == "biscuits"
    expected = (np.arange(16 * CLOUD_POINTS, dtype=np.uint32) % 256).tolist()
    assert obj["cloud"]["data"] == expected


def test_echo_field_of_a_nested_field_without_dds():
    from std_msgs.msg import Header

    from ros2_subset.topic import _format_echo

    class Args:
        field, full_length, truncate_length, no_arr, no_str = "stamp.sec", False, 128, False, False

    header = Header(frame_id="world")
    header.stamp.sec = 42
    assert _format_echo(header, Args) == "42\n"


@dds
def test_service_call_runs_a_real_mover(tmp_path):
    """`ros2 service call /mover_node/run std_srvs/srv/Trigger`, against a mover process."""
    mover = subprocess.Popen([sys.executable, "-m", "pr2_pick_place.nodes.mover_node",
                              "--ros-args", "--params-file", str(REPO / "pr2_pick_place" / "config" / "pick_list_1.yaml"),
                              "--params-file", str(REPO / "pr2_pick_place" / "config" / "dropbox.yaml"),
                              "-p", f"output_dir:={tmp_path}"], env=cli_env(),
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        result = ros2("service", "call", "--timeout", "20", "/mover_node/run",
                      "std_srvs/srv/Trigger")
    finally:
        mover.send_signal(signal.SIGINT)
        try:
            mover.communicate(timeout=COMMAND_TIMEOUT)
        except subprocess.TimeoutExpired:
            mover.kill()
            mover.communicate()
    assert result.returncode == 0, result.stderr
    assert ("std_srvs.srv.Trigger_Response(success=True, "
            "message='waiting for stable detections')") in result.stdout
