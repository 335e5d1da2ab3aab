"""The challenge world's picks as the graph runs them, without ROS, and the picture of them.

    python -m pr2_tools.challenge_picks [--seed 0] [--frames 3] [--png docs/images/challenge_grasps.png]

The scene settles; the robot turns to each wing and back (yaw 1.57, -1.57, 0), and each view's
frames go through the filter (config/perception_challenge.yaml) into a collision map (a voxel
seen in three frames); each object of the pick list (config/pick_list_4.yaml) is then picked
by the arm on its side, its cluster (from the last view that saw it) taken out of the map
first and its centroid the pick pose, as the mover asks. Clusters are named by the
simulator's ground truth: recognition is not what this exercises. It prints one line per
object (grasp kind, outcome) and draws each wing in section with the grasp each object was
picked with.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from pr2_perception.paths import CHECKOUT, config_dir, resolve_data_path
from pr2_pick_place.collision_map import OBJECTS, SURFACES, CollisionMap
from pr2_pick_place.results import Grasp, PickReason
from pr2_sim.furniture import TWIN_TABLE_SOLIDS
from pr2_sim.simulator import Simulator

WING_YAWS = (1.57, -1.57, 0.0)  # the views: each wing, then the front


@dataclass(frozen=True)
class ChallengePick:
    """One pick's outcome, the grasp it was planned with (None: refused before moving) and
    the object's box as it stood (world corners, (8, 3))."""

    name: str
    reason: PickReason
    grasp: Grasp | None
    arm_contacts: int
    message: str
    corners: np.ndarray


def pick_list() -> list[str]:
    with open(config_dir("pr2_pick_place") / "pick_list_4.yaml") as stream:
        return yaml.safe_load(stream)["mover_node"]["ros__parameters"]["pick_list"]["objects"]


def look_at_the_wings(sim: Simulator, frames: int = 3):
    """The collision map of every view (a voxel seen in three frames) and, per object the
    views saw, its cluster from the last view that saw it."""
    from pr2_perception.frames import IDENTITY
    from pr2_perception.pipeline import cluster_objects, filter_scene, load_params

    from .scene_check import cluster_truth

    params = load_params(resolve_data_path("config/perception_challenge.yaml"))
    cmap, clusters_of = CollisionMap(0.01, min_hits=3), {}
    for yaw in WING_YAWS:
        sim.command_world_joint(yaw)
        while not sim.advance_world_joint(1.0):
            pass
        for _ in range(frames):
            frame = sim.capture()
            result = filter_scene(frame.cloud, params, to_working=IDENTITY)
            cmap.add(SURFACES, result.surfaces.xyz)
            cmap.add(OBJECTS, result.objects.xyz)
        clusters, _ = cluster_objects(result.objects, params)
        clusters_of.update((name, cluster) for name, cluster in zip(cluster_truth(clusters, frame), clusters))
    return cmap, clusters_of


def start_pick(sim: Simulator, cmap: CollisionMap, name: str, cluster):
    """The pick of ``name`` (seen as ``cluster``) as the mover asks for it: by the arm on its
    side, its cluster taken out of the map first, at the cluster's centroid."""
    arm = "left" if cluster.centroid()[1] > 0 else "right"
    cmap.remove_cluster(cluster.xyz)
    sim.set_collision_map(cmap.points())
    return sim.start_pick_place(name, arm, cluster.centroid(), sim.layout.dropbox_for_arm(arm).position)


def run_picks(seed: int = 0, frames: int = 3) -> list[ChallengePick]:
    """Every pick of the pick list in order, in a fresh noisy challenge world."""
    sim = Simulator("challenge", noise=True, seed=seed, shadows=False)
    try:
        sim.settle()
        cmap, clusters = look_at_the_wings(sim, frames)
        sim.set_collision_map(cmap.points())
        picks = []
        for name in pick_list():
            position, rotation = sim.object_pose(name)
            corners = sim.catalogue[name].box_corners() @ rotation.T + position
            if name not in clusters:
                picks.append(ChallengePick(name, PickReason.NO_OBJECT_IN_MAP, None, 0, "no cluster seen", corners))
                continue
            task = start_pick(sim, cmap, name, clusters[name])
            result = task.run()
            picks.append(ChallengePick(name, result.reason, task.grasp if result.grasp else None,
                                       result.arm_contacts, result.message, corners))
        return picks
    finally:
        sim.close()


def draw(picks: list[ChallengePick], path: Path) -> None:
    """Each wing in section (its solids grey, across y and z), each object's box coloured by
    its grasp kind, and the hand's way in to the grip and out with the object."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from pr2_sim.pick_place import SIDE_LIFT

    colours = {"top": "tab:blue", "side": "tab:orange"}
    figure, axes = plt.subplots(1, 2, figsize=(13, 5.4), sharey=True)
    for ax, sign, title in ((axes[0], 1.0, "left wing (robot turned to +1.57)"),
                            (axes[1], -1.0, "right wing (robot turned to -1.57)")):
        for name, (_, (_, cy), (_, hy), (z0, z1)) in TWIN_TABLE_SOLIDS.items():
            if sign * cy < 0.3:
                continue
            light = "support" in name or "pedestal" in name
            ax.add_patch(Rectangle((sign * cy - hy, z0), 2 * hy, z1 - z0, facecolor="0.85" if light else "0.7",
                                   edgecolor="0.4", zorder=1 if light else 2))
        for pick in picks:
            y, z = sign * pick.corners[:, 1], pick.corners[:, 2]
            if y.mean() < 0.3:
                continue
            kind = pick.grasp.kind.value if pick.grasp else None
            ax.add_patch(Rectangle((y.min(), z.min()), np.ptp(y), np.ptp(z), alpha=0.35, zorder=3,
                                   facecolor=colours.get(kind, "white"), edgecolor="k" if kind is None else "none"))
            outcome = "" if pick.reason is PickReason.PLACED else f" ({pick.reason.name.lower()})"
            ax.annotate(pick.name + outcome, (y.mean(), z.max() + 0.01), ha="center", fontsize=8, zorder=6)
            if pick.grasp is None:
                continue
            grip = np.array(pick.grasp.grip)
            approach = np.array(pick.grasp.approach)
            back = max(pick.grasp.back, 0.12) if kind == "side" else 0.15
            start = grip - approach * back
            # Out beside the way in where the two coincide (a top grasp lifts straight up).
            beside = np.zeros(3) if kind == "side" else np.array([0.0, sign * 0.012, 0.0])
            lifted = grip + np.array([0.0, 0.0, SIDE_LIFT if kind == "side" else back])
            out = (lifted - approach * back if kind == "side" else lifted) + beside
            lifted = lifted + beside
            ax.annotate("", (sign * grip[1], grip[2]), (sign * start[1], start[2]), zorder=5,
                        arrowprops=dict(arrowstyle="-|>", color="tab:red", lw=2))
            ax.plot(sign * np.array([grip[1] + beside[1], lifted[1], out[1]]), [grip[2], lifted[2], out[2]],
                    "--", color="tab:green", zorder=5)
            ax.plot(sign * grip[1], grip[2], "k.", zorder=6)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(f"{'+' if sign > 0 else '-'}y, away from the robot (m)")
        ax.set_xlim(0.35, 1.3)
        ax.set_ylim(0.4, 1.1)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("z (m)")
    handles = [plt.Line2D([], [], color="tab:red", lw=2, label="hand in (to the grip, dot)"),
               plt.Line2D([], [], color="tab:green", ls="--", label="out with the object"),
               Rectangle((0, 0), 1, 1, facecolor=colours["top"], alpha=0.35, label="top grasp"),
               Rectangle((0, 0), 1, 1, facecolor=colours["side"], alpha=0.35, label="side grasp")]
    axes[1].legend(handles=handles, loc="upper left", fontsize=8)
    figure.suptitle("Challenge world: each wing in section (solids grey), each object with the grasp "
                    "the planner used", fontsize=11)
    figure.subplots_adjust(left=0.06, right=0.99, top=0.88, bottom=0.1, wspace=0.05)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="the camera noise's seed")
    parser.add_argument("--frames", type=int, default=3, help="frames per view in the map (>= 3)")
    parser.add_argument("--png", default=str(CHECKOUT / "docs" / "images" / "challenge_grasps.png"),
                        help="where to draw the picture ('' for none)")
    options = parser.parse_args(argv)
    if options.frames < 3:
        parser.error(f"--frames must be at least 3 (a map voxel is one seen in 3 frames), got {options.frames}")
    picks = run_picks(options.seed, options.frames)
    print("| object | grasp | outcome | arm contacts |\n|---|---|---|---|")
    for pick in picks:
        kind = pick.grasp.kind.value if pick.grasp else "-"
        print(f"| {pick.name} | {kind} | {pick.reason.name.lower()} | {pick.arm_contacts} |")
    landed = sum(pick.reason is PickReason.PLACED for pick in picks)
    print(f"{landed}/{len(picks)} landed")
    if options.png:
        draw(picks, Path(options.png))
        print(options.png)
    return 0 if landed == len(picks) else 1


if __name__ == "__main__":
    sys.exit(main())
