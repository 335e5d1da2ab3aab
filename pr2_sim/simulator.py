"""The simulated task: the PR2 in a scene, its head camera, ground truth and pick-place.

Concurrency: one ``Simulator`` may be used from several threads. ``_physics`` (a lock)
guards MjData; ``_render`` guards the camera. A frame holds the physics lock only while
it snapshots the scene (microseconds), so a pick-place stepping physics in one thread and
a camera loop in another run side by side; a running pick simply shows up in the frames.
A pick-place advances in chunks of physics steps (``PickPlaceTask.step``), taking the
physics lock per chunk, so it can also be interleaved with rendering in a single thread.

Grasping: the gripper closes on the object with position-controlled fingers; once both
pads touch it, a weld equality constraint (palm <-> object, defined inactive in the MJCF)
is activated at the current relative pose and holds the object while it is carried.
Releasing deactivates the weld and opens the fingers, and the object falls into the bin.
"""
from __future__ import annotations

import math
import threading
import time as wallclock
from dataclasses import dataclass
from typing import Iterator

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from . import furniture, robot, world
from .camera import HAZE, NOT_AN_OBJECT, RGBDCamera, Frame  # noqa: F401  (re-exported ids)
from .objects import ObjectModel, load_catalogue
from .scenes import Scene, load_scene, validate_scene

CHUNK_STEPS = 10                 # physics steps per PickPlaceTask.step (20 ms of sim time)
PICK_TOLERANCE = 0.10            # pick_position must be this close to the object (m)
MAX_GRASP_WIDTH = 2 * robot.GRIPPER_OPEN - 0.01
HAND_SPEED = 0.3                 # m/s along Cartesian segments
IK_POSITION_TOLERANCE = 0.01
IK_ROTATION_TOLERANCE = 0.08
READY_POSITION = (0.3, 0.3, 1.05)  # tool frame, y mirrored for the right arm


@dataclass(frozen=True)
class GroundTruthObject:
    """An object on a table: its name, the centroid of its visible points in a frame."""

    name: str
    centroid: np.ndarray | None
    """Mean (x, y, z) of the object's camera points (None when not visible)."""
    n_points: int
    position: np.ndarray
    """True position of the object's origin (base centre)."""

    def to_dict(self) -> dict:
        return {"name": self.name, "n_points": self.n_points,
                "centroid": None if self.centroid is None else [float(v) for v in self.centroid],
                "position": [float(v) for v in self.position]}


class Simulator:
    """The PR2 in a scene.

    Args:
        scene: a scene name (config/scenes), a path to a scene YAML, or a Scene.
        catalogue: object models by name (default: the package's models/objects).
        width, height: camera resolution (1024 x 576 is the real camera; keep 16:9 for the
            1.5 rad horizontal field of view).
        noise: add the reference noise model to every frame unless told otherwise.
        seed: seeds the noise model (frames are reproducible in order).
        shadows: render shadows (the reference has them; off is faster).
        head_pan: head pan angle, rad (0 = the reference view along +x; + turns left).
    """

    def __init__(self, scene: str | Scene = "test1", catalogue: dict[str, ObjectModel] | None = None,
                 width: int = 1024, height: int = 576, noise: bool = True, seed: int = 0,
                 shadows: bool = True, head_pan: float = 0.0):
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self.catalogue = load_catalogue() if catalogue is None else catalogue
        validate_scene(self.scene, self.catalogue)
        self.layout: furniture.Layout = self.scene.furniture
        self.model = mujoco.MjModel.from_xml_string(
            world.scene_xml(self.scene, self.catalogue, width, height))
        self.data = mujoco.MjData(self.model)
        self.noise = noise
        self._seed = seed
        self.rng = np.random.default_rng(seed)
        self._physics = threading.RLock()
        self._render = threading.Lock()
        self._picking = threading.Lock()
        self.object_names = self.scene.object_names
        self._body_ids = {n: self.model.body(world.body_name(n)).id for n in self.object_names}
        self._geom_ids = {n: self.model.geom(world.body_name(n)).id for n in self.object_names}
        self.geom_to_object = np.full(self.model.ngeom, NOT_AN_OBJECT, dtype=np.int32)
        for index, name in enumerate(self.object_names):
            self.geom_to_object[self._geom_ids[name]] = index
        self._welds = {(arm, n): self.model.equality(world.weld_name(robot.ARMS[arm].prefix, n)).id
                       for arm in robot.ARMS for n in self.object_names}
        self._kinematics = {arm: robot.ArmKinematics(self.model, a) for arm, a in robot.ARMS.items()}
        self.camera = RGBDCamera(self.model, world.CAMERA_NAME, width, height, shadows=shadows)
        self._head_pan_joint = self.model.joint(robot.HEAD_PAN_JOINT)
        self._head_pan_actuator = self.model.actuator(robot.HEAD_PAN_ACTUATOR).id
        self._head_pan = self._checked_head_pan(head_pan)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the scene's initial state (objects at their poses, robot at home)."""
        with self._physics:
            mujoco.mj_resetData(self.model, self.data)
            robot.apply_home(self.model, self.data)
            self._hold_head_pan()
            self.data.eq_active[:] = self.model.eq_active0
            mujoco.mj_forward(self.model, self.data)
            self.rng = np.random.default_rng(self._seed)

    # ------------------------------------------------------------------ head
    @property
    def head_pan_range(self) -> tuple[float, float]:
        low, high = self._head_pan_joint.range
        return float(low), float(high)

    @property
    def head_pan(self) -> float:
        """The head's pan angle, rad (+ turns the camera to the robot's left)."""
        return self._head_pan

    def set_head_pan(self, angle: float) -> None:
        """Turn the head, and the camera with it, to ``angle`` (rad). The head is put there
        at once (the camera shows no motion blur to wait for) and its servo then holds it,
        also while a pick-place steps physics. ValueError outside the joint's range."""
        angle = self._checked_head_pan(angle)
        with self._physics:
            self._head_pan = angle
            self._hold_head_pan()
            mujoco.mj_forward(self.model, self.data)

    def _checked_head_pan(self, angle: float) -> float:
        low, high = self.head_pan_range
        angle = float(angle)
        if not low <= angle <= high:
            raise ValueError(f"head pan {angle} rad is outside the joint's range [{low}, {high}]")
        return angle

    def _hold_head_pan(self) -> None:
        self.data.qpos[self._head_pan_joint.qposadr[0]] = self._head_pan
        self.data.qvel[self._head_pan_joint.dofadr[0]] = 0.0
        self.data.ctrl[self._head_pan_actuator] = self._head_pan

    def step(self, seconds: float) -> None:
        """Advance physics by ``seconds`` of simulated time."""
        steps = max(1, int(round(seconds / self.model.opt.timestep)))
        with self._physics:
            mujoco.mj_step(self.model, self.data, nstep=steps)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def object_position(self, name: str) -> np.ndarray:
        """World position of an object's origin (base centre)."""
        with self._physics:
            return self.data.xpos[self._body_ids[name]].copy()

    def object_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation matrix of an object's origin."""
        with self._physics:
            body = self._body_ids[name]
            return self.data.xpos[body].copy(), self.data.xmat[body].reshape(3, 3).copy()

    def object_centre(self, name: str) -> np.ndarray:
        """World position of the centre of the object's bounding box."""
        position, rotation = self.object_pose(name)
        return position + rotation @ self.catalogue[name].box_centre

    def dropbox_containing(self, name: str) -> furniture.Dropbox | None:
        centre = self.object_centre(name)
        return next((box for box in self.layout.dropboxes if box.contains(centre)), None)

    def is_on_table(self, name: str) -> bool:
        """Standing or lying on a table top (not carried, not in a bin, not on the floor)."""
        if self._held_by(name) is not None or self.dropbox_containing(name) is not None:
            return False
        position = self.object_position(name)
        for table in self.layout.tables:
            if (table.covers(position[None, :2])[0]
                    and table.height - 0.03 <= position[2] <= table.height + 0.15):
                return True
        return False

    def objects_on_table(self) -> list[str]:
        return [n for n in self.object_names if self.is_on_table(n)]

    def _held_by(self, name: str) -> str | None:
        with self._physics:
            for arm in robot.ARMS:
                if self.data.eq_active[self._welds[(arm, name)]]:
                    return arm
        return None

    # ------------------------------------------------------------------ camera
    def capture(self, noise: bool | None = None) -> Frame:
        """One camera frame (cloud in the world frame, RGB image, per-point object ids).

        ``noise`` overrides the simulator's default for this frame.
        """
        noise = self.noise if noise is None else noise
        with self._render:
            with self._physics:
                pose, time = self.camera.update(self.data)
            rgb, depth, geoms = self.camera.draw()
            return self.camera.make_frame(pose, time, rgb, depth, geoms, self.geom_to_object,
                                          self.object_names, self.rng if noise else None)

    def ground_truth(self, frame: Frame | None = None) -> list[GroundTruthObject]:
        """Objects still on a table, with the centroid of their visible points in ``frame``
        (a fresh noise-free frame when not given)."""
        frame = self.capture(noise=False) if frame is None else frame
        camera_ids = frame.object_ids[:frame.n_camera_points]
        xyz = frame.cloud.xyz[:frame.n_camera_points]
        counts = np.bincount(camera_ids[camera_ids >= 0], minlength=len(self.object_names))
        result = []
        for index, name in enumerate(self.object_names):
            if not self.is_on_table(name):
                continue
            centroid = xyz[camera_ids == index].mean(axis=0).astype(float) if counts[index] else None
            result.append(GroundTruthObject(name, centroid, int(counts[index]),
                                            self.object_position(name)))
        return result

    # ------------------------------------------------------------------ pick and place
    def pick_place(self, object_name: str, arm: str, pick_position, place_position,
                   real_time_factor: float | None = None) -> tuple[bool, str]:
        """Pick ``object_name`` with ``arm`` and drop it over ``place_position``.

        Returns (success, reason); success only if the object ends inside the dropbox of
        the arm that was asked for. Never raises. ``real_time_factor`` paces the physics
        against the wall clock (1.0 = real time); None runs as fast as possible.
        """
        try:
            task = self.start_pick_place(object_name, arm, pick_position, place_position)
        except Exception as error:  # the API promise: a bad request is an answer, not a crash
            return False, f"pick-place failed: {error}"
        return task.run(real_time_factor)

    def start_pick_place(self, object_name: str, arm: str, pick_position,
                         place_position) -> "PickPlaceTask":
        """A pick-place that advances when stepped (see PickPlaceTask)."""
        return PickPlaceTask(self, object_name, arm, pick_position, place_position)

    # --- helpers used by PickPlaceTask
    def _arm_qpos(self, arm: str) -> np.ndarray:
        with self._physics:
            return self.data.qpos[self._kinematics[arm].qpos_index].copy()

    def _qpos(self) -> np.ndarray:
        with self._physics:
            return self.data.qpos.copy()

    def _set_arm_ctrl(self, arm: str, q: np.ndarray) -> None:
        with self._physics:
            for name, value in zip(robot.ARMS[arm].actuators, q):
                self.data.ctrl[self.model.actuator(name).id] = value

    def _set_gripper(self, arm: str, opening: float) -> None:
        with self._physics:
            self.data.ctrl[self.model.actuator(robot.ARMS[arm].gripper_actuator).id] = opening

    def _finger_opening(self, arm: str) -> float:
        with self._physics:
            return float(self.data.qpos[self.model.joint(robot.ARMS[arm].finger_joint).qposadr[0]])

    def _fingers_touch(self, arm: str, name: str) -> bool:
        pads = {self.model.geom(g).id for g in robot.ARMS[arm].finger_geoms}
        target = self._geom_ids[name]
        touched = set()
        with self._physics:
            for contact in self.data.contact[:self.data.ncon]:
                pair = {int(contact.geom1), int(contact.geom2)}
                if target in pair:
                    touched |= pair & pads
        return touched == pads

    def _attach(self, arm: str, name: str) -> None:
        """Activate the palm-object weld at the current relative pose."""
        with self._physics:
            weld = self._welds[(arm, name)]
            palm = self.model.body(robot.ARMS[arm].palm_body).id
            body = self._body_ids[name]
            p1, q1 = self.data.xpos[palm], self.data.xquat[palm]
            p2, q2 = self.data.xpos[body], self.data.xquat[body]
            relpos = self.data.xmat[palm].reshape(3, 3).T @ (p2 - p1)
            q1_inverse = np.zeros(4)
            mujoco.mju_negQuat(q1_inverse, q1)
            relquat = np.zeros(4)
            mujoco.mju_mulQuat(relquat, q1_inverse, q2)
            self.model.eq_data[weld, 0:3] = 0.0        # anchor: object origin
            self.model.eq_data[weld, 3:6] = relpos
            self.model.eq_data[weld, 6:10] = relquat
            self.model.eq_data[weld, 10] = 1.0         # torque scale
            self.data.eq_active[weld] = 1

    def _detach(self, arm: str, name: str) -> None:
        with self._physics:
            self.data.eq_active[self._welds[(arm, name)]] = 0

    def close(self) -> None:
        self.camera.close()


@dataclass(frozen=True)
class _Waypoints:
    joints: list[np.ndarray]
    durations: list[float]


class PickPlaceTask:
    """One pick-place, executed in chunks of physics steps.

    ``step()`` advances one chunk and returns False when finished; ``result`` then holds
    (success, reason). ``run()`` steps to the end. Validation and planning (IK for every
    waypoint) happen up front, so a bad request finishes at the first step.
    """

    def __init__(self, sim: Simulator, object_name: str, arm: str, pick_position, place_position):
        self.sim = sim
        self.object_name = object_name
        self.arm = arm
        self.pick_position = pick_position
        self.place_position = place_position
        self.result: tuple[bool, str] | None = None
        self.phase = "waiting"
        self._steps: Iterator[None] = self._execute()

    @property
    def done(self) -> bool:
        return self.result is not None

    def step(self) -> bool:
        """Advance one chunk; False once the task has finished."""
        if self.result is not None:
            return False
        try:
            next(self._steps)
            return True
        except StopIteration as stop:
            self.result = stop.value
        except Exception as error:  # never raise out of a pick-place
            self.result = (False, f"pick-place failed: {error!r}")
        finally:
            if self.result is not None and self.sim._picking.locked() and self._holds_lock:
                self._holds_lock = False
                self.sim._picking.release()
        return False

    _holds_lock = False

    def run(self, real_time_factor: float | None = None) -> tuple[bool, str]:
        chunk = CHUNK_STEPS * self.sim.model.opt.timestep
        start_wall, start_sim = wallclock.monotonic(), self.sim.time
        while self.step():
            if real_time_factor:
                ahead = (self.sim.time - start_sim) / real_time_factor - (wallclock.monotonic() - start_wall)
                if ahead > 0:
                    wallclock.sleep(min(ahead, chunk))
        return self.result

    # ------------------------------------------------------------------ the sequence
    def _execute(self) -> Iterator[None]:
        sim, name, arm_name = self.sim, self.object_name, self.arm
        problem = self._validate()
        if problem:
            return False, problem
        if not sim._picking.acquire(blocking=False):
            return False, "another pick-place is running"
        self._holds_lock = True
        arm = robot.ARMS[arm_name]
        box = sim.layout.dropbox_for_arm(arm_name)

        self.phase = "planning"
        plan = self._plan(arm, box)
        if isinstance(plan, str):
            return False, plan
        ready, approach, descend, lift, carry = plan
        q_home = sim._arm_qpos(arm_name)

        self.phase = "approach"
        sim._set_gripper(arm_name, robot.GRIPPER_OPEN)
        yield from self._follow(ready)
        yield from self._follow(approach)
        yield from self._follow(descend)
        self.phase = "grasp"
        sim._set_gripper(arm_name, robot.GRIPPER_CLOSED)
        yield from self._wait(0.25)
        for _ in range(40):
            if sim._fingers_touch(arm_name, name):
                break
            yield from self._wait(0.02)
        if not sim._fingers_touch(arm_name, name) or sim._finger_opening(arm_name) < 0.003:
            sim._set_gripper(arm_name, robot.GRIPPER_OPEN)
            yield from self._follow(self._reverse(descend))
            yield from self._follow(self._reverse(approach))
            yield from self._follow(_Waypoints([q_home], [2.0]))
            return False, f"grasp failed: the {arm_name} gripper closed without holding {name}"
        sim._attach(arm_name, name)
        yield from self._wait(0.1)

        self.phase = "carry"
        yield from self._follow(lift)
        yield from self._follow(carry)
        self.phase = "release"
        sim._detach(arm_name, name)
        sim._set_gripper(arm_name, robot.GRIPPER_OPEN)
        yield from self._wait(1.2)

        self.phase = "retreat"
        # Both ends are high above the tables, so a joint-space move home is safe.
        yield from self._follow(_Waypoints([q_home], [2.0]))
        yield from self._wait(0.3)
        self.phase = "done"
        landed = sim.dropbox_containing(name)
        where = np.round(sim.object_centre(name), 3).tolist()
        if landed is None:
            return False, f"{name} ended at {where}, not in a dropbox"
        if box is None or landed.name != box.name:
            return False, f"{name} landed in the {landed.name} dropbox, not the {arm_name} arm's"
        return True, f"{name} placed in the {landed.name} ({landed.group}) dropbox by the {arm_name} arm"

    def _validate(self) -> str | None:
        sim, name, arm = self.sim, self.object_name, self.arm
        if arm not in robot.ARMS:
            return f"unknown arm {arm!r}; use 'left' or 'right'"
        if name not in sim.object_names:
            return f"unknown object {name!r}; objects in scene {sim.scene.name}: {', '.join(sim.object_names)}"
        try:
            pick = None if self.pick_position is None else np.asarray(self.pick_position, float).reshape(3)
            place = np.asarray(self.place_position, float).reshape(3)
        except (TypeError, ValueError):
            return "pick_position and place_position must be (x, y, z)"
        if (pick is not None and not np.isfinite(pick).all()) or not np.isfinite(place).all():
            return "pick_position and place_position must be finite"
        if sim.layout.dropbox_for_arm(arm) is None:
            return f"this scene has no dropbox for the {arm} arm"
        if not sim.is_on_table(name):
            return f"{name} is not on a table (already picked?)"
        if pick is not None:
            distance = float(np.linalg.norm(pick - sim.object_centre(name)))
            if distance > PICK_TOLERANCE:
                return (f"pick position {np.round(pick, 3).tolist()} is {distance:.3f} m from {name} "
                        f"(tolerance {PICK_TOLERANCE} m)")
        self.place_position = place
        return None

    # ------------------------------------------------------------------ planning
    def _grasp(self) -> tuple[np.ndarray, float, float, float] | str:
        """Grip point, finger closing direction (yaw), object drop below the grip, table height."""
        sim, name = self.sim, self.object_name
        model = sim.catalogue[name]
        position, rotation = sim.object_pose(name)
        corners = model.box_corners() @ rotation.T + position
        centre = position + rotation @ model.box_centre
        box_axes = rotation @ np.array([[math.cos(model.yaw), -math.sin(model.yaw), 0],
                                        [math.sin(model.yaw), math.cos(model.yaw), 0],
                                        [0, 0, 1.0]])
        up = int(np.argmax(np.abs(box_axes[2])))
        horizontal = [i for i in range(3) if i != up]
        narrow = min(horizontal, key=lambda i: model.size[i])
        width = model.size[narrow]
        if width > MAX_GRASP_WIDTH:
            return f"{name} is {width:.3f} m wide, wider than the gripper opens ({MAX_GRASP_WIDTH:.3f} m)"
        axis = box_axes[:, narrow]
        yaw = math.atan2(axis[1], axis[0])
        top, bottom = corners[:, 2].max(), corners[:, 2].min()
        table_height = bottom
        grip_z = max(top - 0.03, bottom + 0.025, table_height + 0.035)
        return np.array([centre[0], centre[1], grip_z]), yaw, grip_z - bottom, table_height

    def _plan(self, arm: robot.Arm, box: furniture.Dropbox):
        sim = self.sim
        grasp = self._grasp()
        if isinstance(grasp, str):
            return grasp
        grip, yaw, hang, table_height = grasp
        place = np.asarray(self.place_position, float)
        # The request's z is the bin's floor in the task; a higher one raises the release
        # point (up to 0.25 m over the rim).
        release_z = min(max(box.rim_height, place[2]), box.rim_height + 0.25) + hang + 0.05
        carry_z = max(release_z, grip[2] + 0.15)
        kin = sim._kinematics[arm.name]
        base = sim._qpos()
        q_home = sim._arm_qpos(arm.name)

        best = None
        for finger_yaw in (yaw, yaw + math.pi):
            down = robot.gripper_rotation(finger_yaw)
            above = np.array([grip[0], grip[1], carry_z])
            solution = kin.solve(above, down, base)
            if best is None or solution.position_error < best[1].position_error:
                best = (down, solution)
        down, _ = best
        above_object = np.array([grip[0], grip[1], carry_z])
        over_bin = np.array([place[0], place[1], carry_z])

        # From home the hand first swings (joint space, high above everything) to a ready
        # pose in front of its shoulder, pointing down; straight lines start from there.
        ready_pos = np.array([READY_POSITION[0], arm.side * READY_POSITION[1], READY_POSITION[2]])
        ready_rot = robot.gripper_rotation(math.pi / 2)
        ready = self._joint_move(kin, base, q_home, ready_pos, ready_rot, False,
                                 min_height=READY_POSITION[2] - 0.05)
        if ready is None:
            return f"the ready pose is unreachable for the {arm.name} arm"
        segments = [ready]
        q = ready.joints[-1]
        for start, end, rot0, rot1, label, axis_only in (
                (ready_pos, above_object, ready_rot, down, "the object", False),
                (above_object, grip, down, down, "the grasp pose", False),
                (grip, above_object, down, down, "the lift pose", False),
                (above_object, over_bin, down, down, "the place position", True)):
            path = self._line(kin, base, q, start, end, rot0, rot1, axis_only)
            if isinstance(path, str) and label in ("the object", "the place position"):
                # High above everything: a joint-space move is fine if the hand stays high.
                path = self._joint_move(kin, base, q, end, rot1, axis_only,
                                        min_height=min(start[2], end[2]) - 0.05) or path
            if isinstance(path, str):
                return f"{label} is unreachable for the {arm.name} arm ({path})"
            segments.append(path)
            q = path.joints[-1]
        return segments

    def _joint_move(self, kin: robot.ArmKinematics, base, q, end, rotation, axis_only: bool,
                    min_height: float) -> _Waypoints | None:
        """A straight line in joint space to an IK solution for ``end``, if the tool frame
        stays above ``min_height`` all the way."""
        solution = kin.solve(end, rotation, base, initial=q, axis_only=axis_only)
        if solution.position_error > IK_POSITION_TOLERANCE or (
                solution.rotation_error > (0.3 if axis_only else IK_ROTATION_TOLERANCE)):
            return None
        steps = np.linspace(0.0, 1.0, 21)[1:]
        joints = [q + s * (solution.q - q) for s in steps]
        if min(kin.forward(j, base)[0][2] for j in joints) < min_height:
            return None
        duration = max(np.abs(solution.q - q).max() / 1.0, 1.0)
        return _Waypoints(joints, [duration / len(joints)] * len(joints))

    def _line(self, kin: robot.ArmKinematics, base, q, start, end, rot0, rot1,
              axis_only: bool) -> _Waypoints | str:
        """IK along a straight line (and a slerp between the orientations)."""
        length = float(np.linalg.norm(end - start))
        angle = float((Rotation.from_matrix(rot1) * Rotation.from_matrix(rot0).inv()).magnitude())
        count = max(2, int(math.ceil(max(length / 0.03, angle / 0.15))))
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([rot0, rot1])))
        joints, durations = [], []
        for s in np.linspace(0.0, 1.0, count + 1)[1:]:
            target = start + s * (end - start)
            rotation = slerp([s]).as_matrix()[0]
            solution = kin.solve(target, rotation, base, initial=q, axis_only=axis_only)
            if solution.position_error > IK_POSITION_TOLERANCE or (
                    solution.rotation_error > (0.3 if axis_only else IK_ROTATION_TOLERANCE)):
                return (f"best IK misses {np.round(target, 3).tolist()} by "
                        f"{solution.position_error:.3f} m / {solution.rotation_error:.2f} rad")
            step = np.abs(solution.q - q).max()
            joints.append(solution.q)
            durations.append(max(length / count / HAND_SPEED, step / 1.5, 0.02))
            q = solution.q
        return _Waypoints(joints, durations)

    @staticmethod
    def _reverse(path: _Waypoints) -> _Waypoints:
        return _Waypoints(path.joints[::-1][1:] + [path.joints[0]], path.durations[::-1])

    # ------------------------------------------------------------------ execution
    def _chunk(self) -> Iterator[None]:
        self.sim.step(CHUNK_STEPS * self.sim.model.opt.timestep)
        yield

    def _wait(self, seconds: float) -> Iterator[None]:
        for _ in range(max(1, int(round(seconds / (CHUNK_STEPS * self.sim.model.opt.timestep))))):
            yield from self._chunk()

    def _follow(self, path: _Waypoints) -> Iterator[None]:
        """Track the waypoints with the arm's position actuators (linear in joint space)."""
        sim, arm = self.sim, self.arm
        chunk = CHUNK_STEPS * sim.model.opt.timestep
        q_from = sim._arm_qpos(arm)
        for q_to, duration in zip(path.joints, path.durations):
            n = max(1, int(math.ceil(duration / chunk)))
            for i in range(1, n + 1):
                sim._set_arm_ctrl(arm, q_from + (q_to - q_from) * (i / n))
                yield from self._chunk()
            q_from = q_to
        for _ in range(50):  # let the servos catch up with the last waypoint (<= 1 s)
            if np.abs(sim._arm_qpos(arm) - path.joints[-1]).max() < 0.01:
                break
            yield from self._chunk()
