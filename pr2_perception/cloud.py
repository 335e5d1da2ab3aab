"""The one point-cloud type shared by the simulator, the perception core and the nodes."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Cloud:
    """An unorganised XYZRGB cloud: ``xyz`` (N, 3) float32 metres, ``rgb`` (N, 3) uint8."""

    xyz: np.ndarray
    rgb: np.ndarray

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

    def __len__(self) -> int:
        return len(self.xyz)

    def select(self, index) -> "Cloud":
        """The sub-cloud picked by a boolean mask or an index array."""
        if isinstance(index, slice):
            return Cloud(self.xyz[index], self.rgb[index])
        index = np.asarray(index)
        if index.dtype == bool:
            if index.shape != (len(self),):
                raise IndexError(
                    f"boolean mask must have shape ({len(self)},), got {index.shape}"
                )
            # take() with the mask's indices is several times faster than
            # boolean indexing of (N, 3) arrays.
            index = np.flatnonzero(index)
        return Cloud(self.xyz.take(index, axis=0), self.rgb.take(index, axis=0))

    @staticmethod
    def empty() -> "Cloud":
        return Cloud(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8))

    @staticmethod
    def concatenate(clouds) -> "Cloud":
        clouds = list(clouds)
        if not clouds:
            return Cloud.empty()
        return Cloud(
            np.concatenate([c.xyz for c in clouds]), np.concatenate([c.rgb for c in clouds])
        )
