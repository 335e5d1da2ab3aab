"""`bringup` starts a scene's whole graph; the `ros2` subset inspects and tunes it over Fast DDS.

One graph (scene 1 at 512x288, picks off) runs for the module; the tests
query it in any order, and one that changes it (a parameter) puts it back.
The stopping tests start a small graph of their own each. Discovery on
this machine takes from a fraction of a second to several seconds per
process, and the nodes start one after another on two cores, so every wait
is generous and bounded: the tests poll until what they expect shows up or
a deadline passes, and never assert how long anything took.
"""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import yaml

BIN = Path(sys.executable).parent
GRAPH_NODES = ["/classifier_node", "/cluster_node", "/filter_node", "/mover_node", "/tabletop_sim"]
SCENE_1_OBJECTS = ["biscuits", "soap", "soap2"]   # config/pick_list_1.yaml, in order
STARTUP_TIMEOUT = 120.0   # whole graph up and seen by a fresh ros2 process
COMMAND_TIMEOUT = 90.0    # one ros2 invocation (its own discovery waits included)
SPIN_TIME = "30"          # --spin-time of targeted look-ups: waits for a node / topic
STOP_TIMEOUT = 60.0       # bringup's own stop waits up to 10 s, then kills


def env(**extra):
    variables = dict(os.environ, PYTHONUNBUFFERED="1")
    variables.update(extra)
    return variables


def bringup_command(*args):
    script = BIN / "bringup"
    if script.is_file():
        return [str(script), *args]
    return [sys.executable, "-m", "pr2_tools.bringup", *args]


def ros2(*args, timeout=COMMAND_TIMEOUT):
    script = BIN / "ros2"
    command = [str(script)] if script.is_file() else [sys.executable, "-m",
                                                      "ros2_subset"]
    return subprocess.run(command + list(args), capture_output=True, text=True, env=env(),
                          timeout=timeout)


def poll(probe, timeout, period=1.0):
    """`probe()` until it returns something truthy or `timeout` passes; its last value."""
    deadline = time.monotonic() + timeout
    while True:
        result = probe()
        if result or time.monotonic() >= deadline:
            return result
        time.sleep(period)


def children_of(process):
    try:
        return psutil.Process(process.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def log_tail(path, size=4000):
    try:
        return Path(path).read_text(errors="replace")[-size:]
    except OSError:
        return ""


def stop_and_clean_up(process, children):
    """Teardown safety net: whatever a failed test left running goes (by pid only)."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    for child in children:
        try:
            child.kill()
        except psutil.NoSuchProcess:
            pass


class RunningGraph:
    def __init__(self, output_dir: Path, log_path: Path, extra_args=(), preexec_fn=None):
        self.output_dir = output_dir
        self.log_path = log_path
        self.log = open(log_path, "w")
        self.process = subprocess.Popen(
            bringup_command(*extra_args, f"output_dir:={output_dir}"),
            stdout=self.log, stderr=subprocess.STDOUT, env=env(), preexec_fn=preexec_fn)
        self.children = []

    def wait_for_children(self, count, timeout=60.0):
        """The processes bringup started (all of them, once `count` are there)."""
        poll(lambda: len(children_of(self.process)) >= count, timeout, period=0.2)
        self.children = children_of(self.process)
        return self.children

    def wait_for_log(self, text, timeout):
        return poll(lambda: text in log_tail(self.log_path, 100_000), timeout, period=0.5)

    def close(self):
        stop_and_clean_up(self.process, self.children + children_of(self.process))
        self.log.close()

    def describe(self):
        return f"bringup log ({self.log_path}):\n{log_tail(self.log_path)}"


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    work = tmp_path_factory.mktemp("bringup")
    running = RunningGraph(work / "outputs", work / "bringup.log",
                           ["scene:=test1", "width:=512", "height:=288", "execute_picks:=false"])
    running.wait_for_children(3)
    yield running
    running.close()


# -- arguments (no graph) ---------------------------------------------------------
def test_an_unknown_scene_is_refused_at_once_with_the_scene_names():
    result = subprocess.run(bringup_command("scene:=nosuch"), capture_output=True, text=True,
                            env=env(), timeout=60)
    assert result.returncode != 0
    assert "unknown scene 'nosuch'" in result.stderr
    for scene in ("test1", "test2", "test3"):
        assert scene in result.stderr


@pytest.mark.parametrize("argument, message", [
    ("foo", "arguments look like name:=value, got 'foo'"),
    ("colour:=red", "unknown argument 'colour'"),
])
def test_arguments_that_are_not_known_name_value_pairs_are_refused(argument, message):
    result = subprocess.run(bringup_command(argument), capture_output=True, text=True,
                            env=env(), timeout=60)
    assert result.returncode == 2
    assert message in result.stderr


def test_the_graph_commands_name_executables_that_exist():
    from pr2_tools.bringup import DEFAULTS, graph_commands

    composed = graph_commands(dict(DEFAULTS, scene="test1"))
    separate = graph_commands(dict(DEFAULTS, scene="test1", composed="false"))
    names = [Path(command[0]).name for command in separate]
    assert names == ["tabletop_sim", "filter_node", "cluster_node", "classifier_node", "collision_map_node",
                     "mover_node"]
    assert [Path(command[0]).name for command in composed] == [
        "tabletop_sim", "perception_container", "mover_node"]
    for command in composed + separate:
        assert os.path.isabs(command[0]) and os.access(command[0], os.X_OK), command[0]
    # a scene with no pick list has no mover
    assert [Path(c[0]).name for c in graph_commands(dict(DEFAULTS, scene="random"))] == [
        "tabletop_sim", "perception_container"]


def test_composed_all_puts_the_simulator_in_the_container_with_its_own_parameters():
    from pr2_tools.bringup import DEFAULTS, graph_commands

    commands = graph_commands(dict(DEFAULTS, scene="test2", composed="all", width="640", height="360"))
    assert [Path(command[0]).name for command in commands] == ["perception_container", "mover_node"]
    container = commands[0]
    assert container[container.index("--nodes") + 1] == "sim,filter,cluster,classifier,collision_map"
    for name, value in (("scene", "test2"), ("width", "640"), ("height", "360"), ("rate", "15.0")):
        assert f"tabletop_sim:{name}:={value}" in container  # the simulator's alone
    assert not any(arg.startswith(("scene:=", "width:=")) for arg in container)
    # Without a simulator here there is nothing more to compose.
    real = graph_commands(dict(DEFAULTS, sim="false", composed="all"))
    assert real == graph_commands(dict(DEFAULTS, sim="false", composed="true"))
    perception_side = graph_commands(dict(DEFAULTS, scene="test2", side="perception", composed="all"))
    assert perception_side == graph_commands(dict(DEFAULTS, scene="test2", side="perception"))
    with pytest.raises(ValueError, match="composed must be true, false or all, got 'sometimes'"):
        graph_commands(dict(DEFAULTS, composed="sometimes"))


# -- the command lines (no graph) ---------------------------------------------------
CONFIG = Path(__file__).resolve().parent.parent / "pr2_perception" / "config"
TASK_CONFIG = Path(__file__).resolve().parent.parent / "pr2_pick_place" / "config"
CAMERA_TOPIC = "/camera/depth_registered/points"


def exe(name):
    from pr2_tools.bringup import executable

    return executable(name)


def write_params(path, parameters, node="mover_node"):
    path.write_text(yaml.safe_dump({node: {"ros__parameters": parameters}}))
    return str(path)


def own_pick_list(folder, **extra):
    """A real robot's pick list with its own bins (in base_link)."""
    return write_params(folder / "my_pick_list.yaml", {
        "test_scene_num": 1, "pick_list": {"objects": ["soap"], "groups": ["red"]},
        "dropbox": {"arms": ["left"], "groups": ["red"], "positions": [0.2, 0.6, 0.5]}, **extra})


def test_the_simulated_scene_s_command_lines():
    """What `bringup scene:=test1` (and the demo) start: the simulator's files, and the frame
    every node agrees on."""
    from pr2_tools.bringup import DEFAULTS, graph_commands

    assert graph_commands(dict(DEFAULTS)) == [
        [exe("tabletop_sim"), "--ros-args", "-p", "scene:=test1", "-p", "seed:=0", "-p", "rate:=15.0",
         "-p", "noise:=true", "-p", "width:=1024", "-p", "height:=576"],
        [exe("perception_container"), "--nodes", "filter,cluster,classifier,collision_map", "--ros-args",
         "--params-file", str(CONFIG / "perception.yaml"),
         "-p", "filter_node:working_frame:=world", "-p", "collision_map_node:frame_id:=world",
         "-p", "classifier_node:camera_frame:=camera_rgb_optical_frame",
         "-p", "classifier_node:camera_info_topic:=camera/rgb/camera_info"],
        [exe("mover_node"), "--ros-args", "--params-file", str(TASK_CONFIG / "pick_list_1.yaml"),
         "--params-file", str(TASK_CONFIG / "dropbox.yaml"),
         "-p", "output_dir:=outputs", "-p", "execute_picks:=true", "-p", "frame_id:=world"]]
    challenge = graph_commands(dict(DEFAULTS, scene="challenge"))
    assert challenge[1][4:8] == ["--params-file", str(CONFIG / "perception.yaml"),
                                 "--params-file", str(CONFIG / "perception_challenge.yaml")]
    assert challenge[2][2:6] == ["--params-file", str(TASK_CONFIG / "pick_list_4.yaml"),
                                 "--params-file", str(TASK_CONFIG / "dropbox_challenge.yaml")]


def test_foxglove_true_adds_the_bridge_under_the_graph_s_namespace(tmp_path):
    """foxglove:=true: one more process, the Foxglove bridge on its defaults, namespaced with
    the rest so that it serves this robot's topics."""
    from pr2_tools.bringup import DEFAULTS, graph_commands

    plain = graph_commands(dict(DEFAULTS))
    assert graph_commands(dict(DEFAULTS, foxglove="true")) == plain + [[exe("foxglove_bridge"), "--ros-args"]]
    assert graph_commands(dict(DEFAULTS, foxglove="true", ns="robot1"), tmp_path)[-1] == [
        exe("foxglove_bridge"), "--ros-args", "-r", "__ns:=/robot1"]


def test_a_real_robot_s_command_lines_use_no_simulator_file(tmp_path):
    """sim:=false with no scene: the built-in perception parameters (no crop of the
    simulator's table, auto_level on), the working frame for the filter, the collision map
    and the mover, and the pick list's own dropboxes."""
    from pr2_tools.bringup import DEFAULTS, graph_commands

    pick_list = own_pick_list(tmp_path)
    commands = graph_commands(dict(DEFAULTS, sim="false", cloud_topic=CAMERA_TOPIC, working_frame="base_link",
                                   pick_list=pick_list, execute_picks="false"))
    assert commands == [
        [exe("perception_container"), "--nodes", "filter,cluster,classifier,collision_map", "--ros-args",
         "-p", "filter_node:working_frame:=base_link", "-p", "collision_map_node:frame_id:=base_link",
         "-r", f"filter_node:/pr2/world/points:={CAMERA_TOPIC}"],
        [exe("mover_node"), "--ros-args", "--params-file", pick_list,
         "-p", "output_dir:=outputs", "-p", "execute_picks:=false", "-p", "frame_id:=base_link"]]
    # Without a pick list there is no mover, and perception alone runs.
    assert graph_commands(dict(DEFAULTS, sim="false", working_frame="base_link")) == [commands[0][:-2]]


def test_a_real_robot_s_own_files_come_after_the_defaults_and_before_the_frame(tmp_path):
    from pr2_tools.bringup import DEFAULTS, graph_commands

    pick_list = own_pick_list(tmp_path, frame_id="odom")
    dropboxes = write_params(tmp_path / "my_dropboxes.yaml", {
        "dropbox": {"arms": ["right"], "groups": ["red"], "positions": [0.2, -0.6, 0.5]}})
    perception = write_params(tmp_path / "my_perception.yaml", {"crop_z": [0.6, 1.2]}, node="filter_node")
    separate = graph_commands(dict(DEFAULTS, sim="false", composed="false", working_frame="base_link",
                                   pick_list=pick_list, dropboxes=dropboxes, perception_params=perception))
    perception_args = ["--ros-args", "--params-file", perception,
                       "-p", "filter_node:working_frame:=base_link", "-p", "collision_map_node:frame_id:=base_link"]
    assert separate == [[exe(f"{name}_node"), *perception_args]
                        for name in ("filter", "cluster", "classifier", "collision_map")] + [
        # dropboxes:= over the pick list's bins; working_frame over the pick list's frame_id
        [exe("mover_node"), "--ros-args", "--params-file", pick_list, "--params-file", dropboxes,
         "-p", "output_dir:=outputs", "-p", "execute_picks:=true", "-p", "frame_id:=base_link"]]


def test_every_node_with_a_frame_parameter_gets_the_working_frame():
    """The frame parameters as the nodes declare them (docs/nodes.md, which test_docs keeps
    equal to the live nodes), against what bringup hands each of the graph's nodes."""
    from pr2_tools.bringup import DEFAULTS, FRAME_PARAMETERS, PERCEPTION_NODES, graph_commands

    graph_nodes = [f"{name}_node" for name in PERCEPTION_NODES] + ["mover_node"]
    reference = (Path(__file__).resolve().parent.parent / "docs" / "nodes.md").read_text()
    declared = {}
    for section in reference.split("\n## ")[1:]:
        node = section.split("\n", 1)[0].strip()
        for name in re.findall(r"^\| `([a-z_.]+)` \| string \|", section, flags=re.M):
            # camera_frame names the camera, not the working frame (tested below).
            if node in graph_nodes and (name == "frame_id" or name.endswith("_frame")) \
                    and name != "camera_frame":
                declared[node] = name
    assert declared == FRAME_PARAMETERS
    separate = graph_commands(dict(DEFAULTS, scene="test1", composed="false", working_frame="odom"))
    by_node = {Path(command[0]).name: command for command in separate}
    for node, parameter in FRAME_PARAMETERS.items():
        prefix = "" if node == "mover_node" else f"{node}:"
        assert f"{prefix}{parameter}:=odom" in by_node[node], by_node[node]


def test_the_classifier_knows_the_simulator_s_camera_or_the_one_named():
    from pr2_sim.sim_node import CAMERA_INFO_TOPIC, OPTICAL_FRAME
    from pr2_tools.bringup import DEFAULTS, SIMULATOR_CAMERA_FRAME, SIMULATOR_CAMERA_INFO, graph_commands

    assert (SIMULATOR_CAMERA_FRAME, SIMULATOR_CAMERA_INFO) == (OPTICAL_FRAME, CAMERA_INFO_TOPIC)

    def classifier_args(**settings):
        commands = graph_commands(dict(DEFAULTS, composed="false", **settings))
        return [arg for command in commands if Path(command[0]).name == "classifier_node"
                for arg in command if "camera_" in arg]

    simulator = ["classifier_node:camera_frame:=camera_rgb_optical_frame",
                 "classifier_node:camera_info_topic:=camera/rgb/camera_info"]
    assert classifier_args(scene="test1") == simulator
    assert classifier_args(sim="false", scene="test3") == simulator
    assert classifier_args(sim="false") == []  # a robot's camera is unknown: the fixed viewpoint
    assert classifier_args(sim="false", camera_frame="kinect_rgb_optical_frame") == \
        ["classifier_node:camera_frame:=kinect_rgb_optical_frame"]
    assert classifier_args(sim="false", camera_frame="kinect_rgb_optical_frame",
                           camera_info_topic="/kinect/rgb/camera_info") == \
        ["classifier_node:camera_frame:=kinect_rgb_optical_frame",
         "classifier_node:camera_info_topic:=/kinect/rgb/camera_info"]


def test_the_simulator_on_another_host_takes_the_scene_s_files():
    """sim:=false scene:=test3: everything the simulator's graph has but the simulator."""
    from pr2_tools.bringup import DEFAULTS, graph_commands

    assert graph_commands(dict(DEFAULTS, sim="false", scene="test3")) == \
        graph_commands(dict(DEFAULTS, scene="test3"))[1:]


def test_a_user_s_perception_file_goes_over_the_simulator_s(tmp_path):
    from pr2_tools.bringup import DEFAULTS, graph_commands

    mine, copies = tmp_path / "mine", tmp_path / "copies"
    mine.mkdir(), copies.mkdir()
    perception = write_params(mine / "perception.yaml", {"voxel_leaf": 0.01}, node="filter_node")
    container = graph_commands(dict(DEFAULTS, scene="test1", perception_params=perception))[1]
    assert container[4:8] == ["--params-file", str(CONFIG / "perception.yaml"), "--params-file", perception]
    # Under a namespace both are copied, and the same name must not make them one copy.
    container = graph_commands(dict(DEFAULTS, scene="test1", perception_params=perception, ns="robot1"), copies)[1]
    files = [Path(container[i + 1]) for i, arg in enumerate(container) if arg == "--params-file"]
    assert len(set(files)) == len(files) == 5  # ours, the user's, the two nodes' frames, the camera
    shipped, own = (yaml.safe_load(f.read_text())["robot1"]["filter_node"]["ros__parameters"] for f in files[:2])
    assert shipped["crop_x"] == [0.33, 0.87]
    assert own == {"voxel_leaf": 0.01}


def test_the_camera_side_and_the_perception_side_split_the_graph_at_the_filter():
    """side:=camera runs what must sit beside the camera (the simulator, the filter that
    shrinks its clouds), side:=perception the rest; between them, every process of side:=all."""
    from pr2_tools.bringup import DEFAULTS, graph_commands

    everything = graph_commands(dict(DEFAULTS))
    camera = graph_commands(dict(DEFAULTS, side="camera"))
    perception = graph_commands(dict(DEFAULTS, side="perception"))
    assert camera == [
        everything[0],
        [exe("perception_container"), "--nodes", "filter", "--ros-args",
         "--params-file", str(CONFIG / "perception.yaml"), "-p", "filter_node:working_frame:=world"]]
    assert perception == [
        [exe("perception_container"), "--nodes", "cluster,classifier,collision_map", "--ros-args",
         "--params-file", str(CONFIG / "perception.yaml"), "-p", "collision_map_node:frame_id:=world",
         "-p", "classifier_node:camera_frame:=camera_rgb_optical_frame",
         "-p", "classifier_node:camera_info_topic:=camera/rgb/camera_info"],
        everything[2]]
    separate = [Path(c[0]).name for side in ("camera", "perception")
                for c in graph_commands(dict(DEFAULTS, side=side, composed="false"))]
    assert separate == [Path(c[0]).name for c in graph_commands(dict(DEFAULTS, composed="false"))]
    # A real robot's camera host: the filter on the robot's cloud topic, no simulator.
    assert graph_commands(dict(DEFAULTS, side="camera", sim="false", cloud_topic=CAMERA_TOPIC,
                               working_frame="base_link")) == [
        [exe("perception_container"), "--nodes", "filter", "--ros-args",
         "-p", "filter_node:working_frame:=base_link", "-r", f"filter_node:/pr2/world/points:={CAMERA_TOPIC}"]]


@pytest.mark.parametrize("arguments, message", [
    ({"side": "robot"}, "side must be one of all, camera, perception, got 'robot'"),
    ({"side": "camera", "pick_list": "/some/pick_list.yaml"}, "the mover, which runs on side:=perception"),
])
def test_a_side_that_does_not_exist_or_does_not_run_the_mover_is_refused(arguments, message):
    from pr2_tools.bringup import DEFAULTS, graph_commands

    with pytest.raises(ValueError, match=re.escape(message)):
        graph_commands(dict(DEFAULTS, **arguments))


@pytest.mark.parametrize("environ, warned", [
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, True),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": "192.168.1.20"}, False),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, False),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF", "ROS_STATIC_PEERS": "192.168.1.20"}, True),
])
def test_a_side_whose_discovery_cannot_reach_another_host_is_warned_about(environ, warned):
    from pr2_tools.bringup import discovery_warning

    assert bool(discovery_warning("camera", environ)) == warned
    assert discovery_warning("all", environ) == ""


@pytest.mark.parametrize("arguments, message", [
    ({"pick_list": "PICK_LIST_WITHOUT_BINS"}, "no dropboxes for the mover"),
    ({"dropboxes": "DROPBOXES"}, "dropboxes:= is for the mover, which runs only with a pick list"),
    ({"perception_params": "/nowhere.yaml"}, "perception params file not found: /nowhere.yaml"),
    ({"pick_list": "PICK_LIST_WITHOUT_BINS", "dropboxes": "/nowhere.yaml"}, "dropboxes file not found"),
])
def test_a_real_robot_graph_that_cannot_work_is_refused(tmp_path, arguments, message):
    from pr2_tools.bringup import DEFAULTS, graph_commands

    files = {"PICK_LIST_WITHOUT_BINS": write_params(tmp_path / "pick_list.yaml", {"test_scene_num": 1}),
             "DROPBOXES": write_params(tmp_path / "dropboxes.yaml", {"dropbox": {"arms": ["left"]}})}
    arguments = {name: files.get(value, value) for name, value in arguments.items()}
    with pytest.raises(ValueError, match=re.escape(message)):
        graph_commands(dict(DEFAULTS, sim="false", **arguments))


def test_bringup_refuses_a_real_robot_pick_list_without_bins_before_starting_anything(tmp_path):
    pick_list = write_params(tmp_path / "pick_list.yaml", {"test_scene_num": 1})
    result = subprocess.run(bringup_command("sim:=false", f"pick_list:={pick_list}"), capture_output=True,
                            text=True, env=env(), timeout=60)
    assert result.returncode == 2
    assert "dropboxes:=FILE" in result.stderr, result.stderr


# -- the running graph, through the ros2 subset -------------------------------------
@pytest.mark.dds
@pytest.mark.slow
def test_node_list_shows_every_node_of_the_graph(graph):
    def listed():
        result = ros2("node", "list", "--spin-time", "10")
        names = result.stdout.splitlines()
        return names if all(node in names for node in GRAPH_NODES) else None

    names = poll(listed, STARTUP_TIMEOUT)
    assert names, f"not all of {GRAPH_NODES} appeared\n{graph.describe()}"
    assert graph.process.poll() is None, graph.describe()


def detected_labels(stdout):
    message = yaml.safe_load(stdout.partition("---\n")[0]) or {}
    return [obj["label"] for obj in message.get("objects") or []]


@pytest.mark.dds
@pytest.mark.slow
def test_echo_once_shows_the_scene_1_objects_recognised(graph):
    seen = []

    def recognised():
        result = ros2("topic", "echo", "--once", "--spin-time", SPIN_TIME,
                      "/pr2/detected_objects")
        if result.returncode != 0:
            seen.append(result.stderr.strip()[-300:])
            return None
        labels = detected_labels(result.stdout)
        seen.append(labels)
        return labels if set(SCENE_1_OBJECTS) <= set(labels) else None

    # A few messages at most: the first frames can come before the classifier is loaded.
    labels = poll(recognised, STARTUP_TIMEOUT)
    assert labels, f"echo results: {seen}\n{graph.describe()}"
    assert sorted(labels) == sorted(SCENE_1_OBJECTS), labels


@pytest.mark.dds
@pytest.mark.slow
def test_the_mover_writes_output_1_yaml(graph):
    output = graph.output_dir / "output_1.yaml"
    assert poll(output.is_file, STARTUP_TIMEOUT), graph.describe()
    entries = yaml.safe_load(output.read_text())["object_list"]
    assert [e["object_name"] for e in entries] == SCENE_1_OBJECTS
    assert {e["test_scene_num"] for e in entries} == {1}
    assert [e["arm_name"] for e in entries] == ["right", "right", "left"]


def param_get(node, name):
    return ros2("param", "get", "--spin-time", SPIN_TIME, node, name)


def param_set(node, name, value):
    return ros2("param", "set", "--spin-time", SPIN_TIME, node, name, value)


def param_get_when_up(node, name):
    """`param get` once the node answers: a node that is listed can still be too busy
    starting (loading the model, the first frames) to answer before the call times out."""
    results = []

    def answered():
        results.append(param_get(node, name))
        return results[-1].returncode == 0

    poll(answered, STARTUP_TIMEOUT)
    return results[-1]


@pytest.mark.dds
@pytest.mark.slow
def test_param_set_changes_the_cluster_tolerance(graph):
    before = param_get_when_up("/cluster_node", "cluster_tolerance")
    assert before.returncode == 0, before.stderr + graph.describe()
    assert before.stdout != "Double value is: 0.02\n"  # so that setting it changes it
    try:
        result = param_set("/cluster_node", "cluster_tolerance", "0.02")
        assert result.returncode == 0, result.stderr + graph.describe()
        assert result.stdout == "Set parameter successful\n"
        got = param_get("/cluster_node", "cluster_tolerance")
        assert got.returncode == 0, got.stderr
        assert got.stdout == "Double value is: 0.02\n"
    finally:
        # The other tests see the graph as bringup started it, whatever their order.
        original = before.stdout.removeprefix("Double value is: ").strip()
        restored = param_set("/cluster_node", "cluster_tolerance", original)
        assert restored.returncode == 0, restored.stderr
        assert param_get("/cluster_node", "cluster_tolerance").stdout == before.stdout


@pytest.mark.dds
@pytest.mark.slow
@pytest.mark.parametrize("name, value, words", [
    ("cluster_tolerance", "-0.1", ["cluster_tolerance", "out of range"]),
    ("cluster_min_size", "30000", ["cluster_max_size", "cluster_min_size"]),
])
def test_param_set_refuses_a_bad_value_with_its_reason(graph, name, value, words):
    before = param_get_when_up("/cluster_node", name)
    assert before.returncode == 0, before.stderr + graph.describe()

    result = param_set("/cluster_node", name, value)
    assert result.returncode == 1, result.stdout + result.stderr
    assert result.stderr.startswith("Setting parameter failed: "), result.stderr
    reason = result.stderr.partition("Setting parameter failed: ")[2]
    for word in words:
        assert word in reason, reason
    assert param_get("/cluster_node", name).stdout == before.stdout  # unchanged


# -- a real robot's graph (its own, under a namespace: the module's graph runs meanwhile) --
@pytest.mark.dds
@pytest.mark.slow
def test_a_real_robot_s_graph_runs_every_node_in_its_frame_with_its_own_files(tmp_path):
    pick_list = own_pick_list(tmp_path)
    running = RunningGraph(tmp_path / "outputs", tmp_path / "bringup.log",
                           ["sim:=false", "ns:=robot", "working_frame:=base_link", "execute_picks:=false",
                            f"pick_list:={pick_list}", "cloud_topic:=camera/points"])
    try:
        expected = {
            ("filter_node", "working_frame"): "String value is: base_link",
            ("collision_map_node", "frame_id"): "String value is: base_link",
            ("mover_node", "frame_id"): "String value is: base_link",
            ("filter_node", "auto_level"): "Boolean value is: True",
            ("filter_node", "crop_z"): "-100.0, 100.0",            # no crop of the simulator's table
            ("mover_node", "dropbox.positions"): "0.2, 0.6, 0.5",  # the pick list's own bin
        }
        for (node, name), text in expected.items():
            got = param_get_when_up(f"/robot/{node}", name)
            assert got.returncode == 0 and text in got.stdout, (node, name, got.stdout, got.stderr,
                                                                running.describe())
        assert running.process.poll() is None, running.describe()
    finally:
        running.close()


# -- stopping (a small graph of its own each) -----------------------------------------
def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def process_name(process):
    """The executable a child runs: the script of a Python console script, else its name."""
    command = process.cmdline()
    return Path(command[1] if len(command) > 1 else process.name()).name


@pytest.mark.dds
@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGINT", "SIGTERM", "SIGINT inherited as ignored"])
def test_bringup_stops_every_process_of_the_graph(tmp_path, how):
    """Ctrl-C (SIGINT), SIGTERM (what `kill` and process managers send), and SIGINT for a
    bringup that was started in the background by a shell script (which makes it inherit
    SIGINT ignored)."""
    running = RunningGraph(tmp_path / "outputs", tmp_path / "bringup.log",
                           ["scene:=test1", "width:=128", "height:=72", "execute_picks:=false"],
                           preexec_fn=_ignore_sigint if how.endswith("ignored") else None)
    try:
        children = running.wait_for_children(3)
        assert len(children) == 3, running.describe()
        assert running.wait_for_log("[tabletop_sim]: scene test1", STARTUP_TIMEOUT), \
            running.describe()
        names = sorted(process_name(c) for c in children if c.is_running())
        assert names == ["mover_node", "perception_container", "tabletop_sim"], names
        assert running.process.poll() is None, running.describe()
        running.process.send_signal(signal.SIGTERM if how == "SIGTERM" else signal.SIGINT)
        assert running.process.wait(timeout=STOP_TIMEOUT) == 0, running.describe()
        _, alive = psutil.wait_procs(children, timeout=10)
        assert not alive, f"still running after bringup exited: {alive}"
    finally:
        running.close()
