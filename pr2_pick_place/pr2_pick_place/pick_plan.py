"""From detections and a pick list to pick-place requests and output_N.yaml (ROS-free)."""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import yaml

from pr2_perception.atomic import write_text_atomic
from pr2_perception.classifier import UNKNOWN_LABEL


@dataclass(frozen=True)
class PickItem:
    name: str
    group: str


@dataclass(frozen=True)
class Dropbox:
    arm: str
    group: str
    position: tuple[float, float, float]


@dataclass(frozen=True)
class Detection:
    label: str
    confidence: float
    centroid: tuple[float, float, float]
    points: int = 0
    """How many points its cluster has (0: unknown): how completely it was seen."""


@dataclass(frozen=True)
class PickRequest:
    test_scene_num: int
    object_name: str
    arm_name: str
    pick_position: tuple[float, float, float]
    place_position: tuple[float, float, float]


@dataclass(frozen=True)
class PickAnswer:
    """What the pick-place service answered to one request: ``success``, or None when no
    answer came. ``in_flight``: the request was sent and its answer has not come yet (a
    mover stopped while it was in flight left it so in the journal)."""

    object_name: str
    arm_name: str
    success: bool | None
    in_flight: bool = False


def make_pick_list(objects: Sequence[str], groups: Sequence[str]) -> list[PickItem]:
    """Pair the parallel `pick_list.objects` / `pick_list.groups` arrays, checking them."""
    objects, groups = list(objects), list(groups)
    if not objects:
        raise ValueError("the pick list is empty: set pick_list.objects (e.g. --params-file config/pick_list_1.yaml)")
    if len(objects) != len(groups):
        raise ValueError(
            f"pick_list.objects has {len(objects)} entries but pick_list.groups has {len(groups)}; "
            "give one group per object"
        )
    duplicates = sorted({name for name in objects if objects.count(name) > 1})
    if duplicates:
        raise ValueError(f"the pick list names {', '.join(duplicates)} more than once")
    return [PickItem(str(name), str(group)) for name, group in zip(objects, groups)]


def make_dropboxes(arms: Sequence[str], groups: Sequence[str], positions: Sequence[float]) -> dict[str, Dropbox]:
    """Dropboxes by group, from the parallel `dropbox.*` arrays (positions flat: x, y, z per box)."""
    arms, groups, positions = list(arms), list(groups), [float(v) for v in positions]
    if not (len(arms) == len(groups) and len(positions) == 3 * len(arms)) or not arms:
        raise ValueError(
            f"dropbox.arms ({len(arms)}), dropbox.groups ({len(groups)}) and dropbox.positions "
            f"({len(positions)} numbers) do not match: give one arm and group and three coordinates per box"
        )
    unknown_arms = sorted(set(arms) - {"left", "right"})
    if unknown_arms:
        raise ValueError(f"dropbox.arms may only be 'left' or 'right', got {', '.join(unknown_arms)}")
    boxes = {}
    for i, (arm, group) in enumerate(zip(arms, groups)):
        boxes[str(group)] = Dropbox(str(arm), str(group), tuple(positions[3 * i: 3 * i + 3]))
    return boxes


def check_pick_list(pick_list: Iterable[PickItem], dropboxes: dict[str, Dropbox],
                    known_labels: Iterable[str] | None = None) -> None:
    """Raise ValueError naming every pick-list entry that can never be satisfied."""
    problems = []
    for item in pick_list:
        if item.name == UNKNOWN_LABEL:
            problems.append(f"'{UNKNOWN_LABEL}' is the label of objects the classifier does "
                            f"not recognise; they are never picked")
        if item.group not in dropboxes:
            problems.append(f"'{item.name}' has group '{item.group}' but the dropboxes serve "
                            f"{', '.join(sorted(dropboxes))}")
    if known_labels is not None:
        known = set(known_labels)
        unknown = [item.name for item in pick_list if item.name not in known]
        if unknown:
            problems.append(f"the classifier does not know {', '.join(unknown)} "
                            f"(it knows {', '.join(sorted(known))}); train it on them first")
    if problems:
        raise ValueError("bad pick list: " + "; ".join(problems))


def best_detection_per_label(detections: Iterable[Detection]) -> dict[str, Detection]:
    """Each label once: where the classifier gave a label twice, the most confident wins.
    Unknown objects are left out: what the classifier did not recognise is never picked,
    however a pick list is spelt."""
    best: dict[str, Detection] = {}
    for detection in detections:
        if detection.label == UNKNOWN_LABEL:
            continue
        if detection.label and (detection.label not in best
                                or detection.confidence > best[detection.label].confidence):
            best[detection.label] = detection
    return best


def plan_picks(scene: int, pick_list: Sequence[PickItem], dropboxes: dict[str, Dropbox],
               detections: Iterable[Detection]) -> tuple[list[PickRequest], list[str]]:
    """Requests in pick-list order for the objects that were recognised, and the names not found."""
    found = best_detection_per_label(detections)
    requests, missing = [], []
    for item in pick_list:
        detection = found.get(item.name)
        if detection is None:
            missing.append(item.name)
            continue
        box = dropboxes[item.group]
        requests.append(PickRequest(int(scene), item.name, box.arm,
                                    tuple(float(v) for v in detection.centroid), box.position))
    return requests, missing


def unknown_detections(detections: Iterable[Detection]) -> list[Detection]:
    """The detections the classifier labelled unknown (see ``best_detection_per_label``)."""
    return [d for d in detections if d.label == UNKNOWN_LABEL]


def implausible(detection: Detection, workspace) -> str | None:
    """Why a detection cannot be picked, or None: its centroid must be finite and inside
    ``workspace`` ``((xmin, xmax), (ymin, ymax), (zmin, zmax))``, bounds included."""
    centroid = np.asarray(detection.centroid, float)
    if not np.isfinite(centroid).all():
        return f"'{detection.label}' at {tuple(centroid.tolist())} is not finite"
    low, high = np.asarray(workspace, float).T
    if not ((centroid >= low) & (centroid <= high)).all():
        return (f"'{detection.label}' at ({', '.join(f'{v:.3g}' for v in centroid)}) is outside "
                f"the workspace x {tuple(workspace[0])}, y {tuple(workspace[1])}, z {tuple(workspace[2])}")
    return None


def merge_requests(pick_list: Sequence[PickItem], new: Sequence[PickRequest],
                   previous: Sequence[PickRequest], placed: Iterable[str]) -> list[PickRequest]:
    """The output of a resumed run, in pick-list order, never smaller than ``previous``: an
    object already placed keeps its earlier entry (it is in a dropbox now, or a stray detection
    would replace the pose it was picked at), others take the new detection, and an object
    not detected now keeps its earlier entry."""
    placed, fresh = set(placed), {r.object_name: r for r in new}
    earlier = {r.object_name: r for r in previous}
    merged = []
    for item in pick_list:
        first, second = (earlier, fresh) if item.name in placed else (fresh, earlier)
        chosen = first.get(item.name) or second.get(item.name)
        if chosen is not None:
            merged.append(chosen)
    return merged


def read_output(path) -> list[PickRequest]:
    """The requests of an existing output_N.yaml ([] when there is none); ValueError naming
    the file when it is not one."""
    path = Path(path)
    if not path.exists():
        return []
    try:
        entries = yaml.safe_load(path.read_text())["object_list"]
        return [PickRequest(int(e["test_scene_num"]), str(e["object_name"]), str(e["arm_name"]),
                            _position(e["pick_pose"]), _position(e["place_pose"])) for e in entries]
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path} is not an output file the mover can resume from ({error}); "
                         f"move it away to start afresh") from None


def _position(pose) -> tuple[float, float, float]:
    return tuple(float(pose["position"][axis]) for axis in "xyz")


class PickJournal:
    """The answered picks of an unfinished run, beside its output (``output_N.picks.yaml``).

    Rewritten atomically after every answer, so a mover killed at any moment leaves either
    the journal before or after that answer; a restarted mover reads it and does not ask
    again for an object already placed. A run that ends removes it: the next start is a
    fresh run.
    """

    def __init__(self, path, scene: int):
        self.path, self.scene = Path(path), int(scene)
        self.picks: list[PickAnswer] = []

    @classmethod
    def for_output(cls, output_path, scene: int) -> "PickJournal":
        output_path = Path(output_path)
        return cls(output_path.with_name(output_path.stem + ".picks.yaml"), scene)

    def load(self) -> bool:
        """Read the journal if there is one (True); ValueError naming the file if it is damaged
        or of another scene."""
        if not self.path.exists():
            return False
        try:
            document = yaml.safe_load(self.path.read_text())
            scene = int(document["test_scene_num"])
            picks = [PickAnswer(str(p["object"]), str(p["arm"]),
                                None if p["success"] is None else bool(p["success"]),
                                bool(p.get("in_flight", False)))
                     for p in document["picks"]]
        except (yaml.YAMLError, KeyError, TypeError, ValueError) as error:
            raise ValueError(f"damaged pick journal {self.path} ({error}); delete it to start afresh") from None
        if scene != self.scene:
            raise ValueError(f"pick journal {self.path} is of scene {scene}, not {self.scene}; "
                             f"delete it to start afresh")
        self.picks = picks
        return True

    def placed(self) -> set[str]:
        """Objects whose latest answer was a success."""
        latest = {answer.object_name: answer.success for answer in self.picks}
        return {name for name, success in latest.items() if success}

    def in_flight(self) -> dict[str, PickAnswer]:
        """Objects whose latest entry is a request sent and never answered, by name."""
        latest = {answer.object_name: answer for answer in self.picks}
        return {name: answer for name, answer in latest.items() if answer.in_flight}

    def record(self, answer: PickAnswer) -> None:
        self.picks.append(answer)
        write_text_atomic(self.path, yaml.safe_dump({
            "test_scene_num": self.scene,
            "picks": [{"object": a.object_name, "arm": a.arm_name, "success": a.success,
                       **({"in_flight": True} if a.in_flight else {})} for a in self.picks],
        }, sort_keys=False))

    def remove(self) -> None:
        self.picks = []
        self.path.unlink(missing_ok=True)


def _pose(position) -> dict:
    x, y, z = (float(v) for v in position)
    # Orientation is unused by the original task and left all-zero, as there.
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}}


def output_document(requests: Sequence[PickRequest]) -> dict:
    """The output_N.yaml structure, keys in the original's order."""
    return {"object_list": [
        {
            "test_scene_num": r.test_scene_num,
            "arm_name": r.arm_name,
            "object_name": r.object_name,
            "pick_pose": _pose(r.pick_position),
            "place_pose": _pose(r.place_position),
        }
        for r in requests
    ]}


def output_yaml(requests: Sequence[PickRequest]) -> str:
    # default_flow_style=None writes leaf mappings inline, as the original files do.
    return yaml.safe_dump(output_document(requests), default_flow_style=None, sort_keys=False)


def write_output(path, requests: Sequence[PickRequest]) -> Path:
    return write_text_atomic(path, output_yaml(requests))


class StableLabels:
    """True once the same non-empty set of labels has been seen in `frames` consecutive frames."""

    def __init__(self, frames: int):
        if int(frames) < 1:
            raise ValueError(f"stable_frames must be >= 1, got {frames}")
        self.recent: deque = deque(maxlen=int(frames))

    def update(self, labels: Iterable[str]) -> bool:
        """Add one frame's labels. An empty frame is never stable: a table seen empty (a camera
        hiccup, a filter misconfigured) must not end a run with nothing picked."""
        self.recent.append(frozenset(labels))
        return (len(self.recent) == self.recent.maxlen and len(set(self.recent)) == 1
                and bool(self.recent[0]))
