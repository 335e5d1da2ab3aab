"""bringup: start one scene's whole graph and keep it running (our stand-in for a launch file).

    bringup scene:=test2 [seed:=0] [rate:=15.0] [noise:=true] [execute_picks:=true]
            [width:=1024] [height:=576] [output_dir:=outputs] [composed:=true]
    bringup sim:=false cloud_topic:=/camera/depth/points [working_frame:=base_link]
            [pick_list:=my_pick_list.yaml] [execute_picks:=false]

Processes: tabletop_sim, perception_container (filter, cluster and classifier
in one process; composed:=false runs them as three processes), and for the
test scenes the mover_node with config/pick_list_N.yaml and config/dropbox.yaml.
On a real robot (sim:=false) there is no simulator: the filter reads the robot's
own cloud topic (cloud_topic) and brings it into working_frame with the robot's
tf; the mover runs with pick_list (default: the scene's) and calls the robot's
/pick_place_routine unless execute_picks:=false.
Ctrl-C stops them all. Then, in another terminal: `ros2 topic list`,
`ros2 topic echo /pr2/detected_objects --once`, `ros2 param set /filter_node ...`.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from pr2_perception.paths import config_dir
from pr2_perception.ros.process import isolate_graph
from .defaults import OUTPUT_DIR, SEED, TEST_SCENE_NUMBERS, TEST_SCENES

PICK_LISTS = dict(zip(TEST_SCENES, TEST_SCENE_NUMBERS))
"""Scenes with a pick list (config/pick_list_N.yaml), hence a mover: the test scenes."""
DEFAULTS = {"scene": TEST_SCENES[0], "seed": str(SEED), "rate": "15.0", "noise": "true",
            "execute_picks": "true", "width": "1024", "height": "576", "output_dir": OUTPUT_DIR,
            "composed": "true", "sim": "true", "cloud_topic": "/pr2/world/points",
            "working_frame": "world", "pick_list": ""}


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


def executable(name: str) -> str:
    """The path of one of the package's executables.

    They are installed beside the script that is running (the venv's bin/,
    or lib/pr2_perception/ of a colcon install, which is not on PATH) or
    beside the interpreter; PATH is the last resort. So `.venv/bin/bringup`
    works without the venv being activated.
    """
    for directory in (Path(sys.argv[0]).absolute().parent, Path(sys.executable).parent):
        candidate = directory / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    return shutil.which(name) or name


def true(settings: dict, name: str) -> bool:
    value = settings[name].lower()
    if value not in ("true", "false"):
        raise ValueError(f"{name} must be true or false, got '{settings[name]}'")
    return value == "true"


def graph_commands(settings: dict) -> list[list[str]]:
    """The command line of each process of the graph."""
    simulated = true(settings, "sim")
    if simulated or not settings["pick_list"]:
        check_scene(settings["scene"])
    config = config_dir()
    # The filter's own arguments, prefixed with its name so that, in the container, the
    # other nodes neither get the parameter (they would warn about it) nor the remapping.
    perception_params = ["--ros-args", "--params-file", str(config / "perception.yaml"),
                         "-p", f"filter_node:working_frame:={settings['working_frame']}"]
    if settings["cloud_topic"] != DEFAULTS["cloud_topic"]:
        perception_params += ["-r", f"filter_node:{DEFAULTS['cloud_topic']}:={settings['cloud_topic']}"]
    if true(settings, "composed"):
        perception = [[executable("perception_container")] + perception_params]
    else:
        perception = [[executable(name)] + perception_params
                      for name in ("filter_node", "cluster_node", "classifier_node")]
    commands = perception
    if simulated:
        commands = [[executable("tabletop_sim"), "--ros-args"] + [
            arg for name in ("scene", "seed", "rate", "noise", "width", "height")
            for arg in ("-p", f"{name}:={settings[name]}")]] + perception
    number = PICK_LISTS.get(settings["scene"])
    pick_list = settings["pick_list"] or (number is not None and str(config / f"pick_list_{number}.yaml"))
    if pick_list:
        if not os.path.isfile(pick_list):
            raise ValueError(f"pick list not found: {pick_list}")
        commands.append([
            executable("mover_node"), "--ros-args",
            "--params-file", pick_list,
            "--params-file", str(config / "dropbox.yaml"),
            "-p", f"output_dir:={settings['output_dir']}",
            "-p", f"execute_picks:={settings['execute_picks']}",
        ])
    return commands


@dataclass
class Graph:
    """The running processes of a scene's graph."""

    processes: list = field(default_factory=list)

    @classmethod
    def start(cls, settings: dict, **popen_kwargs) -> "Graph":
        return cls.start_commands(graph_commands(settings), **popen_kwargs)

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
    try:
        settings = parse_launch_args(argv)
        commands = graph_commands(settings)
    except ValueError as error:
        print(f"bringup: {error}", file=sys.stderr)
        return 2
    previous_handlers = _handle_stop_signals()
    graph = None
    try:
        graph = Graph.start(settings)
        what = f"scene {settings['scene']}" if settings["sim"].lower() == "true" else \
            f"perception on {settings['cloud_topic']} (frame {settings['working_frame']}), no simulator"
        print(f"bringup: {what} running ({len(commands)} processes); Ctrl-C stops", file=sys.stderr)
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
