"""The one point-cloud type shared by the simulator, the perception core and the nodes."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The colour given to points of a cloud that has none (a grey that no histogram favours).
DEFAULT_GREY = (128, 128, 128)


@dataclass(frozen=True)
class Cloud:
    """An unorganised XYZRGB cloud: ``xyz`` (N, 3) float32 metres, ``rgb`` (N, 3) uint8.

    ``weight`` (N,) float32, optional: how many raw camera points each point
    stands for. The voxel grid sets it, so that a centroid taken after
    downsampling is still the mean of the camera's points (a voxel grid
    weights surfaces by area, the camera by pixels: on a tall box seen from
    above the two means differ by 3 cm). None means one point each.
    """

    xyz: np.ndarray
    rgb: np.ndarray
    weight: np.ndarray | None = None

    def __post_init__(self):
        xyz = np.ascontiguousarray(self.xyz, dtype=np.float32)
        rgb = np.ascontiguousarray(self.rgb, dtype=np.uint8)
        if xyz.ndim != 2 or xyz.shape[1] != 3:
            raise ValueError(f"Cloud.xyz must have shape (N, 3), got {xyz.shape}")
        if rgb.shape != xyz.shape:
            raise ValueError(
                f"Cloud.rgb must match xyz's shape {xyz.shape}, got {rgb.shape}"
            )
        object.__setattr__(self, "xyz", xyz)
        object.__setattr__(self, "rgb", rgb)
        if self.weight is not None:
            weight = np.ascontiguousarray(self.weight, dtype=np.float32)
            if weight.shape != (len(xyz),):
                raise ValueError(f"Cloud.weight must have shape ({len(xyz)},), got {weight.shape}")
            object.__setattr__(self, "weight", weight)

    def __len__(self) -> int:
        return len(self.xyz)

    def select(self, index) -> "Cloud":
        """The sub-cloud picked by a boolean mask or an index array."""
        if isinstance(index, slice):
            return Cloud(self.xyz[index], self.rgb[index],
                         None if self.weight is None else self.weight[index])
        index = np.asarray(index)
        if index.dtype == bool:
            if index.shape != (len(self),):
                raise IndexError(
                    f"boolean mask must have shape ({len(self)},), got {index.shape}"
                )
            # take() with the mask's indices is several times faster than
            # boolean indexing of (N, 3) arrays.
            index = np.flatnonzero(index)
        return Cloud(self.xyz.take(index, axis=0), self.rgb.take(index, axis=0),
                     None if self.weight is None else self.weight.take(index))

    def weights(self) -> np.ndarray:
        """``weight``, or ones when the points are raw camera points."""
        return np.ones(len(self), np.float32) if self.weight is None else self.weight

    def centroid(self) -> np.ndarray:
        """Mean position of the camera points this cloud stands for (see ``weight``)."""
        if len(self) == 0:
            raise ValueError("the centroid of an empty cloud is undefined")
        if self.weight is None:
            return self.xyz.mean(axis=0, dtype=np.float64)
        return np.average(self.xyz, axis=0, weights=self.weight.astype(np.float64))

    @staticmethod
    def empty() -> "Cloud":
        return Cloud(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8))

    @staticmethod
    def concatenate(clouds) -> "Cloud":
        clouds = list(clouds)
        if not clouds:
            return Cloud.empty()
        weighted = any(c.weight is not None for c in clouds)
        return Cloud(
            np.concatenate([c.xyz for c in clouds]), np.concatenate([c.rgb for c in clouds]),
            np.concatenate([c.weights() for c in clouds]) if weighted else None,
        )
