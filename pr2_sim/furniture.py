"""The furniture of the task: tables and the two dropboxes (bins), with the reference numbers.

A layout is the furniture a scene stands on: ``tabletop`` (front table, two side tables
with a dropbox each, the three test scenes) and ``twin_table`` (the challenge's big
U-shaped table, objects on its three sides).

A bin describes its walls as boxes in its own frame (``Bin.boxes``), so the MuJoCo world
(pr2_sim.world) and the analytic renderer (pr2_sim.analytic) build the same bins.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TABLE_GREY = (0.3, 0.3, 0.3, 1.0)
FLOOR_GREY = (0.18, 0.18, 0.18, 1.0)

FurnitureBox = tuple[str, tuple[float, float, float], tuple[float, float, float]]
"""(geom name, half size, centre) of one box of a piece, in the piece's own frame."""


@dataclass(frozen=True)
class Table:
    """A table: one or more rectangular tops at ``height``, placed at (x, y, yaw) on the floor.

    ``tops`` are (x_min, x_max, y_min, y_max) rectangles in the table's own frame.
    """

    name: str
    tops: tuple[tuple[float, float, float, float], ...]
    height: float
    x: float
    y: float
    yaw: float
    rgba: tuple[float, float, float, float] = TABLE_GREY

    @staticmethod
    def rectangle(name: str, size: tuple[float, float, float], x: float, y: float,
                  yaw: float) -> "Table":
        sx, sy, sz = size
        return Table(name, ((-sx / 2, sx / 2, -sy / 2, sy / 2),), sz, x, y, yaw)

    def to_local(self, points_xy: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        shifted = np.atleast_2d(points_xy) - np.array([self.x, self.y])
        return shifted @ np.array([[c, -s], [s, c]])

    def covers(self, points_xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether each (x, y) world point lies over one of the tops (shrunk by ``margin``)."""
        local = self.to_local(points_xy)
        inside = np.zeros(len(local), dtype=bool)
        for x0, x1, y0, y1 in self.tops:
            inside |= ((local[:, 0] >= x0 + margin) & (local[:, 0] <= x1 - margin)
                       & (local[:, 1] >= y0 + margin) & (local[:, 1] <= y1 - margin))
        return inside


@dataclass(frozen=True)
class Bin:
    """An open-top bin: ``size`` (x, y, z) in its own frame, bottom centre at ``position``."""

    name: str
    group: str
    arm: str
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    yaw: float
    rgba: tuple[float, float, float, float]
    wall: float = 0.01

    def contains(self, point, margin: float = 0.0, above_rim: float = 0.15) -> bool:
        """Whether a world point is within the bin's walls, above its floor and at most
        ``above_rim`` over the rim (objects piled in a full bin may stick out)."""
        p = np.asarray(point, dtype=float) - np.asarray(self.position)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        local_x = c * p[0] + s * p[1]
        local_y = -s * p[0] + c * p[1]
        hx, hy = self.size[0] / 2 - margin, self.size[1] / 2 - margin
        return bool(abs(local_x) <= hx and abs(local_y) <= hy and -0.01 <= p[2] <= self.size[2] + above_rim)

    @property
    def rim_height(self) -> float:
        return self.position[2] + self.size[2]

    def boxes(self) -> list[FurnitureBox]:
        """Floor and four walls (named ``dropbox_<bin>_floor``, ``..._wall<i>``); the frame's
        origin is the bottom centre."""
        sx, sy, sz = self.size
        w = self.wall
        prefix = f"dropbox_{self.name}"
        return [(f"{prefix}_floor", (sx / 2, sy / 2, w / 2), (0, 0, w / 2)),
                (f"{prefix}_wall1", (w / 2, sy / 2, sz / 2), (sx / 2 - w / 2, 0, sz / 2)),
                (f"{prefix}_wall2", (w / 2, sy / 2, sz / 2), (-sx / 2 + w / 2, 0, sz / 2)),
                (f"{prefix}_wall3", (sx / 2, w / 2, sz / 2), (0, sy / 2 - w / 2, sz / 2)),
                (f"{prefix}_wall4", (sx / 2, w / 2, sz / 2), (0, -sy / 2 + w / 2, sz / 2))]


@dataclass(frozen=True)
class Layout:
    name: str
    tables: tuple[Table, ...]
    dropboxes: tuple[Bin, ...]
    work_table: str
    """The table random scenes are generated on."""

    def table(self, name: str) -> Table:
        return next(t for t in self.tables if t.name == name)

    def dropbox_for_arm(self, arm: str) -> Bin | None:
        return next((b for b in self.dropboxes if b.arm == arm), None)


SHORT_TABLE = (0.54, 0.914, 0.61)
DROPBOX_SIZE = (0.3, 0.6, 0.2)
DROPBOX_YAW = -1.569
RED = (0.7, 0.0, 0.2, 1.0)
TEAL = (0.0, 0.7, 0.7, 1.0)

TABLETOP = Layout(
    name="tabletop",
    tables=(
        Table.rectangle("front_table", SHORT_TABLE, 0.6, 0.0, 0.0),
        Table.rectangle("left_table", SHORT_TABLE, 0.0, 0.7, 1.57),
        Table.rectangle("right_table", SHORT_TABLE, 0.0, -0.7, 1.57),
    ),
    dropboxes=(
        Bin("left", "red", "left", DROPBOX_SIZE, (0.0, 0.71, 0.605), DROPBOX_YAW, RED),
        Bin("right", "green", "right", DROPBOX_SIZE, (0.0, -0.71, 0.605), DROPBOX_YAW, TEAL),
    ),
    work_table="front_table",
)

# The challenge's twin table: 1.75 x 2.5 x 0.825 m, bounds x -0.5..1.25, y -1.25..1.25 in its
# own frame, turned round (yaw pi) at (0.6, 0). It is U-shaped so the robot stands in the
# opening: a front top across the full width and two wings along the robot's sides.
TWIN_TABLE_HEIGHT = 0.825
TWIN_TABLE = Layout(
    name="twin_table",
    tables=(
        Table("twin_table",
              ((-0.5, 0.15, -1.25, 1.25),      # front top (world x 0.45..1.1)
               (0.15, 1.25, 0.75, 1.25),       # wing on the robot's right (world y < 0)
               (0.15, 1.25, -1.25, -0.75)),    # wing on the robot's left (world y > 0)
              TWIN_TABLE_HEIGHT, 0.6, 0.0, 3.14),
    ),
    dropboxes=(
        Bin("left", "red", "left", DROPBOX_SIZE, (-0.2, 1.0, TWIN_TABLE_HEIGHT), DROPBOX_YAW, RED),
        Bin("right", "green", "right", DROPBOX_SIZE, (-0.2, -1.0, TWIN_TABLE_HEIGHT), DROPBOX_YAW, TEAL),
    ),
    work_table="twin_table",
)

LAYOUTS = {layout.name: layout for layout in (TABLETOP, TWIN_TABLE)}


def layout(name: str) -> Layout:
    try:
        return LAYOUTS[name]
    except KeyError:
        raise ValueError(f"unknown furniture layout {name!r}; known: {sorted(LAYOUTS)}") from None
