"""Geometric point-cloud primitives for the core's unit tests: a plane grid, a box surface.

Whole tabletop scenes (furniture, catalogue objects, the camera and its haze) are
rendered by pr2_sim.analytic, which reads the scene files and the object catalogue.
"""
from __future__ import annotations

import numpy as np

from .cloud import Cloud


def plane_grid(x_range, y_range, z: float, spacing: float, colour=(77, 77, 77)) -> Cloud:
    """A horizontal rectangle of points on a regular grid."""
    xs = np.arange(x_range[0], x_range[1] + spacing / 2, spacing)
    ys = np.arange(y_range[0], y_range[1] + spacing / 2, spacing)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    xyz = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)
    return Cloud(xyz.astype(np.float32), np.broadcast_to(np.asarray(colour, np.uint8), xyz.shape))


def box_surface(centre, size, spacing: float, face_colours=None, yaw: float = 0.0) -> Cloud:
    """Points on a box's top and four sides (not its bottom) on a regular grid.

    ``face_colours``: six RGB triples for the faces -x, +x, -y, +y, -z (unused), +z.
    """
    face_colours = face_colours or [(200, 40, 40), (40, 200, 40), (40, 40, 200),
                                    (200, 200, 40), (0, 0, 0), (200, 40, 200)]
    half = np.asarray(size, np.float64) / 2
    parts, colours = [], []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        grids = [np.arange(-half[a], half[a] + spacing / 2, spacing) for a in others]
        g0, g1 = np.meshgrid(*grids, indexing="ij")
        for sign_index, sign in enumerate((-1.0, 1.0)):
            if axis == 2 and sign < 0:
                continue  # the bottom rests on the table
            face = np.empty((g0.size, 3))
            face[:, axis] = sign * half[axis]
            face[:, others[0]] = g0.ravel()
            face[:, others[1]] = g1.ravel()
            parts.append(face)
            colours.append(np.broadcast_to(np.asarray(face_colours[2 * axis + sign_index]),
                                           face.shape))
    xyz = np.concatenate(parts)
    c, s = np.cos(yaw), np.sin(yaw)
    xyz = xyz @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) + np.asarray(centre)
    # Edge points are shared by two faces: keep one copy of each.
    _, first = np.unique(np.round(xyz / (spacing / 4)).astype(np.int64), axis=0, return_index=True)
    first.sort()
    return Cloud(xyz[first].astype(np.float32), np.concatenate(colours)[first].astype(np.uint8))
