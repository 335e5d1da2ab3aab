"""The graph split over two hosts, as a robot runs it: `bringup side:=camera` beside the camera,
`bringup side:=perception` on another host, the link between them a real network.

The two hosts are two network namespaces of this machine joined by a veth pair shaped to a
gigabit (when tc is there), each with a /dev/shm and a machine id of its own, so that nothing
can pass through Fast DDS shared memory: every byte between them goes over UDP on the veth,
whose counters the test reads. Discovery crosses it as between two machines, both of ROS 2's
ways: ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (DDS discovery's multicast over the veth), and
LOCALHOST with ROS_STATIC_PEERS naming the other host; on this run's own domain. The simulator runs
scene 1 at 2 Hz (full-size 1024 x 576 clouds; a low rate, so that this shared 2-core machine
keeps up with both hosts at once), the mover picks all three objects, and the frames are
counted while it does. The machinery (the namespaces, each host's listener) is
test/peers/two_hosts_lab.py, which bench/bench_two_hosts.py uses too. Needs root and iproute2
(ip, nsenter); skipped otherwise.
"""
import shutil
import sys
import time
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent / "peers"))
from two_hosts_lab import (ADDRESSES, BIN, CLOUD_BYTES, Link, Recording, lab_missing,  # noqa: E402
                           observer_command, wait_for)

pytestmark = [pytest.mark.dds, pytest.mark.slow]

TASK_CONFIG = Path(__file__).resolve().parent.parent / "pr2_pick_place" / "config"
RATE = 2.0
STABLE_FRAMES = 10
SCENE_1_PICKS = [("biscuits", "right"), ("soap", "right"), ("soap2", "left")]  # pick_list_1.yaml's order
SETTLE_S = 5.0  # frames stamped this soon after the first detections are not counted
AFTER_PICKS_S = 20.0  # frames counted after the last pick
TAIL_S = 3.0  # the last frames' answers are still on their way: not counted
PICKS_TIMEOUT = 300.0


@pytest.fixture
def link():
    if missing := lab_missing():
        pytest.skip(missing)
    made = Link(shape="1gbit" if shutil.which("tc") else None)  # tc shapes it like a real link
    yield made
    made.close()


@pytest.mark.parametrize("discovery", ["SUBNET", "STATIC_PEERS"])
def test_perception_on_another_host_answers_the_camera_s_frames_and_picks_across_the_link(link, tmp_path,
                                                                                         discovery):
    if discovery == "SUBNET":
        envs = {role: link.env() for role in ADDRESSES}
    else:  # no multicast: each host names the other
        envs = {role: link.env(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                               ROS_STATIC_PEERS=next(a for r, a in ADDRESSES.items() if r != role))
                for role in ADDRESSES}
    # Scene 1's pick list, the mover acting after STABLE_FRAMES frames: the collision map it
    # picks around needs min_hits (3) of the filter's table clouds first, and the mover does
    # not wait for the map; at 2 Hz its default of 3 frames can come before them.
    pick_list = yaml.safe_load((TASK_CONFIG / "pick_list_1.yaml").read_text())
    pick_list["mover_node"]["ros__parameters"]["stable_frames"] = STABLE_FRAMES
    (tmp_path / "pick_list_1.yaml").write_text(yaml.safe_dump(pick_list))
    listeners = {role: tmp_path / f"{role}_listener.jsonl" for role in link.hosts}
    for role, host in link.hosts.items():
        host.start(observer_command(role), envs[role], listeners[role])
    link.hosts["camera"].start([str(BIN / "bringup"), "side:=camera", "scene:=test1", f"rate:={RATE}"],
                               envs["camera"], tmp_path / "camera.log")
    link.hosts["perception"].start([str(BIN / "bringup"), "side:=perception", "scene:=test1",
                                    f"pick_list:={tmp_path / 'pick_list_1.yaml'}",
                                    f"output_dir:={tmp_path / 'outputs'}"], envs["perception"], tmp_path / "perception.log")

    def logs() -> str:
        return "\n".join(f"--- {path.name}\n{path.read_text(errors='replace')[-3000:]}"
                         for path in sorted(tmp_path.glob("*.log")))

    def recorded() -> Recording:
        return Recording.read(*listeners.values())

    done = wait_for(lambda: (recorded().mover or {}).get("state") in ("done", "error"), PICKS_TIMEOUT)
    assert done, f"the mover did not finish within {PICKS_TIMEOUT:.0f} s\n{logs()}"
    time.sleep(AFTER_PICKS_S)
    stopped_ns = time.time_ns()
    crossed = link.counters()
    time.sleep(TAIL_S)
    recording = recorded()

    # The picks: the mover on the perception host called the simulator on the camera host,
    # which placed each object in its arm's bin.
    assert recording.mover["state"] == "done", recording.mover
    assert [(p["object"], p["arm"], p["success"]) for p in recording.mover["picks"]] == \
        [(name, arm, True) for name, arm in SCENE_1_PICKS]
    placed = [(p["object"], p["arm"]) for p in recording.picks if p["success"]]
    assert placed == SCENE_1_PICKS, recording.picks
    assert all("placed in the" in p["message"] for p in recording.picks), recording.picks
    output = yaml.safe_load((tmp_path / "outputs" / "output_1.yaml").read_text())["object_list"]
    assert [e["object_name"] for e in output] == [name for name, _ in SCENE_1_PICKS]

    # Recognition across the link: the first frames' detections are the scene's three objects.
    first = [recording.detections[stamp][1] for stamp in sorted(recording.detections)[:5]]
    assert max(first, key=first.count) == sorted(name for name, _ in SCENE_1_PICKS), first

    # Every frame the camera host published in the window got its detections.
    start = recording.first_detection() + int(SETTLE_S * 1e9)
    frames, latencies = recording.window(start, stopped_ns - int(TAIL_S * 1e9))
    assert len(frames) >= 20, f"only {len(frames)} frames counted\n{logs()}"
    assert len(latencies) >= 0.97 * len(frames), f"{len(latencies)}/{len(frames)} frames answered\n{logs()}"

    # The filter's outputs crossed the veth (UDP: no shared memory between the hosts), and
    # the clouds did not: far less than a cloud per frame went from the camera host.
    per_frame = crossed["camera->perception"] / len(recording.frames)
    print(f"two hosts: {len(latencies)}/{len(frames)} frames answered, {per_frame / 1e3:.0f} kB a frame "
          f"camera -> perception, {crossed['drops']} UDP datagrams dropped")
    assert 1000 < per_frame < CLOUD_BYTES / 4, f"{per_frame:.0f} bytes a frame crossed"
