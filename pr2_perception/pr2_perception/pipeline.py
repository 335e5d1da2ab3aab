"""The tabletop pipeline, shared by the three nodes, ``detect_cloud`` and the training tool.

    filter_scene:   working frame (given, or auto-levelled) -> optional workspace crop ->
                    voxel grid -> voxel outliers -> support surfaces -> points above them
    cluster_objects: Euclidean clustering of the non-table points
    featurise / recognise: feature vector per cluster -> classifier

Why this order: the simulator's input is ~640k world-frame points (the camera
cloud plus a displaced 2 cm voxel copy, the "haze"). Its workspace hint (the
front table's box, ``config/perception.yaml``; real clouds need none) is a
handful of whole-array comparisons and leaves ~150k points; the voxel grid then brings
the table region to ~27k points, one per 5 mm voxel. The outlier filter
counts each voxel's occupied neighbours on that grid (about 2 ms, where the
statistical k-nearest-neighbour filter, still an option, takes ~25 ms and
would be the costliest stage). It runs before the surface
search, so the haze just above the table and around the objects is removed
rather than being left in the objects' clusters. Measured numbers are in
``bench/bench_core.py``.

Parameters are grouped per node (``FilterParams``, ``ClusterParams``,
``ClassifierParams``); every field is a ROS parameter of that node, and the
field holds its only default, with its description and valid range in the
field's metadata, so the nodes declare them with descriptors straight from
here (:func:`parameter_specs`, :func:`parameter_group`).
"""
from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .checks import check_cloud, check_float, check_int, check_interval
from .cloud import Cloud
from .features import COLOUR_NORMALISATIONS, COLOUR_SPACES, FeatureConfig, compute_features
from .filters import (crop_box, remove_statistical_outliers, remove_voxel_outliers, voxel_downsample,
                      voxel_cells)
from .frames import (Levelling, auto_level, check_transform, is_identity, transform_cloud,
                     transform_points)
from .segmentation import euclidean_clusters
from .support import Surface, find_surfaces, points_above, without_object_tops

# The PR2 torso camera in the world frame (reference facts); normals are
# oriented towards it.
DEFAULT_VIEWPOINT = (0.015, 0.022, 1.39)
NODE_NAMES = ("filter_node", "cluster_node", "classifier_node")
OUTLIER_METHODS = ("voxel", "statistical")
# The crop_* range: an axis left at it is not cropped (the workspace hint is optional).
NO_WORKSPACE = (-100.0, 100.0)
# Points farther than this from the working frame's origin (m) are corrupted, not seen.
MAX_DISTANCE = 1000.0


def _param(default, description: str, low=None, high=None):
    meta = {"description": description, "range": (low, high)}
    if isinstance(default, (list, tuple)):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


class _NodeParams:
    """Shared behaviour of the per-node parameter groups."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            low, high = f.metadata["range"]
            if isinstance(f.default, bool):
                if not isinstance(value, bool):
                    raise ValueError(f"{f.name} must be true or false, got {value!r}")
            elif isinstance(f.default, int):
                object.__setattr__(self, f.name, check_int(value, f.name, low, high))
            elif isinstance(f.default, float):
                object.__setattr__(self, f.name, check_float(value, f.name, low, high))
            elif isinstance(f.default, str):
                if not isinstance(value, str):
                    raise ValueError(f"{f.name} must be a string, got {value!r}")
            else:  # number lists: crop intervals and the viewpoint
                length = len(f.default_factory())
                if not isinstance(value, (list, tuple)) or len(value) != length:
                    raise ValueError(f"{f.name} must be a list of {length} numbers, got {value!r}")
                values = [check_float(v, f"{f.name}[{i}]", low, high) for i, v in enumerate(value)]
                if f.name.startswith("crop_"):
                    check_interval(values[0], values[1], f.name)
                object.__setattr__(self, f.name, values)
        self._validate()

    def _validate(self):
        pass

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping, source: str = "parameters"):
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {unknown} in {source}; {cls.NODE} accepts {sorted(known)}"
            )
        return cls(**dict(values))


@dataclass(frozen=True)
class FilterParams(_NodeParams):
    NODE = "filter_node"
    crop_x: list = _param(list(NO_WORKSPACE),
                          "optional workspace hint: keep working-frame x in [min, max], m "
                          "([-100, 100]: no hint)", -100.0, 100.0)
    crop_y: list = _param(list(NO_WORKSPACE),
                          "optional workspace hint: keep working-frame y in [min, max], m "
                          "([-100, 100]: no hint)", -100.0, 100.0)
    crop_z: list = _param(list(NO_WORKSPACE),
                          "optional workspace hint: keep working-frame z in [min, max], m "
                          "([-100, 100]: no hint)", -100.0, 100.0)
    auto_level: bool = _param(
        True, "with no transform into the working frame, take 'up' from the dominant plane's "
        "normal turned toward the sensor (the cloud's origin)")
    voxel_leaf: float = _param(0.005, "voxel grid leaf size, m (applied after the crop)",
                               0.0005, 1.0)
    outlier_method: str = _param(
        "voxel", "outlier filter: 'voxel' (occupied-neighbour count on the voxel grid) "
        "or 'statistical' (the course's k-nearest-neighbour filter, slower)")
    outlier_min_neighbours: int = _param(
        5, "voxel outlier filter: a voxel is kept when at least this many of the 26 voxels "
        "around it are occupied (a surface fills 5 or more, the haze 0 to 2)", 0, 26)
    outlier_mean_k: int = _param(10, "statistical outlier filter: neighbours per point", 1, 200)
    outlier_std_dev_mul: float = _param(
        0.5, "statistical outlier filter: a point is an outlier when its mean neighbour "
        "distance exceeds mean + std_dev_mul * stddev", 0.01, 20.0)
    plane_distance_threshold: float = _param(
        0.01, "RANSAC: max distance of a surface point from its plane, m", 0.0001, 0.5)
    plane_iterations: int = _param(200, "RANSAC: number of plane hypotheses", 1, 100_000)
    plane_seed: int = _param(0, "RANSAC: random seed (fixed, so results are reproducible)",
                             0, 2**31 - 1)
    surface_max_angle_deg: float = _param(
        20.0, "max angle between a support surface's normal and the working frame's z, degrees",
        0.0, 90.0)
    surface_min_points: int = _param(
        2000, "smallest support surface, in voxels (2000 of 5 mm: 0.05 m2, a 22 cm square; "
        "larger than the top of any object)", 3, 10_000_000)
    surface_edge_margin: float = _param(
        0.015, "a surface's polygon is shrunk by this much, m, so that the riser up to a higher "
        "step, standing on its edge, is no object; what hangs within this much of a higher "
        "surface's edge (an overhang's face) or lies hidden under it linked to nothing "
        "outside (its support) is no object either (0: no overhang test)", 0.0, 1.0)
    min_height: float = _param(
        0.01, "objects: lowest point height above their surface, m", 0.0, 10.0)
    max_height: float = _param(
        0.4, "objects: highest point height above their surface, m", 0.0, 10.0)

    def _validate(self):
        if self.outlier_method not in OUTLIER_METHODS:
            raise ValueError(f"outlier_method must be one of {OUTLIER_METHODS}, got {self.outlier_method!r}")
        if self.max_height <= self.min_height:
            raise ValueError(f"max_height must be > min_height ({self.min_height}), got {self.max_height}")

    @property
    def crop_limits(self) -> dict[str, tuple[float, float]] | None:
        """The workspace hint's narrowed axes ``{axis: (min, max)}``, or None without a hint."""
        limits = {axis: tuple(interval) for axis, interval in
                  (("x", self.crop_x), ("y", self.crop_y), ("z", self.crop_z))
                  if tuple(interval) != NO_WORKSPACE}
        return limits or None


@dataclass(frozen=True)
class ClusterParams(_NodeParams):
    NODE = "cluster_node"
    cluster_tolerance: float = _param(
        0.015, "Euclidean clustering: max gap between neighbouring points of one object, m "
        "(must exceed the voxel leaf; objects closer than this merge)", 0.0001, 1.0)
    cluster_min_size: int = _param(30, "smallest cluster kept, points", 1, 10_000_000)
    cluster_max_size: int = _param(20000, "largest cluster kept, points", 1, 10_000_000)

    def _validate(self):
        if self.cluster_max_size < self.cluster_min_size:
            raise ValueError(
                f"cluster_max_size must be >= cluster_min_size ({self.cluster_min_size}), "
                f"got {self.cluster_max_size}"
            )


@dataclass(frozen=True)
class ClassifierParams(_NodeParams):
    NODE = "classifier_node"
    model_path: str = _param("models/classifier/model.skops",
                             "trained classifier file (made by train_svm)")
    viewpoint: list = _param(list(DEFAULT_VIEWPOINT),
                             "camera position in the cloud's frame, m; normals face it",
                             -100.0, 100.0)
    min_confidence: float = _param(
        0.0, "detections below this confidence are labelled 'unknown'", 0.0, 1.0)
    feature_colour_space: str = _param("hsv", f"colour histogram space, one of {COLOUR_SPACES}")
    feature_colour_bins: int = _param(32, "bins per colour channel", 2, 256)
    feature_normal_bins: int = _param(32, "bins per normal component over [-1, 1]", 2, 256)
    feature_normal_radius: float = _param(0.0125, "normal estimation: every point within this "
                                          "radius, m", 0.001, 1.0)
    feature_use_normals: bool = _param(True, "append surface-normal histograms")
    feature_colour_normalisation: str = _param(
        "grey_world", f"per-cluster colour normalisation before the histograms, one of "
        f"{COLOUR_NORMALISATIONS}")

    def _validate(self):
        self.feature_config  # noqa: B018 -- raises ValueError on a bad combination

    @property
    def feature_config(self) -> FeatureConfig:
        return FeatureConfig(
            colour_space=self.feature_colour_space,
            colour_bins=self.feature_colour_bins,
            normal_bins=self.feature_normal_bins,
            normal_radius=self.feature_normal_radius,
            use_normals=self.feature_use_normals,
            colour_normalisation=self.feature_colour_normalisation,
        )


_GROUPS = {"filter_node": FilterParams, "cluster_node": ClusterParams,
           "classifier_node": ClassifierParams}


@dataclass(frozen=True)
class PerceptionParams:
    """All pipeline parameters, one group per node."""

    filter: FilterParams = field(default_factory=FilterParams)
    cluster: ClusterParams = field(default_factory=ClusterParams)
    classifier: ClassifierParams = field(default_factory=ClassifierParams)

    def group(self, node: str):
        return {"filter_node": self.filter, "cluster_node": self.cluster,
                "classifier_node": self.classifier}[node]

    @classmethod
    def from_yaml(cls, path) -> "PerceptionParams":
        return load_params(path)

    def to_yaml_dict(self) -> dict:
        """The ROS 2 params-file structure ``{node: {ros__parameters: {...}}}``."""
        return {node: {"ros__parameters": self.group(node).to_dict()} for node in NODE_NAMES}

    def with_viewpoint(self, viewpoint) -> "PerceptionParams":
        """These params with the classifier's viewpoint (the camera's position, which the
        normals face and the occlusion test looks from) at ``viewpoint``."""
        classifier = dataclasses.replace(self.classifier, viewpoint=[float(v) for v in viewpoint])
        return dataclasses.replace(self, classifier=classifier)


def parameter_group(node: str) -> type:
    """The settings class whose fields are ``node``'s parameters (``FilterParams``, ...)."""
    if node not in _GROUPS:
        raise ValueError(f"node must be one of {NODE_NAMES}, got {node!r}")
    return _GROUPS[node]


def parameter_specs(node: str) -> list[tuple[str, object, str, tuple]]:
    """``(name, default, description, (low, high))`` of every parameter of ``node``."""
    group = parameter_group(node)
    defaults = group()
    return [(f.name, getattr(defaults, f.name), f.metadata["description"], f.metadata["range"])
            for f in dataclasses.fields(group)]


def load_params(path=None) -> PerceptionParams:
    """Read a ROS 2 params file; missing nodes/keys keep their defaults, unknown keys are errors.

    Sections are matched by node name, also as ``/filter_node`` or
    ``/namespace/filter_node``; a ``/**`` section applies to every node
    (keys another node owns are ignored there, as ROS would).
    """
    import yaml

    if path is None:
        return PerceptionParams()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"parameters file not found: {path}")
    try:
        document = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as error:
        raise ValueError(f"{path} is not valid YAML: {error}") from None
    if not isinstance(document, dict):
        raise ValueError(f"{path}: expected a mapping of node names, got {type(document).__name__}")
    wildcard: dict = {}
    per_node: dict[str, dict] = {node: {} for node in NODE_NAMES}
    for key, section in document.items():
        name = str(key).rstrip("/").split("/")[-1]
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ValueError(f"{path}: section {key!r} must contain 'ros__parameters'")
        values = section["ros__parameters"] or {}
        if not isinstance(values, dict):
            raise ValueError(f"{path}: {key}.ros__parameters must be a mapping")
        if name == "**":
            wildcard.update(values)
        elif name in per_node:
            per_node[name].update(values)
        # sections for other nodes (e.g. the simulator) are not ours to check
    groups = {}
    for node, cls in _GROUPS.items():
        known = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in wildcard.items() if k in known}
        values.update(per_node[node])
        groups[node] = cls.from_dict(values, f"{path} [{node}]")
    return PerceptionParams(groups["filter_node"], groups["cluster_node"], groups["classifier_node"])


def _filter_params(params) -> FilterParams:
    if isinstance(params, PerceptionParams):
        return params.filter
    if isinstance(params, FilterParams):
        return params
    raise TypeError(f"params must be PerceptionParams or FilterParams, got {type(params).__name__}")


def warm_up() -> None:
    """Import the lazily imported libraries (Open3D: ~1 s) and compile, or load from Numba's
    on-disk cache, every compiled kernel of the perception core on each path a frame can
    take, so a node's first frame and the stage times do not pay for them. Call once at
    start-up; ``ros.pointcloud2.compile_decoder`` does the same for the message decoder."""
    import open3d  # noqa: F401

    from .neighbours import compile_kernels
    from .occlusion import occluded
    compile_kernels()
    # A 20 x 20 plate of 1 cm voxels and a point standing on it: the surface search finds
    # the plate (its hull, polygon and standing-point tests run) and every filter stage
    # runs. With a point 30 m away as well the voxel grid spans too many cells for a
    # bitmap: the sorted-key paths of a cloud wider than a room.
    cells = np.stack(np.meshgrid(np.arange(20), np.arange(20), [0]), -1).reshape(-1, 3)
    xyz = np.vstack([(cells + 0.5) * 0.01, [[0.105, 0.105, 0.015]]])
    plate = Cloud(xyz, np.zeros(xyz.shape, np.uint8))
    spread = Cloud(np.vstack([xyz, [[30.0, 30.0, 30.0]]]), np.zeros((len(xyz) + 1, 3), np.uint8))
    for cloud in (plate, spread):
        crop_box(cloud, {"z": (-1.0, 1.0)})
        remove_voxel_outliers(voxel_downsample(cloud, 0.01), 0.01, 1)
        cells = voxel_cells(cloud, 0.01)
        clean = cells.means(cells.neighbour_counts() >= 1)
        surfaces, _, _ = find_surfaces(clean, 0.005, 10, max_angle_deg=10.0, min_points=50,
                                       patch_gap=0.01)
        points_above(clean, surfaces, min_height=0.005, max_height=0.1, edge_margin=0.0)
        # The plate again 1 cm higher: the point is under it (the overhang's paths).
        raised = [dataclasses.replace(s, plane=s.plane - (0.0, 0.0, 0.0, 0.01 * s.plane[2]))
                  for s in surfaces]
        points_above(clean, surfaces + raised, min_height=0.005, max_height=0.1, edge_margin=0.01)
    compute_features(plate, FeatureConfig())
    # The plate's point seen past a second plate's edge from above: the occlusion test.
    occluded([xyz, xyz + (0.25, 0.0, 0.05)], (0.5, 0.0, 1.0))


@dataclass(frozen=True)
class FilterResult:
    """What :func:`filter_scene` found, in the working frame.

    ``objects``: the points standing on a support surface; ``surfaces``: the
    surfaces' points; ``times``: seconds per stage (level when auto-levelling
    ran, crop, voxel, outliers, plane). ``transform``: cloud frame -> working
    frame as used; ``levelling``: what auto-levelling assumed (None when a
    transform was given or auto_level is off). ``points``: how many points
    each stage kept. ``problem``: None, or one line naming the likely cause of
    an empty result and the parameter to change. Unpacks as the triple
    ``objects, surfaces, times`` the callers used before working frames.
    """

    objects: Cloud
    surfaces: Cloud
    times: dict[str, float]
    transform: np.ndarray
    levelling: Levelling | None
    surface_list: list[Surface]
    points: dict[str, int]
    problem: str | None = None

    def __iter__(self):
        return iter((self.objects, self.surfaces, self.times))

    @property
    def surface_heights(self) -> list[float]:
        return [round(s.height, 4) for s in self.surface_list]


def filter_scene(cloud: Cloud, params=None, *, to_working=None, crop: bool = True) -> FilterResult:
    """Objects and support surfaces of a scene cloud in any frame; see :class:`FilterResult`.

    ``to_working``: the 4x4 transform from the cloud's frame into a
    gravity-aligned working frame (z up), when the caller knows it (tf, a
    camera pose). Without it the cloud is auto-levelled when
    ``params.auto_level`` is true (:func:`frames.auto_level`), else taken as
    already z-up. ``crop=False`` skips the workspace hint for a cloud already
    cropped to ``params.crop_limits`` in the working frame (filter_node can
    crop while decoding a world-frame message); there is then no crop stage.
    """
    check_cloud(cloud)
    p = _filter_params(params if params is not None else PerceptionParams())
    times: dict[str, float] = {}
    points = {"input": len(cloud)}
    limits = p.crop_limits if crop else None
    levelling = None
    if to_working is None and p.auto_level and len(cloud) >= 3:
        start = time.perf_counter()
        cloud = _valid_points(cloud)
        levelling = auto_level(cloud, p.plane_distance_threshold, p.plane_iterations,
                               level_tolerance_deg=p.surface_max_angle_deg, seed=p.plane_seed)
        transform = levelling.transform
        times["level"] = _lap(start)
    else:
        transform = np.eye(4) if to_working is None else check_transform(to_working, "to_working")
    if crop:
        start = time.perf_counter()
        working = cloud if is_identity(transform) else transform_cloud(cloud, transform)
        # The crop drops NaN points too; without one they (and corrupted far ones) are dropped here.
        working = crop_box(working, limits) if limits else _valid_points(working)
        times["crop"] = _lap(start)
    else:
        working = cloud if is_identity(transform) else transform_cloud(cloud, transform)
    points["workspace"] = len(working)
    start = time.perf_counter()
    cells = voxel_cells(working, p.voxel_leaf)
    times["voxel"] = _lap(start)
    start = time.perf_counter()
    if p.outlier_method == "voxel":
        # Counted before the means: only the voxels kept are averaged (not the haze's).
        clean = cells.means(cells.neighbour_counts() >= p.outlier_min_neighbours)
    else:
        clean = remove_statistical_outliers(cells.means(), p.outlier_mean_k, p.outlier_std_dev_mul)
    times["outliers"] = _lap(start)
    points["voxels"] = len(clean)
    start = time.perf_counter()
    surfaces, on_surface, largest = find_surfaces(
        clean, p.plane_distance_threshold, p.plane_iterations, max_angle_deg=p.surface_max_angle_deg,
        min_points=p.surface_min_points, patch_gap=2 * p.voxel_leaf, seed=p.plane_seed)
    surfaces, on_surface = without_object_tops(clean, surfaces, on_surface, max_height=p.max_height,
                                               distance_threshold=p.plane_distance_threshold)
    standing = points_above(clean, surfaces, min_height=p.min_height, max_height=p.max_height,
                            edge_margin=p.surface_edge_margin, on_surface=on_surface)
    objects, table = clean.select(standing), clean.select(on_surface)
    times["plane"] = _lap(start)
    points.update(surfaces=len(table), objects=len(objects))
    return FilterResult(objects, table, times, transform, levelling, surfaces, points,
                        _problem(p, points, surfaces, largest, levelling, to_working, limits))


def in_working_frame(params: PerceptionParams, result: FilterResult) -> PerceptionParams:
    """``params`` with the classifier's viewpoint (normals face it) in ``result``'s working
    frame: the sensor itself when auto-levelling placed it, else the configured one,
    transformed. A cloud file or a recorded message is featurised with these, at detection
    (detect_cloud) and in training (capture_features --from-clouds) alike."""
    levelling = result.levelling
    if levelling is not None and levelling.sensor_in_working is not None:
        viewpoint = levelling.sensor_in_working
    else:
        viewpoint = transform_points(params.classifier.viewpoint, result.transform)
    return params.with_viewpoint(viewpoint)


def _valid_points(cloud: Cloud) -> Cloud:
    """The points with finite coordinates within MAX_DISTANCE of the origin: NaN is a
    sensor's "no return", and a point kilometres away is a corrupted one."""
    # Two reductions over the flat array first (NaN fails both): a per-row test (axis=1
    # over 3 columns) is several times slower, and most clouds have no such point.
    flat = cloud.xyz.reshape(-1)
    if len(flat) == 0 or (flat.min() >= -MAX_DISTANCE and flat.max() <= MAX_DISTANCE):
        return cloud
    return cloud.select((np.abs(cloud.xyz) <= MAX_DISTANCE).all(axis=1))


def _problem(p: FilterParams, points, surfaces, largest, levelling, to_working, limits) -> str | None:
    """One line naming the likely cause of an empty result and the parameter to change."""
    if points["input"] == 0:
        return "the cloud is empty (no points with a finite position)"
    if points["workspace"] == 0:
        if limits:
            return (f"no points in the workspace hint {limits} (working frame): the hint misses the "
                    f"cloud; check the frame, widen crop_x/crop_y/crop_z or set them to "
                    f"{list(NO_WORKSPACE)} (no hint)")
        return "the cloud has no points with a finite position"
    if not surfaces:
        if to_working is not None:
            frame = "the transform into the working frame may be wrong (its z must point up)"
        elif levelling is not None:
            frame = f"auto-levelling took up = {np.round(levelling.up, 3).tolist()}"
        else:
            frame = "auto_level is false, so the cloud's z is taken as up: set auto_level true"
        return (f"no support surface: the largest near-horizontal patch has {largest} voxels, "
                f"surface_min_points is {p.surface_min_points} (within surface_max_angle_deg "
                f"{p.surface_max_angle_deg:g} of up); {frame}; lower surface_min_points or "
                f"raise surface_max_angle_deg")
    return None


def cluster_objects(objects_cloud: Cloud, params=None) -> tuple[list[Cloud], dict[str, float]]:
    """One Cloud per Euclidean cluster (largest first) and ``{'cluster': seconds}``."""
    check_cloud(objects_cloud, "objects_cloud")
    if params is None:
        params = PerceptionParams()
    p = params.cluster if isinstance(params, PerceptionParams) else params
    if not isinstance(p, ClusterParams):
        raise TypeError(f"params must be PerceptionParams or ClusterParams, got {type(p).__name__}")
    start = time.perf_counter()
    indices = euclidean_clusters(objects_cloud, p.cluster_tolerance, p.cluster_min_size,
                                 p.cluster_max_size)
    clusters = [objects_cloud.select(index) for index in indices]
    return clusters, {"cluster": _lap(start)}


def featurise(cluster_cloud: Cloud, feature_config: FeatureConfig,
              viewpoint=DEFAULT_VIEWPOINT) -> np.ndarray:
    """The feature vector of one cluster (normals oriented towards ``viewpoint``)."""
    return compute_features(cluster_cloud, feature_config, viewpoint=viewpoint)


@dataclass(frozen=True)
class Recognition:
    """What ``classify_clusters`` found, per cluster."""

    labels: list
    """The published labels: 'unknown' for weak or novel ones."""
    confidences: np.ndarray
    """The SVC's confidence in its guess (see ``classifier.predict``)."""
    guesses: list
    """The SVC's label before the open-set test and ``min_confidence``."""
    novelties: np.ndarray
    """Open-set distance over the guess's threshold: above 1 is unknown (0 without an open set)."""
    times: dict


def classify_clusters(clusters, model, params=None, image=None) -> Recognition:
    """Labels of ``clusters`` with a loaded model (see ``classifier.py``), with the open-set
    test's scores.

    Without a model (``None``) every cluster is ``'unknown'`` with confidence 0. A cluster
    whose colours or size are far from every training capture of the class the SVC gives
    it (the model's open set), or whose confidence is below ``min_confidence``, is
    ``'unknown'``. The size of a partial view is only a lower bound: of a cluster another
    one may hide from the camera at ``viewpoint``, and, when the camera's ``image`` is
    known (an :class:`~.occlusion.CameraImage` in the clusters' frame), of a cluster at the
    image's edge.
    """
    from .classifier import UNKNOWN_LABEL, novelty, open_set_labels, predict_open_set
    from .occlusion import cut_by_image_edge, occluded

    if params is None:
        params = PerceptionParams()
    p = params.classifier if isinstance(params, PerceptionParams) else params
    times: dict[str, float] = {}
    clusters = list(clusters)
    if model is None or not clusters:
        n = len(clusters)
        return Recognition([UNKNOWN_LABEL] * n, np.zeros(n), [UNKNOWN_LABEL] * n, np.zeros(n),
                           times)
    start = time.perf_counter()
    features = np.stack([featurise(c, model.feature_config, p.viewpoint) for c in clusters])
    times["features"] = _lap(start)
    start = time.perf_counter()
    labels, confidences, guesses, novelties = predict_open_set(model, features)
    novel = np.asarray(novelties) > 1.0
    if novel.any():
        # A cluster another one may partly hide is only a lower bound on its object's size;
        # only the novel ones need the test (it can only lower a novelty).
        views = [c.xyz for c in clusters]
        hidden = occluded(views, p.viewpoint, only=novel)
        if image is not None:
            hidden |= cut_by_image_edge(views, image, only=novel)
        if hidden.any():  # the SVC's guesses stand; only the novelties change
            novelties = novelty(model, features, guesses, hidden)
            labels = open_set_labels(guesses, novelties)
    labels = [label if conf >= p.min_confidence else UNKNOWN_LABEL
              for label, conf in zip(labels, confidences)]
    times["classify"] = _lap(start)
    return Recognition(labels, confidences, guesses, novelties, times)


def recognise(clusters, model, params=None, image=None
              ) -> tuple[list[str], np.ndarray, dict[str, float]]:
    """``(labels, confidences, times)`` of ``classify_clusters``."""
    result = classify_clusters(clusters, model, params, image)
    return result.labels, result.confidences, result.times


def _lap(start: float) -> float:
    return time.perf_counter() - start
