"""Object features: colour histograms + surface-normal histograms.

The feature vector of a cluster is the concatenation of

* one histogram per colour channel (HSV by default, ``colour_bins`` each; H, S
  and V are each binned over [0, 1]), of the colours after ``colour_normalisation``
  (none by default, the course's features), and
* one histogram per normal component (nx, ny, nz, ``normal_bins`` each,
  binned over [-1, 1]: a unit normal's components live there; the course
  code's (0, 256) range put every normal into the first bin or two), of the
  normals turned about the vertical to the view's heading (:func:`view_turn`),
  so that an object seen by a robot turned towards a side table has the histograms it
  has in front of the robot, and
* the cluster's size (:func:`shape_features`, :data:`SHAPE_LENGTH` values, metres): the
  extents of its points along their three principal axes. The SVC does not
  see them (a partly hidden object looks smaller, not different); the open-set test of
  :mod:`.classifier` does: a mug is not glue-sized whatever its colours.

Every histogram is divided by the number of points, so it is a distribution
and a cluster's point count does not change the vector. The whole
computation is described by a :class:`FeatureConfig`, which is stored with a
trained model so a model is never fed features computed differently.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numba import njit

from .checks import check_cloud, check_float, check_int
from .cloud import Cloud
from .neighbours import radius_normals

# Bump when the feature computation changes in a way the fields below do not
# describe; a model trained with another version is then refused.
# Version 2: normals from every point within normal_radius (was: Open3D's up-to-30 nearest).
# Version 3: the cluster's size appended (shape_features).
# Version 4: the normals turned to the view's heading before their histograms.
FEATURE_VERSION = 4
SHAPE_LENGTH = 3
# The share of points left out at either end of each axis by shape_features: a cluster
# that survived the filter still carries a few haze points beside it.
SHAPE_TRIM = 0.02
# Extents below this (m) are read as this: below the sensor's resolution, and the
# open-set test compares logarithms.
MIN_EXTENT = 0.002
COLOUR_SPACES = ("hsv", "rgb")
# How a cluster's colours are normalised before their histograms (see normalise_colours):
#   none                   the colours as sensed (the course's features)
#   grey_world             per-channel gains that make the cluster's mean colour grey:
#                          removes a colour cast of the light or the white balance
#   grey_world_brightness  the same gains scaled so the mean is mid-grey: also removes the
#                          light's intensity and the exposure
#   chromaticity           grey_world, then histograms of r = R/(R+G+B), g = G/(R+G+B) and
#                          of the brightness relative to the cluster's mean, over [0, 2]
COLOUR_NORMALISATIONS = ("none", "grey_world", "grey_world_brightness", "chromaticity")
MID_GREY = 127.5


@dataclass(frozen=True)
class FeatureConfig:
    """How a feature vector is computed (stored with, and checked against, a trained model).

    ``normal_radius`` is the neighbourhood of the normal estimate: every point
    within that many metres.
    """

    colour_space: str = "hsv"
    colour_bins: int = 32
    normal_bins: int = 32
    normal_radius: float = 0.0125
    use_normals: bool = True
    version: int = FEATURE_VERSION
    # Last among the fields, with the course's behaviour as its default: a model file
    # written before it existed reads as "none", which is what it was trained with.
    colour_normalisation: str = "none"

    def __post_init__(self):
        if self.colour_space not in COLOUR_SPACES:
            raise ValueError(
                f"colour_space must be one of {COLOUR_SPACES}, got {self.colour_space!r}"
            )
        if self.colour_normalisation not in COLOUR_NORMALISATIONS:
            raise ValueError(f"colour_normalisation must be one of {COLOUR_NORMALISATIONS}, "
                             f"got {self.colour_normalisation!r}")
        check_int(self.colour_bins, "colour_bins", 2, 256)
        check_int(self.normal_bins, "normal_bins", 2, 256)
        check_float(self.normal_radius, "normal_radius", 0.0, 1.0, low_open=True)
        if not isinstance(self.use_normals, bool):
            raise ValueError(f"use_normals must be a bool, got {self.use_normals!r}")
        check_int(self.version, "version", 1)

    @property
    def appearance_length(self) -> int:
        """Number of histogram entries (colour, then normals): what the SVC classifies."""
        return 3 * self.colour_bins + (3 * self.normal_bins if self.use_normals else 0)

    @property
    def length(self) -> int:
        """Number of entries of a feature vector: the histograms, then the size."""
        return self.appearance_length + SHAPE_LENGTH

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> "FeatureConfig":
        if values.get("version") != FEATURE_VERSION:
            raise ValueError(
                f"features of version {values.get('version')!r}; this code computes version "
                f"{FEATURE_VERSION} (surface normals from every point within normal_radius, "
                "turned to the view's heading; the cluster's size appended): retrain the "
                "model (capture_features --train)")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown FeatureConfig fields {unknown}; known: {sorted(known)}")
        return cls(**values)

    def differences(self, other: "FeatureConfig") -> dict[str, tuple]:
        """``{field: (self's value, other's value)}`` for every field that differs."""
        mine, theirs = self.to_dict(), other.to_dict()
        return {k: (mine[k], theirs[k]) for k in mine if mine[k] != theirs[k]}


def rgb_to_hsv(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 RGB to (N, 3) float HSV, every channel in [0, 1] (hue 0 for greys)."""
    rgb = np.asarray(rgb, np.float32) / 255.0
    maximum = rgb.max(axis=1)
    minimum = rgb.min(axis=1)
    chroma = maximum - minimum
    safe_chroma = np.where(chroma > 0, chroma, 1.0)
    r, g, b = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    hue = np.where(
        maximum == r,
        ((g - b) / safe_chroma) % 6.0,
        np.where(maximum == g, (b - r) / safe_chroma + 2.0, (r - g) / safe_chroma + 4.0),
    )
    hue = np.where(chroma > 0, hue / 6.0, 0.0)
    saturation = np.where(maximum > 0, chroma / np.where(maximum > 0, maximum, 1.0), 0.0)
    return np.stack([hue, saturation, maximum], axis=1)


def estimate_normals(cloud: Cloud, radius: float, viewpoint=None) -> np.ndarray:
    """Unit surface normals (N, 3) float32 from a local PCA of each point's neighbourhood.

    The neighbourhood is every point within ``radius`` (see :mod:`.neighbours`). With
    ``viewpoint`` (the sensor position, in the cloud's frame) each normal is flipped to
    face it, as PCL does; without one the sign is arbitrary, so always pass one for
    features.
    """
    check_cloud(cloud)
    radius = check_float(radius, "radius", 0.0, 10.0, low_open=True)
    if viewpoint is not None:
        viewpoint = np.asarray(viewpoint, np.float64)
        if viewpoint.shape != (3,) or not np.isfinite(viewpoint).all():
            raise ValueError(f"viewpoint must be a finite 3-vector, got {viewpoint!r}")
    return radius_normals(cloud.xyz, radius, viewpoint)


def view_turn(xyz: np.ndarray, viewpoint) -> tuple[float, float]:
    """``(cos, sin)`` of the turn about the vertical that brings the horizontal direction
    from the centroid of the points ``xyz`` (a z-up frame) to ``viewpoint`` onto -x: the
    direction the captures' camera looks at an object from. The components of a normal in
    the frame itself say which way the robot faced as much as what the object is (a box's
    front face is -x in front of the robot and +y on a table to its right); turned to the
    view they describe only what the sensor sees. A turn about the vertical keeps nz, and
    the histograms of an object in front of the robot change by the few degrees of its
    bearing. Straight above a cluster the heading is undefined and the turn follows the
    centroid's small offsets: a turn about the vertical like an object's own yaw, which
    the captures' random yaws cover."""
    offset = np.asarray(viewpoint, np.float64)[:2] - np.asarray(xyz, np.float64).mean(axis=0)[:2]
    turn = np.pi - np.arctan2(offset[1], offset[0])
    return float(np.cos(turn)), float(np.sin(turn))


@njit(cache=True, nogil=True)
def _turned_normal_counts(normals, c, s, bins):
    """(3 * bins,) int64 histograms of nx, ny and nz over [-1, 1] of (N, 3) float32
    ``normals`` turned about the vertical by (``c``, ``s``) = (cos, sin): each normal turned
    in float64 and stored as float32, then binned in float32 as :func:`_histograms` bins a
    float32 array, in one compiled pass (test/reference.py holds the NumPy formulation)."""
    counts = np.zeros(3 * bins, np.int64)
    low, scale = np.float32(-1.0), np.float32(bins / 2.0)
    for i in range(normals.shape[0]):
        nx, ny = np.float64(normals[i, 0]), np.float64(normals[i, 1])
        turned = (np.float32(c * nx - s * ny), np.float32(s * nx + c * ny), normals[i, 2])
        for axis in range(3):
            index = np.int64(np.floor((turned[axis] - low) * scale))
            counts[axis * bins + min(max(index, 0), bins - 1)] += 1
    return counts


def _histograms(values: np.ndarray, bins: int, low: float, high: float) -> np.ndarray:
    """Per-column histograms of (N, C) ``values`` over [low, high], concatenated, each / N."""
    n, columns = values.shape
    index = np.floor((values - low) * (bins / (high - low))).astype(np.int64)
    np.clip(index, 0, bins - 1, out=index)
    index += np.arange(columns) * bins
    return np.bincount(index.ravel(), minlength=columns * bins) / float(n)


def normalise_colours(rgb: np.ndarray, method: str) -> np.ndarray:
    """(N, 3) uint8 colours with the per-cloud gains of ``method`` (see
    COLOUR_NORMALISATIONS; "chromaticity" applies grey_world's here). A colour cast or a
    change of brightness multiplies each channel of every point by one factor (von Kries's
    model of a change of illuminant); dividing by the cloud's own channel means undoes it
    whatever the factors were. Channels at 0 in the whole cloud stay 0."""
    if method == "none":
        return rgb
    values = np.asarray(rgb, np.float32).reshape(-1, 3)
    return np.clip(np.rint(values * colour_gains(values, method)), 0, 255).astype(np.uint8)


def colour_gains(values: np.ndarray, method: str) -> np.ndarray:
    """(3,) float32: the per-channel gains of ``method`` for (N, 3) float32 colours (see
    :func:`normalise_colours`)."""
    if method not in COLOUR_NORMALISATIONS:
        raise ValueError(f"colour normalisation must be one of {COLOUR_NORMALISATIONS}, "
                         f"got {method!r}")
    if method == "none":
        return np.ones(3, np.float32)
    means = values.mean(axis=0)
    target = MID_GREY if method == "grey_world_brightness" else float(means.mean())
    return np.where(means > 0, target / np.maximum(means, 1e-6), 0.0).astype(np.float32)


def _chromaticity_histograms(rgb: np.ndarray, bins: int) -> np.ndarray:
    values = normalise_colours(rgb, "grey_world").astype(np.float32)
    total = values.sum(axis=1)
    safe = np.where(total > 0, total, 1.0)
    # A black point has no chromaticity: count it as neutral (1/3, 1/3).
    r = np.where(total > 0, values[:, 0] / safe, 1.0 / 3.0)
    g = np.where(total > 0, values[:, 1] / safe, 1.0 / 3.0)
    mean = float(total.mean())
    brightness = total / mean if mean > 0 else np.zeros_like(total)
    return np.concatenate([_histograms(np.stack([r, g], axis=1), bins, 0.0, 1.0),
                           _histograms(brightness[:, None], bins, 0.0, 2.0)])


def colour_histograms(rgb: np.ndarray, config: FeatureConfig) -> np.ndarray:
    bins = config.colour_bins
    if config.colour_normalisation == "chromaticity":
        return _chromaticity_histograms(rgb, bins)
    if config.colour_space != "hsv":
        rgb = normalise_colours(rgb, config.colour_normalisation)
        return _histograms(np.asarray(rgb) / 255.0, bins, 0.0, 1.0)
    rgb = np.ascontiguousarray(rgb, np.uint8).reshape(-1, 3)
    # The gains come from NumPy's float32 means; the kernel applies them as
    # normalise_colours does, in its pass over the colours.
    gains = colour_gains(rgb.astype(np.float32), config.colour_normalisation)
    return _hsv_counts(rgb, gains, bins) / float(len(rgb))


@njit(cache=True, nogil=True)
def _hsv_counts(rgb, gains, bins):
    """(3 * bins,) int64 histograms of H, S and V (each over [0, 1]) of (N, 3) uint8 ``rgb``
    with the channel ``gains`` (3,) float32 applied as :func:`normalise_colours` applies them
    (rounded, then clipped to 0..255): what normalise_colours, :func:`rgb_to_hsv` and
    :func:`_histograms` give, in one compiled pass with the same float32 arithmetic (tested
    equal on all 2^24 colours), without their whole-array intermediates, which take fifteen
    times as long on scene 3's eight clusters."""
    counts = np.zeros(3 * bins, np.int64)
    lowest, highest = np.float32(0.0), np.float32(255.0)
    scale, full = np.float32(bins), np.float32(255.0)
    for i in range(rgb.shape[0]):
        # The normalised channels as normalise_colours stores them (uint8), then in 0..1.
        red = min(max(np.rint(np.float32(rgb[i, 0]) * gains[0]), lowest), highest)
        green = min(max(np.rint(np.float32(rgb[i, 1]) * gains[1]), lowest), highest)
        blue = min(max(np.rint(np.float32(rgb[i, 2]) * gains[2]), lowest), highest)
        r = np.float32(np.uint8(red)) / full
        g = np.float32(np.uint8(green)) / full
        b = np.float32(np.uint8(blue)) / full
        maximum = max(r, max(g, b))
        chroma = maximum - min(r, min(g, b))
        hue = np.float32(0.0)
        if chroma > 0:
            if maximum == r:
                hue = ((g - b) / chroma) % np.float32(6.0)
            elif maximum == g:
                hue = (b - r) / chroma + np.float32(2.0)
            else:
                hue = (r - g) / chroma + np.float32(4.0)
            hue = hue / np.float32(6.0)
        saturation = chroma / maximum if maximum > 0 else np.float32(0.0)
        counts[min(max(np.int64(np.floor(hue * scale)), 0), bins - 1)] += 1
        counts[bins + min(max(np.int64(np.floor(saturation * scale)), 0), bins - 1)] += 1
        counts[2 * bins + min(max(np.int64(np.floor(maximum * scale)), 0), bins - 1)] += 1
    return counts


def normal_histograms(normals: np.ndarray, config: FeatureConfig, turn=(1.0, 0.0)) -> np.ndarray:
    """The histograms of ``normals`` turned about the vertical by ``turn`` ((cos, sin):
    :func:`view_turn`; none by default), each over [-1, 1] / N."""
    normals = np.ascontiguousarray(normals, np.float32)
    counts = _turned_normal_counts(normals, float(turn[0]), float(turn[1]), config.normal_bins)
    return counts / float(len(normals))


def shape_features(xyz: np.ndarray) -> np.ndarray:
    """(SHAPE_LENGTH,) float64, metres: the extents of the points along their three
    principal axes, longest first, each between the SHAPE_TRIM and 1 - SHAPE_TRIM
    quantiles, at least MIN_EXTENT. The axes turn with the object, so an object turned,
    tilted or lying on a face keeps its size, whatever the frame."""
    xyz = np.asarray(xyz, np.float64)
    centred = xyz - xyz.mean(axis=0)
    # eigh sorts its eigenvalues ascending: the last axis is the longest.
    _, axes = np.linalg.eigh(centred.T @ centred)
    # The coordinates along each axis as one contiguous row (a partition along rows is
    # several times faster than along the columns of an (N, 3) array).
    along = np.ascontiguousarray((centred @ axes[:, ::-1]).T)
    low, high = _quantiles(along, SHAPE_TRIM, 1.0 - SHAPE_TRIM)
    return np.maximum(high - low, MIN_EXTENT)


def _quantiles(rows: np.ndarray, *qs: float) -> list[np.ndarray]:
    """``np.quantile(rows, q, axis=1)`` of (C, N) float64 rows (N >= 1) for each q, bit for
    bit (its default: linear interpolation between the two order statistics around
    (N - 1) q), from one partition of each row: np.quantile's generic machinery costs more
    than the partition on a cluster's few thousand points, and shape_features runs on
    every cluster of every frame."""
    last = rows.shape[1] - 1
    positions = [(last * q, min(int(np.floor(last * q)), last)) for q in qs]
    kth = sorted({k for _, below in positions for k in (below, min(below + 1, last))})
    ordered = np.partition(rows, kth, axis=1)
    result = []
    for position, below in positions:
        a, b = ordered[:, below], ordered[:, min(below + 1, last)]
        t = position - np.floor(position)
        # np.quantile's lerp: from the nearer end, so that t 0 and 1 give the ends exactly.
        result.append(a + (b - a) * t if t < 0.5 else b - (b - a) * (1.0 - t))
    return result


def compute_features(cloud: Cloud, config: FeatureConfig, viewpoint=None,
                     normals: np.ndarray | None = None) -> np.ndarray:
    """The feature vector (``config.length``,) float64 of one object's cloud.

    ``normals`` may be passed when already known; otherwise they are
    estimated with the config's neighbourhood and oriented towards
    ``viewpoint`` (see :func:`estimate_normals`). With a ``viewpoint`` their histograms
    are of the normals turned to the view's heading (:func:`view_turn`).
    """
    check_cloud(cloud)
    if not isinstance(config, FeatureConfig):
        raise TypeError(f"config must be a FeatureConfig, got {type(config).__name__}")
    if len(cloud) == 0:
        raise ValueError("cannot compute features of an empty cloud")
    parts = [colour_histograms(cloud.rgb, config)]
    if config.use_normals:
        parts.append(normal_features(cloud, config, viewpoint, normals))
    parts.append(shape_features(cloud.xyz))
    return np.concatenate(parts)


def normal_features(cloud: Cloud, config: FeatureConfig, viewpoint=None,
                    normals: np.ndarray | None = None) -> np.ndarray:
    """The normals' part of :func:`compute_features`: the histograms of the cloud's normals
    (estimated when not given), turned to the view's heading when there is a viewpoint."""
    if normals is None:
        normals = estimate_normals(cloud, config.normal_radius, viewpoint)
    elif np.shape(normals) != cloud.xyz.shape:
        raise ValueError(f"normals must have shape {cloud.xyz.shape}, got {np.shape(normals)}")
    turn = (1.0, 0.0) if viewpoint is None else view_turn(cloud.xyz, viewpoint)
    return normal_histograms(normals, config, turn)
