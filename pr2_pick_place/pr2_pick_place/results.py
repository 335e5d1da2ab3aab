"""What a pick-place plans with and what it ends in, as types (ROS-free).

``PickReason`` says why a pick-place ended as it did; its values are the constants of
pr2_perception_interfaces/msg/PickReport, which carries a ``PickResult`` over ROS. The
planner's refusals are ``PlanningFailure`` exceptions with a reason; a plan is made of
``Segment``\\ s, and a grasp to try is a ``Grasp``.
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
        return f"{self.message}; arm contacts: {self.arm_contacts}" + (f" ({pairs})" if pairs else "")


class PlanningFailure(Exception):
    """A pick-place refused before the arm moves: why (``reason``) and how (``message``);
    ``segment`` is the part of the plan that failed, when one did."""

    def __init__(self, reason: PickReason, message: str, segment: Segment | None = None):
        super().__init__(message)
        self.reason, self.message, self.segment = reason, message, segment

    def result(self) -> PickResult:
        return PickResult(self.reason, self.message)


class Segment(enum.Enum):
    """The legs of a pick-place plan, in the order the arm follows them.

    ``description`` names the leg in messages and ``goal`` the pose it ends at;
    ``runs_high`` legs keep high above everything (a joint-space move may replace a straight
    line there); ``vertical`` ones go straight down to the grasp or up from it (raising the
    transfer height cannot clear them); from the lift on the arm ``carries`` the object.
    """

    SWING_TO_READY = ("the swing to the ready pose", "the ready pose", True, False, False)
    APPROACH = ("the approach over the object", "the object", True, False, False)
    DESCENT = ("the descent to the grasp", "the grasp pose", False, True, False)
    LIFT = ("the lift", "the lift pose", False, True, True)
    TRANSFER = ("the transfer to the bin", "the place position", True, False, True)

    def __init__(self, description: str, goal: str, runs_high: bool, vertical: bool, carries: bool):
        self.description, self.goal = description, goal
        self.runs_high, self.vertical, self.carries = runs_high, vertical, carries


@dataclass(frozen=True)
class Grasp:
    """One way to take an object: the tool frame at ``grip`` (world, m) with the fingers
    closing along ``yaw`` (rad); the object's lowest point ``hang`` (m) below the grip, so
    the carried object's clearance and the release height follow."""

    grip: tuple[float, float, float]
    yaw: float
    hang: float
