"""bringup: start one scene's whole graph and keep it running (our stand-in for a launch file).

    bringup scene:=test2 [seed:=0] [rate:=15.0] [noise:=true] [execute_picks:=true]
            [width:=1024] [height:=576] [output_dir:=outputs] [composed:=true|false|all] [ns:=robot1]
            [side:=all|camera|perception] [foxglove:=true]
    bringup sim:=false cloud_topic:=/camera/depth/points [working_frame:=base_link]
            [camera_frame:=camera_rgb_optical_frame] [camera_info_topic:=/camera/rgb/camera_info]
            [pick_list:=my_pick_list.yaml]
            [dropboxes:=my_dropboxes.yaml] [perception_params:=my_perception.yaml]
            [execute_picks:=false]

Processes: tabletop_sim, perception_container (filter, cluster, classifier and the
collision map in one process; composed:=false runs them as four processes, composed:=all
puts the simulator in the container too, which hands its cloud to the filter decoded), and
for the test scenes the mover_node with config/pick_list_N.yaml and config/dropbox.yaml.
working_frame goes to every node that has a frame parameter (the filter's working_frame,
the collision map's and the mover's frame_id), after any params file, so they agree.
camera_frame goes to the classifier: the camera's tf frame, whose origin surface normals
face (the simulator's camera when a scene is given; on a real robot, without it, the
classifier's fixed viewpoint parameter). So does camera_info_topic, the camera's CameraInfo,
which tells the classifier where the image's edges are (the simulator's when a scene is
given; on a real robot, without it, none).

On a real robot (sim:=false) there is no simulator: the filter reads the robot's own
cloud topic (cloud_topic) and brings it into working_frame with the robot's tf, with the
built-in perception parameters (no workspace crop, auto_level on) and perception_params
over them; with a pick_list the mover runs and calls the robot's /pick_place_routine
unless execute_picks:=false. Its dropboxes come from dropboxes:=FILE, else from the pick
list itself; none of the simulator's files is used. sim:=false scene:=test3 instead means
the simulator runs elsewhere: that scene's pick list, perception files and dropboxes, as
with the simulator here.
Ctrl-C stops them all. Then, in another terminal: `ros2 topic list`,
`ros2 topic echo /pr2/detected_objects --once`, `ros2 param set /filter_node ...`.

side:=camera and side:=perception split the graph between two hosts (docs/across-machines.md):
the camera's host runs the simulator (with sim:=true) and the filter, so that only the filter's
small outputs cross the network, not the 9 MB clouds; the perception host runs the cluster and
classifier nodes, the collision map and the mover. side:=all (the default) runs both here. Both
hosts need the same ROS_DOMAIN_ID and discovery that reaches the other one
(ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, or ROS_STATIC_PEERS); bringup warns when it is LOCALHOST.

foxglove:=true adds the Foxglove bridge (foxglove_bridge, docs/foxglove.md) on its defaults:
ws://localhost:8765 for the Foxglove app, this host only.

ns:=robot1 runs the whole graph under the namespace /robot1 (`-r __ns:=/robot1` for every
process): /robot1/pr2/world/points, /robot1/pick_place_routine, /robot1/tf, /robot1/filter_node
..., so a second robot's graph shares the domain without crossing the first one's.
cloud_topic, when relative, resolves under the namespace too.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from pr2_perception.paths import config_dir
from pr2_perception.ros.process import isolate_graph
from .defaults import OUTPUT_DIR, SCENE_CONFIG, SCENE_NUMBERS, SEED, TEST_SCENES

PICK_LISTS = SCENE_NUMBERS
"""Scenes with a pick list (config/pick_list_N.yaml), hence a mover: the test scenes and the
challenge (scene 4)."""
DEFAULTS = {"scene": "", "seed": str(SEED), "rate": "15.0", "noise": "true",
            "execute_picks": "true", "width": "1024", "height": "576", "output_dir": OUTPUT_DIR,
            "composed": "true", "sim": "true", "cloud_topic": "pr2/world/points",
            "working_frame": "world", "camera_frame": "", "camera_info_topic": "", "pick_list": "", "dropboxes": "", "perception_params": "",
            "ns": "", "side": "all", "foxglove": "false"}
"""Every argument and its value when not given. An empty scene is test1 with the simulator, and
with sim:=false a real robot, which uses none of the simulator's files (see scene_of)."""
SIMULATED_SCENE = TEST_SCENES[0]
PERCEPTION_NODES = ("filter", "cluster", "classifier", "collision_map")
"""The perception graph's nodes: composable names, and executables with ``_node`` appended."""
SIDES = {"all": PERCEPTION_NODES, "camera": PERCEPTION_NODES[:1], "perception": PERCEPTION_NODES[1:]}
"""The perception nodes each side:= runs. The camera's side has the simulator too, the perception
side the mover: beside the camera, the filter shrinks each 9 MB cloud to its table and object
points (about 0.6 MB a frame in scene 1, bench/bench_two_hosts.py) before anything crosses."""
FILTER_INPUT = "pr2/world/points"
"""The filter's input topic, relative (filter_node.INPUT_TOPIC; not imported: it would load the node)."""
SIMULATOR_CAMERA_FRAME = "camera_rgb_optical_frame"
"""The simulator's camera frame on tf (pr2_sim.sim_node.OPTICAL_FRAME; not imported: it would
load the node)."""
SIMULATOR_CAMERA_INFO = "camera/rgb/camera_info"
"""The simulator's CameraInfo topic, relative (pr2_sim.sim_node's)."""
FRAME_PARAMETERS = {"filter_node": "working_frame", "collision_map_node": "frame_id", "mover_node": "frame_id"}
"""The graph's nodes that take a frame, and the parameter naming it: working_frame goes to each,
since the collision map and the mover drop anything not in the frame the filter publishes in."""
NAMESPACE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*")


def parse_launch_args(argv) -> dict:
    """`name:=value` arguments, as ros2 launch takes them; unknown names are errors."""
    settings = dict(DEFAULTS)
    for arg in argv:
        name, sep, value = arg.partition(":=")
        if not sep:
            raise ValueError(f"arguments look like name:=value, got '{arg}'")
        if name not in DEFAULTS:
            raise ValueError(f"unknown argument '{name}'; known: {', '.join(DEFAULTS)}")
        settings[name] = value
    return settings


def check_scene(scene: str) -> None:
    from pr2_sim.scenes import list_scenes

    if scene != "random" and scene not in list_scenes() and not os.path.isfile(scene):
        raise ValueError(f"unknown scene '{scene}'; choose one of {', '.join(list_scenes() + ['random'])} "
                         "or give a path to a scene YAML")


def owning_package(name: str) -> str | None:
    """The ament package whose console script ``name`` is (`ros2 run <package> <name>`): the
    top-level module its entry point names, as each of our packages is named after its module."""
    from importlib.metadata import entry_points

    for entry in entry_points(group="console_scripts", name=name):
        return entry.module.partition(".")[0]
    return None


def executable(name: str) -> str:
    """The path of one of our executables.

    In the venv they are all linked beside the running script (bin/) and the interpreter,
    so `.venv/bin/bringup` works without the venv being activated; in a colcon install
    each is in lib/<its package>/ of the package's prefix, which is not on PATH. PATH is
    the last resort.
    """
    directories = [Path(sys.argv[0]).absolute().parent, Path(sys.executable).parent]
    package = owning_package(name)
    if package is not None:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix

        try:
            directories.append(Path(get_package_prefix(package)) / "lib" / package)
        except PackageNotFoundError:
            pass
    for directory in directories:
        candidate = directory / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    return shutil.which(name) or name


def true(settings: dict, name: str) -> bool:
    value = settings[name].lower()
    if value not in ("true", "false"):
        raise ValueError(f"{name} must be true or false, got '{settings[name]}'")
    return value == "true"


COMPOSITIONS = ("true", "false", "all")
"""``composed``'s values: the perception nodes in one container, a process each, or the
simulator in that container too."""


def composition(settings: dict) -> str:
    """``composed``, one of COMPOSITIONS."""
    value = settings["composed"].lower()
    if value not in COMPOSITIONS:
        raise ValueError(f"composed must be true, false or all, got '{settings['composed']}'")
    return value


def namespace(settings: dict) -> str:
    """The graph's namespace without slashes ('' = the root); ValueError for an invalid one."""
    ns = settings["ns"].strip("/")
    if ns and not NAMESPACE.fullmatch(ns):
        raise ValueError(f"ns must be a ROS namespace like robot1 or fleet/robot1, got '{settings['ns']}'")
    return ns


class ParamsFiles:
    """Params files as the processes of a graph under ``ns`` take them.

    rcl matches a file's ``filter_node:`` only to /filter_node (and ``-p filter_node:name:=``
    likewise), never to /robot1/filter_node; so under a namespace each file is copied into
    ``folder`` with its nodes nested under the namespace key (what nav2's
    ``RewrittenYaml(root_key=namespace)`` does), which rcl reads as /robot1/filter_node.
    At the root the files are used as they are.
    """

    def __init__(self, ns: str, folder: Path | None):
        self.ns, self.folder = ns, folder
        self.written: set[str] = set()
        if ns and folder is None:
            raise ValueError("a graph under a namespace needs a folder for its params files")

    def file(self, path) -> list[str]:
        if not self.ns:
            return ["--params-file", str(path)]
        return self._write(Path(path).name, yaml.safe_load(Path(path).read_text()) or {})

    def node_values(self, node: str, values: dict) -> list[str]:
        """Parameters for one node of a process (the others neither get nor warn about them)."""
        if not self.ns:
            return [arg for name, value in values.items() for arg in ("-p", f"{node}:{name}:={value}")]
        return self._write(f"{node}_overrides.yaml", {node: {"ros__parameters": values}})

    def _write(self, name: str, content: dict) -> list[str]:
        nested = content
        for part in reversed(self.ns.split("/")):
            nested = {part: nested}
        # Two files of one name (a user's perception.yaml beside ours) get a copy each: one
        # copy would hold only the last file's values, named twice on the command line.
        unique, copy = name, 1
        while unique in self.written:
            unique, copy = f"{copy}_{name}", copy + 1
        self.written.add(unique)
        path = self.folder / unique
        path.write_text(yaml.safe_dump(nested, sort_keys=False))
        return ["--params-file", str(path)]


def side_of(settings: dict) -> str:
    side = settings["side"]
    if side not in SIDES:
        raise ValueError(f"side must be one of {', '.join(SIDES)}, got '{side}'")
    return side


def scene_of(settings: dict) -> str:
    """The simulated scene whose files the graph uses: the scene given, else test1 with the
    simulator here; '' for a real robot (sim:=false and no scene), which uses none of them."""
    if settings["scene"] or not true(settings, "sim"):
        return settings["scene"]
    return SIMULATED_SCENE


def users_file(settings: dict, name: str, what: str) -> str:
    """The path given as argument ``name`` ('' when not given); ValueError if it is no file."""
    path = settings[name]
    if path and not os.path.isfile(path):
        raise ValueError(f"{what} not found: {path}")
    return path


def sets_dropboxes(path) -> bool:
    """Whether a mover params file gives dropboxes: a ``dropbox`` group (or ``dropbox.*``
    names) in some node's ros__parameters, at whatever nesting (a namespace, ``/**``)."""
    def search(content) -> bool:
        if not isinstance(content, dict):
            return False
        parameters = content.get("ros__parameters")
        if isinstance(parameters, dict) and any(key == "dropbox" or str(key).startswith("dropbox.")
                                                for key in parameters):
            return True
        return any(search(value) for key, value in content.items() if key != "ros__parameters")

    return search(yaml.safe_load(Path(path).read_text()))


def graph_commands(settings: dict, params_dir: Path | None = None) -> list[list[str]]:
    """The command line of each process of the graph; under a namespace (ns) the params files
    it rewrites go to ``params_dir``, which must live as long as the graph runs.

    Params files come in this order, a later one winning: the scene's (none on a real robot),
    then the user's (pick_list, dropboxes, perception_params); the frame parameters come last.
    """
    simulated = true(settings, "sim")
    side = side_of(settings)
    nodes = SIDES[side]
    if side == "camera" and (settings["pick_list"] or settings["dropboxes"]):
        raise ValueError("pick_list:= and dropboxes:= are for the mover, which runs on side:=perception")
    scene = scene_of(settings)
    if scene:
        check_scene(scene)
    ns = namespace(settings)
    files = ParamsFiles(ns, params_dir)
    config, task_config = config_dir(), config_dir("pr2_pick_place")
    frame = settings["working_frame"]
    scene_config = SCENE_CONFIG.get(scene, {})
    if scene:
        # The simulator's table: its workspace crop (in world), auto_level off (world is z up).
        perception_files = [config / "perception.yaml"] + (
            [config / scene_config["perception"]] if "perception" in scene_config else [])
    else:
        # A real table is not where the simulator's crop box is, and a cloud whose frame tf
        # lacks is better levelled than refused: the built-in defaults, as detect_cloud's.
        perception_files = []
    if own := users_file(settings, "perception_params", "perception params file"):
        perception_files.append(own)
    # The perception nodes' own arguments, prefixed with their names so that, in the
    # container, the other nodes neither get the parameter (they would warn about it) nor
    # the remapping.
    framed = [f"{node}_node" for node in nodes if f"{node}_node" in FRAME_PARAMETERS]
    perception_params = ["--ros-args", *(arg for path in perception_files for arg in files.file(path)),
                         *(arg for node in framed
                           for arg in files.node_values(node, {FRAME_PARAMETERS[node]: frame}))]
    camera = {"camera_frame": settings["camera_frame"] or (SIMULATOR_CAMERA_FRAME if scene else ""),
              "camera_info_topic": settings["camera_info_topic"] or (SIMULATOR_CAMERA_INFO if scene else "")}
    camera = {name: value for name, value in camera.items() if value}
    if camera and "classifier" in nodes:
        perception_params += files.node_values("classifier_node", camera)
    filter_input = f"/{ns}/{FILTER_INPUT}" if ns else f"/{FILTER_INPUT}"
    if "filter" in nodes and settings["cloud_topic"] not in (FILTER_INPUT, filter_input):
        # The rule names the input as it resolves (remap rules match fully qualified names).
        perception_params += ["-r", f"filter_node:{filter_input}:={settings['cloud_topic']}"]
    composed = composition(settings)
    simulator = dict(settings, scene=scene)
    simulator = {name: simulator[name] for name in ("scene", "seed", "rate", "noise", "width", "height")}
    with_simulator = simulated and side != "perception"
    if composed == "all" and with_simulator:
        # The camera's cloud goes to the filter decoded, without a 9 MB PointCloud2.
        commands = [[executable("perception_container"), "--nodes", ",".join(("sim",) + nodes)]
                    + perception_params + files.node_values("tabletop_sim", simulator)]
    else:
        if composed == "false":
            commands = [[executable(f"{name}_node")] + perception_params for name in nodes]
        else:
            commands = [[executable("perception_container"), "--nodes", ",".join(nodes)] + perception_params]
        if with_simulator:
            commands.insert(0, [executable("tabletop_sim"), "--ros-args"] + [
                arg for name, value in simulator.items() for arg in ("-p", f"{name}:={value}")])
    number = PICK_LISTS.get(scene)
    pick_list = side != "camera" and (users_file(settings, "pick_list", "pick list") or (
        number is not None and str(task_config / f"pick_list_{number}.yaml")))
    if settings["dropboxes"] and not pick_list:
        raise ValueError("dropboxes:= is for the mover, which runs only with a pick list: give pick_list:=FILE")
    if pick_list:
        # The scene's bins are where the simulator put them, so its file comes after the pick
        # list; a real robot has no such file, and its pick list's own bins stand.
        dropboxes = users_file(settings, "dropboxes", "dropboxes file") or (
            scene and str(task_config / scene_config.get("dropboxes", "dropbox.yaml")))
        if not dropboxes and not sets_dropboxes(pick_list):
            raise ValueError(f"no dropboxes for the mover: {pick_list} has none; give your robot's "
                             "with dropboxes:=FILE (a mover_node params file like "
                             "pr2_pick_place/config/dropbox.yaml, positions in working_frame) or "
                             "a dropbox section in the pick list")
        commands.append([
            executable("mover_node"), "--ros-args",
            *files.file(pick_list),
            *(files.file(dropboxes) if dropboxes else []),
            "-p", f"output_dir:={settings['output_dir']}",
            "-p", f"execute_picks:={settings['execute_picks']}",
            "-p", f"{FRAME_PARAMETERS['mover_node']}:={frame}",
        ])
    if true(settings, "foxglove"):
        commands.append([executable("foxglove_bridge"), "--ros-args"])
    if ns:  # every command has its --ros-args section already: the rule joins it
        commands = [command + ["-r", f"__ns:=/{ns}"] for command in commands]
    return commands


@dataclass
class Graph:
    """The running processes of a scene's graph."""

    processes: list = field(default_factory=list)

    @classmethod
    def start_commands(cls, commands, **popen_kwargs) -> "Graph":
        graph = cls()
        for command in commands:
            graph.add(command, **popen_kwargs)
        return graph

    def add(self, command, **popen_kwargs) -> None:
        """Start one more process of the graph."""
        try:
            self.processes.append(subprocess.Popen(command, **popen_kwargs))
        except BaseException:
            # A missing executable (or Ctrl-C) half-way: stop what already runs.
            self.stop()
            raise

    def poll_failed(self):
        """The first process that has exited, or None while all run."""
        return next((p for p in self.processes if p.poll() is not None), None)

    def stop(self, timeout_s: float = 10.0) -> None:
        for process in self.processes:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for process in self.processes:
            try:
                process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _handle_stop_signals() -> dict:
    """SIGINT, SIGTERM and SIGHUP all stop the graph; returns the handlers they replace.

    SIGINT is installed explicitly: a shell starting bringup in the
    background (`bringup ... &` in a script) makes it inherit SIGINT as
    ignored, and Python then leaves it ignored. SIGTERM and SIGHUP would
    otherwise end bringup at once and leave every child running.
    """
    previous = {signum: signal.getsignal(signum) for signum in STOP_SIGNALS}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, _raise_keyboard_interrupt)
    return previous


def _ignore_stop_signals() -> None:
    """While stopping: a second Ctrl-C must not cut the clean-up short (it is bounded)."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def main(argv=None) -> int:
    isolate_graph()  # localhost-only, off domain 0, unless the user chose
    argv = sys.argv[1:] if argv is None else argv
    if any(arg in ("-h", "--help") for arg in argv):
        print(__doc__)
        return 0
    # The namespaced copies of the params files live as long as the graph.
    with tempfile.TemporaryDirectory(prefix="bringup_") as params_dir:
        try:
            settings = parse_launch_args(argv)
            commands = graph_commands(settings, Path(params_dir))
        except ValueError as error:
            print(f"bringup: {error}", file=sys.stderr)
            return 2
        if warning := discovery_warning(settings["side"]):
            print(f"bringup: {warning}", file=sys.stderr)
        return run(settings, commands)


def discovery_warning(side: str, environ=os.environ) -> str:
    """Why one side of a split graph would not find the other host's ('' when it can)."""
    reach = environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper()
    # Static peers are found from LOCALHOST too, never from OFF (the ROS 2 discovery tables).
    if side == "all" or reach not in ("LOCALHOST", "OFF") or \
            (reach == "LOCALHOST" and environ.get("ROS_STATIC_PEERS")):
        return ""
    return (f"side:={side} with ROS_AUTOMATIC_DISCOVERY_RANGE={environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}: "
            "only a side on this host will find it; for two hosts export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET "
            "(or ROS_STATIC_PEERS=<the other host>) on both")


def run(settings: dict, commands) -> int:
    """Start the graph's processes, wait until one exits or a stop signal comes, stop them all."""
    previous_handlers = _handle_stop_signals()
    graph = None
    try:
        graph = Graph.start_commands(commands)
        what = f"scene {scene_of(settings)}" if settings["sim"].lower() == "true" else \
            f"perception on {settings['cloud_topic']} (frame {settings['working_frame']}), no simulator"
        if settings["side"] != "all":
            what += f", the {settings['side']} side"
        if settings["side"] != "camera" and \
                not any(os.path.basename(command[0]) == "mover_node" for command in commands):
            what += ", no mover (no pick list)"
        where = f" in namespace /{namespace(settings)}" if namespace(settings) else ""
        print(f"bringup: {what} running{where} ({len(commands)} processes); Ctrl-C stops", file=sys.stderr)
        while (failed := graph.poll_failed()) is None:
            time.sleep(0.5)
        print(f"bringup: '{os.path.basename(failed.args[0])}' exited with code {failed.returncode}; "
              "stopping", file=sys.stderr)
        return 1
    except OSError as error:
        print(f"bringup: cannot start {error.filename or 'a process'}: {error.strerror or error}",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        _ignore_stop_signals()
        if graph is not None:
            graph.stop()
        for signum, handler in previous_handlers.items():
            signal.signal(signum, handler)


if __name__ == "__main__":
    sys.exit(main())
