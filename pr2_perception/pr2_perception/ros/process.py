"""Process life of every node: environment settings, rclpy start-up with one-line
configuration errors, spin until Ctrl-C, clean shutdown; and the DDS isolation
of the project's own entry points (isolate_graph).

rclpy is imported only where it is used, so that tools which only start other
processes (bringup, the benchmarks, the test set-up) can set the environment
first without loading it.
"""
from __future__ import annotations

import fcntl
import gc
import os
import re
import sys
import time
import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from pr2_perception.paths import config_dir

if TYPE_CHECKING:
    from rclpy.node import Node

FASTDDS_PROFILE = "fastdds_large_data.xml"
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")

# Domains. 0 is every ROS 2 user's default graph; ours is another one, so that a
# bringup never joins (or sends pick requests into) a graph the user runs anyway.
DEFAULT_DOMAIN_ID = 73
# Domains a test or benchmark run claims for itself: 0-101 is the range the ROS 2
# docs give as safe on Linux (Fast DDS computes UDP ports 7400 + 250 * domain + ...;
# above 101 they run into the kernel's ephemeral ports); 0 and ours stay free for
# the user's live graphs.
PRIVATE_DOMAIN_IDS = [d for d in range(1, 102) if d != DEFAULT_DOMAIN_ID]
DOMAIN_LOCK_DIR = "/tmp"
# Set by claim_domain_id: the children of a run use the domain their parent holds.
CLAIMED_DOMAIN_VARIABLE = "PR2_PERCEPTION_CLAIMED_DOMAIN"
_held_domain_locks = []  # open lock files: a claim lasts as long as the process

# Fast DDS shared-memory segments: /dev/shm/fastrtps_<16 hex digits>, each with a
# "_el" file its participant keeps flock()ed while alive. Fast DDS does not remove
# the segment of a killed process (measured with 2.14: kill -9, start another
# participant, the 70 MB file stays), so configure_process does.
SHM_DIR = "/dev/shm"
_SEGMENT_NAME = re.compile(r"fastrtps_[0-9a-f]{16}")
# A segment this young may belong to a participant that has not locked it yet.
STALE_SEGMENT_AGE = 10.0
# Fast DDS adds its bookkeeping to the profile's segment_size (70.3 MB for 64 MiB).
SHM_OVERHEAD = 1.1


def isolate_graph(environ=os.environ, *, private: bool = False) -> list[str]:
    """Keep the graph of this process and its children on this machine and off the
    default domain 0: ROS_DOMAIN_ID=DEFAULT_DOMAIN_ID and
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless the user has set them.

    private=True (tests, benchmarks) replaces ROS_DOMAIN_ID with a domain claimed
    for this process alone (claim_domain_id), or the one an ancestor claimed, so
    a run never joins a user's live graph or another run's. Returns what was set.
    """
    applied = []
    if private:
        inherited = environ.get(CLAIMED_DOMAIN_VARIABLE)
        if not (inherited and inherited == environ.get("ROS_DOMAIN_ID")):
            domain = str(claim_domain_id())
            environ["ROS_DOMAIN_ID"] = environ[CLAIMED_DOMAIN_VARIABLE] = domain
            applied.append(f"ROS_DOMAIN_ID={domain} (claimed)")
    elif not environ.get("ROS_DOMAIN_ID"):
        environ["ROS_DOMAIN_ID"] = str(DEFAULT_DOMAIN_ID)
        applied.append(f"ROS_DOMAIN_ID={DEFAULT_DOMAIN_ID}")
    if not environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"):
        environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        applied.append("ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST")
    return applied


def claim_domain_id(lock_dir=DOMAIN_LOCK_DIR) -> int:
    """A domain id no other process on this machine holds: an exclusive flock on
    <lock_dir>/pr2_perception_domain_<id>.lock, kept until this process exits
    (the kernel drops it even after kill -9, so a claim never goes stale)."""
    start = os.getpid() % len(PRIVATE_DOMAIN_IDS)  # parallel runs try different ids first
    for domain in PRIVATE_DOMAIN_IDS[start:] + PRIVATE_DOMAIN_IDS[:start]:
        path = Path(lock_dir, f"pr2_perception_domain_{domain}.lock")
        try:
            # Read-only, so that another user's lock file can be locked too.
            fd = os.open(path, os.O_RDONLY | (0 if path.exists() else os.O_CREAT), 0o644)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held_domain_locks.append(fd)
        return domain
    raise RuntimeError(f"every ROS domain id {PRIVATE_DOMAIN_IDS[0]}-{PRIVATE_DOMAIN_IDS[-1]} "
                       f"is claimed by another run (lock files in {lock_dir})")


def reclaim_stale_segments(shm_dir=SHM_DIR, min_age: float = STALE_SEGMENT_AGE) -> list[str]:
    """Remove the Fast DDS segments of dead participants: ours (same user), named
    like a segment, older than min_age s, whose "_el" lock nobody holds. Returns
    the names removed."""
    removed = []
    try:
        entries = list(os.scandir(shm_dir))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        name = entry.name[:-3]
        if not (entry.name.endswith("_el") and _SEGMENT_NAME.fullmatch(name)):
            continue
        try:
            info = entry.stat(follow_symlinks=False)
            if info.st_uid != os.getuid() or now - info.st_mtime < min_age:
                continue
            fd = os.open(entry.path, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # fails while the owner lives
        except OSError:
            os.close(fd)
            continue
        try:
            for path in (os.path.join(shm_dir, name), entry.path):
                try:
                    os.unlink(path)
                except FileNotFoundError:
                    pass
            removed.append(name)
        finally:
            os.close(fd)
    return removed


def profile_segment_bytes(profile) -> int:
    """The largest shared-memory segment_size a Fast DDS profile file asks for."""
    sizes = [int(element.text) for element in ElementTree.parse(profile).iter()
             if element.tag.rsplit("}", 1)[-1] == "segment_size"]
    return max(sizes, default=0)


# Freed blocks up to this size stay in the process's heap (a 576k-point cloud is 9 MB).
MALLOC_REUSE_BYTES = 32 << 20  # glibc's ceiling for M_MMAP_THRESHOLD on 64-bit
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # mallopt parameters (malloc.h)


def keep_freed_memory() -> bool:
    """Make glibc's malloc reuse freed cloud-sized blocks instead of returning them to the
    kernel; True when it did (False on another C library).

    Every received PointCloud2 passes through a few fresh 9 MB buffers (Fast DDS's
    sample, the C message, the Python message), allocated and freed by different
    threads. Left to itself, glibc maps and unmaps them anew for each message: in two
    processes passing 100 messages of 9 MB at 15 Hz (a 2-core Xeon), the subscriber takes
    703k page faults and 14.6 ms of kernel time per message, and publication -> callback
    21 ms median; with this, 38k faults in the whole run (start-up included), 1.5 ms of
    kernel time per message and 11 ms. The cost: a few cloud-sized blocks stay allocated
    to the process.
    """
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    # Trimming only when much more than that is free at the heap's top: a few clouds' worth.
    return bool(mallopt(_M_MMAP_THRESHOLD, MALLOC_REUSE_BYTES)) and \
        bool(mallopt(_M_TRIM_THRESHOLD, 4 * MALLOC_REUSE_BYTES))


def configure_process(environ=os.environ, *, shm_dir=SHM_DIR, shm_free: int | None = None) -> list[str]:
    """Process settings for the perception nodes, applied before rclpy and Open3D load;
    each only when the user has not set it. Returns what was set, for the log.

    - The Fast DDS large-data profile (config/fastdds_large_data.xml): a 9 MB
      cloud takes ~20 ms instead of ~50-60 ms between processes. Its segment
      needs ~70 MB of shared memory per process: with less free in shm_dir
      (Docker's default /dev/shm is 64 MB; shm_free overrides the measurement,
      for tests) the process stays on Fast DDS's default transports, with one
      warning. Segments left by killed processes are removed first.
    - OMP_NUM_THREADS=1 for Open3D, and one BLAS thread: the nodes are a
      pipeline whose stages already run in parallel (one process each, on a
      2-core machine), and OpenMP threads that spin while waiting for a busy
      core made the outlier filter 1.6x slower, not faster, under that load.
    - glibc malloc keeps freed cloud-sized blocks for reuse (:func:`keep_freed_memory`).
    """
    applied = []
    if keep_freed_memory():
        applied.append(f"malloc: blocks up to {MALLOC_REUSE_BYTES >> 20} MB reused, not unmapped")
    rmw = environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if rmw.startswith("rmw_fastrtps"):
        removed = reclaim_stale_segments(shm_dir)
        if removed:
            applied.append(f"removed {len(removed)} stale Fast DDS segment(s) from {shm_dir}")
    if rmw.startswith("rmw_fastrtps") and not any(environ.get(v) for v in PROFILE_VARIABLES):
        profile = Path(config_dir(), FASTDDS_PROFILE)
        if profile.is_file():
            needed = int(profile_segment_bytes(profile) * SHM_OVERHEAD)
            if shm_free is None:
                try:
                    stat = os.statvfs(shm_dir)
                    shm_free = stat.f_bavail * stat.f_frsize
                except OSError:
                    shm_free = 0
            if shm_free >= needed:
                environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
                applied.append(f"FASTRTPS_DEFAULT_PROFILES_FILE={profile}")
            else:
                print(f"[WARN] {shm_dir} has {shm_free / 2**20:.0f} MB free, the large-data "
                      f"transport needs {needed / 2**20:.0f} MB: using Fast DDS's default "
                      f"transports (large clouds ~2.5x slower; give the container more, "
                      f"e.g. docker run --shm-size=1g)", file=sys.stderr)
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
    import rclpy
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


def settle_heap() -> None:
    """Move everything allocated while starting (the imports of rclpy, NumPy, SciPy,
    Open3D, Numba: ~175k objects) out of the garbage collector's sight (gc.freeze).

    Python's full collections traverse every tracked object; in a started node one took
    160 ms, and a frame arriving then waited for it (two such pauses in 10 s of a latency
    run). What starts the node lives as long as the process, so collecting it again and
    again finds nothing; objects made later are collected as usual."""
    gc.collect()
    gc.freeze()


def spin_node(node_factory: Callable[[], Node], args=None) -> int:
    """The body of every node's main(): init, spin until Ctrl-C, shut down.

    Returns 1 (with the reason in one line on stderr) when the node cannot
    start, e.g. a parameter given with --ros-args is out of range.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    configure_process()
    if not init_ros(args):
        return 1
    node = None
    try:
        node = node_factory()
        settle_heap()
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
