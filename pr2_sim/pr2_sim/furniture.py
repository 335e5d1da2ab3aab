"""The furniture of the task: tables and the two dropboxes (bins), with the reference numbers.

A layout is the furniture a scene stands on: ``tabletop`` (front table, two side tables
with a dropbox each, the three test scenes) and ``twin_table`` (the course's challenge
world: one big stepped table around the robot, objects on its two wings at two heights,
and three robot bases on the floor far away as clutter).

A bin describes its walls as boxes in its own frame (``Bin.boxes``), so the MuJoCo world
(pr2_sim.world) and the analytic renderer (pr2_sim.analytic) build the same bins.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

TABLE_GREY = (0.3, 0.3, 0.3, 1.0)
FLOOR_GREY = (0.18, 0.18, 0.18, 1.0)

FurnitureBox = tuple[str, tuple[float, float, float], tuple[float, float, float]]
"""(geom name, half size, centre) of one box of a piece, in the piece's own frame."""


# MuJoCo has no elliptic cylinder: an elliptic solid is a polygon prism (a convex mesh).
# Its vertices at equal steps of the ellipse's parameter lie on the ellipse; between them a
# chord sags at most a * step^2 / 8 (at the ends of the major axis a): 0.16 mm for the
# twin table's 0.5 m semi-axis with 128 vertices.
ELLIPSE_VERTICES = 128


@dataclass(frozen=True)
class Solid:
    """One solid of a table, in the table's frame: a box or a vertical cylinder, elliptic
    where its two semi-axes differ. ``centre`` and ``half`` are its (x, y) centre and half
    sizes (the semi-axes of a cylinder); it spans heights ``z0`` .. ``z1``."""

    name: str
    shape: Literal["box", "cylinder"]
    centre: tuple[float, float]
    half: tuple[float, float]
    z0: float
    z1: float

    def __post_init__(self):
        if self.shape not in ("box", "cylinder"):
            raise ValueError(f"solid {self.name!r}: shape {self.shape!r} is not 'box' or 'cylinder'")
        if min(self.half) <= 0 or self.z1 <= self.z0:
            raise ValueError(f"solid {self.name!r}: needs positive half sizes and z1 > z0")

    @property
    def is_elliptic(self) -> bool:
        return self.shape == "cylinder" and self.half[0] != self.half[1]

    def outline(self, vertices: int = ELLIPSE_VERTICES) -> np.ndarray:
        """(vertices, 2) points of a cylinder's cross-section, centred on the origin: a
        polygon inscribed in the ellipse."""
        angle = np.arange(vertices) * (2 * np.pi / vertices)
        return np.stack([self.half[0] * np.cos(angle), self.half[1] * np.sin(angle)], axis=1)


@dataclass(frozen=True)
class Table:
    """A table: one or more rectangular tops, placed at (x, y, yaw) on the floor.

    ``tops`` are (x_min, x_max, y_min, y_max) rectangles in the table's own frame, all at
    ``height`` unless ``top_heights`` gives each its own (a stepped table; ``height`` is
    then the highest). Tops may overlap: where they do, a higher top lies over a lower one
    (a step reaching under an upper slab, or a shelf under an overhang). ``solids``, when
    given, are what the table is built of (slabs, supports, pedestals); otherwise each top is
    a 4 cm slab standing on four legs.
    """

    name: str
    tops: tuple[tuple[float, float, float, float], ...]
    height: float
    x: float
    y: float
    yaw: float
    rgba: tuple[float, float, float, float] = TABLE_GREY
    top_heights: tuple[float, ...] | None = None
    solids: tuple[Solid, ...] = ()

    def __post_init__(self):
        if self.top_heights is not None and (len(self.top_heights) != len(self.tops)
                                             or max(self.top_heights) != self.height):
            raise ValueError(f"table {self.name!r}: top_heights needs one height per top, "
                             f"the highest equal to height {self.height}")

    @property
    def heights(self) -> tuple[float, ...]:
        """The height of each top, in the order of ``tops``."""
        return self.top_heights if self.top_heights is not None else (self.height,) * len(self.tops)

    @staticmethod
    def rectangle(name: str, size: tuple[float, float, float], x: float, y: float,
                  yaw: float) -> "Table":
        sx, sy, sz = size
        return Table(name, ((-sx / 2, sx / 2, -sy / 2, sy / 2),), sz, x, y, yaw)

    def to_local(self, points_xy: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        shifted = np.atleast_2d(points_xy) - np.array([self.x, self.y])
        return shifted @ np.array([[c, -s], [s, c]])

    def _inside_tops(self, points_xy: np.ndarray, margin: float) -> np.ndarray:
        """(N, tops) whether each (x, y) world point lies over each top (shrunk by ``margin``)."""
        local = self.to_local(points_xy)[:, :, None]
        x0, x1, y0, y1 = np.asarray(self.tops, dtype=float).T
        return ((local[:, 0] >= x0 + margin) & (local[:, 0] <= x1 - margin)
                & (local[:, 1] >= y0 + margin) & (local[:, 1] <= y1 - margin))

    def covers(self, points_xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether each (x, y) world point lies over one of the tops (shrunk by ``margin``)."""
        return self._inside_tops(points_xy, margin).any(axis=1)

    def height_at(self, points_xy: np.ndarray, below: float | np.ndarray | None = None) -> np.ndarray:
        """The surface height under each (x, y) world point: the highest top over it, or,
        with ``below``, the highest top not above ``below`` (per point or one for all): the
        surface under a point at that height, a lower step under an overhang. NaN where
        there is none."""
        heights = np.where(self._inside_tops(points_xy, 0.0), np.asarray(self.heights), -np.inf)
        if below is not None:
            heights = np.where(heights <= np.reshape(below, (-1, 1)), heights, -np.inf)
        highest = heights.max(axis=1)
        return np.where(np.isfinite(highest), highest, np.nan)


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
class FloorClutter:
    """A cylinder standing on the floor (a robot base, a bin): something the camera may see
    that is not on a table and must not be taken for an object."""

    name: str
    x: float
    y: float
    radius: float
    height: float
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Layout:
    name: str
    tables: tuple[Table, ...]
    dropboxes: tuple[Bin, ...]
    work_table: str
    """The table random scenes are generated on."""
    clutter: tuple[FloorClutter, ...] = ()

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

# The course's challenge world (its challenge.world): one twin table at (0.6, 0), turned
# round (the course's yaw 3.14 is its half turn to two decimals; with pi the table's frame
# maps the facts' world rectangles exactly), with six horizontal surfaces at three heights.
# Tops and solids are written in world coordinates (reference/tabletop-facts.md) and turned
# into the table's frame (local x = 0.6 - world x, local y = -world y). Lower steps reach
# under the upper slabs: each upper slab overhangs its lower step, held by an elliptic
# support set back underneath.
TWIN_TABLE_X = 0.6
TWIN_TABLE_HEIGHT = 0.825


def _twin_local(x: tuple[float, float], y: tuple[float, float]) -> tuple[float, float, float, float]:
    """A world rectangle (x range, y range) in the turned-round twin table's frame."""
    return (TWIN_TABLE_X - x[1], TWIN_TABLE_X - x[0], -y[1], -y[0])


# name: (world x range, world y range, top z)
TWIN_TABLE_SURFACES = {
    "centre_upper": ((0.60, 1.10), (-0.50, 0.50), 0.825),
    "centre_front_step": ((0.35, 0.85), (-0.50, 0.50), 0.556),
    "left_lower": ((-0.65, 0.35), (0.50, 1.00), 0.55),
    "left_upper": ((-0.65, 0.35), (0.75, 1.25), 0.825),
    "right_lower": ((-0.65, 0.35), (-1.00, -0.50), 0.55),
    "right_upper": ((-0.65, 0.35), (-1.25, -0.75), 0.825),
}
# name: (shape, world (x, y) centre, half sizes or semi-axes (x, y), z range)
TWIN_TABLE_SOLIDS = {
    "left_lower_slab": ("box", (-0.15, 0.75), (0.5, 0.25), (0.45, 0.55)),
    "right_lower_slab": ("box", (-0.15, -0.75), (0.5, 0.25), (0.45, 0.55)),
    "left_upper_slab": ("box", (-0.15, 1.0), (0.5, 0.25), (0.775, 0.825)),
    "right_upper_slab": ("box", (-0.15, -1.0), (0.5, 0.25), (0.775, 0.825)),
    "left_support": ("cylinder", (-0.15, 0.95), (0.5, 0.05), (0.50, 0.80)),
    "right_support": ("cylinder", (-0.15, -0.95), (0.5, 0.05), (0.50, 0.80)),
    "centre_front_step": ("box", (0.60, 0.0), (0.25, 0.5), (0.456, 0.556)),
    "centre_upper_slab": ("box", (0.85, 0.0), (0.25, 0.5), (0.775, 0.825)),
    "centre_support": ("cylinder", (0.80, 0.0), (0.05, 0.5), (0.50, 0.80)),
    "centre_pedestal": ("cylinder", (0.60, 0.0), (0.10, 0.10), (0.0, 0.50)),
    "left_pedestal": ("cylinder", (-0.15, 0.75), (0.10, 0.10), (0.0, 0.50)),
    "right_pedestal": ("cylinder", (-0.15, -0.75), (0.10, 0.10), (0.0, 0.50)),
}
# The iRobot Create bases of the course's world: 0.33 m across, 7 cm high, dark grey.
CREATE_RADIUS, CREATE_HEIGHT = 0.165, 0.07
CREATE_GREY = (0.25, 0.25, 0.25, 1.0)
# The course's world has no bins; the project's pick-place variant puts two on the centre
# block's front step (x 0.35 .. 0.60, z 0.556), either side of the centre line against the
# upper block's riser: the one surface in front of the robot, in both arms' easy reach, and
# outside config/perception_challenge.yaml's crop (the camera turned to a wing sees their
# edge). On the centre top the 0.27 m higher carry put every pick out of reach.
CHALLENGE_BIN_SIZE = (0.22, 0.42, 0.15)
TWIN_TABLE = Layout(
    name="twin_table",
    tables=(
        Table("twin_table", tuple(_twin_local(x, y) for x, y, _ in TWIN_TABLE_SURFACES.values()),
              TWIN_TABLE_HEIGHT, TWIN_TABLE_X, 0.0, math.pi,
              top_heights=tuple(z for _, _, z in TWIN_TABLE_SURFACES.values()),
              # turned round, a solid's centre and its x/y half sizes swap nothing but signs
              solids=tuple(Solid(name, shape, (TWIN_TABLE_X - cx, -cy), half, *z)
                           for name, (shape, (cx, cy), half, z) in TWIN_TABLE_SOLIDS.items())),
    ),
    dropboxes=(
        Bin("left", "red", "left", CHALLENGE_BIN_SIZE, (0.475, 0.25, 0.556), 0.0, RED),
        Bin("right", "green", "right", CHALLENGE_BIN_SIZE, (0.475, -0.25, 0.556), 0.0, TEAL),
    ),
    work_table="twin_table",
    clutter=tuple(FloorClutter(f"create_{i}", x, y, CREATE_RADIUS, CREATE_HEIGHT, CREATE_GREY)
                  for i, (x, y) in enumerate(((1.52, 3.26), (-1.42, 2.22), (3.03, -3.44)))),
)

LAYOUTS = {layout.name: layout for layout in (TABLETOP, TWIN_TABLE)}


def layout(name: str) -> Layout:
    try:
        return LAYOUTS[name]
    except KeyError:
        raise ValueError(f"unknown furniture layout {name!r}; known: {sorted(LAYOUTS)}") from None
