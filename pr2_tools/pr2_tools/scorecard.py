"""The demo's scorecards: one per scene, and an index of every scene scored in the folder.

For scene N the demo writes scorecard_N.md (for people) and scorecard_N.yaml (the same
numbers, for programs), then rebuilds scorecard.md from every scorecard_N.yaml present. A
run of some scenes replaces only theirs, so `make demo` then `demo --scenes 4` lists all four
scenes; each row says when and on what machine its scene ran, which is how a row left from
an older run shows as one.
"""
from __future__ import annotations

import dataclasses
import platform
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np
import yaml

from pr2_perception.atomic import write_text_atomic
from pr2_perception.machine import describe as describe_machine
from .defaults import CHALLENGE_SCENE_NUMBER

# The course's passing bars; its challenge world's goal is every object recognised.
COURSE_BAR = {1: 3, 2: 4, 3: 6, CHALLENGE_SCENE_NUMBER: 8}

INDEX = "scorecard.md"
COLUMNS = ("scene", "recognised", "course bar", "centroid error mean / max (cm)", "in the right bin",
           "arm contacts", "perception per frame (ms)", "cloud->detections (ms)", "wall time (s)")
# Last, so a reader that counts cells finds the numbers where the printed table has them.
WHEN_AND_WHERE = ("ran at", "machine")


@dataclass
class SceneScore:
    scene: int
    total: int
    recognised: int = 0
    errors_cm: list = field(default_factory=list)
    picks_ok: int = 0
    picks: int = 0
    arm_contacts: int | None = None
    """Arm contacts with anything but the targets over the scene's picks (None: not reported)."""
    perception_ms: float = float("nan")
    latency_ms: float = float("nan")
    wall_s: float = 0.0
    problem: str | None = None
    ran_at: str = ""
    """When the scene started: local time with its UTC offset (see `local_time`)."""
    machine: str = ""
    """The host and what it offered as the scene ended (see `this_machine`)."""

    @property
    def bar(self) -> int:
        return COURSE_BAR.get(self.scene, self.total)

    @property
    def passed(self) -> bool:
        return self.problem is None and self.recognised >= self.bar


def local_time(moment: datetime) -> str:
    # With the offset: rows from machines in other zones, or across a clock change, still compare.
    return moment.astimezone().isoformat(sep=" ", timespec="seconds")


def this_machine() -> str:
    # The host name tells apart two machines of the same make; the load explains a slow row.
    return f"{platform.node() or 'unknown host'}; {describe_machine()}"


def table(scores, when_and_where: bool = False) -> str:
    """The scores as a Markdown table, then each failed scene's problem. The files add when
    and where each scene ran (`when_and_where`); the run's own printout needs no such columns."""
    columns = COLUMNS + (WHEN_AND_WHERE if when_and_where else ())
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for s in scores:
        errors = f"{np.mean(s.errors_cm):.2f} / {np.max(s.errors_cm):.2f}" if s.errors_cm else "-"
        cells = [s.scene, f"{s.recognised}/{s.total}", f"{'PASS' if s.passed else 'FAIL'} (>= {s.bar}/{s.total})",
                 errors, f"{s.picks_ok}/{s.picks}", "-" if s.arm_contacts is None else s.arm_contacts,
                 f"{s.perception_ms:.0f}", f"{s.latency_ms:.0f}", f"{s.wall_s:.0f}"]
        if when_and_where:
            cells += [s.ran_at or "-", s.machine or "-"]
        lines.append("| " + " | ".join(map(str, cells)) + " |")
    lines += [f"scene {s.scene}: {s.problem}" for s in scores if s.problem]
    return "\n".join(lines)


def numbers(score: SceneScore) -> dict:
    """What scorecard_N.yaml holds: the score's fields, then what the table derives from them."""
    record = dataclasses.asdict(score)
    record["errors_cm"] = [float(e) for e in score.errors_cm]  # numpy floats are no YAML
    errors = record["errors_cm"] or [float("nan")]
    record.update(centroid_error_mean_cm=float(np.mean(errors)), centroid_error_max_cm=float(np.max(errors)),
                  course_bar=score.bar, passed=score.passed)
    return record


def read_scene(path: Path) -> SceneScore:
    record = yaml.safe_load(path.read_text())
    if not isinstance(record, dict):
        raise ValueError("not a mapping")
    # The derived numbers are recomputed from the fields, so a file can't disagree with its row.
    names = {f.name for f in dataclasses.fields(SceneScore)}
    return SceneScore(**{key: value for key, value in record.items() if key in names})


def write_scene(output_dir: Path, score: SceneScore) -> None:
    """scorecard_N.yaml and scorecard_N.md of the score's scene, each replaced whole."""
    # Unwrapped, so each number is one line to grep.
    record = yaml.safe_dump(numbers(score), sort_keys=False, width=float("inf"))
    write_text_atomic(output_dir / f"scorecard_{score.scene}.yaml", record)
    write_text_atomic(output_dir / f"scorecard_{score.scene}.md", table([score], when_and_where=True) + "\n")


def rebuild_index(output_dir: Path) -> str:
    """scorecard.md from every scorecard_N.yaml in `output_dir`, by scene; returns its text."""
    scores, unreadable = [], []
    for path in sorted(output_dir.glob("scorecard_*.yaml")):
        try:
            scores.append(read_scene(path))
        except (OSError, yaml.YAMLError, TypeError, ValueError) as error:
            # One bad file (an edit, another version's format) must not hide the other scenes.
            unreadable.append(f"{path.name}: unreadable ({error})")
    scores.sort(key=lambda s: s.scene)
    text = "\n".join([
        "# Demo scorecard", "",
        f"The latest run of each scene scored in this folder (from its scorecard_N.yaml; index rebuilt "
        f"{local_time(datetime.now())}).", "",
        table(scores, when_and_where=True), *unreadable]) + "\n"
    write_text_atomic(output_dir / INDEX, text)
    return text
