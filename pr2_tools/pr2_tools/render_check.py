"""render_check: recognition on scenes drawn by a second renderer, not the one it learnt from.

    python -m pr2_tools.render_check [--scenes test1,test2,test3,challenge]
        [--cameras kinect,course,hd] [--lights white,warm,...] [--gammas 0.8,1,1.25,1.5]
        [--mounts pr2,low,high,overhead] [--model M] [--params P] [--pictures DIR] [--detail]

The model is trained on MuJoCo's picture. Here each scene is drawn by pr2_sim.raycast
instead (Open3D ray casting of the objects' textured meshes and of the furniture's solids,
its own shading, shadows and sensor noise), through each camera, under each light and with
each tone response (gamma) of the sensor. A scene whose pick list turns the robot to look
(the challenge's two wings) is drawn once per turn, as scene_check does. Every frame then
takes the runtime path (filter_scene -> cluster_objects -> classify_clusters, with the
scene's perception params as scene_check picks them and the camera's image, as the
classifier node knows it from CameraInfo and tf) and each cluster's object is read off
the renderer's per-point objects. One row per light and gamma: each view's objects
recognised of those with a cluster of their own, the total, and the known objects labelled
unknown. ``--mounts`` puts the camera elsewhere than the PR2's head (the captures' view):
lower, higher and steeper, or straight above the table; the classifier's viewpoint is
then that camera's position, as a user sets it for their own camera. Nothing is
asserted; the numbers are in docs/performance.md.
"""
from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
from pathlib import Path

import numpy as np
from pr2_sim import robot

from . import defaults
from .scene_check import (light_table, objects_in_view, params_groups, recognise_view, report,
                          scene_names, scene_views, summary)

CAMERAS = {
    # A Kinect-type sensor: 640 x 480, 58 degrees across, the range noise of one.
    "kinect": dict(width=640, height=480, hfov=1.02, depth_noise=1.5e-3, colour_noise=3.0),
    # The course's camera (1024 x 576, 1.5 rad) with a perfect sensor.
    "course": dict(width=1024, height=576, hfov=1.5, depth_noise=0.0, colour_noise=0.0),
    # A 720p camera with a narrower lens.
    "hd": dict(width=1280, height=720, hfov=1.2, depth_noise=1.0e-3, colour_noise=2.0),
}
LIGHTS = {
    # direction (where it shines towards), colour, ambient
    "white": ((0.3, 0.2, -1.0), (0.8, 0.8, 0.8), (0.35, 0.35, 0.35)),
    "warm": ((-0.6, 0.4, -0.7), (1.0, 0.8, 0.55), (0.3, 0.25, 0.2)),
    "cold": ((0.2, -0.5, -0.8), (0.6, 0.7, 0.9), (0.25, 0.28, 0.35)),
    "bright": ((0.1, 0.1, -1.0), (1.1, 1.1, 1.1), (0.45, 0.45, 0.45)),
    "dim": ((0.5, 0.3, -0.6), (0.4, 0.4, 0.4), (0.15, 0.15, 0.15)),
    "low side": ((0.0, 0.9, -0.45), (0.9, 0.85, 0.8), (0.3, 0.3, 0.3)),
}
GAMMAS = (0.8, 1.0, 1.25, 1.5)
# Where the camera is (m, in the robot's frame at yaw 0) and how far it looks down (rad),
# each aimed near the front table's middle (x 0.6, 0.1 m above its top at 0.61).
MOUNTS = {
    "pr2": (robot.CAMERA_MOUNT_POSITION, robot.CAMERA_MOUNT_PITCH),  # the captures' view
    "low": ((0.0, 0.0, 1.05), 0.5),  # a shorter robot's, nearly level with the objects
    "high": ((-0.1, 0.0, 1.8), 1.0),  # a tall mast's, looking steeply down
    "overhead": ((0.6, 0.0, 1.6), np.pi / 2),  # 1 m above the table, straight down
}


def check_frame(scene, catalogue, camera, light, model, params, seed: int):
    """``(SceneResult, RayFrame)``: one scene drawn by the ray caster, recognised, against
    the renderer's ground truth (the view's objects: those with a cluster's worth of points
    in it); the result is named after the scene and, when the robot is turned
    (``camera.yaw``), its yaw."""
    from pr2_sim.raycast import render

    frame = render(scene, catalogue, camera, light, seed=seed)
    name = f"{scene.name} (yaw {camera.yaw:g})" if camera.yaw else scene.name
    in_view = objects_in_view(frame.object_index, frame.names, params.cluster.cluster_min_size)
    return recognise_view(name, frame.cloud, frame.cloud.xyz, frame.object_index, frame.names,
                          in_view, model, params, camera.image), frame


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="render_check", description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=",".join([*defaults.TEST_SCENES, "challenge"]),
                        help="comma-separated scene names or YAML paths")
    parser.add_argument("--cameras", default=",".join(CAMERAS),
                        help=f"comma-separated, of {', '.join(CAMERAS)}")
    parser.add_argument("--lights", default=",".join(LIGHTS),
                        help=f"comma-separated, of {', '.join(LIGHTS)}")
    parser.add_argument("--gammas", default=",".join(f"{g:g}" for g in GAMMAS),
                        help="comma-separated tone responses of the sensor (1: linear)")
    parser.add_argument("--mounts", default="pr2",
                        help=f"comma-separated camera mounts, of {', '.join(MOUNTS)} (default: pr2)")
    parser.add_argument("--model", help="model file (default: the params file's model_path)")
    parser.add_argument("--params", help="perception params file for every scene (default: each "
                                         "scene's own, as scene_check)")
    parser.add_argument("--seed", type=int, default=defaults.SEED, help="noise seed of the frames")
    parser.add_argument("--pictures", type=Path, metavar="DIR",
                        help="also write each scene's picture (first camera, light and gamma)")
    parser.add_argument("--detail", action="store_true", help="every frame's clusters, as scene_check")
    args = parser.parse_args(argv)
    try:
        cameras = {name: CAMERAS[name] for name in scene_names(args.cameras)}
        lights = {name: LIGHTS[name] for name in scene_names(args.lights)}
        mounts = {name: MOUNTS[name] for name in scene_names(args.mounts)}
    except KeyError as error:
        print(f"render_check: no camera, light or mount {error}: choose from cameras "
              f"{', '.join(CAMERAS)}, lights {', '.join(LIGHTS)} and mounts {', '.join(MOUNTS)}",
              file=sys.stderr)
        return 2
    try:
        gammas = [float(g) for g in scene_names(args.gammas)]
    except ValueError:
        print(f"render_check: --gammas {args.gammas!r}: give numbers, e.g. 1,1.5", file=sys.stderr)
        return 2
    if not all(g > 0 for g in gammas):
        print("render_check: every gamma must be > 0", file=sys.stderr)
        return 2

    from pr2_perception.classifier import ModelError, ModelNotFoundError, load_model
    from pr2_perception.paths import resolve_data_path
    from pr2_perception.pipeline import load_params
    from pr2_sim.objects import load_catalogue
    from pr2_sim.raycast import RayCamera, RayLight
    from pr2_sim.scenes import load_scene

    try:
        views = []  # (scene, turn, params, model) of each view
        for path, group in params_groups(scene_views(scene_names(args.scenes)), args.params).items():
            params = load_params(path)
            model_path = resolve_data_path(args.model) if args.model else defaults.model_path(params)
            model = load_model(model_path, params.classifier.feature_config)
            views += [(load_scene(scene), turn, params, model) for scene, turn in group]
    except (OSError, ValueError, ModelError, ModelNotFoundError) as error:
        print(f"render_check: {error}", file=sys.stderr)
        return 2
    catalogue = load_catalogue()
    everything = []  # every frame's result, for the summary
    for (camera_name, settings), (mount_name, (position, pitch)) in itertools.product(
            cameras.items(), mounts.items()):
        results_by_row = {}
        for gamma in gammas:
            camera = RayCamera(**settings, gamma=gamma, position=position, pitch=pitch)
            for light_name, (direction, colour, ambient) in lights.items():
                light = RayLight(direction, colour, ambient)
                row = f"{light_name}, gamma {gamma:g}"
                results = []
                for scene, turn, params, model in views:
                    view_camera = dataclasses.replace(camera, yaw=turn or 0.0)
                    if mount_name != "pr2":  # the classifier's viewpoint: this camera
                        params = params.with_viewpoint(view_camera.origin)
                    result, frame = check_frame(scene, catalogue, view_camera, light, model,
                                                params, args.seed)
                    results.append(result)
                    if args.pictures and not results_by_row:
                        suffix = f"_yaw_{turn:g}" if turn else ""
                        suffix += "" if mount_name == "pr2" else f"_{mount_name}"
                        _save_picture(args.pictures / f"raycast_{scene.name}{suffix}.png", frame.image)
                results_by_row[row] = results
                everything.extend(results)
                if args.detail:
                    print(f"-- {camera_name}, {mount_name} mount, {row}\n{report(results)}")
        print(f"\ncamera {camera_name}: {settings['width']} x {settings['height']}, "
              f"{settings['hfov']:g} rad across, depth noise k {settings['depth_noise']:g}, "
              f"colour noise {settings['colour_noise']:g}; {mount_name} mount at "
              f"{', '.join(f'{v:g}' for v in position)} m, looking {pitch:.2f} rad down")
        print(light_table(list(results_by_row), results_by_row))
    print("\n" + summary(everything))
    return 0


def _save_picture(path: Path, image) -> None:
    from PIL import Image

    from .pictures import save_png_atomic

    path.parent.mkdir(parents=True, exist_ok=True)
    save_png_atomic(Image.fromarray(image), path)


if __name__ == "__main__":
    sys.exit(main())
