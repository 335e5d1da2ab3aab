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

from . import world
from .camera import RGBDCamera, Frame, reference_noise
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
        for index, name in enumerate(self.names):
            self.geom_to_object[self.model.geom(world.body_name(name)).id] = index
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
