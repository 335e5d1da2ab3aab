"""Training captures: one catalogue object at a random orientation on a stand, in-process.

The capture station is an otherwise empty world: the floor, a round stand in front of
the head camera (at the reference mount) and every catalogue object, parked out of
sight until it is posed on the stand. Posing is kinematic (no physics), so consecutive
captures reuse the same model and renderer and cost one render each.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from pr2_perception.cloud import Cloud

from . import robot, world
from .camera import RGBDCamera, Frame, reference_noise
from .lighting import Conditions, apply_light, apply_sensor
from .objects import ObjectModel, load_catalogue


@dataclass(frozen=True)
class Capture:
    name: str
    cloud: Cloud
    """The object's points (world frame), plus their haze when noise was asked for."""
    position: np.ndarray
    quaternion: np.ndarray
    """(w, x, y, z) of the object's orientation."""
    frame: Frame


class CaptureStation:
    """Renders single objects on the stand. Reuse one station for many captures."""

    def __init__(self, catalogue: dict[str, ObjectModel] | None = None, width: int = 320,
                 height: int = 180, shadows: bool = False):
        self.catalogue = load_catalogue() if catalogue is None else catalogue
        self.model = mujoco.MjModel.from_xml_string(
            world.capture_station_xml(self.catalogue, width, height))
        self.data = mujoco.MjData(self.model)
        self.names = list(self.catalogue)
        self._mocap = {n: int(self.model.body_mocapid[self.model.body(world.body_name(n)).id])
                       for n in self.names}
        self._parking = {n: self.data.mocap_pos[i].copy() for n, i in self._mocap.items()}
        self.geom_to_object = np.full(self.model.ngeom, -1, dtype=np.int32)
        for index, name in enumerate(self.names):  # every geom of the body: visual too
            self.geom_to_object[self.model.geom_bodyid == self.model.body(world.body_name(name)).id] = index
        self.camera = RGBDCamera(self.model, world.CAMERA_NAME, width, height, shadows=shadows)
        mujoco.mj_forward(self.model, self.data)

    def capture(self, name: str, rng: np.random.Generator | int | None = None,
                noise: bool = False) -> Capture:
        """``name`` at a uniformly random orientation resting on the stand.

        ``rng`` (a Generator or a seed) makes the orientation and the noise reproducible.
        """
        if name not in self._mocap:
            raise ValueError(f"unknown object {name!r}; catalogue: {', '.join(self.names)}")
        rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
        rotation = Rotation.from_quat(Rotation.random(random_state=rng).as_quat())
        model = self.catalogue[name]
        corners = rotation.apply(model.box_corners())
        centre = rotation.apply(model.box_centre)
        stand_x, stand_y = world.STAND_POSITION
        # Centre the rotated box over the stand and rest its lowest corner on the stand top.
        position = np.array([stand_x - centre[0], stand_y - centre[1],
                             world.STAND_HEIGHT - corners[:, 2].min()])
        x, y, z, w = rotation.as_quat()
        quaternion = np.array([w, x, y, z])
        for other, index in self._mocap.items():
            self.data.mocap_pos[index] = self._parking[other]
            self.data.mocap_quat[index] = (1, 0, 0, 0)
        index = self._mocap[name]
        self.data.mocap_pos[index] = position
        self.data.mocap_quat[index] = quaternion
        mujoco.mj_kinematics(self.model, self.data)
        frame = self.camera.frame(self.data, self.geom_to_object, self.names, None)
        mine = frame.object_ids[:frame.n_camera_points] == self.names.index(name)
        cloud = frame.cloud.select(np.flatnonzero(mine))
        if noise:
            cloud = Cloud.concatenate([cloud, reference_noise(cloud, rng)])
        return Capture(name, cloud, position, quaternion, frame)

    def close(self) -> None:
        self.camera.close()


# --------------------------------------------------------------------------- on the table

POSES = ("upright", "faces")
"""How ``TableCaptureStation`` orients an object: ``upright`` stands it on its base as in
the task's scenes; ``faces`` rests it on a random one of its bounding box's six faces."""


@dataclass(frozen=True)
class TableCapture:
    name: str
    frame: Frame
    """The whole camera frame, exactly as the simulator publishes it (haze included when
    noise was asked for); ``frame.object_ids`` tells which camera points are the object's."""
    position: np.ndarray
    quaternion: np.ndarray
    """(w, x, y, z) of the object's orientation."""
    conditions: Conditions | None = None
    """The light and sensor it was captured with (None: the course's world as built)."""
    sensed: Cloud | None = None
    """``frame.cloud`` through the sensor of ``conditions`` (None: the frame's as rendered)."""

    @property
    def cloud(self) -> Cloud:
        """The world-frame scene cloud the perception pipeline would receive."""
        return self.frame.cloud if self.sensed is None else self.sensed

    @property
    def object_cloud(self) -> Cloud:
        """The object's own camera points (no haze): the ground truth of its cluster."""
        ids = self.frame.object_ids[:self.frame.n_camera_points]
        mine = ids == self.frame.object_names.index(self.name)
        return self.cloud.select(np.flatnonzero(mine))


# Lying a box on each of its faces: rotations of its own axes (identity = standing on its base).
_FACE_DOWN = (Rotation.identity(),
              Rotation.from_euler("x", 90, degrees=True), Rotation.from_euler("x", -90, degrees=True),
              Rotation.from_euler("x", 180, degrees=True),
              Rotation.from_euler("y", 90, degrees=True), Rotation.from_euler("y", -90, degrees=True))
PARKING_Z = -20.0  # below the floor and beyond the camera's 4.5 m range


class TableCaptureStation:
    """Training captures in the task's own world, one catalogue object on the front table.

    The world is a :class:`~pr2_sim.simulator.Simulator` scene: the robot at home, the
    tabletop furniture, the head camera at the resolution given (the real one by default),
    shadows and the reference noise model, so a capture is the cloud the perception
    pipeline receives at run time with a single object in it. Every catalogue object is in
    the scene, parked below the floor; a capture moves one onto the table (kinematically,
    no physics), renders one frame and parks it again. One station serves many captures.

    Args:
        region: ``{"x": (min, max), "y": (min, max)}`` where the object's bounding-box
            centre may go (default: the random scene generator's region of the table).
        edge_margin: the object's footprint stays this far inside the table edge.
        tilt: standard deviation (rad) of a small random roll and pitch, as of an object
            that does not sit quite flat (test scene 3's snacks box: ~0.03 rad).
        camera_mount: ``(x, y, z, pitch)``: the camera fixed at (x, y, z) (m, the world at
            the robot's home) looking along +x, ``pitch`` rad below the horizontal, instead
            of the PR2's head: the view of a camera mounted elsewhere (None: the head's).
    """

    def __init__(self, catalogue: dict[str, ObjectModel] | None = None, width: int = 1024,
                 height: int = 576, shadows: bool = True, region: dict | None = None,
                 edge_margin: float = 0.03, tilt: float = 0.02,
                 camera_mount: tuple[float, float, float, float] | None = None):
        from .scenes import RANDOM_REGION, PlacedObject, Scene
        from .simulator import Simulator

        self.catalogue = load_catalogue() if catalogue is None else catalogue
        self.names = list(self.catalogue)
        parked = tuple(PlacedObject(name, float(i), 0.0, PARKING_Z)
                       for i, name in enumerate(self.names))
        self.simulator = Simulator(Scene("capture_table", "tabletop", parked), self.catalogue,
                                   width=width, height=height, noise=True, shadows=shadows)
        self.table = self.simulator.layout.table(self.simulator.layout.work_table)
        self.region = dict(RANDOM_REGION if region is None else region)
        self.edge_margin, self.tilt = float(edge_margin), float(tilt)
        if camera_mount is not None:
            mount_camera(self.simulator, camera_mount[:3], camera_mount[3])
        # The world's own light, put back for a capture without conditions after one with.
        self._built_light = light_state(self.simulator.model)
        self._lit = False

    @property
    def width(self) -> int:
        return self.simulator.camera.width

    @property
    def height(self) -> int:
        return self.simulator.camera.height

    def random_pose(self, name: str, rng: np.random.Generator,
                    pose: str = "upright") -> tuple[np.ndarray, np.ndarray]:
        """``(position, quaternion (w, x, y, z))`` of ``name`` resting on the table at a
        random place and yaw, its footprint inside the table (see the class docstring)."""
        if pose not in POSES:
            raise ValueError(f"pose must be one of {POSES}, got {pose!r}")
        model = self.catalogue[name]
        box_yaw = Rotation.from_euler("z", model.yaw)
        face = (_FACE_DOWN[0] if pose == "upright"
                else _FACE_DOWN[int(rng.integers(len(_FACE_DOWN)))])
        for _ in range(1000):
            roll, pitch = rng.normal(0.0, self.tilt, 2) if self.tilt > 0 else (0.0, 0.0)
            yaw = rng.uniform(-np.pi, np.pi)
            # Turn the box about its own axes (face down), then tilt and yaw it in the world.
            rotation = (Rotation.from_euler("zyx", [yaw, pitch, roll])
                        * box_yaw * face * box_yaw.inv())
            corners = rotation.apply(model.box_corners())
            centre = rotation.apply(model.box_centre)
            x, y = rng.uniform(*self.region["x"]), rng.uniform(*self.region["y"])
            position = np.array([x - centre[0], y - centre[1],
                                 self.table.height - corners[:, 2].min()])
            footprint = corners[:, :2] + position[:2]
            if self.table.covers(footprint, margin=self.edge_margin).all():
                qx, qy, qz, qw = rotation.as_quat()
                return position, np.array([qw, qx, qy, qz])
        raise ValueError(f"{name!r} does not fit inside the table region {self.region}")

    def capture(self, name: str, rng: np.random.Generator | int | None = None,
                noise: bool = True, pose: str = "upright",
                conditions: Conditions | None = None) -> TableCapture:
        """``name`` at a random pose on the table (see :meth:`random_pose`), one frame.

        ``rng`` (a Generator or a seed) makes the pose and the noise reproducible.
        ``conditions`` lights the world and passes the frame through its sensor
        (``pr2_sim.lighting``); without them the world is lit as built.
        """
        if name not in self.catalogue:
            raise ValueError(f"unknown object {name!r}; catalogue: {', '.join(self.names)}")
        rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
        position, quaternion = self.random_pose(name, rng, pose)
        sim = self.simulator
        sim.reset()  # every object back in its parking place, the robot at home
        sim.move_object(name, position, quaternion)
        if conditions is not None:
            apply_light(sim.model, sim.data, conditions)
            self._lit = True
        elif self._lit:
            restore_light(sim.model, sim.data, self._built_light)
            self._lit = False
        sim.rng = rng
        if conditions is None:
            return TableCapture(name, sim.capture(noise=noise), position, quaternion)
        # Rendered afresh by the camera itself: the simulator reuses its last render while
        # nothing moved, and that render may have had another light.
        frame = sim.camera.frame(sim.data, sim.geom_to_object, list(sim.object_names),
                                 rng if noise else None)
        sensed = apply_sensor(frame.cloud, frame.n_camera_points, frame.pose.position,
                              conditions, rng)
        return TableCapture(name, frame, position, quaternion, conditions, sensed)

    def close(self) -> None:
        self.simulator.close()


def mount_camera(sim, position, pitch: float) -> None:
    """Fix ``sim``'s camera at ``position`` (m, world) looking along +x, ``pitch`` rad below
    the horizontal, while the robot stays as it is (a capture station's robot stays at
    home): the camera's pose on the head it hangs from is rewritten in the model."""
    position = np.asarray(position, np.float64)
    if position.shape != (3,) or not np.isfinite(position).all() or not np.isfinite(pitch):
        raise ValueError(f"a camera mount is x, y, z (m) and a pitch (rad), got {position!r}, "
                         f"{pitch!r}")
    model, data = sim.model, sim.data
    camera = sim.camera.camera_id
    # MuJoCo's camera frame: x right, y up, looking along -z.
    right, up, forward = robot.camera_axes(pitch)
    world_from_camera = np.column_stack([right, up, -forward])
    body = int(model.cam_bodyid[camera])
    world_from_body = data.xmat[body].reshape(3, 3)
    model.cam_pos[camera] = world_from_body.T @ (position - data.xpos[body])
    qx, qy, qz, qw = Rotation.from_matrix(world_from_body.T @ world_from_camera).as_quat()
    model.cam_quat[camera] = (qw, qx, qy, qz)
    mujoco.mj_forward(model, data)


def light_state(model: mujoco.MjModel) -> tuple[np.ndarray, ...]:
    """Copies of what ``apply_light`` changes in ``model``."""
    return (model.light_diffuse.copy(), model.light_specular.copy(), model.light_dir.copy(),
            model.light_pos.copy(), model.vis.headlight.ambient.copy())


def restore_light(model: mujoco.MjModel, data: mujoco.MjData, state) -> None:
    diffuse, specular, direction, position, ambient = state
    model.light_diffuse[:], model.light_specular[:] = diffuse, specular
    model.light_dir[:], model.light_pos[:] = direction, position
    model.vis.headlight.ambient[:] = ambient
    mujoco.mj_forward(model, data)
