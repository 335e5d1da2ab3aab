"""The mover's run, ROS-free: detections and a pick list in, one pick-place request at a time out.

A ``PickSequence`` is one run, from its start to DONE or ERROR (``~/run`` starts another).
The mover node feeds it events (a detections frame, the world joint's position, a collision
map's stamp, a pick-place answer, a pick report, a tick of its timer) and carries out what
each returns: typed actions (turn to this yaw, take this cloud out of the collision map,
send this request, stop waiting for it, publish this report, log this line).

A run, by ``Phase``:

1. LOOKING_AROUND (with ``turn_to_look``): a ``LookAround`` turns the robot to each yaw and
   takes its view; the views merged are the detections. Otherwise WAITING_FOR_LABELS: the
   detections of the frame that made the label set stable for ``stable_frames`` frames.
2. The detections are matched to the pick list and output_N.yaml is written (atomically;
   when resuming, merged with the interrupted run's).
3. One request per object, in pick-list order, skipping objects the journal has placed:
   WAITING_FOR_SERVICE (at most ``service_wait`` s), WAITING_FOR_MAP (the target's cluster
   sent to the collision map node, at most ``map_wait`` s for the map that echoes its stamp), then
   WAITING_FOR_ANSWER. Each request is journaled (output_N.picks.yaml) as in flight before
   it is sent, and its answer before anything else, as a restart trusts the journal. An
   answer later than ``pick_timeout`` s is logged as overdue but still awaited and journaled
   as it comes: the service answers one request at a time, so a next request would only
   queue behind it, and its true outcome would be lost.
   A run resumed with a request in flight waits ``pick_timeout`` s from its start (so that
   request has ended, answered or refused as stale) before it looks at the table: an object
   still there is asked for again; one gone is taken as moved by that request and recorded
   unanswered, never asked for twice.
4. DONE: the journal is removed and the report published. ERROR: the reason, also published.

Time comes in with the events: ``now`` is a monotonic clock in seconds (every deadline),
``stamp_ns`` the clock that stamps messages (a collision map counts when it carries the
exclusion).
"""
from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from .look_around import LookAround
from .pick_plan import (
    Detection, Dropbox, PickAnswer, PickItem, PickJournal, PickRequest, StableLabels, check_pick_list,
    make_dropboxes, make_pick_list, merge_requests, plan_picks, read_output, unknown_detections,
    write_output,
)
from .results import PickResult

TURN_REPEAT = 1.0
"""s: a turn not yet arrived is commanded again this often (a command sent before the
controller subscribed is lost)."""


class Phase(enum.Enum):
    IDLE = "idle"
    LOOKING_AROUND = "looking around"
    WAITING_FOR_LABELS = "waiting for stable labels"
    WAITING_FOR_SERVICE = "waiting for the pick-place service"
    WAITING_FOR_MAP = "waiting for the collision map without the target"
    WAITING_FOR_ANSWER = "waiting for a pick-place answer"
    DONE = "done"
    ERROR = "error"

    @property
    def picking(self) -> bool:
        return self in (Phase.WAITING_FOR_SERVICE, Phase.WAITING_FOR_MAP, Phase.WAITING_FOR_ANSWER)


@dataclass(frozen=True)
class RunSettings:
    """What a run needs of the mover's parameters (see mover_node.PARAMETERS)."""

    test_scene_num: int
    pick_objects: Sequence[str]
    pick_groups: Sequence[str]
    dropbox_arms: Sequence[str]
    dropbox_groups: Sequence[str]
    dropbox_positions: Sequence[float]
    model: str
    output_dir: str
    stable_frames: int
    execute_picks: bool
    service_wait: float
    pick_timeout: float
    map_wait: float
    turn_to_look: Sequence[float]
    look_frames: int
    merge_distance: float


# ---------------------------------------------------------------- actions
@dataclass(frozen=True)
class CommandYaw:
    """Turn the robot (its world joint) to ``yaw``, rad."""

    yaw: float


@dataclass(frozen=True)
class ExcludeFromMap:
    """Publish ``cloud`` (the target's cluster as it was detected) stamped ``stamp_ns``, for
    the collision map to drop it."""

    cloud: Any
    stamp_ns: int


@dataclass(frozen=True)
class SendPick:
    request: PickRequest


@dataclass(frozen=True)
class PublishReport:
    """The run's outcome (``PickSequence.report``), for people and the demo's scorecard."""

    document: dict


class LogLevel(enum.Enum):
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


@dataclass(frozen=True)
class Log:
    level: LogLevel
    text: str


@dataclass(frozen=True)
class ReportProblem:
    """A problem that may recur: warn (throttled) and show it on /diagnostics under ``kind``."""

    kind: str
    text: str


Action = CommandYaw | ExcludeFromMap | SendPick | PublishReport | Log | ReportProblem


def known_labels(model_setting: str):
    """The labels of the configured classifier, or None when the check is off."""
    if not model_setting:
        return None
    from pr2_perception.classifier import load_model
    from pr2_perception.paths import resolve_data_path
    from pr2_perception.pipeline import ClassifierParams

    path = ClassifierParams().model_path if model_setting == "default" else model_setting
    return load_model(resolve_data_path(path)).labels


class PickSequence:
    """One run of the mover; see the module docstring. ``service_name`` is how messages
    name the pick-place service."""

    def __init__(self, settings: RunSettings, service_name: str = "pick_place_routine"):
        self.settings = settings
        self.service_name = service_name
        self.phase = Phase.IDLE
        self.error: str | None = None
        self.pick_list: list[PickItem] = []
        self.dropboxes: dict[str, Dropbox] = {}
        self.stability: StableLabels | None = None
        self.look: LookAround | None = None
        self.turned_at = 0.0
        self.output_file = Path(settings.output_dir) / f"output_{settings.test_scene_num}.yaml"
        self.journal = PickJournal.for_output(self.output_file, settings.test_scene_num)
        self.written: Path | None = None
        """output_file once it is written."""
        self.missing: list[str] = []
        """Pick-list objects not recognised, in pick-list order."""
        # The clouds of the detections the closed views kept, and by label the detections
        # (with their clouds) the picks were planned from.
        self.view_clouds: dict[Detection, Any] = {}
        self.target_clouds: dict[str, list[tuple[Detection, Any]]] = {}
        self.queue: deque[PickRequest] = deque()
        """Requests not yet sent, in order."""
        self.current: PickRequest | None = None
        """The request sent and not yet answered."""
        self.since = 0.0
        """When the current wait (for the service, the map or the answer) began, s."""
        self.exclusion_stamp = 0
        self.overdue = False
        """The current request's answer is later than pick_timeout."""
        self.started = 0.0
        self.in_flight: dict[str, PickAnswer] = {}
        """A resumed run's requests that were in flight when the earlier mover stopped."""
        self.answers: list[PickAnswer] = []
        self.reports: dict[str, PickResult] = {}
        """The simulator's latest report on each object, by name."""

    # --- events ----------------------------------------------------------------
    def start(self, now: float, *, resume: bool) -> list[Action]:
        """Check the settings and begin. ``resume``: continue an unfinished run's journal (at
        the node's start); otherwise remove it (``~/run``)."""
        settings, actions = self.settings, []
        try:
            if settings.test_scene_num < 1:
                raise ValueError("test_scene_num is not set: pass --params-file config/pick_list_N.yaml")
            self.pick_list = make_pick_list(settings.pick_objects, settings.pick_groups)
            if not settings.dropbox_arms:
                raise ValueError("no dropboxes: pass --params-file config/dropbox.yaml")
            self.dropboxes = make_dropboxes(settings.dropbox_arms, settings.dropbox_groups,
                                            settings.dropbox_positions)
            check_pick_list(self.pick_list, self.dropboxes, known_labels(settings.model))
            self.stability = StableLabels(settings.stable_frames)
            if settings.turn_to_look:
                self.look = LookAround(settings.turn_to_look, settings.stable_frames, settings.look_frames,
                                       settings.merge_distance)
            if not resume:
                self.journal.remove()
            elif self.journal.load():
                self.in_flight = self.journal.in_flight()
                actions.append(Log(LogLevel.WARNING, (
                    f"resuming the unfinished run in {self.journal.path}: already placed "
                    f"{', '.join(sorted(self.journal.placed())) or 'nothing'} (delete the file, or "
                    f"call ~/run, to start afresh)")))
                if self.in_flight:
                    actions.append(Log(LogLevel.WARNING, (
                        f"a pick of {', '.join(sorted(self.in_flight))} was in flight: waiting "
                        f"pick_timeout {settings.pick_timeout:g} s for it to end before looking")))
        except (ValueError, OSError) as error:
            return self._fail(str(error))
        self.phase = Phase.LOOKING_AROUND if self.look is not None else Phase.WAITING_FOR_LABELS
        self.started = now
        actions.append(Log(LogLevel.INFO, (
            f"scene {settings.test_scene_num}: waiting for {settings.stable_frames} stable frames to pick "
            + ", ".join(item.name for item in self.pick_list)
            + (f", turning to look at yaws {list(settings.turn_to_look)} first" if self.look else ""))))
        return actions + self._turn(now)

    @property
    def wants_detections(self) -> bool:
        return self.phase in (Phase.LOOKING_AROUND, Phase.WAITING_FOR_LABELS)

    def detections(self, detections: Sequence[Detection], clouds: Mapping[Detection, Any], stamp_ns: int,
                   now: float) -> list[Action]:
        """One frame's plausible detections, each with its cluster's cloud, stamped as the
        frame's cloud."""
        if self.in_flight and now - self.started < self.settings.pick_timeout:
            return []  # what the table shows may still change under the earlier request
        if self.phase is Phase.WAITING_FOR_LABELS:
            if not self.stability.update(d.label for d in detections):
                return []
            return self._plan(detections, clouds, now)
        if self.phase is not Phase.LOOKING_AROUND:
            return []
        actions = []
        if self.look.frame(detections, stamp_ns):
            view = self.look.views[-1]
            self.view_clouds.update({d: clouds[d] for d in view.detections})
            actions.append(Log(LogLevel.INFO, f"looked at yaw {view.yaw:g}: "
                                              f"{', '.join(sorted(d.label for d in view.detections)) or 'nothing'}"))
            actions += self._turn(now)
        if not self.look.done:
            return actions
        return actions + self._plan(self.look.merged(), self.view_clouds, now)

    def joint_state(self, position: float, stamp_ns: int) -> None:
        """The world joint's position at ``stamp_ns``."""
        if self.phase is Phase.LOOKING_AROUND:
            self.look.joint_state(position, stamp_ns)

    def collision_map(self, stamp_ns: int, now: float) -> list[Action]:
        """A collision map stamped ``stamp_ns`` arrived."""
        # Only the node's answer to the exclusion, which carries its stamp: a map stamped
        # later may still have been published before the exclusion reached the node.
        if self.phase is Phase.WAITING_FOR_MAP and stamp_ns == self.exclusion_stamp:
            return self._send(now)
        return []

    def pick_answered(self, request: PickRequest, success: bool, now: float) -> list[Action]:
        """The service's answer to ``request`` (one this run gave up on, or an earlier run's,
        is ignored)."""
        if self.phase is not Phase.WAITING_FOR_ANSWER or request is not self.current:
            return []
        late = " (late)" if self.overdue else ""
        self.overdue = False
        actions = self._book(PickAnswer(request.object_name, request.arm_name, success))
        actions.append(Log(LogLevel.INFO, f"pick-place of {request.object_name}: success{late}") if success
                       else Log(LogLevel.WARNING, f"pick-place of {request.object_name}: FAILED{late}"))
        return actions + self._next_pick(now)

    def pick_report(self, object_name: str, result: PickResult) -> list[Action]:
        """The simulator's report on a pick of ``object_name`` (it may come after the answer)."""
        self.reports[object_name] = result
        if self.phase is Phase.DONE:  # the last pick's report came after the run's: tell again
            return [PublishReport(self.report())]
        return []

    def tick(self, now: float, stamp_ns: int, *, service_ready: bool, map_listening: bool) -> list[Action]:
        """Time passing: deadlines, and whether the pick-place service has a server and a
        collision map node takes exclusions."""
        if self.phase is Phase.LOOKING_AROUND:
            if not self.look.arrived and now - self.turned_at > TURN_REPEAT:
                return self._turn(now)
        elif self.phase is Phase.WAITING_FOR_SERVICE:
            if service_ready:
                return self._start_pick(now, stamp_ns, map_listening)
            if now - self.since > self.settings.service_wait:
                unsent = len(self.queue)
                self.answers += [PickAnswer(r.object_name, r.arm_name, None) for r in self.queue]
                self.queue.clear()
                return self._fail(f"service {self.service_name} is not available (is tabletop_sim running?); "
                                  f"{unsent} picks not sent, {self.written} was written")
        elif self.phase is Phase.WAITING_FOR_MAP:
            if now - self.since >= self.settings.map_wait:
                return [Log(LogLevel.WARNING, f"no collision map without {self.queue[0].object_name} within "
                                              f"map_wait {self.settings.map_wait} s; asking anyway")
                        ] + self._send(now)
        elif self.phase is Phase.WAITING_FOR_ANSWER:
            if now - self.since > self.settings.pick_timeout and not self.overdue:
                self.overdue = True
                return [Log(LogLevel.ERROR, f"pick-place of {self.current.object_name}: no answer within "
                                            f"pick_timeout {self.settings.pick_timeout:g} s; still waiting "
                                            f"for it before the next request"),
                        PublishReport(self.report())]
        return []

    # --- what a run reports ------------------------------------------------------
    @property
    def succeeded(self) -> int:
        return sum(1 for answer in self.answers if answer.success)

    def describe(self) -> str:
        """The run's state in a line (the error when it stopped)."""
        if self.phase is Phase.ERROR:
            return self.error
        if self.phase.picking:
            overdue = f"; the answer on {self.current.object_name} is overdue" if self.overdue else ""
            return (f"picking: {len(self.answers)} answered, "
                    f"{len(self.queue) + (self.current is not None)} to go{overdue}")
        if self.phase is Phase.LOOKING_AROUND:
            return (f"turned to yaw {self.look.yaw:g} to look ({len(self.look.views)} of "
                    f"{len(self.look.yaws)} views taken)")
        if self.phase is Phase.WAITING_FOR_LABELS:
            return "waiting for stable detections"
        return self.phase.value

    def report(self) -> dict:
        """The outcome: the run's state, its output and every pick's answer with the arm
        contacts the simulator reported for it (None: no report)."""
        return {
            "test_scene_num": self.settings.test_scene_num,
            "state": self.phase.value,
            "error": self.error,
            "output": str(self.written) if self.written else None,
            "not_found": list(self.missing),
            "picks": [{"object": answer.object_name, "arm": answer.arm_name, "success": answer.success,
                       "arm_contacts": (self.reports[answer.object_name].arm_contacts
                                        if answer.object_name in self.reports else None)}
                      for answer in self.answers],
        }

    # --- steps -------------------------------------------------------------------
    def _turn(self, now: float) -> list[Action]:
        """Command the view's yaw (nothing once every view is taken)."""
        if self.look is None or self.look.done:
            return []
        self.turned_at = now
        return [CommandYaw(float(self.look.yaw))]

    def _plan(self, detections: Sequence[Detection], clouds: Mapping[Detection, Any],
              now: float) -> list[Action]:
        self.target_clouds = {}
        for detection in detections:
            self.target_clouds.setdefault(detection.label, []).append((detection, clouds[detection]))
        requests, _ = plan_picks(self.settings.test_scene_num, self.pick_list, self.dropboxes, detections)
        placed = self.journal.placed()
        try:
            previous = read_output(self.output_file) if self.journal.picks else []
            written = merge_requests(self.pick_list, requests, previous, placed)
            self.written = write_output(self.output_file, written)
        except (OSError, ValueError) as error:
            return self._fail(f"could not write {self.output_file}: {error}")
        listed = {request.object_name for request in written}
        self.missing = [item.name for item in self.pick_list if item.name not in listed]
        actions = [Log(LogLevel.WARNING, f"pick-list object '{name}' was not recognised in the scene")
                   for name in self.missing]
        unknown = unknown_detections(detections)
        if unknown:
            where = "; ".join(f"({', '.join(f'{v:.2f}' for v in d.centroid)})" for d in unknown)
            actions.append(Log(LogLevel.WARNING, (
                f"leaving {len(unknown)} unknown object(s) on the table, not picked: the "
                f"classifier recognised none of them (at {where})")))
        actions.append(Log(LogLevel.INFO, f"wrote {self.output_file} with {len(written)} of "
                                          f"{len(self.pick_list)} objects"))
        self.answers = [answer for answer in self.journal.picks
                        if answer.object_name in placed and not answer.in_flight]
        asked = {request.object_name for request in requests}
        for name, answer in sorted(self.in_flight.items()):
            if name not in asked:  # gone from the table: the earlier request took it
                self.answers.append(PickAnswer(name, answer.arm_name, None))
                actions.append(Log(LogLevel.WARNING, (
                    f"{name} was being picked when the mover stopped and is no longer on the table: "
                    f"taken as moved by that request, not asked for again")))
        if not self.settings.execute_picks:
            return actions + self._finish()
        self.queue = deque(r for r in requests if r.object_name not in placed)
        return actions + self._next_pick(now)

    def _next_pick(self, now: float) -> list[Action]:
        self.current = None
        if not self.queue:
            return self._finish()
        self.phase, self.since = Phase.WAITING_FOR_SERVICE, now
        return []

    def _start_pick(self, now: float, stamp_ns: int, map_listening: bool) -> list[Action]:
        """Take the next target out of the collision map first: the cluster of the detection
        its pick pose came from (after turning to look, the view that saw it most completely;
        a view that caught it at the image's edge holds a part of it, and the map would keep
        the rest in the arm's way). Straight to the request with nothing to wait for (no map
        node listening, map_wait 0, no cloud); a map node that has not yet published counts,
        as its map would have the target in it."""
        request = self.queue[0]
        candidates = self.target_clouds.get(request.object_name, [])
        if not (candidates and self.settings.map_wait and map_listening):
            return self._send(now)
        _, cloud = min(candidates, key=lambda c: math.dist(c[0].centroid, request.pick_position))
        self.phase, self.since, self.exclusion_stamp = Phase.WAITING_FOR_MAP, now, stamp_ns
        return [ExcludeFromMap(cloud, stamp_ns)]

    def _send(self, now: float) -> list[Action]:
        request = self.queue.popleft()
        self.phase, self.since, self.current = Phase.WAITING_FOR_ANSWER, now, request
        self.overdue = False
        # In the journal before it goes: a mover killed from here on must not ask again blindly.
        problem = self._journal(PickAnswer(request.object_name, request.arm_name, None, in_flight=True))
        return problem + [SendPick(request),
                Log(LogLevel.INFO, f"picking {request.object_name} with the {request.arm_name} arm")]

    def _book(self, answer: PickAnswer) -> list[Action]:
        """Record an answer, in the journal first: it is what a restart trusts."""
        self.answers.append(answer)
        return self._journal(answer)

    def _journal(self, entry: PickAnswer) -> list[Action]:
        try:
            self.journal.record(entry)
        except OSError as error:
            return [ReportProblem("journal", f"could not journal the pick of {entry.object_name} in "
                                             f"{self.journal.path}: {error}; a restart would ask for it again")]
        return []

    def _finish(self) -> list[Action]:
        self.phase = Phase.DONE
        actions = []
        try:
            self.journal.remove()  # the run is complete: a restart starts afresh
        except OSError as error:
            actions.append(ReportProblem("journal", f"could not remove {self.journal.path}: {error}"))
        summary = (f"scene {self.settings.test_scene_num}: {len(self.pick_list) - len(self.missing)}/"
                   f"{len(self.pick_list)} recognised, {self.succeeded} picks succeeded; output {self.written}")
        if self.missing:
            summary += f"; not found: {', '.join(self.missing)}"
        return actions + [Log(LogLevel.INFO, summary), PublishReport(self.report())]

    def _fail(self, reason: str) -> list[Action]:
        self.phase, self.error = Phase.ERROR, reason
        return [Log(LogLevel.ERROR, reason), PublishReport(self.report())]
