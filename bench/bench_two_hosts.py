"""The graph split over two hosts joined by a gigabit link (a benchmark, not a test).

    sudo .venv/bin/python bench/bench_two_hosts.py [--layouts whole,filter,quarter]
         [--rate 15] [--seconds 20] [--shape 1gbit|none] [--udp-buffers 4194304]

Two "hosts" on this machine: two Linux network namespaces, each with a /dev/shm and a
machine id of its own (so Fast DDS shared memory cannot carry anything between them), joined
by a veth pair with
addresses 10.231.0.1 (camera) and 10.231.0.2 (perception), shaped to --shape with a token
bucket (tc tbf). Discovery crosses it the ROS 2 way: ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
(multicast over the veth), on a domain claimed for this run. Needs root (ip netns).

Layouts (--layouts):
  whole    the camera host runs tabletop_sim only; `bringup sim:=false scene:=test1` on the
           perception host: every 9 MB cloud crosses the link;
  filter   `bringup side:=camera` (simulator and filter) and `bringup side:=perception`
           (cluster, classifier, collision map, mover): only the filter's outputs cross;
  quarter  as whole, with the camera at 512 x 288: a quarter of the points cross.
The mover runs with execute_picks:=false, so the scene stays as it is. --udp-buffers gives
every process the shipped Fast DDS profile with UDP socket buffers of that size.

Each layout: warm-up until detections arrive, then --seconds counted. Frames are the stamps
of /camera/rgb/camera_info seen on the camera host (published with each cloud, with its
stamp); answered frames are those whose /pr2/detected_objects reached the perception host;
latency is that arrival minus the stamp (one clock: both hosts are this machine). Link
bytes are the veth's counters over the window, each way.

The hosts and their listeners are test/peers/two_hosts_lab.py's, which the test uses too.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "test" / "peers"))
from two_hosts_lab import ADDRESSES, BIN, ROOT, Link, Recording, lab_missing, observer_command, wait_for  # noqa: E402


# -- the benchmark -----------------------------------------------------------------------
LAYOUTS = {
    "whole": "whole cloud across the link (simulator alone on the camera host)",
    "filter": "filter beside the camera (bringup side:=camera / side:=perception)",
    "quarter": "whole cloud at 512 x 288 across the link",
}


def model_files(model: Path, work: Path) -> list[str]:
    """bringup arguments giving the classifier, and the mover's label check, ``model``."""
    perception = work / "model_path.yaml"
    perception.write_text(f"classifier_node:\n  ros__parameters:\n    model_path: {model}\n")
    pick_list = ROOT / "pr2_pick_place" / "config" / "pick_list_1.yaml"
    own = work / pick_list.name
    own.write_text(pick_list.read_text() + f"    model: {model}\n")
    return [f"perception_params:={perception}", f"pick_list:={own}"]


def profile_with_buffers(size: int, work: Path) -> Path:
    """The shipped Fast DDS profile with UDP socket buffers of ``size`` bytes (the kernel caps
    them at net.core.rmem_max / wmem_max)."""
    from pr2_perception.ros.process import FASTDDS_PROFILE

    shipped = (ROOT / "pr2_perception" / "config" / FASTDDS_PROFILE).read_text()
    udp = "<type>UDPv4</type>"
    if udp not in shipped:
        raise ValueError(f"{FASTDDS_PROFILE} has no UDPv4 transport to give buffers to")
    path = work / f"udp_buffers_{size}.xml"
    path.write_text(shipped.replace(udp, f"{udp}\n      <sendBufferSize>{size}</sendBufferSize>"
                                         f"\n      <receiveBufferSize>{size}</receiveBufferSize>"))
    return path


def usable_model(path: Path, work: Path) -> tuple[Path, str]:
    """``path`` if the classifier loads it, else a small model trained here; and what it is."""
    from pr2_perception.classifier import load_model

    try:
        load_model(path)
        return path, str(path)
    except (OSError, ValueError) as error:
        from bench_latency import small_model

        return small_model(work / "model.skops"), f"a small model trained here on synthetic renders ({error})"


def layout_commands(layout: str, rate: float, output_dir: Path, model_args=()) -> dict[str, list[list[str]]]:
    """Each host's command lines for a layout."""
    bringup = str(BIN / "bringup")
    perception_args = ["scene:=test1", "execute_picks:=false", f"output_dir:={output_dir}", *model_args]
    if layout == "filter":
        return {"camera": [[bringup, "side:=camera", "scene:=test1", f"rate:={rate}"]],
                "perception": [[bringup, "side:=perception", *perception_args]]}
    size = ["-p", "width:=512", "-p", "height:=288"] if layout == "quarter" else []
    return {"camera": [[str(BIN / "tabletop_sim"), "--ros-args", "-p", "scene:=test1", "-p", f"rate:={rate}",
                        *size]],
            "perception": [[bringup, "sim:=false", *perception_args]]}


def stats(values) -> str:
    values = np.asarray(values, float)
    if values.size == 0:
        return "n/a"
    return f"median {np.median(values):.0f} ms, p90 {np.percentile(values, 90):.0f} ms"


def run_layout(layout: str, args, work: Path) -> dict:
    link = Link(None if args.shape == "none" else args.shape)
    logs = work / layout
    logs.mkdir()
    try:
        env = link.env(**args.profile)
        listeners = {role: logs / f"{role}_listener.jsonl" for role in ADDRESSES}
        for role, host in link.hosts.items():
            host.start(observer_command(role), env, listeners[role])
        for role, commands in layout_commands(layout, args.rate, logs / "outputs", args.model_args).items():
            for i, command in enumerate(commands):
                link.hosts[role].start(command, env, logs / f"{role}_{i}.log")
        first = wait_for(lambda: Recording.read(*listeners.values()).first_detection(), args.startup)
        if first is None:
            raise RuntimeError(f"{layout}: no detections within {args.startup:.0f} s (logs: {logs})")
        time.sleep(args.warmup)
        before, start = link.counters(), time.time_ns()
        time.sleep(args.seconds)
        after, end = link.counters(), time.time_ns()
        time.sleep(2.0)  # the window's last frames' answers
        recording = Recording.read(*listeners.values())
    finally:
        link.close()
    frames, latencies = recording.window(start, end)
    seconds = (end - start) / 1e9
    rates = {way: (after[way] - before[way]) / seconds for way in after}
    return {"layout": layout, "frames": len(frames), "answered": len(latencies), "latency": stats(latencies),
            "rates": rates, "seconds": seconds}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--layouts", default=",".join(LAYOUTS), help="comma-separated, of: " + ", ".join(LAYOUTS))
    parser.add_argument("--rate", type=float, default=15.0, help="the simulator's rate, Hz")
    parser.add_argument("--seconds", type=float, default=20.0, help="counted seconds per layout")
    parser.add_argument("--warmup", type=float, default=5.0, help="seconds after the first detections")
    parser.add_argument("--startup", type=float, default=120.0, help="longest wait for the first detections, s")
    parser.add_argument("--shape", default="1gbit", help="the link's rate (tc tbf), or none")
    parser.add_argument("--udp-buffers", type=int, default=0,
                        help="UDP socket buffer bytes for every process (default: as the shipped profile)")
    parser.add_argument("--model", type=Path, default=ROOT / "pr2_perception/models/classifier/model.skops",
                        help="the classifier's model (one is trained here if this one does not load)")
    args = parser.parse_args(argv)
    layouts = [name.strip() for name in args.layouts.split(",") if name.strip()]
    if unknown := [name for name in layouts if name not in LAYOUTS]:
        parser.error(f"unknown layout(s) {', '.join(unknown)}; choose from {', '.join(LAYOUTS)}")
    if missing := lab_missing():
        print(f"bench_two_hosts: {missing}", file=sys.stderr)
        return 2
    import summary
    from pr2_perception.machine import describe as describe_machine
    from pr2_perception.ros.process import isolate_graph

    isolate_graph(private=True)
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    os.environ.setdefault("MUJOCO_GL", "egl")
    print(f"{describe_machine()}; RMW {os.environ['RMW_IMPLEMENTATION']}; ROS_DOMAIN_ID "
          f"{os.environ['ROS_DOMAIN_ID']}, discovery SUBNET over the link")
    print(f"link: veth pair in two network namespaces, each with its own /dev/shm, "
          f"{'unshaped' if args.shape == 'none' else f'shaped to {args.shape} (tc tbf)'}; UDP socket buffers: "
          f"{f'{args.udp_buffers} B' if args.udp_buffers else 'as shipped (the kernel default)'}; "
          f"scene test1 at {args.rate:g} Hz, {args.seconds:g} s counted per layout")
    work = Path(tempfile.mkdtemp(prefix="bench_two_hosts_"))
    model, described = usable_model(args.model, work)
    args.model_args = model_files(model, work)
    args.profile = {"FASTRTPS_DEFAULT_PROFILES_FILE": str(profile_with_buffers(args.udp_buffers, work))} \
        if args.udp_buffers else {}
    print(f"model: {described}")
    print("\n| layout | frames answered | stamp -> detections | camera -> perception | perception -> camera "
          "| UDP datagrams dropped: receive buffers full, link queue full |\n|---|---|---|---|---|---|")
    for layout in layouts:
        result = run_layout(layout, args, work)
        rates = result["rates"]
        print(f"| {LAYOUTS[layout]} | {result['answered']}/{result['frames']} | {result['latency']} | "
              f"{rates['camera->perception'] * 8 / 1e6:.1f} Mbit/s | {rates['perception->camera'] * 8 / 1e6:.1f} Mbit/s "
              f"| {rates['drops'] * result['seconds']:.0f}, {rates['queue drops'] * result['seconds']:.0f} |",
              flush=True)
        summary.record("two hosts", f"{LAYOUTS[layout]}, {args.rate:g} Hz over {args.shape}",
                       f"{result['latency']}; {result['answered']}/{result['frames']} frames answered; "
                       f"{rates['camera->perception'] * 8 / 1e6:.0f} Mbit/s on the link")
    print(f"\nload average after: {', '.join(f'{v:.2f}' for v in os.getloadavg())}; logs: {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
