"""Rigid transforms and a small tree of coordinate frames over time (what tf2's buffer does).

tf2 comes with a ROS installation, not from PyPI, so this is our own buffer with tf2's
semantics:

- Each frame has one parent; a transform ``parent <- child`` maps points given in the child
  frame into the parent frame (a ``geometry_msgs/TransformStamped`` with
  ``header.frame_id = parent`` and ``child_frame_id = child``).
- Static transforms (``/tf_static``) hold at every time and are kept forever; dynamic ones
  (``/tf``) are kept for ``cache_s`` seconds of history behind the newest stamp.
- :meth:`TransformBuffer.lookup` finds the path between any two frames through their
  common ancestor and evaluates every dynamic edge at the requested time, interpolating
  the translation linearly and the rotation by slerp between the two nearest stamps.
  ``at=None`` means "the latest time every edge of the path has data for" (tf2's time 0).
- A time outside an edge's history is refused, naming the frames and the times, unless it
  is within ``tolerance_s`` of the nearest stamp (then that sample is used): a camera
  stamps its cloud a few milliseconds after the last /tf message, and tf2 users would wait
  for the next one, which a node handling a stream cannot afford to do.

Quaternions are ``(x, y, z, w)``, as in ROS messages. Times are seconds (float).
"""
from __future__ import annotations

import bisect
import threading
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

DEFAULT_CACHE_S = 10.0  # tf2's default buffer length
DEFAULT_TOLERANCE_S = 0.05


class TransformError(LookupError):
    """A transform cannot be looked up; the message says which frames and why."""


class UnknownFrameError(TransformError):
    """A frame no transform has named (tf2's LookupException)."""


class NotConnectedError(TransformError):
    """Both frames are known, but in separate trees (tf2's ConnectivityException)."""


class ExtrapolationError(TransformError):
    """The time is outside the history of an edge of the path (tf2's ExtrapolationException)."""


def matrix_from_quaternion(translation, quaternion) -> np.ndarray:
    """The 4x4 homogeneous matrix of a translation ``(x, y, z)`` and a quaternion ``(x, y, z, w)``.

    The quaternion is normalised (hand-written ones rarely have unit length); a zero
    quaternion is a ValueError rather than a silent identity.
    """
    q = np.asarray(quaternion, dtype=float)
    norm = np.linalg.norm(q)
    if q.shape != (4,) or not np.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"a rotation quaternion must be 4 finite numbers (x, y, z, w), not all "
                         f"zero; got {list(np.ravel(quaternion))}")
    x, y, z, w = q / norm
    matrix = np.eye(4)
    matrix[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    t = np.asarray(translation, dtype=float)
    if t.shape != (3,) or not np.isfinite(t).all():
        raise ValueError(f"a translation must be 3 finite numbers, got {list(np.ravel(translation))}")
    matrix[:3, 3] = t
    return matrix


def quaternion_from_matrix(matrix) -> tuple[np.ndarray, np.ndarray]:
    """``(translation, quaternion)`` of a 4x4 rigid transform; the quaternion has w >= 0."""
    matrix = np.asarray(matrix, dtype=float)
    q = Rotation.from_matrix(matrix[:3, :3]).as_quat()
    return matrix[:3, 3].copy(), (q if q[3] >= 0 else -q)


def pose_matrix(values) -> np.ndarray:
    """The 4x4 matrix of a pose written ``[x, y, z, qx, qy, qz, qw]`` (a ROS parameter)."""
    values = list(values)
    if len(values) != 7:
        raise ValueError(f"a pose is [x, y, z, qx, qy, qz, qw] (7 numbers), got {len(values)}: {values}")
    return matrix_from_quaternion(values[:3], values[3:])


def invert(matrix: np.ndarray) -> np.ndarray:
    """The inverse of a rigid transform (transpose the rotation; no general matrix inverse)."""
    inverse = np.eye(4)
    rotation = matrix[:3, :3].T
    inverse[:3, :3] = rotation
    inverse[:3, 3] = -rotation @ matrix[:3, 3]
    return inverse


def slerp(q0, q1, fraction: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions, along the shorter arc."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    dot = float(q0 @ q1)
    if dot < 0.0:  # q and -q are the same rotation; going via -q1 is the short way round
        q1, dot = -q1, -dot
    if dot > 0.9995:  # nearly equal: sin(angle) ~ 0, a normalised lerp is exact enough
        q = q0 + fraction * (q1 - q0)
        return q / np.linalg.norm(q)
    angle = np.arccos(dot)
    return (np.sin((1 - fraction) * angle) * q0 + np.sin(fraction * angle) * q1) / np.sin(angle)


@dataclass
class _Edge:
    """The history of one ``parent <- child`` transform, in stamp order."""

    parent: str
    static: bool
    stamps: list = field(default_factory=list)
    translations: list = field(default_factory=list)
    quaternions: list = field(default_factory=list)

    def insert(self, stamp: float, translation, quaternion) -> None:
        if self.static:  # a static transform has one value, the latest given
            self.stamps, self.translations, self.quaternions = [stamp], [translation], [quaternion]
            return
        index = bisect.bisect_left(self.stamps, stamp)
        if index < len(self.stamps) and self.stamps[index] == stamp:  # a repeat replaces
            self.translations[index], self.quaternions[index] = translation, quaternion
            return
        self.stamps.insert(index, stamp)
        self.translations.insert(index, translation)
        self.quaternions.insert(index, quaternion)

    def prune(self, keep_after: float) -> None:
        drop = bisect.bisect_left(self.stamps, keep_after)
        drop = min(drop, len(self.stamps) - 1)  # always keep the newest sample
        if drop > 0:
            del self.stamps[:drop], self.translations[:drop], self.quaternions[:drop]

    def at(self, time: float, child: str, tolerance_s: float) -> np.ndarray:
        if self.static:
            return matrix_from_quaternion(self.translations[0], self.quaternions[0])
        first, last = self.stamps[0], self.stamps[-1]
        if time > last or time < first:
            index, nearest = (-1, last) if time > last else (0, first)
            if abs(time - nearest) > tolerance_s:
                direction = "future" if time > last else "past"
                raise ExtrapolationError(
                    f"the transform {self.parent} <- {child} at {time:.3f} s would need "
                    f"extrapolation into the {direction}: its data spans {first:.3f} to {last:.3f} s "
                    f"(tolerance {tolerance_s:g} s)")
            return matrix_from_quaternion(self.translations[index], self.quaternions[index])
        upper = bisect.bisect_left(self.stamps, time)
        if self.stamps[upper] == time:
            return matrix_from_quaternion(self.translations[upper], self.quaternions[upper])
        lower = upper - 1
        fraction = (time - self.stamps[lower]) / (self.stamps[upper] - self.stamps[lower])
        translation = ((1 - fraction) * self.translations[lower] + fraction * self.translations[upper])
        return matrix_from_quaternion(translation, slerp(self.quaternions[lower], self.quaternions[upper],
                                                         fraction))


class TransformBuffer:
    """A tree of frames with static and time-stamped transforms; see the module docstring.

    Thread-safe (one lock, as tf2's BufferCore): a listener thread fills it while a node's
    callbacks look transforms up.
    """

    def __init__(self, cache_s: float = DEFAULT_CACHE_S, tolerance_s: float = DEFAULT_TOLERANCE_S):
        if cache_s <= 0 or tolerance_s < 0:
            raise ValueError(f"cache_s must be > 0 and tolerance_s >= 0, got {cache_s}, {tolerance_s}")
        self.cache_s, self.tolerance_s = float(cache_s), float(tolerance_s)
        self._edges: dict[str, _Edge] = {}  # by child frame
        self._lock = threading.Lock()

    def set_transform(self, parent: str, child: str, stamp: float, translation, quaternion,
                      static: bool = False) -> None:
        """Add ``parent <- child`` at ``stamp``; ValueError for a malformed or self-referencing one."""
        if not parent or not child:
            raise ValueError(f"a transform needs both frame names, got parent {parent!r}, child {child!r}")
        if parent == child:
            raise ValueError(f"a transform from frame {child!r} to itself is meaningless")
        translation = np.asarray(translation, float)
        quaternion = np.asarray(quaternion, float)
        matrix_from_quaternion(translation, quaternion)  # validates both
        quaternion = quaternion / np.linalg.norm(quaternion)
        with self._lock:
            self._set(parent, child, float(stamp), translation, quaternion, static)

    def _set(self, parent, child, stamp, translation, quaternion, static) -> None:
        if self._would_loop(parent, child):
            raise ValueError(f"the transform {parent} <- {child} would close a loop: {child} is "
                             f"already an ancestor of {parent}")
        edge = self._edges.get(child)
        if edge is None or edge.parent != parent or edge.static != static:
            # A frame re-parented (or turned static/dynamic): its old history no longer applies.
            edge = self._edges[child] = _Edge(parent, static)
        edge.insert(stamp, translation, quaternion)
        if not static:
            edge.prune(edge.stamps[-1] - self.cache_s)

    def _would_loop(self, parent: str, child: str) -> bool:
        frame = parent
        while frame in self._edges:
            frame = self._edges[frame].parent
            if frame == child:
                return True
        return False

    def frames(self) -> set[str]:
        with self._lock:
            return self._frames()

    def _frames(self) -> set[str]:
        return set(self._edges) | {edge.parent for edge in self._edges.values()}

    def _path_to_root(self, frame: str) -> list[str]:
        path = [frame]
        while path[-1] in self._edges:
            path.append(self._edges[path[-1]].parent)
        return path

    def lookup(self, target: str, source: str, at: float | None = None) -> np.ndarray:
        """The 4x4 matrix mapping points in ``source`` into ``target`` at time ``at``.

        ``at=None`` is the latest time all dynamic edges of the path share. Raises
        UnknownFrameError, NotConnectedError or ExtrapolationError with the reason.
        """
        if target == source:
            return np.eye(4)
        with self._lock:
            return self._lookup(target, source, at)

    def _lookup(self, target: str, source: str, at: float | None) -> np.ndarray:
        known = self._frames()
        for frame in (source, target):
            if frame not in known:
                listing = ", ".join(sorted(known)) or "none yet"
                raise UnknownFrameError(f"frame '{frame}' is not in the transform tree "
                                        f"(known frames: {listing})")
        up_from_source, up_from_target = self._path_to_root(source), self._path_to_root(target)
        target_ancestors = set(up_from_target)
        common = next((f for f in up_from_source if f in target_ancestors), None)
        if common is None:
            raise NotConnectedError(
                f"frames '{source}' and '{target}' are in separate trees (roots "
                f"'{up_from_source[-1]}' and '{up_from_target[-1]}'): no transform connects them")
        source_chain = up_from_source[:up_from_source.index(common)]
        target_chain = up_from_target[:up_from_target.index(common)]
        edges = [self._edges[f] for f in source_chain + target_chain]
        if at is None:
            dynamic = [edge.stamps[-1] for edge in edges if not edge.static]
            at = min(dynamic) if dynamic else 0.0
        common_from_source = self._chain(source_chain, at)
        common_from_target = self._chain(target_chain, at)
        return invert(common_from_target) @ common_from_source

    def _chain(self, chain: list[str], at: float) -> np.ndarray:
        """The transform from chain[0] into the parent of chain[-1] (the common ancestor)."""
        matrix = np.eye(4)
        for child in chain:
            matrix = self._edges[child].at(at, child, self.tolerance_s) @ matrix
        return matrix

    def can_transform(self, target: str, source: str, at: float | None = None) -> bool:
        try:
            self.lookup(target, source, at)
        except TransformError:
            return False
        return True
