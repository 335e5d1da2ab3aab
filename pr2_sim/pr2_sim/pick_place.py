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
from dataclasses import dataclass, field, replace
from typing import Iterator

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation, Slerp

from pr2_pick_place.grasp_space import clear_grasp, connected_object, over_footprint, without_voxels
from pr2_pick_place.results import Grasp, GraspKind, PickReason, PickResult, PlanningFailure, Segment

from . import furniture, robot

CHUNK_STEPS = 10                 # physics steps per PickPlaceTask.step (20 ms of sim time)
PICK_TOLERANCE = 0.10            # without a map, pick_position must be this close to the object (m)
PERCEIVED_RADIUS = 0.08          # the perceived object: map voxels this close to the pick pose
TOP_LAYER = 0.02                 # its top face: its voxels this far below its highest
SEED_HEIGHT = 0.10               # it grows from voxels this close to the pick pose's height (not an overhang's)
MAX_GRASP_WIDTH = 2 * robot.GRIPPER_OPEN - 0.01
HAND_SPEED = 0.3                 # m/s along Cartesian segments
IK_POSITION_TOLERANCE = 0.01
IK_ROTATION_TOLERANCE = 0.08
MAX_JOINT_STEP = 0.8             # rad between waypoints of a straight line (more: another IK branch)
READY_POSITION = (0.3, 0.3, 1.05)  # tool frame, y mirrored for the right arm
# Turned to pick, the hand carries the object here (the robot's frame) while the robot turns
# back: a side grasp's level hand reaches no closer in.
SIDE_CARRY_POSITION = (0.5, 0.3, 1.05)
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
# Grasp choice: from above when the map has nothing over the object's footprint up to
# ABOVE_HEIGHT over its top (the hand and forearm come down through there), else from the
# side. A side grasp comes in level from PRE_GRASP back, its tool frame SIDE_DEPTH past the
# near face and at least SIDE_LOW over the support (the wrist's 3.5 cm cylinder clears it),
# along a footprint axis within MAX_APPROACH_ANGLE of the robot's line to the object; it
# lifts SIDE_LIFT before pulling out (an object under an overhang has 7 cm or less over it).
ABOVE_HEIGHT = 0.30
# A haze voxel that lasted min_hits frames over an object is no overhang: it takes two (the
# slab's edge over the book, 1 cm of it, is two to three) to put the side grasp first.
MIN_OVERHANG_VOXELS = 2
PRE_GRASP = 0.12
SIDE_DEPTH = 0.03
SIDE_LOW = 0.05
MAX_APPROACH_ANGLE = 1.0
SIDE_LIFT = 0.02
OUT_MARGIN = 0.03                # and pulls its object out this far past an overhang's edge
# Turning for a pick: an object within FRONT_ANGLE (rad) of the robot's heading is picked
# without turning; otherwise the robot turns (the course's world joint: about +-1.57 rad)
# to put its bearing these far off its heading, towards the picking arm's side.
TURN_LIMIT = 1.57
FRONT_ANGLE = 0.8
TURN_OFFSETS = (0.0, 0.3, 0.5, 0.7, 0.9)


MAX_GRASP_TILT = 0.35            # rad an object may tip while the fingers close on it
CARRIED_REACH = 0.12             # an object this close to the tool frame is in the hand


def _tilt(rotation: np.ndarray, before: np.ndarray) -> float:
    """How far (rad) an object's up axis turned from ``before`` to ``rotation``."""
    return float(math.acos(min(1.0, abs(float(rotation[:, 2] @ before[:, 2])))))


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
    """Arm joint vectors to follow and the time to each, with the robot turned to
    ``heading``; a turn of the robot has the world joint's heading at each instead (``yaws``,
    the arm held still)."""

    joints: list[np.ndarray]
    durations: list[float]
    yaws: list[float] | None = None
    heading: float | None = None
    """The world joint while the arm follows them (None: where the robot stands)."""


@dataclass(frozen=True)
class _Target:
    """What is known of the object to pick: its footprint, a rectangle about ``centre``
    (x, y) along the columns of ``axes`` (minor side first) with ``widths``; its ``top``
    and the support it stands on (``bottom``); a width may read up to ``doubt`` (m) more
    than the object's (a voxel, perceived). ``voxels``: the map voxels' centres it was
    read from (perceived; none from the true pose)."""

    centre: np.ndarray
    axes: np.ndarray
    widths: np.ndarray
    top: float
    bottom: float
    doubt: float = 0.0
    voxels: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))


@dataclass(frozen=True)
class _Plan:
    """A pick-place planned to the end: its segments in order, the grasp, and the heading
    (world joint) the robot picks at."""

    segments: dict[Segment, _Waypoints]
    grasp: Grasp
    yaw: float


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
        self.grasp: Grasp | None = None
        """The grasp the arm went for, once planned."""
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
            moved = self.grasp is not None and stop.value.reason.arm_moved
            self.result = replace(stop.value, touched=tuple(sorted(self.contacts)),
                                  grasp=self.grasp.kind if moved else None)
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
        # Turning belongs to the pick: the request names an object and a bin, and the robot
        # doing the pick knows where it must stand to reach it, as a real robot's pick
        # service plans its own base motion. A turn is planned and checked with the arm's
        # motion (the map, the reach), so a pick that cannot be done is refused before the
        # robot moves at all; a caller only sees the robot back where it stood.
        self.grasp = plan.grasp
        segments, yaw0 = plan.segments, sim.world_joint
        q_home = sim.arm_joints(arm_name)
        upright = sim.object_pose(name)[1]

        self.phase = PickPhase.APPROACH
        if Segment.TURN_TO_PICK in segments:
            yield from self._turn(plan.yaw)
        sim.set_gripper(arm_name, robot.GRIPPER_OPEN)
        reach = [s for s in (Segment.SWING_TO_READY, Segment.APPROACH, Segment.DESCENT, Segment.INSERT)
                 if s in segments]
        for segment in reach:
            yield from self._follow(segments[segment])
        self.phase = PickPhase.GRASP
        sim.set_gripper(arm_name, robot.GRIPPER_CLOSED)
        yield from self._wait(0.25)
        for _ in range(40):
            if sim.fingers_touch(arm_name, name):
                break
            yield from self._wait(0.02)
        held = sim.fingers_touch(arm_name, name) and sim.finger_opening(arm_name) >= 0.003
        tilt = _tilt(sim.object_pose(name)[1], upright)
        if not held or tilt > MAX_GRASP_TILT:
            # An object tipped over in the closing fingers would be welded lying across them:
            # let go, it stays on the table, instead of carrying it off (open over the bin, the
            # fingers would go on holding it across their span).
            sim.set_gripper(arm_name, robot.GRIPPER_OPEN)
            for segment in reach[:0:-1]:  # back out the way it came; the swing home replaces the last
                yield from self._follow(self._reverse(segments[segment]))
            yield from self._follow(_Waypoints([q_home], [2.0]))
            if Segment.TURN_TO_PICK in segments:
                yield from self._turn(yaw0)
            why = (f"the {arm_name} gripper closed without holding {name}" if not held else
                   f"{name} tipped {math.degrees(tilt):.0f} deg as the {arm_name} gripper closed on it")
            return PickResult(PickReason.GRASP_FAILED, f"grasp failed: {why}")
        sim.attach(arm_name, name)
        yield from self._wait(0.1)

        self.phase = PickPhase.CARRY
        for segment in (Segment.LIFT, Segment.RETRACT, Segment.TO_CARRY):
            if segment in segments:
                yield from self._follow(segments[segment])
        if Segment.TURN_BACK in segments:
            yield from self._turn(yaw0)
        yield from self._follow(segments[Segment.TRANSFER])
        if Segment.LOWER in segments:
            yield from self._follow(segments[Segment.LOWER])
        self.phase = PickPhase.RELEASE
        let_go = np.round(sim.object_centre(name), 3).tolist()
        sim.detach(arm_name, name)
        sim.set_gripper(arm_name, robot.GRIPPER_OPEN)
        yield from self._wait(1.2)
        # An object that did not fall (lying across the open fingers) goes home with the hand:
        # the result says so rather than only where it ended.
        still = sim.fingers_touch(arm_name, name) or sim.held_by(name) is not None

        self.phase = PickPhase.RETREAT
        if Segment.LOWER in segments:
            yield from self._follow(self._reverse(segments[Segment.LOWER]))
        # Both ends are high above the tables, so a joint-space move home is safe.
        yield from self._follow(_Waypoints([q_home], [2.0]))
        yield from self._wait(0.3)
        self.phase = PickPhase.DONE
        landed = sim.dropbox_containing(name)
        where = np.round(sim.object_centre(name), 3).tolist()
        if landed is None:
            hand = np.linalg.norm(sim.object_centre(name) - self._tool_position()) < CARRIED_REACH
            return PickResult(PickReason.MISSED_BIN,
                              f"{name} ended at {where}, not in a dropbox"
                              + (f" (still in the {arm_name} hand: it did not fall when let go)"
                                 if hand or still else f" (let go at {let_go})"))
        if box is None or landed.name != box.name:
            return PickResult(PickReason.WRONG_BIN,
                              f"{name} landed in the {landed.name} dropbox, not the {arm_name} arm's")
        return PickResult(PickReason.PLACED,
                          f"{name} placed in the {landed.name} ({landed.group}) dropbox by the {arm_name} arm")

    def _tool_position(self) -> np.ndarray:
        """Where the picking arm's tool frame is now (world)."""
        sim = self.sim
        return sim.kinematics(self.arm).forward(sim.arm_joints(self.arm), sim.joint_positions())[0]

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
    def _target(self) -> _Target:
        """What is known of the object to pick (PlanningFailure when nothing is): from
        perception when the simulator has a collision map and the request a pick pose;
        otherwise (no map) from the object's true pose."""
        if self.sim.perceived is not None and self.pick_position is not None:
            return self._perceived_target()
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
        axes = box_axes[:2, horizontal]
        target = _Target(centre[:2], axes / np.linalg.norm(axes, axis=0),
                         np.array([model.size[i] for i in horizontal]),
                         float(corners[:, 2].max()), float(corners[:, 2].min()))
        if target.widths[0] > MAX_GRASP_WIDTH:
            raise PlanningFailure(PickReason.TOO_WIDE, f"{name} is {target.widths[0]:.3f} m wide, wider than "
                                                       f"the gripper opens ({MAX_GRASP_WIDTH:.3f} m)")
        return target

    def _perceived_target(self) -> _Target:
        """The object at the request's pick pose as the maps showed it: the voxels connected
        to it within PERCEIVED_RADIUS above its support give the object's top, and the
        principal axes of their footprint its orientation and widths."""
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
        found = connected_object(points[above], keys[above], pick, PERCEIVED_RADIUS, seed_distance=0.03,
                                 seed_height=SEED_HEIGHT)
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
        if widths[0] - voxel > MAX_GRASP_WIDTH:
            raise PlanningFailure(PickReason.TOO_WIDE,
                                  f"{self.object_name} looks {widths[0]:.3f} m wide, wider than the gripper "
                                  f"opens ({MAX_GRASP_WIDTH:.3f} m, with a voxel's {voxel:.3f} m of doubt)")
        return _Target(mean + axes @ ((low + high) / 2), axes, widths, float(top), float(table_height),
                       doubt=voxel, voxels=target)

    def _top_grasps(self, target: _Target) -> list[Grasp]:
        """Straight down onto the footprint's centre, across the narrow side first, then
        across the other if the gripper spans it (a neighbour may block the first). The grip
        keeps the fingers 3.5 cm above the support."""
        grip_z = max(target.top - 0.03, target.bottom + 0.035)
        grip = (float(target.centre[0]), float(target.centre[1]), float(grip_z))
        return [Grasp(grip, math.atan2(target.axes[1, i], target.axes[0, i]), float(grip_z - target.bottom))
                for i in (0, 1) if target.widths[i] - target.doubt <= MAX_GRASP_WIDTH]

    def _side_grasps(self, target: _Target, over: np.ndarray) -> list[Grasp]:
        """Horizontally from the robot's side, along a footprint axis that points away from
        the robot (within MAX_APPROACH_ANGLE of the bearing from the base centre), closing
        across the other axis where the gripper spans it: along the long side first. The
        tool frame stops SIDE_DEPTH in from the near face (the fingers hold the near end; an
        object reaching under an overhang is held by the part in front of it), as high on
        the object as a top grasp holds it (the forearm, level behind the hand, then passes
        highest over what stands in front), the wrist clear of the support. It comes in from
        PRE_GRASP back, or further when ``over`` (map voxels over the object) would stop the
        object's far end rising once pulled out that far."""
        bearing = target.centre - self.sim.base_centre
        bearing = bearing / max(float(np.linalg.norm(bearing)), 1e-9)
        grip_z = float(max(target.top - 0.03, target.bottom + SIDE_LOW))
        grasps = []
        for along, across in ((1, 0), (0, 1)):
            if target.widths[across] - target.doubt > MAX_GRASP_WIDTH:
                continue
            direction = target.axes[:, along] * (1.0 if target.axes[:, along] @ bearing >= 0 else -1.0)
            if math.acos(min(1.0, float(direction @ bearing))) > MAX_APPROACH_ANGLE:
                continue
            depth = min(SIDE_DEPTH, target.widths[along] / 2)
            grip = target.centre - direction * (target.widths[along] / 2 - depth)
            ahead = float(target.widths[along] / 2 - depth)
            # Out from under what is over it: the far end comes back behind the nearest of it.
            under = 2 * ahead + depth - float(((over[:, :2] - grip) @ direction).min()) if len(over) else 0.0
            grasps.append(Grasp((float(grip[0]), float(grip[1]), grip_z),
                                math.atan2(target.axes[1, across], target.axes[0, across]),
                                grip_z - target.bottom, (float(direction[0]), float(direction[1]), 0.0),
                                ahead, max(PRE_GRASP, under + OUT_MARGIN)))
        return grasps

    def _headings(self, arm: robot.Arm, target: _Target, yaw0: float) -> list[float]:
        """Where the robot may pick from: where it stands (``yaw0``), then turned to face the
        object, then turned further so that the object lies towards the picking arm's side
        (the arm reaches furthest out over its own shoulder), within the course's
        TURN_LIMIT."""
        bearing = target.centre - self.sim.base_centre
        facing = math.atan2(bearing[1], bearing[0])
        headings = [yaw0]
        for offset in TURN_OFFSETS:
            yaw = float(np.clip(facing - arm.side * offset, -TURN_LIMIT, TURN_LIMIT))
            if min(abs(yaw - h) for h in headings) > 0.05:
                headings.append(yaw)
        return headings

    @staticmethod
    def _in_front(target: _Target, base_centre: np.ndarray, yaw0: float) -> bool:
        """Whether the object lies in front of the robot as it stands (within FRONT_ANGLE of
        its heading): it then picks without turning."""
        bearing = target.centre - base_centre
        off = math.atan2(bearing[1], bearing[0]) - yaw0
        return abs(math.atan2(math.sin(off), math.cos(off))) <= FRONT_ANGLE

    def _reach(self, arm: robot.Arm, grasp: Grasp, base) -> tuple[robot.Reach, np.ndarray]:
        """The reach check before anything moves: IK for the grasp's pre-grasp, grasp and
        lift poses with the robot turned as in ``base``; the better of the two hand rolls
        (the reach and the rotation it was found with)."""
        kin, grip = self.sim.kinematics(arm.name), np.asarray(grasp.grip)
        approach = np.asarray(grasp.approach)
        best = None
        for flip in (False, True):
            if grasp.kind is GraspKind.TOP:
                rotation = robot.gripper_rotation(grasp.yaw + (math.pi if flip else 0.0))
                poses = [grip + (0, 0, 0.15), grip]
            else:
                rotation = robot.side_rotation(math.atan2(approach[1], approach[0]), flip)
                lift = np.array([0.0, 0.0, SIDE_LIFT])
                poses = [grip - grasp.back * approach, grip, grip + lift, grip + lift - grasp.back * approach]
            reach = kin.reach([(p, rotation) for p in poses], base, IK_POSITION_TOLERANCE, IK_ROTATION_TOLERANCE)
            key = (not reach.ok, reach.worst.position_error)
            if best is None or key < best[0]:
                best = (key, reach, rotation)
        return best[1], best[2]

    def grasp_choice(self) -> list[Grasp]:
        """The grasps a plan tries, best first, from the request's target and the map
        (PlanningFailure: no object, or none the gripper can take); nothing moves."""
        self._validate()
        return self._choose()[2]

    def _choose(self) -> tuple[_Target, dict[GraspKind, np.ndarray] | None, list[Grasp]]:
        """The target, the map without it (per grasp kind) and the grasps to try: from above
        first where the map has nothing over the object, from the side first otherwise."""
        target = self._target()
        maps = self._obstacles(target)
        over = np.empty((0, 3)) if maps is None else over_footprint(
            maps[GraspKind.SIDE], target.centre, target.axes, target.widths,
            target.top + self.sim.collision_map_voxel, ABOVE_HEIGHT)
        top, side = self._top_grasps(target), self._side_grasps(target, over)
        grasps = side + top if len(over) >= MIN_OVERHANG_VOXELS else top + side
        if not grasps:
            raise PlanningFailure(PickReason.UNREACHABLE, f"{self.object_name} has no side the gripper spans "
                                                          f"facing the robot")
        return target, maps, grasps

    def _plan(self, arm: robot.Arm, box: furniture.Bin) -> _Plan:
        """The grasp, the heading and every segment's waypoints, clear of the collision map
        (PlanningFailure: why not), all before anything moves.

        The grasp kind comes from the map: from above where the space over the object is
        clear, otherwise from the side first. An object in front of the robot is picked where
        it stands if any grasp works there (the front table of scenes 1-3); one beside it
        (a wing of the challenge world) with the robot turned (``_headings``), every grasp at
        each heading in turn, and only then from where it stands. The reach check (IK for
        the grasp's poses) says whether a heading can work before its whole plan is made.
        Refused, the reason is that of the attempt that got furthest: a plan blocked by the
        map, then a plan with a segment out of reach, then a missed reach check."""
        target, maps, grasps = self._choose()
        yaw0 = self.sim.world_joint
        headings = self._headings(arm, target, yaw0)
        here = [(g, yaw0) for g in grasps]
        turned = [(g, y) for g in grasps for y in headings[1:]]
        trees = {kind: cKDTree(points) for kind, points in (maps or {}).items() if len(points)}
        failures: list[tuple[int, PlanningFailure]] = []  # (how far it got: 0 furthest, the refusal)
        for grasp, yaw in here + turned if self._in_front(target, self.sim.base_centre, yaw0) else turned + here:
            reach, rotation = self._reach(arm, grasp, self.sim.joint_positions(world_joint=yaw))
            if not reach.ok:
                failures.append((2, PlanningFailure(
                    PickReason.UNREACHABLE,
                    f"refused: the {grasp.kind.value} grasp of {self.object_name} is out of the {arm.name} arm's "
                    f"reach turned to {yaw:+.2f} rad (best IK misses by {reach.worst.position_error:.3f} m)",
                    Segment.DESCENT if grasp.kind is GraspKind.TOP else Segment.INSERT)))
                continue
            for raise_by in RAISE_STEPS:
                try:
                    plan = self._plan_at(arm, box, grasp, rotation, yaw, yaw0, raise_by)
                except PlanningFailure as failure:
                    failures.append((1, failure))
                    break
                obstacles = trees.get(grasp.kind)
                blocked = None if obstacles is None else self._blocked(arm, plan, obstacles, grasp.hang)
                if blocked is None:
                    return plan
                failures.append((0, blocked))
                if blocked.segment.vertical or blocked.segment.turns:  # raising the transfer cannot help
                    break
        raise min(failures, key=lambda ranked: ranked[0])[1]

    def _obstacles(self, target: _Target) -> dict[GraspKind, np.ndarray] | None:
        """The collision map without the target, per grasp kind (None without a map): the
        map has no labels, and the pick pose is where the caller saw the target. A top grasp
        cuts what lies between the open fingers (GRASP_SPAN) and the support under the hand;
        a side grasp holds the object by its near end with the rest ahead of the fingers, so
        the whole footprint goes, and the support under the corridor the hand comes in by."""
        points = self.sim.collision_map
        if points is None:
            return None
        if self.pick_position is None:
            return {GraspKind.TOP: points, GraspKind.SIDE: points}
        voxel = self.sim.collision_map_voxel
        top = clear_grasp(points, self.pick_position, voxel, object_radius=GRASP_SPAN,
                          support_radius=SUPPORT_RADIUS, seed_height=SEED_HEIGHT)
        corners = target.centre + (target.axes @ (np.array([[1, 1, -1, -1], [1, -1, 1, -1]])
                                                  * target.widths[:, None] / 2)).T
        reach = float(np.hypot(*(corners - np.asarray(self.pick_position)[:2]).T).max()) + voxel
        side = clear_grasp(points, self.pick_position, voxel, object_radius=max(GRASP_SPAN, reach),
                           support_radius=max(SUPPORT_RADIUS, reach + PRE_GRASP), seed_height=SEED_HEIGHT)
        # What the publisher's exclusion left of the target is cut too: cut round the
        # pick pose, it can leave pieces (the base of an object reaching under an overhang,
        # seen from other views) that no longer touch the pick pose, so clear_grasp's seed
        # does not find them; they are voxels of the target as the maps showed it.
        return {GraspKind.TOP: top, GraspKind.SIDE: without_voxels(side, target.voxels, voxel)}

    def _path_points(self, arm: robot.Arm, path: _Waypoints) -> np.ndarray:
        """The arm's checked points along a path (W, P, 3): its chain and hand for each
        waypoint; a turn's waypoints hold the arms still and turn the robot (``yaws``), and
        the other arm, at home, sweeps round too (its points first)."""
        joints = np.stack(path.joints)
        if path.yaws is None:
            return self.sim.arm_link_points(arm.name, joints, base=self.sim.joint_positions(world_joint=path.heading))
        other = next(name for name in robot.ARMS if name != arm.name)
        q_other = self.sim.arm_joints(other)[None]
        return np.stack([np.concatenate([
            self.sim.arm_link_points(other, q_other, base=self.sim.joint_positions(world_joint=yaw))[0],
            self.sim.arm_link_points(arm.name, q[None], base=self.sim.joint_positions(world_joint=yaw))[0]])
            for q, yaw in zip(joints, path.yaws)])

    def _blocked(self, arm: robot.Arm, plan: _Plan, obstacles, hang: float) -> PlanningFailure | None:
        """The refusal for the first segment that passes closer to the map than its
        clearances; None when all are clear. The carried object (hanging ``hang`` below the
        grip) counts on the segments that carry it."""
        for segment, path in plan.segments.items():
            points = self._path_points(arm, path)
            clearance = np.full(points.shape[1], ARM_CLEARANCE)
            hand = 1 + len(self.sim.HAND_OUTLINE)  # the tool frame and the hand's outline
            clearance[-hand:] = HAND_CLEARANCE
            if segment.carries:
                tool = points[:, -hand:1 - hand]
                drop = np.linspace(0.0, hang, 4)[None, :, None] * np.array([0.0, 0.0, 1.0])
                # A side grasp's object reaches out ahead of the hand, along its approach axis.
                front, back = self.sim.HAND_OUTLINE[0][0], self.sim.HAND_OUTLINE[2][0]
                axis = (points[:, 2 - hand] - points[:, 4 - hand]) / (front - back)
                ahead = np.linspace(0.0, 2 * plan.grasp.ahead, 4)[None, :, None] * axis[:, None, :]
                carried = np.concatenate([tool - drop, tool + ahead - hang * np.array([0.0, 0.0, 1.0])], axis=1)
                points = np.concatenate([points, carried], axis=1)
                clearance = np.concatenate([clearance, np.full(carried.shape[1], CARRIED_CLEARANCE)])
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
        # No clear spot: over the lowest part of the pile (the hand lets go above it, so the
        # object settles in among the others instead of toppling off the highest).
        spots = [place[:2]] + [end for end in ends if reachable(end)]
        low = min(spots, key=lambda xy: sim.pile_top(box, xy, 0.0, leave_out=self.object_name))
        return np.array([low[0], low[1], place[2]])

    def _plan_at(self, arm: robot.Arm, box: furniture.Bin, grasp: Grasp, rotation: np.ndarray,
                 yaw: float, yaw0: float, raise_by: float) -> _Plan:
        """The segments for ``grasp`` (the hand held at ``rotation``) with the robot turned
        to ``yaw`` for the pick and back to ``yaw0`` for the place, and the transfer
        ``raise_by`` higher (PlanningFailure: a segment is unreachable).

        Turned, the hand comes back to the carry pose (the ready pose, close in front of its
        shoulder, high above every table; a level hand's reaches out to SIDE_CARRY_POSITION)
        with the object before the robot turns back: the carried object then sweeps a small
        circle."""
        sim = self.sim
        grip, hang = np.asarray(grasp.grip), grasp.hang
        approach = np.asarray(grasp.approach)
        side = grasp.kind is GraspKind.SIDE
        turned = abs(yaw - yaw0) > 1e-9
        place = np.asarray(self.place_position, float)
        # Carried, a top grasp's hand points down all the way, a side grasp's stays level:
        # the object upright as it stood, into the bin too. The request's z is the bin's
        # floor in the task; a higher one raises the release point (up to 0.25 m over the rim).
        release_z = min(max(box.rim_height, place[2]), box.rim_height + 0.25) + hang + 0.05
        carry_z = max(release_z, grip[2] + 0.15) + raise_by
        kin = sim.kinematics(arm.name)
        pick_base, place_base = sim.joint_positions(world_joint=yaw), sim.joint_positions(world_joint=yaw0)
        q_home = sim.arm_joints(arm.name)

        def ready(heading: float, where=READY_POSITION) -> tuple[np.ndarray, np.ndarray]:
            """The ready pose (or another one ``where``, in the robot's frame, y mirrored
            for the right arm) of the robot turned to ``heading``, pointing down."""
            c, s = math.cos(heading), math.sin(heading)
            x, y = where[0], arm.side * where[1]
            position = np.array([*(sim.base_centre + (c * x - s * y, s * x + c * y)), where[2]])
            return position, robot.gripper_rotation(heading + math.pi / 2)

        # A side grasp comes down in front of the object, level, and moves in; it lifts a
        # little (clear of an overhang above), pulls back out and rises.
        start = grip - grasp.back * approach if side else grip
        above_object = np.array([start[0], start[1], carry_z])
        ready_pos, ready_rot = ready(yaw)
        flip = bool(rotation[2, 2] < 0)  # a side grasp's hand rolled over: it stays so
        carry_at = SIDE_CARRY_POSITION if side else READY_POSITION
        if turned:  # carried back pointing ahead of the robot
            carry_pos = ready(yaw0, carry_at)[0]
            level = robot.side_rotation(yaw0, flip) if side else ready(yaw0)[1]
        else:
            carry_pos, level = above_object, rotation
        down = robot.gripper_rotation(math.atan2(level[1, 1], level[0, 1]))  # the same closing axis
        short = np.zeros(3)
        if side:
            # Over the bin a level hand reaches pointing out along the bin's long side (it
            # cannot pointing ahead, so close in); the object's centre is ``ahead`` of it.
            long_side = box.yaw + (0.0 if box.size[0] >= box.size[1] else math.pi / 2)
            outward = np.array([math.cos(long_side), math.sin(long_side)])
            if outward @ (np.asarray(box.position[:2]) - sim.base_centre) < 0:
                long_side += math.pi
            down = robot.side_rotation(long_side, flip)
            short = grasp.ahead * down[:, 0]
        place = self._release_spot(box, place, lambda xy: kin.solve(
            np.array([xy[0], xy[1], carry_z]) - short, down, place_base,
            axis_only=not side).position_error <= IK_POSITION_TOLERANCE)
        over_bin = np.array([place[0], place[1], carry_z]) - short

        segments: dict[Segment, _Waypoints] = {}
        if turned:
            segments[Segment.TURN_TO_PICK] = self._turn_path(q_home, yaw0, yaw)
        swing = self._joint_move(kin, pick_base, q_home, ready_pos, ready_rot, False,
                                 min_height=READY_POSITION[2] - 0.05)
        if swing is None:
            raise PlanningFailure(PickReason.UNREACHABLE,
                                  f"{Segment.SWING_TO_READY.goal} is unreachable for the {arm.name} arm",
                                  Segment.SWING_TO_READY)
        segments[Segment.SWING_TO_READY] = swing
        lift = np.array([0.0, 0.0, SIDE_LIFT])
        legs = [(Segment.APPROACH, ready_pos, above_object, ready_rot, rotation, False),
                (Segment.DESCENT, above_object, start, rotation, rotation, False)]
        if side:
            legs += [(Segment.INSERT, start, grip, rotation, rotation, False),
                     (Segment.LIFT, grip, grip + lift, rotation, rotation, False),
                     (Segment.RETRACT, grip + lift, start + lift, rotation, rotation, False),
                     (Segment.RETRACT, start + lift, above_object, rotation, rotation, False)]
        else:
            legs.append((Segment.LIFT, grip, above_object, rotation, rotation, False))
        q = swing.joints[-1]
        for segment, begin, end, rot0, rot1, axis_only in legs:
            path = self._leg(kin, pick_base, q, segment, begin, end, rot0, rot1, axis_only, arm)
            segments[segment] = path if segment not in segments else _Waypoints(
                segments[segment].joints + path.joints, segments[segment].durations + path.durations)
            q = path.joints[-1]
        begin = above_object
        if turned:
            back = robot.side_rotation(yaw, flip) if side else ready_rot
            path = self._leg(kin, pick_base, q, Segment.TO_CARRY, above_object, ready(yaw, carry_at)[0],
                             rotation, back, False, arm)
            segments[Segment.TO_CARRY] = path
            segments[Segment.TURN_BACK] = self._turn_path(path.joints[-1], yaw, yaw0)
            q, begin = path.joints[-1], carry_pos
        segments[Segment.TRANSFER] = replace(self._leg(kin, place_base, q, Segment.TRANSFER, begin, over_bin,
                                                       level, down, not side, arm), heading=yaw0)
        if side or hang > box.size[2]:
            # An upright object held from the side (a book: 0.2 m tall, 2 cm thick) would
            # topple out of the bin dropped from over its rim, and so would one hanging further
            # below the hand than the bin is deep (the snacks box into the challenge's 0.15 m
            # bins, onto what lies there): the hand lowers it to just over what lies there,
            # staying over the rim itself.
            pile = sim.pile_top(box, place, RELEASE_CLEARANCE, leave_out=self.object_name)
            low = over_bin.copy()
            low[2] = min(over_bin[2], max(pile + 0.02 + hang, box.rim_height + 0.05))
            if low[2] < over_bin[2] - 1e-6:
                q = segments[Segment.TRANSFER].joints[-1]
                segments[Segment.LOWER] = replace(self._leg(kin, place_base, q, Segment.LOWER, over_bin, low,
                                                            down, down, False, arm), heading=yaw0)
        return _Plan({segment: path if path.yaws is not None or path.heading is not None
                      else replace(path, heading=yaw) for segment, path in segments.items()}, grasp, yaw)

    @staticmethod
    def _turn_path(q: np.ndarray, start: float, end: float) -> _Waypoints:
        """A turn of the robot from ``start`` to ``end`` with the arm held at ``q``: the
        headings to check it at (every 0.05 rad) and the turn's duration."""
        yaws = np.linspace(start, end, max(2, int(math.ceil(abs(end - start) / 0.05)) + 1)).tolist()
        return _Waypoints([q] * len(yaws), [abs(end - start) / robot.WORLD_JOINT_SPEED / len(yaws)] * len(yaws),
                          yaws)

    def _leg(self, kin: robot.ArmKinematics, base, q, segment: Segment, start, end, rot0, rot1,
             axis_only: bool, arm: robot.Arm) -> _Waypoints:
        """A straight line of ``segment``; a leg that runs high may be a joint-space move
        instead if the hand stays high (PlanningFailure: unreachable)."""
        try:
            return self._line(kin, base, q, start, end, rot0, rot1, axis_only)
        except _IKMiss as miss:
            path = None
            if segment.runs_high:  # above everything: a joint-space move is fine if the hand stays high
                path = self._joint_move(kin, base, q, end, rot1, axis_only,
                                        min_height=min(start[2], end[2]) - 0.05)
            if path is None:
                raise PlanningFailure(PickReason.UNREACHABLE,
                                      f"{segment.goal} is unreachable for the {arm.name} arm ({miss})",
                                      segment) from None
            return path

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
            # The solution nearest the last one first: the arm follows a straight line in
            # joint space between waypoints, so a solution on another branch (the wrist rolled
            # over) would sweep the hand through anything between.
            rotation_tolerance = 0.3 if axis_only else IK_ROTATION_TOLERANCE
            solution = kin.solve(target, rotation, base, initial=q, axis_only=axis_only, seeded=False)
            if solution.position_error > IK_POSITION_TOLERANCE or solution.rotation_error > rotation_tolerance:
                solution = kin.solve(target, rotation, base, initial=q, axis_only=axis_only)
            if solution.position_error > IK_POSITION_TOLERANCE or solution.rotation_error > rotation_tolerance:
                raise _IKMiss(f"best IK misses {np.round(target, 3).tolist()} by "
                              f"{solution.position_error:.3f} m / {solution.rotation_error:.2f} rad")
            step = np.abs(solution.q - q).max()
            if step > MAX_JOINT_STEP:
                raise _IKMiss(f"IK for {np.round(target, 3).tolist()} is {step:.2f} rad away from the last "
                              f"waypoint's, on another branch")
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

    def _turn(self, yaw: float) -> Iterator[None]:
        """Turn the whole robot to ``yaw`` with the world joint at its servo's speed, a chunk
        of physics at a time (a carried object comes along on its weld), the arms held."""
        sim = self.sim
        sim.command_world_joint(yaw)
        while not sim.advance_world_joint(CHUNK_STEPS * sim.timestep):
            yield from self._chunk()
        yield from self._wait(0.2)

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
