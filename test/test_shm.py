"""Fast DDS shared memory: a small /dev/shm falls back to the default
transports with one warning; segments of killed processes are removed."""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pr2_perception.ros import process
from pr2_perception.ros.process import configure_process, reclaim_stale_segments

MiB = 2 ** 20


def _fastdds_env():
    return {"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp", "OMP_NUM_THREADS": "1"}


def test_small_shm_falls_back_with_one_warning(tmp_path, capsys):
    environ = _fastdds_env()
    applied = configure_process(environ, shm_dir=tmp_path, shm_free=60 * MiB)  # Docker's 64 MB
    assert not any(v in environ for v in process.PROFILE_VARIABLES)
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.startswith("[WARN]")]
    assert len(warnings) == 1 and str(tmp_path) in warnings[0] and "default transports" in warnings[0]
    assert not any("PROFILES_FILE" in a for a in applied)


def test_enough_shm_applies_the_large_data_profile(tmp_path, capsys):
    environ = _fastdds_env()
    configure_process(environ, shm_dir=tmp_path, shm_free=256 * MiB)
    assert environ["FASTRTPS_DEFAULT_PROFILES_FILE"].endswith(process.FASTDDS_PROFILE)
    measured = _fastdds_env()
    configure_process(measured, shm_dir=tmp_path)  # statvfs of a disk-backed tmp dir: plenty
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" in measured
    assert "[WARN]" not in capsys.readouterr().err


def test_profile_segment_size_is_what_the_check_uses():
    profile = Path(process.config_dir(), process.FASTDDS_PROFILE)
    assert process.profile_segment_bytes(profile) == 64 * MiB


def test_only_dead_old_segments_of_ours_are_reclaimed(tmp_path):
    import fcntl

    def segment(name, age):
        for path in (tmp_path / name, tmp_path / f"{name}_el"):
            path.write_bytes(b"")
            os.utime(path, (time.time() - age,) * 2)

    segment("fastrtps_00000000000000aa", 60)  # dead: reclaimed
    segment("fastrtps_00000000000000bb", 60)  # alive: its lock is held below
    segment("fastrtps_00000000000000cc", 1)  # just created, maybe not locked yet
    segment("fastrtps_port7411", 60)  # a port segment: Fast DDS's own business
    live = os.open(tmp_path / "fastrtps_00000000000000bb_el", os.O_RDONLY)
    fcntl.flock(live, fcntl.LOCK_EX)
    try:
        assert reclaim_stale_segments(tmp_path) == ["fastrtps_00000000000000aa"]
    finally:
        os.close(live)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fastrtps_00000000000000bb", "fastrtps_00000000000000bb_el",
        "fastrtps_00000000000000cc", "fastrtps_00000000000000cc_el",
        "fastrtps_port7411", "fastrtps_port7411_el"]


PROBE = """
import sys
from pr2_perception.ros.process import configure_process
configure_process()
import rclpy
rclpy.init()
node = rclpy.create_node("shm_probe")
print("up", flush=True)
sys.stdin.read()  # until the test closes it: then a clean exit
node.destroy_node()
rclpy.shutdown()
"""


def _start_probe():
    probe = subprocess.Popen([sys.executable, "-c", PROBE], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    assert probe.stdout.readline().strip() == "up"
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        maps = Path(f"/proc/{probe.pid}/maps").read_text()
        segments = set(re.findall(r"/dev/shm/(fastrtps_[0-9a-f]{16})\b", maps))
        if segments:
            return probe, segments
        time.sleep(0.2)
    probe.kill()
    pytest.fail("the probe participant mapped no Fast DDS segment")


@pytest.mark.dds
def test_segments_of_a_killed_node_are_removed_by_the_next():
    first, segments = _start_probe()
    first.send_signal(signal.SIGKILL)
    first.wait(timeout=10)
    first.stdin.close()
    shm = Path(process.SHM_DIR)
    # Fast DDS leaves them behind (the reason for reclaim_stale_segments) ...
    assert all((shm / name).exists() for name in segments)
    for name in segments:  # ... and they are older than a segment being set up
        os.utime(shm / f"{name}_el", (time.time() - 60,) * 2)
    second, theirs = _start_probe()
    try:
        assert not any((shm / name).exists() or (shm / f"{name}_el").exists() for name in segments)
        assert all((shm / name).exists() for name in theirs)  # a live one is never touched
    finally:
        second.stdin.close()
        second.wait(timeout=30)
