"""Process life of every node: environment settings, rclpy start-up with one-line
configuration errors, spin until Ctrl-C, clean shutdown."""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from pr2_perception.paths import config_dir

FASTDDS_PROFILE = "fastdds_large_data.xml"
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def configure_process(environ=os.environ) -> list[str]:
    """Process settings for the perception nodes, applied before rclpy and Open3D load;
    each only when the user has not set it. Returns what was set, for the log.

    - The Fast DDS large-data profile (config/fastdds_large_data.xml): a 9 MB
      cloud takes ~20 ms instead of ~50-60 ms between processes.
    - OMP_NUM_THREADS=1 for Open3D, and one BLAS thread: the nodes are a
      pipeline whose stages already run in parallel (one process each, on a
      2-core machine), and OpenMP threads that spin while waiting for a busy
      core made the outlier filter 1.6x slower, not faster, under that load.
    """
    applied = []
    rmw = environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if rmw.startswith("rmw_fastrtps") and not any(environ.get(v) for v in PROFILE_VARIABLES):
        profile = Path(config_dir(), FASTDDS_PROFILE)
        if profile.is_file():
            environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
            applied.append(f"FASTRTPS_DEFAULT_PROFILES_FILE={profile}")
    if "OMP_NUM_THREADS" not in environ:
        environ["OMP_NUM_THREADS"] = "1"
        applied.append("OMP_NUM_THREADS=1")
        # NumPy's OpenBLAS (the RANSAC scoring is a matrix product) has its threads
        # already, and they spin after each call too; limit them at run time.
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            pass
        else:
            threadpool_limits(1, user_api="blas")
            applied.append("BLAS threads: 1")
    return applied


def init_ros(args=None) -> bool:
    """rclpy.init, with a one-line error instead of a traceback for bad --ros-args
    (a params file that is missing or not valid YAML is the usual one)."""
    from rclpy._rclpy_pybind11 import RCLError

    try:
        rclpy.init(args=args)
    except RCLError as error:
        report_bad_ros_args(error)
        return False
    return True


def report_bad_ros_args(error) -> None:
    reason = str(error).split(", at /")[0]  # drop rcl's source locations
    print(f"[ERROR] cannot start: {reason}; check the --ros-args (file path, YAML syntax)",
          file=sys.stderr)


def spin_node(node_factory: Callable[[], Node], args=None) -> int:
    """The body of every node's main(): init, spin until Ctrl-C, shut down.

    Returns 1 (with the reason in one line on stderr) when the node cannot
    start, e.g. a parameter given with --ros-args is out of range.
    """
    configure_process()
    if not init_ros(args):
        return 1
    node = None
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, FileNotFoundError) as error:
        # A configuration mistake (unknown scene, bad parameter -- ParameterError is a
        # ValueError): say it in one line.
        print(f"[ERROR] {error}", file=sys.stderr)
        return 1
    except Exception:
        if rclpy.ok():
            raise
        # Stopped (Ctrl-C, SIGTERM) while the node was being created: a normal stop.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
