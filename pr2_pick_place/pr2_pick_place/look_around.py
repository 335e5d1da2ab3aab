"""Turning to look: the course's robot turns its body to each side table before it picks.

``LookAround`` is the ROS-free sequence the mover runs: for each yaw in turn, command the
world joint there, wait until the joint state shows it arrived, then take detections only
from frames captured after that (a frame stamped earlier may show the table swinging by)
until their label set is stable; the views are merged in the world frame at the end.

A yaw may show nothing (turning back to face the front, in a world with nothing there):
after ``look_frames`` frames without a stable label set the view is closed empty, so the
sequence always ends.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pr2_perception.checks import check_float, check_int
from .pick_plan import Detection, StableLabels

ARRIVED_WITHIN = 0.01
"""rad: the world joint counts as arrived this close to its command."""


@dataclass(frozen=True)
class View:
    """What was seen from one yaw: the detections of its last (stable) frame."""

    yaw: float
    detections: tuple[Detection, ...]


def merge_views(views: Sequence[View], merge_distance: float) -> list[Detection]:
    """The detections of every view, each object once: two detections whose centroids lie
    within ``merge_distance`` (m, world frame) are one object seen twice, and the one seen
    most completely (most points; then the more confident) is kept: the other view saw it
    at the edge of the image, or partly hidden, so its centroid and its cloud (what the
    collision map removes before the pick) are a part of the object's."""
    detections = [d for view in views for d in view.detections]
    if not detections:
        return []
    centroids = np.array([d.centroid for d in detections], dtype=float)
    order = np.lexsort(([-d.confidence for d in detections], [-d.points for d in detections]))
    near = np.linalg.norm(centroids[:, None] - centroids[None], axis=2) <= merge_distance
    kept: list[int] = []
    for index in order:  # most confident first; a handful of detections, not points
        if not near[index, kept].any():
            kept.append(int(index))
    return [detections[i] for i in sorted(kept)]


class LookAround:
    """Turn to each of ``yaws`` (rad) in order and look; see the module docstring.

    ``stable_frames``: consecutive post-arrival frames with the same non-empty label set
    that close a view; ``look_frames``: post-arrival frames after which a view closes
    empty; stamps are integers (nanoseconds) of one clock, the joint states' and the
    detections' (the simulator stamps a frame's cloud and joint state alike).
    """

    def __init__(self, yaws: Sequence[float], stable_frames: int, look_frames: int,
                 merge_distance: float = 0.05):
        self.yaws = [check_float(float(y), "turn_to_look yaw", -math.pi, math.pi) for y in yaws]
        self.stable_frames = check_int(stable_frames, "stable_frames", 1)
        self.look_frames = check_int(look_frames, "look_frames", self.stable_frames)
        self.merge_distance = check_float(merge_distance, "merge_distance", 0.0)
        self.views: list[View] = []
        self._start_view()

    def _start_view(self) -> None:
        self.arrived_at: int | None = None
        self.frames = 0
        self.stability = StableLabels(self.stable_frames)

    @property
    def done(self) -> bool:
        return len(self.views) == len(self.yaws)

    @property
    def yaw(self) -> float | None:
        """Where the robot should be turned now (None once every view is taken)."""
        return None if self.done else self.yaws[len(self.views)]

    @property
    def arrived(self) -> bool:
        return self.arrived_at is not None

    def joint_state(self, position: float, stamp: int) -> None:
        """The world joint's position at ``stamp``."""
        if not self.done and not self.arrived and abs(position - self.yaw) <= ARRIVED_WITHIN:
            self.arrived_at = int(stamp)

    def frame(self, detections: Sequence[Detection], stamp: int) -> bool:
        """One frame's detections (stamped with its cloud's stamp); True when it closed a
        view (the caller then turns the robot to the next ``yaw``)."""
        if self.done or not self.arrived or int(stamp) < self.arrived_at:
            return False
        self.frames += 1
        stable = self.stability.update(d.label for d in detections)
        if stable or self.frames >= self.look_frames:
            self.views.append(View(self.yaw, tuple(detections) if stable else ()))
            self._start_view()
            return True
        return False

    def merged(self) -> list[Detection]:
        """Every view's detections, each object once (``merge_views``)."""
        return merge_views(self.views, self.merge_distance)
