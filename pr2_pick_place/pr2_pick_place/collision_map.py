"""The collision map: what perception has seen of the world, as a set of voxels.

The course's robot accumulates the tables and objects it sees while it turns into a
voxelised cloud (/pr2/3d_map/points; in ROS 2, where a name token may not start with a digit,
/pr2/collision_map/points) that its motion planner keeps the arm clear of, and
removes the object it is about to pick from it. This is that map, ROS-free: a set of
occupied voxels (integer cell indices, so the same surface seen in many frames stays one
voxel each), in two layers: support surfaces and objects. A voxel counts once it was seen in
``min_hits`` frames: the camera's haze and edge pixels land in a different voxel each frame,
and over the hundreds of frames of a run they would otherwise wrap every object in a halo.
Removing a pick target takes only object voxels, so the table under it stays an obstacle.
"""
from __future__ import annotations

import numpy as np

SURFACES, OBJECTS = "surfaces", "objects"
LAYERS = (SURFACES, OBJECTS)


# A cell (i, j, k) is packed into one int64, 21 bits an axis, so that the unique cells of a
# frame and of the map are a 1-D np.unique (an order of magnitude faster than unique rows).
_AXIS_BITS = 21
_OFFSET = 1 << (_AXIS_BITS - 1)  # cells from -2**20 to 2**20 - 1 an axis: 10 km at 1 cm


def _pack(cells: np.ndarray) -> np.ndarray:
    shifted = cells + _OFFSET
    return (shifted[:, 0] << (2 * _AXIS_BITS)) | (shifted[:, 1] << _AXIS_BITS) | shifted[:, 2]


def _unpack(packed: np.ndarray) -> np.ndarray:
    mask = (1 << _AXIS_BITS) - 1
    return np.stack([packed >> (2 * _AXIS_BITS), (packed >> _AXIS_BITS) & mask, packed & mask],
                    axis=1) - _OFFSET


def unique_cells(cells: np.ndarray, return_inverse: bool = False):
    """``np.unique(cells, axis=0)`` of (M, 3) int64 cells within the packable range, in the
    same (lexicographic) order, optionally with the inverse."""
    packed = _pack(cells)
    if not return_inverse:
        return _unpack(np.unique(packed))
    unique, inverse = np.unique(packed, return_inverse=True)
    return _unpack(unique), inverse


def voxel_keys(xyz: np.ndarray, voxel_size: float) -> np.ndarray:
    """The unique (M, 3) int64 cell indices of the voxels the points fall in; points that are
    not finite, or farther than 2**20 voxels from the origin (no robot's workspace), are left
    out."""
    xyz = np.asarray(xyz, float).reshape(-1, 3)
    cells = np.floor(xyz[np.isfinite(xyz).all(axis=1)] / voxel_size)
    cells = cells[((cells >= -_OFFSET) & (cells < _OFFSET)).all(axis=1)]
    return unique_cells(cells.astype(np.int64))


class CollisionMap:
    """Occupied voxels of the world seen so far (``voxel_size`` metres a side)."""

    def __init__(self, voxel_size: float = 0.01, min_hits: int = 1):
        if not voxel_size > 0:
            raise ValueError(f"voxel_size must be > 0, got {voxel_size}")
        if min_hits < 1:
            raise ValueError(f"min_hits must be >= 1, got {min_hits}")
        self.voxel_size = float(voxel_size)
        self.min_hits = int(min_hits)
        self._cells = {layer: np.empty((0, 3), np.int64) for layer in LAYERS}
        self._hits = {layer: np.empty(0, np.int64) for layer in LAYERS}

    @property
    def keys(self) -> dict[str, np.ndarray]:
        """Each layer's occupied voxels (cells seen in ``min_hits`` frames or more)."""
        return {layer: self._cells[layer][self._hits[layer] >= self.min_hits] for layer in LAYERS}

    def __len__(self) -> int:
        return sum(int((hits >= self.min_hits).sum()) for hits in self._hits.values())

    def add(self, layer: str, xyz: np.ndarray) -> int:
        """Add one frame's points ``xyz`` (world frame) to ``layer``; the number of voxels
        that became occupied."""
        before = int((self._hits[layer] >= self.min_hits).sum())
        cells = np.concatenate([self._cells[layer], voxel_keys(xyz, self.voxel_size)])
        self._cells[layer], inverse = unique_cells(cells, return_inverse=True)
        weights = np.concatenate([self._hits[layer], np.ones(len(cells) - len(self._hits[layer]), np.int64)])
        self._hits[layer] = np.bincount(inverse.reshape(-1), weights=weights).astype(np.int64)
        return int((self._hits[layer] >= self.min_hits).sum()) - before

    def points(self, layer: str | None = None) -> np.ndarray:
        """Occupied voxels' centres (N, 3) float32 of one layer, or of both."""
        keys = self.keys
        cells = np.concatenate([keys[n] for n in LAYERS]) if layer is None else keys[layer]
        return ((cells + 0.5) * self.voxel_size).astype(np.float32)

    def remove_cluster(self, xyz: np.ndarray, margin: int = 2) -> int:
        """Remove an object seen as the points ``xyz`` (its perceived cluster) from the objects
        layer; the number of voxels removed. What goes: the voxels it falls in and their 26
        neighbours (edge pixels smear an outline by about a voxel; the clusterer's tolerance
        keeps other objects further away), and every object voxel in the column of its
        footprint's bounding box, grown by ``margin`` voxels, from its lowest point up (what
        other frames and views saw of it that this one cluster lacks: measured, the sides of
        a 5 cm glue bottle a frame missed reached 2 cm beyond its cluster)."""
        keys = self._cells[OBJECTS]  # seen once or more: a halo voxel may yet become occupied
        cluster = voxel_keys(xyz, self.voxel_size)
        if not len(keys) or not len(cluster):
            return 0
        offsets = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"), -1).reshape(-1, 3)
        grown = unique_cells((cluster[:, None, :] + offsets[None]).reshape(-1, 3))
        low, high = cluster.min(axis=0) - margin, cluster.max(axis=0) + margin
        in_column = (keys[:, :2] >= low[:2]).all(axis=1) & (keys[:, :2] <= high[:2]).all(axis=1) \
            & (keys[:, 2] >= low[2])
        drop = rows_in(keys, grown) | in_column
        removed = int((self._hits[OBJECTS][drop] >= self.min_hits).sum())
        self._cells[OBJECTS], self._hits[OBJECTS] = keys[~drop], self._hits[OBJECTS][~drop]
        return removed


def rows_in(rows: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Which (N, 3) int64 rows are rows of ``table`` (whole-array, as one void key each)."""
    as_void = np.dtype((np.void, 3 * 8))
    return np.isin(np.ascontiguousarray(rows).view(as_void).ravel(),
                   np.ascontiguousarray(table).view(as_void).ravel())
