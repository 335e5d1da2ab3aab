"""What a pick-place plans with and what it ends in, as types (ROS-free).

``PickReason`` says why a pick-place ended as it did; its values are the constants of
pr2_perception_interfaces/msg/PickReport, which carries a ``PickResult`` over ROS. The
planner's refusals are ``PlanningFailure`` exceptions with a reason; a plan is made of
``Segment``\\ s, and a grasp to try is a ``Grasp`` of a ``GraspKind``.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass


class PickReason(enum.IntEnum):
    """Why a pick-place ended as it did (PLACED is the only success)."""

    PLACED = 0
    # Refused before the arm moved: the request.
    UNKNOWN_ARM = 1
    UNKNOWN_OBJECT = 2
    BAD_REQUEST = 3
    NO_DROPBOX = 4
    NOT_ON_TABLE = 5
    POSE_TOO_FAR = 6
    BUSY = 7
    # Refused before the arm moved: planning.
    TOO_WIDE = 8
    NO_SUPPORT_IN_MAP = 9
    NO_OBJECT_IN_MAP = 10
    POSE_OFF_OBJECT = 11
    UNREACHABLE = 12
    BLOCKED_BY_MAP = 13
    # The arm moved.
    GRASP_FAILED = 14
    MISSED_BIN = 15
    WRONG_BIN = 16
    # Never run, or not to the end.
    STALE = 17
    INTERNAL_ERROR = 18

    @property
    def arm_moved(self) -> bool:
        """Whether a pick-place that ended so moved the arm (so its contacts say something)."""
        return self in _ARM_MOVED


_ARM_MOVED = frozenset({PickReason.PLACED, PickReason.GRASP_FAILED, PickReason.MISSED_BIN,
                        PickReason.WRONG_BIN})


@dataclass(frozen=True)
class PickResult:
    """The outcome of one pick-place.

    ``message`` is for people; ``touched`` holds the (arm body, other body) pairs that were
    in contact while the arm moved, the target aside, sorted (empty when it never moved).
    """

    reason: PickReason
    message: str
    touched: tuple[tuple[str, str], ...] = ()
    grasp: GraspKind | None = None
    """The kind of grasp the arm went for (None: refused before it moved)."""

    @property
    def success(self) -> bool:
        return self.reason is PickReason.PLACED

    @property
    def arm_contacts(self) -> int:
        return len(self.touched)

    def __str__(self) -> str:
        if not self.reason.arm_moved:
            return self.message
        pairs = ", ".join(f"{arm}-{other}" for arm, other in self.touched)
        grasp = f" ({self.grasp.value} grasp)" if self.grasp else ""
        return f"{self.message}{grasp}; arm contacts: {self.arm_contacts}" + (f" ({pairs})" if pairs else "")


class PlanningFailure(Exception):
    """A pick-place refused before the arm moves: why (``reason``) and how (``message``);
    ``segment`` is the part of the plan that failed, when one did."""

    def __init__(self, reason: PickReason, message: str, segment: Segment | None = None):
        super().__init__(message)
        self.reason, self.message, self.segment = reason, message, segment

    def result(self) -> PickResult:
        return PickResult(self.reason, self.message)


class Segment(enum.Enum):
    """The legs of a pick-place plan, in the order the robot follows them.

    ``description`` names the leg in messages and ``goal`` the pose it ends at;
    ``runs_high`` legs keep high above everything (a joint-space move may replace a straight
    line there); ``vertical`` ones go to the grasp or out from it (raising the transfer
    height cannot clear them); from the lift on the arm ``carries`` the object; ``turns``
    legs turn the whole robot (the world joint) with the arm held still.
    """

    TURN_TO_PICK = ("the turn to face the object", "the pick heading", False, False, False, True)
    SWING_TO_READY = ("the swing to the ready pose", "the ready pose", True, False, False, False)
    APPROACH = ("the approach over the object", "the object", True, False, False, False)
    DESCENT = ("the descent to the grasp", "the grasp pose", False, True, False, False)
    INSERT = ("the move in to the grasp", "the grasp pose", False, True, False, False)
    LIFT = ("the lift", "the lift pose", False, True, True, False)
    RETRACT = ("the pull out and up", "the pull-out pose", False, True, True, False)
    TO_CARRY = ("the return to the carry pose", "the carry pose", True, False, True, False)
    TURN_BACK = ("the turn back to the bins", "the place heading", False, False, True, True)
    TRANSFER = ("the transfer to the bin", "the place position", True, False, True, False)
    LOWER = ("the lowering into the bin", "the release pose", False, True, True, False)

    def __init__(self, description: str, goal: str, runs_high: bool, vertical: bool, carries: bool,
                 turns: bool):
        self.description, self.goal = description, goal
        self.runs_high, self.vertical, self.carries, self.turns = runs_high, vertical, carries, turns


class GraspKind(enum.Enum):
    """How the hand comes to the object: ``TOP`` straight down onto it (the space above it
    must be clear), ``SIDE`` horizontally from the robot's side (under an overhang or a
    neighbour above it, or beyond a top grasp's reach)."""

    TOP = "top"
    SIDE = "side"


@dataclass(frozen=True)
class Grasp:
    """One way to take an object: the tool frame at ``grip`` (world, m) with the fingers
    closing along ``yaw`` (rad); the object's lowest point ``hang`` (m) below the grip, so
    the carried object's clearance and the release height follow. ``approach`` is the
    direction the hand moves in along (unit, world): straight down for a top grasp,
    horizontal for a side grasp, whose object's centre lies ``ahead`` (m) beyond the grip
    along it (a side grasp holds an object by its near end), and which it comes in from and
    pulls the object out to ``back`` (m) behind the grip (out from under an overhang)."""

    grip: tuple[float, float, float]
    yaw: float
    hang: float
    approach: tuple[float, float, float] = (0.0, 0.0, -1.0)
    ahead: float = 0.0
    back: float = 0.0

    @property
    def kind(self) -> GraspKind:
        return GraspKind.TOP if self.approach[2] < -0.5 else GraspKind.SIDE
