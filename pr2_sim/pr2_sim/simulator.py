"""The simulated world: the PR2 in a scene, its head camera, ground truth, and the arm and
gripper API a pick-place (pr2_sim.pick_place) drives.

Concurrency: one ``Simulator`` may be used from several threads. ``_physics`` (a lock)
guards MjData; ``_render`` guards the camera's renderer and ``_views`` the back-projection
and the haze. A frame holds the physics lock only while it snapshots the scene
(microseconds), so a pick-place stepping physics in one thread and a camera loop in another
run side by side; a running pick simply shows up in the frames.
Every public method takes the physics lock itself.

The grasp weld: one weld equality constraint per arm and object (palm <-> object, defined
inactive in the MJCF); ``attach`` activates it at the current relative pose.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass

import mujoco
import numpy as np

from pr2_pick_place.results import PickReason, PickResult

from . import furniture, robot, world
from .camera import NOT_AN_OBJECT, CameraPose, Frame, RGBDCamera, View
from .objects import ObjectModel, load_catalogue
from .pick_place import PickPlaceTask
from .scenes import Scene, load_scene, validate_scene


@dataclass
class Drawing:
    """One render of the camera (``Simulator.draw``): the renderer's output at the scene
    ``state`` it shows, and its back-projection, made on first use (``Simulator.frame``)."""

    pose: CameraPose
    rgb: np.ndarray
    depth: np.ndarray
    geoms: np.ndarray
    state: np.ndarray
    view: View | None = None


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
        self.pick_lock = threading.Lock()
        """Held by the running pick-place: one at a time per simulator."""
        self.object_names = self.scene.object_names
        self._body_ids = {n: self.model.body(world.body_name(n)).id for n in self.object_names}
        self._geom_ids = {n: self.model.geom(world.body_name(n)).id for n in self.object_names}
        self.geom_to_object = np.full(self.model.ngeom, NOT_AN_OBJECT, dtype=np.int32)
        for index, name in enumerate(self.object_names):  # every geom of the body: visual too
            self.geom_to_object[self.model.geom_bodyid == self._body_ids[name]] = index
        self._welds = {(arm, n): self.model.equality(world.weld_name(robot.ARMS[arm].prefix, n)).id
                       for arm in robot.ARMS for n in self.object_names}
        self._kinematics = {arm: robot.ArmKinematics(self.model, a) for arm, a in robot.ARMS.items()}
        # The arm's own bodies (links, palm, fingers: every body named with its prefix), for
        # its contacts and the planner's clearance checks.
        body_names = [self.model.body(i).name for i in range(self.model.nbody)]
        self._arm_bodies = {
            arm: np.array([i for i, n in enumerate(body_names) if n.startswith(a.prefix + "_")])
            for arm, a in robot.ARMS.items()}
        self._arm_geoms = {arm: np.flatnonzero(np.isin(self.model.geom_bodyid, bodies))
                           for arm, bodies in self._arm_bodies.items()}
        self.collision_map: np.ndarray | None = None
        """The perceived obstacles a pick-place plans around, (N, 3) world points (None: none
        known, so planning checks nothing); see set_collision_map."""
        self.collision_map_voxel: float | None = None
        self.perceived: np.ndarray | None = None
        """Every voxel centre any collision map has held (None: no map): the map's publisher
        takes a pick's target out before it asks, so a grasp is planned from what was seen."""
        self._hand_outline = np.array(self.HAND_OUTLINE)
        self.camera = RGBDCamera(self.model, world.CAMERA_NAME, width, height, shadows=shadows)
        self._head_pan_joint = self.model.joint(robot.HEAD_PAN_JOINT)
        self._head_pan_actuator = self.model.actuator(robot.HEAD_PAN_ACTUATOR).id
        self._head_pan = self._checked_head_pan(head_pan)
        world_joint = self.model.joint(robot.WORLD_JOINT)
        self._world_qpos, self._world_dof = int(world_joint.qposadr[0]), int(world_joint.dofadr[0])
        self._world_joint_id = int(world_joint.id)
        self._world_range = tuple(float(v) for v in world_joint.range)
        self._world_actuator = self.model.actuator(robot.WORLD_JOINT_ACTUATOR).id
        self._world_target = 0.0
        self._world_velocity = 0.0
        robot_types = [int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)]
        self._robot_joints = np.flatnonzero(np.isin(self.model.jnt_type, robot_types))
        self._robot_joint_names = [self.model.joint(int(i)).name for i in self._robot_joints]
        self._drawing: Drawing | None = None
        """The last render (see ``draw``)."""
        self._views = threading.Lock()  # guards back-projection and the haze's random numbers
        self._truth: tuple[View | None, np.ndarray | None, list[GroundTruthObject]] = (None, None, [])
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> bool:
        """Back to the scene's initial state: every object at its scene pose, nothing held,
        the arms at home, the base facing +x, the noise drawn from its seed again; the head
        keeps its pan. True once done.

        Refused (False, nothing changed) while a pick-place runs: its arm would go on moving
        towards an object that is no longer there, and its outcome would be judged on the
        reset scene. The pick lock is held throughout, so no pick starts half-way either.
        What perception reported (the collision map) stays: it is perception's to renew
        (collision_map_node's ``~/reset``), and a pick must not lose its map meanwhile."""
        if not self.pick_lock.acquire(blocking=False):
            return False
        try:
            with self._physics:
                mujoco.mj_resetData(self.model, self.data)
                robot.apply_home(self.model, self.data)
                self._hold_head_pan()
                self._world_target, self._world_velocity = 0.0, 0.0  # facing +x, at rest
                self.data.eq_active[:] = self.model.eq_active0
                mujoco.mj_forward(self.model, self.data)
                self.rng = np.random.default_rng(self._seed)
        finally:
            self.pick_lock.release()
        return True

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

    # ------------------------------------------------------------------ world joint (base yaw)
    # The course turns its whole robot with a position-controlled world joint. Here the servo
    # is a rate limiter: ``advance_world_joint`` moves the base towards the commanded angle at
    # robot.WORLD_JOINT_SPEED (kinematically, as the head is panned, so a turn needs no physics
    # steps and disturbs nothing), and the joint's position servo holds it during pick-places.
    @property
    def world_joint(self) -> float:
        """The base's yaw in the world, rad (+ turns left)."""
        with self._physics:
            return float(self.data.qpos[self._world_qpos])

    @property
    def world_joint_target(self) -> float:
        return self._world_target

    def command_world_joint(self, angle: float) -> None:
        """Turn the base to ``angle`` (rad), as a command to the course's world_joint_controller;
        ``advance_world_joint`` gets it there. ValueError outside the joint's range."""
        angle = float(angle)
        low, high = self._world_range
        if not low <= angle <= high:
            raise ValueError(f"world joint command {angle} rad is outside the joint's range [{low}, {high}]")
        self._world_target = angle

    def advance_world_joint(self, seconds: float) -> bool:
        """Turn the base towards its commanded angle for ``seconds`` of time at most
        robot.WORLD_JOINT_SPEED; True once it is there."""
        with self._physics:
            current = float(self.data.qpos[self._world_qpos])
            reach = robot.WORLD_JOINT_SPEED * max(float(seconds), 0.0)
            turn = float(np.clip(self._world_target - current, -reach, reach))
            self._world_velocity = turn / seconds if seconds > 0 else 0.0
            if turn:
                self.data.qpos[self._world_qpos] = current + turn
                self.data.qvel[self._world_dof] = 0.0
                self.data.ctrl[self._world_actuator] = current + turn
                mujoco.mj_forward(self.model, self.data)
            return current + turn == self._world_target

    def turn_between_frames(self, seconds: float) -> bool:
        """The world joint's servo between two camera frames ``seconds`` apart (wall clock):
        advance_world_joint, unless a pick-place runs (False). A pick turns the robot itself,
        a chunk of physics at a time; a wall-clock turn on top of it would jump the base, and
        an object carried on its weld, ahead of the plan (a slow frame: tenths of a radian)."""
        if self.pick_lock.locked():
            return False
        return self.advance_world_joint(seconds)

    def joint_state(self) -> tuple[list[str], np.ndarray, np.ndarray]:
        """(names, positions, velocities) of every robot joint, as /joint_states carries them
        (the objects' free joints are no robot joints)."""
        with self._physics:
            positions = self.data.qpos[self.model.jnt_qposadr[self._robot_joints]].copy()
            velocities = self.data.qvel[self.model.jnt_dofadr[self._robot_joints]].copy()
        names = list(self._robot_joint_names)
        velocities[names.index(robot.WORLD_JOINT)] = self._world_velocity  # the servo's, not physics'
        return names, positions, velocities

    def step(self, seconds: float) -> None:
        """Advance physics by ``seconds`` of simulated time."""
        steps = max(1, int(round(seconds / self.model.opt.timestep)))
        with self._physics:
            mujoco.mj_step(self.model, self.data, nstep=steps)

    def settle(self, seconds: float = 1.0) -> None:
        """Let physics run for ``seconds`` with the robot holding still, so the objects come to
        rest before anyone looks: placed at a pose it cannot keep (the challenge's snacks box,
        tilted at the course's pose, rocks back onto its base), an object would otherwise move
        in the first pick-place's physics, after perception had seen it elsewhere."""
        self.step(seconds)

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Seconds of simulated time per physics step."""
        return float(self.model.opt.timestep)

    def object_position(self, name: str) -> np.ndarray:
        """World position of an object's origin (base centre)."""
        with self._physics:
            return self.data.xpos[self._body_ids[name]].copy()

    def object_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation matrix of an object's origin."""
        with self._physics:
            body = self._body_ids[name]
            return self.data.xpos[body].copy(), self.data.xmat[body].reshape(3, 3).copy()

    def move_object(self, name: str, position, quaternion) -> None:
        """Put an object at a world pose at once (kinematically, no physics step);
        ``quaternion`` is (w, x, y, z)."""
        with self._physics:
            address = self.model.jnt_qposadr[self.model.body(self._body_ids[name]).jntadr[0]]
            self.data.qpos[address:address + 3] = position
            self.data.qpos[address + 3:address + 7] = quaternion
            mujoco.mj_forward(self.model, self.data)

    def object_centre(self, name: str) -> np.ndarray:
        """World position of the centre of the object's bounding box."""
        position, rotation = self.object_pose(name)
        return position + rotation @ self.catalogue[name].box_centre

    def dropbox_containing(self, name: str) -> furniture.Bin | None:
        centre = self.object_centre(name)
        return next((box for box in self.layout.dropboxes if box.contains(centre)), None)

    def pile_top(self, box: furniture.Bin, xy, radius: float, *, leave_out: str | None = None) -> float:
        """Height of the highest corner of the objects lying in ``box`` (``leave_out``
        excepted) whose footprint (the horizontal bounds of their box) comes within
        ``radius`` of the point ``xy``, or the bin's floor when none does: what a hand
        letting go over ``xy`` must clear."""
        top = box.position[2]
        for name in self.object_names:
            if name != leave_out and self.dropbox_containing(name) is box:
                position, rotation = self.object_pose(name)
                corners = self.catalogue[name].box_corners() @ rotation.T + position
                low, high = corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)
                gap = np.maximum(np.maximum(low - np.asarray(xy)[:2], np.asarray(xy)[:2] - high), 0.0)
                if np.hypot(*gap) <= radius:
                    top = max(top, float(corners[:, 2].max()))
        return top

    def is_on_table(self, name: str) -> bool:
        """Standing or lying on a table top (not carried, not in a bin, not on the floor)."""
        if self.held_by(name) is not None or self.dropbox_containing(name) is not None:
            return False
        position = self.object_position(name)
        for table in self.layout.tables:
            # the surface under it (a lower step under an overhang); NaN off the table compares False
            surface = table.height_at(position[None, :2], below=position[2] + 0.03)[0]
            if surface - 0.03 <= position[2] <= surface + 0.15:
                return True
        return False

    def objects_on_table(self) -> list[str]:
        return [n for n in self.object_names if self.is_on_table(n)]

    def held_by(self, name: str) -> str | None:
        """The arm whose grasp weld holds ``name``, or None."""
        with self._physics:
            for arm in robot.ARMS:
                if self.data.eq_active[self._welds[(arm, name)]]:
                    return arm
        return None

    # ------------------------------------------------------------------ camera
    def capture(self, noise: bool | None = None) -> Frame:
        """One camera frame (cloud in the world frame, RGB image, per-point object ids):
        ``frame(*draw(), noise)``.

        ``noise`` overrides the simulator's default for this frame. The scene is rendered
        again only when it moved since the last render (see ``draw``); otherwise the last
        render's geometry and colours are reused, which are what a new render would give,
        and only the haze is drawn afresh.
        """
        drawing, time = self.draw()
        return self.frame(drawing, time, noise)

    def draw(self) -> tuple[Drawing, float]:
        """The camera's render of the scene as it is, and the simulation time: the last
        render again when nothing a render depends on moved (a body, the head, the base: see
        ``_scene_state``). The renderer's part of a frame; ``frame`` makes the rest, so one
        thread can draw the next frame while another builds this one's cloud."""
        with self._render:
            with self._physics:
                time = float(self.data.time)
                state = self._scene_state()
                last = self._drawing
                if last is not None and np.array_equal(state, last.state):
                    return last, time
                pose, _ = self.camera.update(self.data)
            rgb, depth, geoms = self.camera.draw()
            self._drawing = Drawing(pose, rgb, depth, geoms, state)
            return self._drawing, time

    def frame(self, drawing: Drawing, time: float, noise: bool | None = None) -> Frame:
        """The frame of a ``draw``: its render back-projected (once per render) and, with
        ``noise`` (default: the simulator's), a freshly displaced haze."""
        noise = self.noise if noise is None else noise
        with self._views:
            if drawing.view is None:
                drawing.view = self.camera.view(drawing.pose, drawing.rgb, drawing.depth,
                                                drawing.geoms, self.geom_to_object)
            return drawing.view.frame(time, self.object_names, self.rng if noise else None)

    def _scene_state(self) -> np.ndarray:
        """What a render depends on in MjData, flat: every body's pose (the robot's links,
        the head and so the camera, the objects, mocap bodies) and the joint positions.
        The model's appearance is fixed once built, so equal states render equal images."""
        return np.concatenate([self.data.xpos.reshape(-1), self.data.xquat.reshape(-1),
                               self.data.qpos])

    def ground_truth(self, frame: Frame | None = None) -> list[GroundTruthObject]:
        """Objects still on a table, with the centroid of their visible points in ``frame``
        (a fresh noise-free frame when not given). Computed once per render and grasp
        state: frames of a scene that did not move share it."""
        frame = self.capture(noise=False) if frame is None else frame
        with self._physics:
            # Valid while nothing moved since the frame's render and no grasp started or
            # ended (a grasp takes an object off the table before it moves).
            last = self._drawing
            still = last is not None and frame.view is last.view and np.array_equal(
                self._scene_state(), last.state)
            welds = self.data.eq_active.copy()
        cached_view, cached_welds, cached = self._truth
        if still and cached_view is frame.view and np.array_equal(cached_welds, welds):
            return list(cached)
        camera_ids, xyz = frame.view.object_ids, frame.view.cloud.xyz
        # The objects' points picked out once, then every object's count and coordinate sums
        # by bincount, instead of a mask of all the camera points per object: ~1.5 ms instead
        # of 13 for scene 3's 532k camera points (the objects' are a tenth of them).
        on_object = np.flatnonzero(camera_ids >= 0)
        ids = camera_ids[on_object].astype(np.intp)
        points = xyz[on_object].astype(np.float64)
        n = len(self.object_names)
        counts = np.bincount(ids, minlength=n)
        sums = np.stack([np.bincount(ids, weights=points[:, axis], minlength=n) for axis in range(3)],
                        axis=1)
        result = []
        for index, name in enumerate(self.object_names):
            if not self.is_on_table(name):
                continue
            centroid = sums[index] / counts[index] if counts[index] else None
            result.append(GroundTruthObject(name, centroid, int(counts[index]),
                                            self.object_position(name)))
        if still:
            self._truth = (frame.view, welds, result)
        return list(result)

    # ------------------------------------------------------------------ pick and place
    def pick_place(self, object_name: str, arm: str, pick_position, place_position,
                   real_time_factor: float | None = None) -> PickResult:
        """Pick ``object_name`` with ``arm`` and drop it over ``place_position``.

        Success only if the object ends inside the dropbox of the arm that was asked for;
        the result says why not, and what the arm touched. Never raises. ``real_time_factor`` paces the physics
        against the wall clock (1.0 = real time); None runs as fast as possible.
        """
        try:
            task = self.start_pick_place(object_name, arm, pick_position, place_position)
        except Exception as error:  # the API promise: a bad request is an answer, not a crash
            return PickResult(PickReason.INTERNAL_ERROR, f"pick-place failed: {error}")
        return task.run(real_time_factor)

    def start_pick_place(self, object_name: str, arm: str, pick_position,
                         place_position) -> PickPlaceTask:
        """A pick-place that advances when stepped (see PickPlaceTask)."""
        return PickPlaceTask(self, object_name, arm, pick_position, place_position)

    # ------------------------------------------------------------------ arms and grippers
    # What a pick-place drives the robot through. ``arm`` is "left" or "right" (robot.ARMS).
    def kinematics(self, arm: str) -> robot.ArmKinematics:
        """IK and forward kinematics of ``arm`` (on scratch data: never moves the robot)."""
        return self._kinematics[arm]

    def joint_positions(self, world_joint: float | None = None) -> np.ndarray:
        """The whole robot-and-world joint state (MjData.qpos), e.g. as IK's base posture;
        ``world_joint`` puts the base's yaw there instead (where a pick will turn it)."""
        with self._physics:
            qpos = self.data.qpos.copy()
        if world_joint is not None:
            qpos[self._world_qpos] = world_joint
        return qpos

    @property
    def base_centre(self) -> np.ndarray:
        """Where the world joint turns the robot about, (x, y) in the world."""
        with self._physics:
            return self.data.xanchor[self._world_joint_id, :2].copy()

    def arm_joints(self, arm: str) -> np.ndarray:
        """The arm's 7 joint angles (robot.ARM_JOINTS order)."""
        with self._physics:
            return self.data.qpos[self._kinematics[arm].qpos_index].copy()

    def set_arm_target(self, arm: str, q: np.ndarray) -> None:
        """Point the arm's 7 position servos at joint angles ``q``; physics steps get it there."""
        with self._physics:
            for name, value in zip(robot.ARMS[arm].actuators, q):
                self.data.ctrl[self.model.actuator(name).id] = value

    def set_gripper(self, arm: str, opening: float) -> None:
        """Servo the fingers to ``opening`` (robot.GRIPPER_OPEN .. GRIPPER_CLOSED)."""
        with self._physics:
            self.data.ctrl[self.model.actuator(robot.ARMS[arm].gripper_actuator).id] = opening

    def finger_opening(self, arm: str) -> float:
        """Where the fingers are now (travel from the centre line, m)."""
        with self._physics:
            return float(self.data.qpos[self.model.joint(robot.ARMS[arm].finger_joint).qposadr[0]])

    def fingers_touch(self, arm: str, name: str) -> bool:
        """Whether both finger pads of ``arm`` are in contact with object ``name``."""
        pads = {self.model.geom(g).id for g in robot.ARMS[arm].finger_geoms}
        target = self._geom_ids[name]
        touched = set()
        with self._physics:
            for contact in self.data.contact[:self.data.ncon]:
                pair = {int(contact.geom1), int(contact.geom2)}
                if target in pair:
                    touched |= pair & pads
        return touched == pads

    def attach(self, arm: str, name: str) -> None:
        """Activate the palm-object weld at the current relative pose: ``arm`` holds ``name``."""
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

    def arm_contacts(self, arm: str, name: str) -> set[tuple[str, str]]:
        """(arm body, other body) pairs now in contact: ``arm``'s links, palm and fingers
        touching anything but object ``name`` (the target) and the arm itself."""
        with self._physics:
            n = self.data.ncon
            if not n:
                return set()
            geoms = self.data.contact.geom[:n].copy()
        target = self.geom_to_object == self.object_names.index(name)
        on_arm = np.isin(geoms, self._arm_geoms[arm])
        others = ~on_arm & ~target[geoms]
        touching = (on_arm[:, 0] & others[:, 1]) | (on_arm[:, 1] & others[:, 0])
        pairs = geoms[touching]
        arm_side = np.where(on_arm[touching, 0], pairs[:, 0], pairs[:, 1])
        other_side = np.where(on_arm[touching, 0], pairs[:, 1], pairs[:, 0])
        body = self.model.geom_bodyid
        return {(self.model.body(int(a)).name, self.model.body(int(b)).name)
                for a, b in zip(body[arm_side], body[other_side])}

    # The open hand's outline in the tool frame (along the approach axis x, along the closing
    # axis y), from the model's geoms: the finger pads reach 2 cm past the tool frame and
    # 5.5 cm to each side when open, the palm 4.5 cm to each side 4.5-12.5 cm behind it.
    HAND_OUTLINE = ((0.02, 0.055), (0.02, -0.055), (-0.045, 0.055), (-0.045, -0.055),
                    (-0.045, 0.045), (-0.045, -0.045), (-0.125, 0.045), (-0.125, -0.045))

    def arm_link_points(self, arm: str, joints: np.ndarray, per_link: int = 5,
                        base: np.ndarray | None = None) -> np.ndarray:
        """Points along ``arm``'s chain, shoulder to tool frame, then the open hand's outline
        (HAND_OUTLINE), for each of the (W, 7) joint vectors ``joints`` (W, P, 3): what a
        planner keeps clear of obstacles (the last 1 + len(HAND_OUTLINE) are the tool frame
        and the hand). Forward kinematics on the arm's scratch data, the rest of the robot as
        it stands now, or as ``base`` (a qpos) has it."""
        kin = self._kinematics[arm]
        base = self.joint_positions() if base is None else base
        chain = self._arm_bodies[arm][:-2]  # the finger links' origins are at the palm
        frames, hands = [], []
        for q in np.asarray(joints, float).reshape(-1, 7):
            tool, rotation = kin.forward(q, base)
            frames.append(np.vstack([kin.scratch.xpos[chain], tool]))
            hands.append(tool + self._hand_outline @ rotation[:, :2].T)
        frames = np.stack(frames)  # (W, links + 1, 3)
        s = np.linspace(0.0, 1.0, per_link, endpoint=False)[None, None, :, None]
        along = frames[:, :-1, None] + s * (frames[:, 1:, None] - frames[:, :-1, None])
        return np.concatenate([along.reshape(len(frames), -1, 3), frames[:, -1:], np.stack(hands)],
                              axis=1)

    def set_collision_map(self, points) -> None:
        """The perceived obstacles, voxel centres (N, 3) in the world (e.g. /pr2/collision_map/points),
        a pick-place plans around from then on; None forgets them."""
        if points is None:
            self.collision_map = self.collision_map_voxel = self.perceived = None
            return
        points = np.asarray(points, float).reshape(-1, 3)
        # The publisher's voxel size, read off the cloud: the spacing of its centres' z layers.
        layers = np.diff(np.unique(np.round(points[:, 2], 5)))
        self.collision_map_voxel = float(layers.min()) if len(layers) else 0.01
        self.collision_map = points
        # Voxel centres repeat exactly between maps, so rounding makes the union a set.
        seen = points if self.perceived is None else np.concatenate([self.perceived, points])
        self.perceived = np.unique(np.round(seen, 5), axis=0)

    def detach(self, arm: str, name: str) -> None:
        """Release the weld: the object is free to fall."""
        with self._physics:
            self.data.eq_active[self._welds[(arm, name)]] = 0

    def close(self) -> None:
        self.camera.close()
