"""MJCF for a whole world: the PR2, the furniture of a layout and the scene's objects.

The robot comes from models/pr2/pr2.xml (included, not copied); furniture and objects are
written from their descriptions (pr2_sim.furniture, the catalogue's object.yaml files).
"""
from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from . import data_dirs, furniture, robot
from .objects import ObjectModel, obj_has_texcoords
from .scenes import Scene

# Collision groups: the world (floor, furniture, objects) has contype 1 and collides with
# both itself and the robot (conaffinity 1|2); the robot's grippers have contype 2,
# conaffinity 1, so they touch the world but not each other.
WORLD_COLLISION = 'contype="1" conaffinity="3"'
# The floor: 12 m square (the camera sees 4.5 m at most, from the robot at the origin), its
# surface drawn as 1 m squares. An infinite plane is drawn as a 200 x 200 grid of quads in
# every pass (shadow map, lit, segmentation): measured 20-40 ms of a 1024x576 frame, for an
# image that differs from this one in 4 pixels (floor shading at grid lines, up to 32/255)
# and by 3 micrometres of floor depth.
FLOOR_XML = f'    <geom name="floor" type="plane" size="6 6 1" material="floor" {WORLD_COLLISION}/>'

CAMERA_NAME = "head_rgbd"
# Clip planes are fractions of the model extent; with extent 2 they are 0.01 m and 9 m.
MODEL_EXTENT = 2.0
ZNEAR, ZFAR = 0.01, 9.0

SUN_DIRECTION = (-0.5, 0.1, -0.9)
CAMERA_FOVY_DEG = 55.31114554  # horizontal FOV 1.5 rad at 16:9


def body_name(object_name: str) -> str:
    return f"obj_{object_name}"


def weld_name(arm: str, object_name: str) -> str:
    return f"grasp_{arm}_{object_name}"


def _f(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.atleast_1d(values))


def _header(name: str, width: int, height: int) -> list[str]:
    return [
        f'<mujoco model="{name}">',
        f'  <statistic extent="{MODEL_EXTENT}" center="0.4 0 0.8"/>',
        "  <visual>",
        f'    <global offwidth="{max(width, 1)}" offheight="{max(height, 1)}"/>',
        f'    <map znear="{ZNEAR / MODEL_EXTENT}" zfar="{ZFAR / MODEL_EXTENT}" shadowclip="3"/>',
        # A 2048 shadow map against 4096: 0.4 % of scene-3 pixels change (shadow edges only) and
        # the render takes about half the time, so a moving scene is re-rendered faster.
        '    <quality shadowsize="2048"/>',
        # The sun's ambient term would vanish in its own shadows, so the scene's 0.4 ambient
        # comes from the (non-shadowing) headlight, which adds no diffuse or specular light.
        '    <headlight active="1" ambient="0.4 0.4 0.4" diffuse="0 0 0" specular="0 0 0"/>',
        "  </visual>",
    ]


def _assets(models: list[ObjectModel], layout: furniture.Layout | None) -> list[str]:
    lines = ["  <asset>",
             f'    <material name="floor" rgba="{_f(furniture.FLOOR_GREY)}" specular="0" shininess="0"/>']
    if layout is not None:
        for table in layout.tables:
            lines.append(f'    <material name="{table.name}" rgba="{_f(table.rgba)}" specular="0.05"/>')
            lines += [f'    <mesh name="{_solid_name(table, solid)}" vertex="{_f(_prism_vertices(solid))}"/>'
                      for solid in table.solids if solid.is_elliptic]
        for box in layout.dropboxes:
            lines.append(f'    <material name="dropbox_{box.name}" rgba="{_f(box.rgba)}" specular="0.1"/>')
    lines.append('    <material name="stand" rgba="0.3 0.3 0.3 1" specular="0.05"/>')
    for model in models:
        material = f"mat_{model.name}"
        texture_type = "cube"
        if model.shape == "mesh":
            lines.append(f'    <mesh name="mesh_{model.name}" file={quoteattr(str(model.mesh_file))} '
                         f'scale="{_f([model.mesh_scale] * 3)}"/>')
        drawn = model.visual_mesh if model.visual_mesh is not None else model.mesh_file
        if model.visual_mesh is not None:
            lines.append(f'    <mesh name="visual_{model.name}" file={quoteattr(str(model.visual_mesh))} '
                         f'scale="{_f([model.visual_scale] * 3)}"/>')
        if drawn is not None and obj_has_texcoords(drawn):
            texture_type = "2d"
        if model.texture is not None:
            lines.append(f'    <texture name="tex_{model.name}" type="{texture_type}" '
                         f'file={quoteattr(str(model.texture))}/>')
            lines.append(f'    <material name="{material}" texture="tex_{model.name}" '
                         f'specular="0.15" shininess="0.3"/>')
        else:
            lines.append(f'    <material name="{material}" rgba="{_f(model.rgba)}" specular="0.15"/>')
    lines.append("  </asset>")
    return lines


def _light() -> str:
    return (f'    <light name="sun" directional="true" castshadow="true" pos="0.5 -0.1 3" '
            f'dir="{_f(SUN_DIRECTION)}" diffuse="0.8 0.8 0.8" ambient="0 0 0" '
            f'specular="0.2 0.2 0.2"/>')


def _solid_name(table: furniture.Table, solid: furniture.Solid) -> str:
    return f"{table.name}_{solid.name}"


def _prism_vertices(solid: furniture.Solid) -> np.ndarray:
    """An elliptic solid's polygon prism, centred on its own origin (MuJoCo builds the
    convex hull of a mesh's vertices)."""
    outline = solid.outline()
    half_height = (solid.z1 - solid.z0) / 2
    return np.concatenate([np.column_stack([outline, np.full(len(outline), z)])
                           for z in (-half_height, half_height)]).ravel()


def _solid_geom(table: furniture.Table, solid: furniture.Solid) -> str:
    (hx, hy), half_height = solid.half, (solid.z1 - solid.z0) / 2
    pos = f'pos="{_f([*solid.centre, (solid.z0 + solid.z1) / 2])}"'
    if solid.is_elliptic:
        shape = f'type="mesh" mesh="{_solid_name(table, solid)}"'
    elif solid.shape == "cylinder":
        shape = f'type="cylinder" size="{_f([hx, half_height])}"'
    else:
        shape = f'type="box" size="{_f([hx, hy, half_height])}"'
    return (f'      <geom name="{_solid_name(table, solid)}" {shape} {pos} material="{table.name}" '
            f'{WORLD_COLLISION}/>')


def _table(table: furniture.Table) -> list[str]:
    top, leg = 0.04, 0.025
    lines = [f'    <body name="{table.name}" pos="{_f([table.x, table.y, 0])}" euler="0 0 {table.yaw:.6g}">']
    if table.solids:  # built of its own slabs, supports and pedestals
        lines += [_solid_geom(table, solid) for solid in table.solids]
        lines.append("    </body>")
        return lines
    for i, ((x0, x1, y0, y1), height) in enumerate(zip(table.tops, table.heights)):
        cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2
        lines.append(f'      <geom name="{table.name}_top{i}" type="box" size="{_f([hx, hy, top / 2])}" '
                     f'pos="{_f([cx, cy, height - top / 2])}" material="{table.name}" {WORLD_COLLISION}/>')
        leg_h = (height - top) / 2
        for sx in (-1, 1):
            for sy in (-1, 1):
                lx, ly = cx + sx * (hx - 0.04), cy + sy * (hy - 0.04)
                lines.append(f'      <geom type="box" size="{_f([leg, leg, leg_h])}" pos="{_f([lx, ly, leg_h])}" '
                             f'material="{table.name}" {WORLD_COLLISION}/>')
    lines.append("    </body>")
    return lines


def _dropbox(box: furniture.Bin) -> list[str]:
    lines = [f'    <body name="dropbox_{box.name}" pos="{_f(box.position)}" euler="0 0 {box.yaw:.6g}">']
    for name, half, centre in box.boxes():
        lines.append(f'      <geom name="{name}" type="box" size="{_f(half)}" pos="{_f(centre)}" '
                     f'material="dropbox_{box.name}" {WORLD_COLLISION}/>')
    lines.append("    </body>")
    return lines


# Geom group the camera does not draw (MjvOption shows groups 0-2 by default): a collision
# shape hidden under its visual mesh.
HIDDEN_GROUP = 3


def object_geoms(model: ObjectModel) -> list[str]:
    """The object's geoms in its body frame: the collision shape, named like the body (the
    simulator's contact checks look it up), then the visual mesh if there is one.

    The visual mesh neither collides nor weighs (contype/conaffinity 0, density 0), and with
    it the collision shape is hidden from the camera; the camera's segmentation maps every
    geom of the body to the object."""
    visual = model.visual_mesh is not None
    look = f'group="{HIDDEN_GROUP}" rgba="0 0 0 0"' if visual else f'material="mat_{model.name}"'
    common = (f'name="{body_name(model.name)}" {look} mass="{model.mass:.6g}" '
              f'friction="1 0.01 0.001" {WORLD_COLLISION}')
    pose = f'pos="{_f(model.offset)}" euler="0 0 {model.yaw:.6g}"'
    if model.shape == "box":
        geoms = [f'<geom type="box" size="{_f(np.asarray(model.size) / 2)}" {pose} {common}/>']
    elif model.shape == "cylinder":
        geoms = [f'<geom type="cylinder" size="{_f([model.radius, model.height / 2])}" {pose} {common}/>']
    else:
        geoms = [f'<geom type="mesh" mesh="mesh_{model.name}" {pose} {common}/>']
    if visual:
        geoms.append(f'<geom name="{body_name(model.name)}_visual" type="mesh" mesh="visual_{model.name}" '
                     f'pos="{_f(model.visual_offset)}" euler="0 0 {model.visual_yaw:.6g}" '
                     f'material="mat_{model.name}" density="0" contype="0" conaffinity="0"/>')
    return geoms


def _object_body(model: ObjectModel, position, quaternion, free: bool = True) -> list[str]:
    lines = [f'    <body name="{body_name(model.name)}" pos="{_f(position)}" quat="{_f(quaternion)}">']
    if free:
        lines.append(f'      <freejoint name="{body_name(model.name)}_free"/>')
    lines += ["      " + geom for geom in object_geoms(model)]
    lines.append("    </body>")
    return lines


def scene_xml(scene: Scene, catalogue: dict[str, ObjectModel], width: int, height: int) -> str:
    """The MJCF of the robot in a scene, with one (inactive) grasp weld per arm and object."""
    layout = scene.furniture
    models = [catalogue[name] for name in scene.object_names]
    lines = _header(f"pr2_{scene.name}", width, height)
    lines.append(f'  <include file={quoteattr(str(data_dirs.robot_xml()))}/>')
    lines += _assets(models, layout)
    lines += ["  <worldbody>", _light(),
              FLOOR_XML]
    for table in layout.tables:
        lines += _table(table)
    for box in layout.dropboxes:
        lines += _dropbox(box)
    for item in layout.clutter:
        lines.append(f'    <geom name="{item.name}" type="cylinder" size="{_f([item.radius, item.height / 2])}" '
                     f'pos="{_f([item.x, item.y, item.height / 2])}" rgba="{_f(item.rgba)}" {WORLD_COLLISION}/>')
    for placed in scene.objects:
        lines += _object_body(catalogue[placed.name], placed.position, placed.quaternion)
    lines.append("  </worldbody>")
    if models:
        lines.append("  <equality>")
        for arm in ("l", "r"):
            for model in models:
                lines.append(f'    <weld name="{weld_name(arm, model.name)}" body1="{arm}_gripper_palm_link" '
                             f'body2="{body_name(model.name)}" active="false" solref="0.004 1"/>')
        lines.append("  </equality>")
    lines.append("</mujoco>")
    return "\n".join(lines)


def mount_camera_xml() -> str:
    """The head camera at the reference mount, for worlds without the robot."""
    right, up, _ = robot.camera_axes(robot.CAMERA_MOUNT_PITCH)
    return (f'    <camera name="{CAMERA_NAME}" pos="{_f(robot.CAMERA_MOUNT_POSITION)}" '
            f'xyaxes="{_f(np.concatenate([right, up]))}" fovy="{CAMERA_FOVY_DEG}"/>')


STAND_POSITION = (0.6, 0.0)
STAND_RADIUS = 0.12
STAND_HEIGHT = 0.6
PARKING_Z = -20.0  # unused catalogue objects wait far below the floor, out of the camera's range


def capture_station_xml(catalogue: dict[str, ObjectModel], width: int, height: int) -> str:
    """An empty world with a round stand in front of the camera and every object parked.

    Objects are mocap-free static bodies moved by setting their body pose (no physics).
    """
    models = list(catalogue.values())
    lines = _header("pr2_capture_station", width, height)
    lines.append('  <compiler angle="radian"/>')
    lines += _assets(models, None)
    lines += ["  <worldbody>", _light(), mount_camera_xml(),
              FLOOR_XML,
              f'    <geom name="stand" type="cylinder" size="{STAND_RADIUS} {STAND_HEIGHT / 2}" '
              f'pos="{_f([*STAND_POSITION, STAND_HEIGHT / 2])}" material="stand" {WORLD_COLLISION}/>']
    for i, model in enumerate(models):
        lines += _mocap_body(model, (i, 0.0, PARKING_Z))
    lines.append("  </worldbody>")
    lines.append("</mujoco>")
    return "\n".join(lines)


def _mocap_body(model: ObjectModel, position) -> list[str]:
    return [f'    <body name="{body_name(model.name)}" mocap="true" pos="{_f(position)}">',
            *("      " + geom for geom in object_geoms(model)),
            "    </body>"]
