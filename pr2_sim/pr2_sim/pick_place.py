"""One pick-place: grasp choice, Cartesian IK planning and execution, in chunks of physics.

The task drives a :class:`~pr2_sim.simulator.Simulator` through its public arm and gripper
API only (joint state, arm targets, gripper, contacts, the grasp weld, object poses,
stepping), so planning and execution live here and the simulator stays the world.

A pick-place ends in a :class:`~pr2_pick_place.results.PickResult`; a request refused before
the arm moves is a :class:`~pr2_pick_place.results.PlanningFailure` on the way there.

A pick-place advances in chunks of physics steps (``PickPlaceTask.step``); the simulator
takes its physics lock per call, so a pick can be interleaved with rendering in a single
thread or run in a thread of its own while another renders. One pick runs at a time per
simulator (``Simulator.pick_lock``).

Grasping: the gripper closes on the object with position-controlled fingers; once both
pads touch it, the palm-object weld is activated at the current relative pose and holds
the object while it is carried. Releasing deactivates the weld and opens the fingers, and
the object falls into the bin.
"""
from __future__ import annotations

import enum
import math
import time as wallclock
from dataclasses import dataclass, replace
from typing import Iterator

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation, Slerp

from pr2_pick_place.collision_map import clear_grasp, connected_object
from pr2_pick_place.results import Grasp, PickReason, PickResult, PlanningFailure, Segment

from . import furniture, robot

CHUNK_STEPS = 10                 # physics steps per PickPlaceTask.step (20 ms of sim time)
PICK_TOLERANCE = 0.10            # without a map, pick_position must be this close to the object (m)
PERCEIVED_RADIUS = 0.08          # the perceived object: map voxels this close to the pick pose
TOP_LAYER = 0.02                 # its top face: its voxels this far below its highest
MAX_GRASP_WIDTH = 2 * robot.GRIPPER_OPEN - 0.01
HAND_SPEED = 0.3                 # m/s along Cartesian segments
IK_POSITION_TOLERANCE = 0.01
IK_ROTATION_TOLERANCE = 0.08
READY_POSITION = (0.3, 0.3, 1.05)  # tool frame, y mirrored for the right arm
# The collision map (Simulator.collision_map, what perception saw; its publisher has taken
# the target out), less what the grasp must come close to (pr2_pick_place.collision_map.
# clear_grasp: the table under the hand, the target between the open fingers): the arm's
# centre line keeps ARM_CLEARANCE from every voxel (the model's forearm and wrist are under 8 cm across), the
# open hand's outline (Simulator.HAND_OUTLINE) HAND_CLEARANCE, the carried object's centre line
# CARRIED_CLEARANCE. A transfer that would pass closer is raised by these steps over its
# planned height; a descent or lift that would is refused.
ARM_CLEARANCE = 0.04
HAND_CLEARANCE = 0.015
CARRIED_CLEARANCE = 0.03
GRASP_SPAN = robot.GRIPPER_OPEN   # the target's voxels between the open fingers are cut
SUPPORT_RADIUS = 0.09            # and the table under the open hand (5.5 cm to each side)
RAISE_STEPS = (0.0, 0.05, 0.10, 0.15, 0.20, 0.30)
RELEASE_CLEARANCE = 0.12         # an object in the bin this close to the release point counts
RELEASE_WALL_MARGIN = 0.12       # a release at the end of a bin stays this far from its wall


class PickPhase(enum.Enum):
    """Where a pick-place is; the arm moves from APPROACH on."""

    WAITING = "waiting"
    PLANNING = "planning"
    APPROACH = "approach"
    GRASP = "grasp"
    CARRY = "carry"
    RELEASE = "release"
    RETREAT = "retreat"
    DONE = "done"


@dataclass(frozen=True)
class _Waypoints:
    joints: list[np.ndarray]
    durations: list[float]


class _IKMiss(Exception):
    """No IK solution close enough to a waypoint of a straight line."""


class PickPlaceTask:
    """One pick-place, executed in chunks of physics steps.

    ``step()`` advances one chunk and returns False when finished; ``result`` then holds
    its PickResult. ``run()`` steps to the end. Validation and planning (IK for every
    waypoint) happen up front, so a bad request finishes at the first step.
    """

    # ``sim`` is a pr2_sim.simulator.Simulator. It is not imported: the simulator builds
    # its tasks from this module, and the layering keeps imports one way.
    def __init__(self, sim, object_name: str, arm: str, pick_position, place_position):
        self.sim = sim
        self.object_name = object_name
        self.arm = arm
        self.pick_position = pick_position
        self.place_position = place_position
        self.result: PickResult | None = None
        self.phase = PickPhase.WAITING
        self.contacts: set[tuple[str, str]] = set()
        """(arm body, other body) pairs that touched during the pick: the arm and anything but
        the target (see Simulator.arm_contacts)."""
        self._holds_lock = False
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
            self.result = replace(stop.value, touched=tuple(sorted(self.contacts)))
        except Exception as error:  # never raise out of a pick-place
            self.result = PickResult(PickReason.INTERNAL_ERROR, f"pick-place failed: {error!r}")
        finally:
            if self.result is not None and self._holds_lock:
                self._holds_lock = False
                self.sim.pick_lock.release()
        return False

    def run(self, real_time_factor: float | None = None) -> PickResult:
        chunk = CHUNK_STEPS * self.sim.timestep
        start_wall, start_sim = wallclock.monotonic(), self.sim.time
        while self.step():
            if real_time_factor:
                ahead = (self.sim.time - start_sim) / real_time_factor - (wallclock.monotonic() - start_wall)
                if ahead > 0:
                    wallclock.sleep(min(ahead, chunk))
        return self.result

    # ------------------------------------------------------------------ the sequence
    def _execute(self) -> Iterator[None]:
        """The pick-place, a chunk per step; its value is the PickResult, less the contacts."""
        sim, name, arm_name = self.sim, self.object_name, self.arm
        try:
            self._validate()
            if not sim.pick_lock.acquire(blocking=False):
                raise PlanningFailure(PickReason.BUSY, "another pick-place is running")
            self._holds_lock = True
            arm = robot.ARMS[arm_name]
            box = sim.layout.dropbox_for_arm(arm_name)
            self.phase = PickPhase.PLANNING
            plan = self._plan(arm, box)
        except PlanningFailure as refusal:
            return refusal.result()
        q_home = sim.arm_joints(arm_name)

        self.phase = PickPhase.APPROACH
        sim.set_gripper(arm_name, robot.GRIPPER_OPEN)
        yield from self._follow(plan[Segment.SWING_TO_READY])
        yield from self._follow(plan[Segment.APPROACH])
        yield from self._follow(plan[Segment.DESCENT])
        self.phase = PickPhase.GRASP
        sim.set_gripper(arm_name, robot.GRIPPER_CLOSED)
        yield from self._wait(0.25)
        for _ in range(40):
            if sim.fingers_touch(arm_name, name):
                break
            yield from self._wait(0.02)
        if not sim.fingers_touch(arm_name, name) or sim.finger_opening(arm_name) < 0.003:
            sim.set_gripper(arm_name, robot.GRIPPER_OPEN)
            yield from self._follow(self._reverse(plan[Segment.DESCENT]))
            yield from self._follow(self._reverse(plan[Segment.APPROACH]))
            yield from self._follow(_Waypoints([q_home], [2.0]))
            return PickResult(PickReason.GRASP_FAILED,
                              f"grasp failed: the {arm_name} gripper closed without holding {name}")
        sim.attach(arm_name, name)
        yield from self._wait(0.1)

        self.phase = PickPhase.CARRY
        yield from self._follow(plan[Segment.LIFT])
        yield from self._follow(plan[Segment.TRANSFER])
        self.phase = PickPhase.RELEASE
        sim.detach(arm_name, name)
        sim.set_gripper(arm_name, robot.GRIPPER_OPEN)
        yield from self._wait(1.2)

        self.phase = PickPhase.RETREAT
        # Both ends are high above the tables, so a joint-space move home is safe.
        yield from self._follow(_Waypoints([q_home], [2.0]))
        yield from self._wait(0.3)
        self.phase = PickPhase.DONE
        landed = sim.dropbox_containing(name)
        where = np.round(sim.object_centre(name), 3).tolist()
        if landed is None:
            return PickResult(PickReason.MISSED_BIN, f"{name} ended at {where}, not in a dropbox")
        if box is None or landed.name != box.name:
            return PickResult(PickReason.WRONG_BIN,
                              f"{name} landed in the {landed.name} dropbox, not the {arm_name} arm's")
        return PickResult(PickReason.PLACED,
                          f"{name} placed in the {landed.name} ({landed.group}) dropbox by the {arm_name} arm")

    def _validate(self) -> None:
        """Refuse (PlanningFailure) a request that cannot be run; keep its place position."""
        sim, name, arm = self.sim, self.object_name, self.arm
        if arm not in robot.ARMS:
            raise PlanningFailure(PickReason.UNKNOWN_ARM, f"unknown arm {arm!r}; use 'left' or 'right'")
        if name not in sim.object_names:
            raise PlanningFailure(PickReason.UNKNOWN_OBJECT,
                                  f"unknown object {name!r}; objects in scene {sim.scene.name}: "
                                  f"{', '.join(sim.object_names)}")
        try:
            pick = None if self.pick_position is None else np.asarray(self.pick_position, float).reshape(3)
            place = np.asarray(self.place_position, float).reshape(3)
        except (TypeError, ValueError):
            raise PlanningFailure(PickReason.BAD_REQUEST,
                                  "pick_position and place_position must be (x, y, z)") from None
        if (pick is not None and not np.isfinite(pick).all()) or not np.isfinite(place).all():
            raise PlanningFailure(PickReason.BAD_REQUEST, "pick_position and place_position must be finite")
        if sim.layout.dropbox_for_arm(arm) is None:
            raise PlanningFailure(PickReason.NO_DROPBOX, f"this scene has no dropbox for the {arm} arm")
        if not sim.is_on_table(name):
            raise PlanningFailure(PickReason.NOT_ON_TABLE, f"{name} is not on a table (already picked?)")
        if pick is not None and sim.perceived is None:  # a map: the outcome judges the pose
            distance = float(np.linalg.norm(pick - sim.object_centre(name)))
            if distance > PICK_TOLERANCE:
                raise PlanningFailure(PickReason.POSE_TOO_FAR,
                                      f"pick position {np.round(pick, 3).tolist()} is {distance:.3f} m "
                                      f"from {name} (tolerance {PICK_TOLERANCE} m)")
        self.place_position = place

    # ------------------------------------------------------------------ planning
    def _grasps(self) -> list[Grasp]:
        """Grasps to try, best first (PlanningFailure when there is none): across the narrow
        side first, then across the other horizontal side if the gripper spans it (a
        neighbour may block the first).

        From perception when the simulator has a collision map and the request a pick pose;
        otherwise (no map) from the object's true pose."""
        if self.sim.perceived is not None and self.pick_position is not None:
            return self._perceived_grasps()
        sim, name = self.sim, self.object_name
        model = sim.catalogue[name]
        position, rotation = sim.object_pose(name)
        corners = model.box_corners() @ rotation.T + position
        centre = position + rotation @ model.box_centre
        box_axes = rotation @ np.array([[math.cos(model.yaw), -math.sin(model.yaw), 0],
                                        [math.sin(model.yaw), math.cos(model.yaw), 0],
                                        [0, 0, 1.0]])
        up = int(np.argmax(np.abs(box_axes[2])))
        horizontal = sorted((i for i in range(3) if i != up), key=lambda i: model.size[i])
        width = model.size[horizontal[0]]
        if width > MAX_GRASP_WIDTH:
            raise PlanningFailure(PickReason.TOO_WIDE, f"{name} is {width:.3f} m wide, wider than the "
                                                       f"gripper opens ({MAX_GRASP_WIDTH:.3f} m)")
        top, bottom = corners[:, 2].max(), corners[:, 2].min()
        # The object stands on the table: the grip keeps the fingers 3.5 cm above it.
        grip_z = max(top - 0.03, bottom + 0.035)
        grip = (float(centre[0]), float(centre[1]), float(grip_z))
        return [Grasp(grip, math.atan2(box_axes[1, i], box_axes[0, i]), float(grip_z - bottom))
                for i in horizontal if model.size[i] <= MAX_GRASP_WIDTH]

    def _perceived_grasps(self) -> list[Grasp]:
        """Grasps at the request's pick pose for what the maps showed there: the voxels
        connected to it within PERCEIVED_RADIUS above its support give the object's top, and
        the principal axes of their footprint its orientation and widths."""
        points, voxel = self.sim.perceived, self.sim.collision_map_voxel
        pick = np.asarray(self.pick_position, float)
        keys = np.floor(points / voxel).astype(np.int64)
        horizontal = np.hypot(points[:, 0] - pick[0], points[:, 1] - pick[1])
        below = (horizontal <= SUPPORT_RADIUS) & (points[:, 2] < pick[2])
        if not below.any():
            raise PlanningFailure(PickReason.NO_SUPPORT_IN_MAP,
                                  f"refused: the collision map has no support under the pick position "
                                  f"{np.round(pick, 3).tolist()}")
        # The support is the most populated layer under the pick pose, as in clear_grasp;
        # the layer above it holds the support's noise, not the object.
        layers, counts = np.unique(keys[below, 2], return_counts=True)
        support = layers[np.argmax(counts)]
        above = np.flatnonzero(keys[:, 2] > support + 1)
        found = connected_object(points[above], keys[above], pick, PERCEIVED_RADIUS, seed_distance=0.03)
        if len(found) < 3:
            raise PlanningFailure(PickReason.NO_OBJECT_IN_MAP,
                                  f"refused: the collision map has no object at the pick position "
                                  f"{np.round(pick, 3).tolist()}")
        target = points[above[found]]
        table_height = (support + 0.5) * voxel
        top = target[:, 2].max() + voxel / 2
        # The footprint from the top face: the camera looks down on it whole, while the faces
        # it sees from the side pile up along their edge and pull the axes and centre its way.
        lid = target[target[:, 2] > top - TOP_LAYER, :2]
        lid = lid if len(lid) >= 5 else target[:, :2]
        mean = lid.mean(axis=0)
        footprint = lid - mean
        _, axes = np.linalg.eigh(footprint.T @ footprint)  # columns: minor, major axis
        # The span of the middle 90 % of the voxels (a voxel wide at each end): the edges'
        # smear and stray noise voxels would widen the full span by a centimetre or two.
        low, high = np.percentile(footprint @ axes, (5, 95), axis=0)
        widths = high - low + voxel
        # The grip is the footprint's centre: a cluster's centroid (the usual pick pose) lies
        # towards the camera, on the faces it saw. The pick pose must lie on what was seen of
        # the object (all its voxels, along those axes).
        seen = (target[:, :2] - mean) @ axes
        offset = (pick[:2] - mean) @ axes
        outside = np.maximum(np.maximum(seen.min(axis=0) - voxel / 2 - offset,
                                        offset - seen.max(axis=0) - voxel / 2), 0.0)
        if outside.max() > 0:
            raise PlanningFailure(PickReason.POSE_OFF_OBJECT,
                                  f"grasp failed: the pick position {np.round(pick, 3).tolist()} is "
                                  f"{np.hypot(*outside):.3f} m outside the object the collision map shows there")
        # A width read off voxels is up to one voxel more than the object's (each end's voxel
        # may be barely touched): refused only when even the narrowest object those voxels
        # allow is too wide. Soap (6.5 cm) looks 7.5-8.1 cm wide through 1 cm voxels.
        graspable = widths - voxel <= MAX_GRASP_WIDTH
        if not graspable[0]:
            raise PlanningFailure(PickReason.TOO_WIDE,
                                  f"{self.object_name} looks {widths[0]:.3f} m wide, wider than the gripper "
                                  f"opens ({MAX_GRASP_WIDTH:.3f} m, with a voxel's {voxel:.3f} m of doubt)")
        grip_z = max(top - 0.03, table_height + 0.035)
        centre = mean + axes @ ((low + high) / 2)
        grip = (float(centre[0]), float(centre[1]), float(grip_z))
        return [Grasp(grip, math.atan2(axes[1, i], axes[0, i]), float(grip_z - table_height))
                for i in (0, 1) if graspable[i]]

    def _plan(self, arm: robot.Arm, box: furniture.Bin) -> dict[Segment, _Waypoints]:
        """Every segment's waypoints, clear of the collision map (PlanningFailure: why not)."""
        grasps = self._grasps()
        obstacles = self._obstacles()
        if obstacles is None:
            return self._plan_at(arm, box, grasps[0], raise_by=0.0)
        blocked = None
        for number, grasp in enumerate(grasps):
            for raise_by in RAISE_STEPS:
                try:
                    plan = self._plan_at(arm, box, grasp, raise_by)
                except PlanningFailure:
                    if number == 0:
                        raise
                    break  # the first grasp's blocking stands
                blocked = self._blocked(arm, plan, obstacles, hang=grasp.hang)
                if blocked is None:
                    return plan
                if blocked.segment.vertical:  # raising the transfer cannot help
                    break
        raise blocked

    def _obstacles(self):
        """A KD-tree of the collision map without the target (None without a map): the map
        has no labels, and the pick pose is where the caller saw the target."""
        points = self.sim.collision_map
        if points is None:
            return None
        if self.pick_position is not None:
            points = clear_grasp(points, self.pick_position, self.sim.collision_map_voxel,
                                 object_radius=GRASP_SPAN, support_radius=SUPPORT_RADIUS)
        return cKDTree(points) if len(points) else None

    def _blocked(self, arm: robot.Arm, plan: dict[Segment, _Waypoints], obstacles,
                 hang: float) -> PlanningFailure | None:
        """The refusal for the first segment that passes closer to the map than its
        clearances; None when all are clear. The carried object (hanging ``hang`` below the
        grip) counts on the segments that carry it."""
        for segment, path in plan.items():
            points = self.sim.arm_link_points(arm.name, np.stack(path.joints))
            clearance = np.full(points.shape[1], ARM_CLEARANCE)
            hand = 1 + len(self.sim.HAND_OUTLINE)  # the tool frame and the hand's outline
            clearance[-hand:] = HAND_CLEARANCE
            if segment.carries:
                tool = points[:, -hand:1 - hand]
                drop = np.linspace(0.0, hang, 4)[None, :, None] * np.array([0.0, 0.0, 1.0])
                points = np.concatenate([points, tool - drop], axis=1)
                clearance = np.concatenate([clearance, np.full(4, CARRIED_CLEARANCE)])
            distance, _ = obstacles.query(points.reshape(-1, 3), distance_upper_bound=ARM_CLEARANCE)
            close = np.flatnonzero(distance < np.tile(clearance, len(points)))
            if len(close):
                where = np.round(points.reshape(-1, 3)[close[0]], 3).tolist()
                return PlanningFailure(PickReason.BLOCKED_BY_MAP,
                                       f"refused: {segment.description} would pass {distance[close[0]]:.3f} m "
                                       f"from the collision map at {where}", segment)
        return None

    def _release_spot(self, box: furniture.Bin, place: np.ndarray, reachable) -> np.ndarray:
        """Where over the bin to let go: the requested point, unless an object already in the
        bin sticks out over the rim near it (a book standing on end with soap on top: the
        fingers touched the soap when glue was let go over it); then the nearer end of the
        bin's long side that is clear and ``reachable`` (a predicate of a point's x, y). The
        simulator reads its own object poses for that, as the course's pick-place server
        knew its scene."""
        sim = self.sim
        clear = box.rim_height
        if sim.pile_top(box, place, RELEASE_CLEARANCE, leave_out=self.object_name) <= clear:
            return place
        along = 0 if box.size[0] >= box.size[1] else 1
        offset = box.size[along] / 2 - RELEASE_WALL_MARGIN
        axis = np.array([math.cos(box.yaw), math.sin(box.yaw)]) if along == 0 else \
            np.array([-math.sin(box.yaw), math.cos(box.yaw)])
        ends = [np.asarray(box.position[:2]) + sign * offset * axis for sign in (1.0, -1.0)]
        ends.sort(key=lambda end: np.hypot(*(end - place[:2])))
        for end in ends:
            if (sim.pile_top(box, end, RELEASE_CLEARANCE, leave_out=self.object_name) <= clear
                    and reachable(end)):
                return np.array([end[0], end[1], place[2]])
        return place

    def _plan_at(self, arm: robot.Arm, box: furniture.Bin, grasp: Grasp,
                 raise_by: float) -> dict[Segment, _Waypoints]:
        """The segments for ``grasp`` with the transfer ``raise_by`` higher (PlanningFailure:
        a segment is unreachable)."""
        sim = self.sim
        grip, yaw, hang = np.asarray(grasp.grip), grasp.yaw, grasp.hang
        place = np.asarray(self.place_position, float)
        # The request's z is the bin's floor in the task; a higher one raises the release
        # point (up to 0.25 m over the rim).
        release_z = min(max(box.rim_height, place[2]), box.rim_height + 0.25) + hang + 0.05
        carry_z = max(release_z, grip[2] + 0.15) + raise_by
        kin = sim.kinematics(arm.name)
        base = sim.joint_positions()
        q_home = sim.arm_joints(arm.name)

        best = None
        for finger_yaw in (yaw, yaw + math.pi):
            down = robot.gripper_rotation(finger_yaw)
            above = np.array([grip[0], grip[1], carry_z])
            solution = kin.solve(above, down, base)
            if best is None or solution.position_error < best[1].position_error:
                best = (down, solution)
        down, _ = best
        above_object = np.array([grip[0], grip[1], carry_z])
        place = self._release_spot(box, place, lambda xy: kin.solve(
            np.array([xy[0], xy[1], carry_z]), down, base).position_error <= IK_POSITION_TOLERANCE)
        over_bin = np.array([place[0], place[1], carry_z])

        # From home the hand first swings (joint space, high above everything) to a ready
        # pose in front of its shoulder, pointing down; straight lines start from there.
        ready_pos = np.array([READY_POSITION[0], arm.side * READY_POSITION[1], READY_POSITION[2]])
        ready_rot = robot.gripper_rotation(math.pi / 2)
        ready = self._joint_move(kin, base, q_home, ready_pos, ready_rot, False,
                                 min_height=READY_POSITION[2] - 0.05)
        if ready is None:
            raise PlanningFailure(PickReason.UNREACHABLE,
                                  f"{Segment.SWING_TO_READY.goal} is unreachable for the {arm.name} arm",
                                  Segment.SWING_TO_READY)
        segments = {Segment.SWING_TO_READY: ready}
        q = ready.joints[-1]
        for segment, start, end, rot0, rot1, axis_only in (
                (Segment.APPROACH, ready_pos, above_object, ready_rot, down, False),
                (Segment.DESCENT, above_object, grip, down, down, False),
                (Segment.LIFT, grip, above_object, down, down, False),
                (Segment.TRANSFER, above_object, over_bin, down, down, True)):
            try:
                path = self._line(kin, base, q, start, end, rot0, rot1, axis_only)
            except _IKMiss as miss:
                path = None
                if segment.runs_high:  # above everything: a joint-space move is fine if the hand stays high
                    path = self._joint_move(kin, base, q, end, rot1, axis_only,
                                            min_height=min(start[2], end[2]) - 0.05)
                if path is None:
                    raise PlanningFailure(PickReason.UNREACHABLE,
                                          f"{segment.goal} is unreachable for the {arm.name} arm ({miss})",
                                          segment) from None
            segments[segment] = path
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
              axis_only: bool) -> _Waypoints:
        """IK along a straight line (and a slerp between the orientations); _IKMiss names
        the first waypoint it cannot reach."""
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
                raise _IKMiss(f"best IK misses {np.round(target, 3).tolist()} by "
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
        self.sim.step(CHUNK_STEPS * self.sim.timestep)
        self.contacts |= self.sim.arm_contacts(self.arm, self.object_name)
        yield

    def _wait(self, seconds: float) -> Iterator[None]:
        for _ in range(max(1, int(round(seconds / (CHUNK_STEPS * self.sim.timestep))))):
            yield from self._chunk()

    def _follow(self, path: _Waypoints) -> Iterator[None]:
        """Track the waypoints with the arm's position actuators (linear in joint space)."""
        sim, arm = self.sim, self.arm
        chunk = CHUNK_STEPS * sim.timestep
        q_from = sim.arm_joints(arm)
        for q_to, duration in zip(path.joints, path.durations):
            n = max(1, int(math.ceil(duration / chunk)))
            for i in range(1, n + 1):
                sim.set_arm_target(arm, q_from + (q_to - q_from) * (i / n))
                yield from self._chunk()
            q_from = q_to
        for _ in range(50):  # let the servos catch up with the last waypoint (<= 1 s)
            if np.abs(sim.arm_joints(arm) - path.joints[-1]).max() < 0.01:
                break
            yield from self._chunk()


class RequestQueue:
    """Pick-place requests answered one at a time, in arrival order, by a worker thread.

    Whoever feeds it (the simulator node's service) only queues each request, so a request's
    wait is measured from its arrival. PickPlace (fixed by the course) cannot be cancelled, and
    a client that gave up on an answer (the mover after its ``pick_timeout``) has moved on: a
    request that waited longer than ``max_wait`` is refused as stale instead of moving an
    object nobody is waiting for.
    """

    def __init__(self, sim):
        import queue
        import threading

        self.sim = sim
        self._queue = queue.Queue()
        self._pending = 0
        self._pending_lock = threading.Lock()
        self._worker = threading.Thread(target=self._work, name="pick_place", daemon=True)
        self._worker.start()

    def submit(self, done, object_name: str, arm: str, pick_position, place_position, *,
               max_wait: float, real_time_factor: float | None = None) -> None:
        """Queue a request; ``done(PickResult)`` is called from the worker thread."""
        with self._pending_lock:
            self._pending += 1
        self._queue.put((wallclock.monotonic(), done, (object_name, arm, pick_position, place_position),
                         max_wait, real_time_factor))

    def _work(self) -> None:
        while (item := self._queue.get()) is not None:
            arrived, done, request, max_wait, real_time_factor = item
            waited = wallclock.monotonic() - arrived
            if waited > max_wait:
                result = PickResult(PickReason.STALE,
                                    f"refused as stale: it waited {waited:.1f} s for earlier pick-places, "
                                    f"longer than max_request_age {max_wait:g} s (its caller has given up)")
            else:
                result = self.sim.pick_place(*request, real_time_factor=real_time_factor)
            # Counted out before the answer goes: a caller acting on it finds the queue free.
            with self._pending_lock:
                self._pending -= 1
            done(result)

    @property
    def pending(self) -> int:
        """Requests queued or running: a queued one has not taken the pick lock yet, but its
        caller waits for it as for a running one."""
        with self._pending_lock:
            return self._pending

    def close(self, timeout: float = 5.0) -> None:
        """Stop after the request being run (queued ones are dropped with the process)."""
        self._queue.put(None)
        self._worker.join(timeout)
