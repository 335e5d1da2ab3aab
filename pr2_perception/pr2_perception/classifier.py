"""The object classifier: an SVC on standardised feature vectors, and its model file.

A model file is a skops archive (never a pickle): skops rebuilds only the
types it is told to trust, so loading a file cannot run code. The file holds
one dict::

    format: "pr2_perception.classifier", format_version: 1,
    classifier: sklearn SVC, scaler: sklearn StandardScaler,
    labels: [str, ...], feature_config: {FeatureConfig fields}, metadata: {...},
    clip: float or None (standardised features are clipped to +-clip),
    open_set: None or {columns: int, references: float64 (n, columns),
                       sizes: float64 (n, SHAPE_LENGTH), reference_classes: int64 (n,),
                       thresholds: float64 (n_classes, 2), percentile: float,
                       tolerance: float, shortfall_weight: float}

``load_model`` refuses files with any type outside :data:`TRUSTED_TYPES` and
:data:`DATA_TYPES` (checked in the archive's schema before anything is built:
skops itself would also trust every scikit-learn estimator and NumPy/SciPy
ufunc), files of another structure, fitted arrays that make no sense
(shapes, dtypes, non-finite values, zero scales, an unknown kernel: libsvm
reads them unchecked) and models whose feature configuration differs from the
runtime's (naming the fields).

Confidences: scikit-learn 1.9 deprecates ``SVC(probability=True)``, and its
Platt scaling could disagree with ``predict`` anyway. ``predict`` therefore
takes the softmax of the SVC's one-vs-rest decision values; the label is
their argmax, so label and confidence always agree. The confidence is a
relative score in (0, 1] (1/n_classes when undecided), not a calibrated
probability.

Open set: an SVC gives every input one of its labels, however unlike the training
objects it is (a mug it never saw comes out as glue, confidently). ``OpenSet`` adds the
tests the SVC lacks, each against the training captures of the class it was given:

* colour: the distance from the cluster's standardised hue and saturation histograms to
  the nearest capture's;
* size: the distance from the logarithms of the cluster's extents (features.shape_features)
  to the nearest capture's, a shortfall counting ``shortfall_weight`` times an excess: a
  partly hidden object looks smaller than every capture of it, never larger, while the
  objects a class is mistaken for are of every size. For a cluster that another cluster of
  its view may partly hide (``occlusion.occluded``, passed in as ``occluded``) the size is
  only a lower bound, and only an excess counts: in clutter such partial views were
  nearly all of the known objects the test rejected.

``calibrate_open_set`` sets each class's two thresholds at ``tolerance`` times a
percentile of the same distances measured on held-out captures of that class (each
capture against the others, or against those of other lights): a capture is one whole
object alone, and the tolerance covers what no capture shows, a known object partly hidden
in clutter or under a light no capture had. ``novelty`` is the larger of the two
distances over their thresholds: above 1 is unknown.
"""
from __future__ import annotations

import functools
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .features import MIN_EXTENT, SHAPE_LENGTH, FeatureConfig
from .svc_decision import KERNELS, SVCDecision

FORMAT = "pr2_perception.classifier"
FORMAT_VERSION = 1
UNKNOWN_LABEL = "unknown"
TRAIN_COMMAND = "train_svm"
# The only objects a model file may build. skops would trust more by default
# (every scikit-learn estimator, NumPy and SciPy ufuncs, bit generators), so
# load_model checks the archive's schema against these lists itself.
TRUSTED_TYPES = [
    "sklearn.svm._classes.SVC",
    "sklearn.preprocessing._data.StandardScaler",
]
# Plain data beside them: containers, JSON scalars and the NumPy arrays and
# scalars a fitted SVC and StandardScaler hold.
DATA_TYPES = [
    "builtins.dict", "builtins.list", "builtins.tuple", "builtins.str", "builtins.int",
    "builtins.float", "builtins.bool", "builtins.NoneType",
    "numpy.ndarray", "numpy.float64", "numpy.int64", "numpy.int32", "numpy.bool_",
]
# How skops builds each kind: objects only through ObjectNode, data only through
# data nodes (never a FunctionNode, MethodNode, ReduceNode, ...).
_DATA_LOADERS = {"DictNode", "ListNode", "TupleNode", "JsonNode", "TypeNode", "NdArrayNode"}
# What libsvm can evaluate from our dense SVC: LIBSVM_IMPL[0] and the kernels
# that need no callable or precomputed Gram matrix (svc_decision.KERNELS, which
# SVCDecision evaluates too).
_SVC_IMPL = "c_svc"


class ModelError(ValueError):
    """A model file that is not a valid, trusted classifier of this package."""


class ModelNotFoundError(FileNotFoundError):
    """No model file at the given path."""


class FeatureConfigMismatch(ModelError):
    """The model was trained with features computed differently from the runtime's."""

    def __init__(self, path, differences: dict):
        self.differences = differences
        listed = ", ".join(f"{k}: model {a!r} vs runtime {b!r}" for k, (a, b) in differences.items())
        super().__init__(
            f"{path}: the model's feature configuration differs from the runtime's ({listed}); "
            f"retrain with `{TRAIN_COMMAND}` or set the classifier_node feature_* parameters "
            f"to the model's values"
        )


@dataclass(frozen=True)
class OpenSet:
    """The nearest-neighbour novelty tests (see the module docstring)."""

    columns: int
    """The first ``columns`` standardised features are compared: the colour histograms."""
    references: np.ndarray
    """(n, columns) float64: the standardised training captures."""
    sizes: np.ndarray
    """(n, SHAPE_LENGTH) float64: the logarithms of the training captures' extents."""
    reference_classes: np.ndarray
    """(n,) int64: each reference's class, an index into the model's labels."""
    thresholds: np.ndarray
    """(n_classes, 2) float64: per class, the colour and the size distance above which a
    cluster given that class is unknown."""
    percentile: float
    """The percentile of the held-out distances the thresholds were set at ..."""
    tolerance: float
    """... times this."""
    shortfall_weight: float
    """How much a size below every reference's counts, relative to one above."""

    def novelties(self, standardised: np.ndarray, sizes: np.ndarray,
                  classes: np.ndarray, occluded: np.ndarray | None = None) -> np.ndarray:
        """(n, 2): each row's colour and size distance to the nearest reference of its
        class, over that class's thresholds. ``sizes``: log extents (``log_sizes``);
        ``occluded``: (n,) bool, rows that may be partly hidden, whose size is a lower
        bound: only an excess counts for them, no shortfall."""
        rows = standardised[:, :self.columns]
        shortfall = np.full(len(rows), self.shortfall_weight)
        if occluded is not None:
            shortfall[occluded] = 0.0
        result = np.empty((len(rows), 2))
        for c in np.unique(classes):
            mine, theirs = classes == c, self._class_rows[c]
            result[mine, 0] = np.sqrt(_squared_distances(rows[mine], self.references[theirs])
                                      .min(axis=1))
            result[mine, 1] = np.sqrt(size_distances(sizes[mine], self.sizes[theirs],
                                                     shortfall[mine]).min(axis=1))
        return result / self.thresholds[classes]

    @functools.cached_property
    def _class_rows(self) -> dict[int, slice | np.ndarray]:
        """Per class, its references' rows: a slice where they lie together (as a model's
        captures do, class by class), so a frame's test copies none of them."""
        rows = {}
        for c in np.unique(self.reference_classes):
            where = np.flatnonzero(self.reference_classes == c)
            contiguous = where[-1] - where[0] + 1 == len(where)
            rows[int(c)] = slice(int(where[0]), int(where[-1]) + 1) if contiguous else where
        return rows

    def to_dict(self) -> dict:
        return {"columns": int(self.columns), "references": self.references,
                "sizes": self.sizes, "reference_classes": self.reference_classes,
                "thresholds": self.thresholds, "percentile": float(self.percentile),
                "tolerance": float(self.tolerance),
                "shortfall_weight": float(self.shortfall_weight)}


def _squared_distances(rows: np.ndarray, references: np.ndarray) -> np.ndarray:
    """(len(rows), len(references)) squared Euclidean distances."""
    squared = ((rows ** 2).sum(1)[:, None] + (references ** 2).sum(1)[None, :]
               - 2.0 * rows @ references.T)
    return np.maximum(squared, 0.0)


def size_distances(sizes: np.ndarray, references: np.ndarray, shortfall_weight
                    ) -> np.ndarray:
    """(len(sizes), len(references)) squared size distances: per extent, the excess of
    the log size over the reference's in full, a shortfall times ``shortfall_weight`` (one
    number, or one per row of ``sizes``)."""
    difference = sizes[:, None, :] - references[None, :, :]
    weight = np.asarray(shortfall_weight, np.float64)
    if weight.ndim:
        weight = weight[:, None, None]
    scaled = np.where(difference > 0, difference, weight * difference)
    return (scaled ** 2).sum(axis=2)


def log_sizes(features: np.ndarray) -> np.ndarray:
    """The logarithms of the extents, the last SHAPE_LENGTH columns of (n, length) features."""
    return np.log(np.maximum(features[:, -SHAPE_LENGTH:], MIN_EXTENT))


@dataclass(frozen=True)
class TrainedClassifier:
    classifier: object  # fitted sklearn.svm.SVC
    scaler: object  # fitted sklearn.preprocessing.StandardScaler
    labels: tuple[str, ...]
    feature_config: FeatureConfig
    metadata: dict = field(default_factory=dict)
    # Standardised features are clipped to +-clip: a histogram bin that hardly
    # varied in training (std 1e-4) would otherwise turn a small difference at
    # run time into a z-score of 50+ and swamp every other bin (measured: all
    # clusters of a scene then got one label).
    clip: float | None = 3.0
    open_set: OpenSet | None = None
    """The novelty test; None: every cluster gets one of ``labels`` (models without one)."""

    @functools.cached_property
    def decision(self):
        """The SVC's decision function on standardised rows: whole-array
        (:class:`~.svc_decision.SVCDecision`) for three or more classes, else scikit-learn's."""
        try:
            return SVCDecision(self.classifier)
        except ValueError:
            return self.classifier.decision_function

    def standardise(self, features: np.ndarray) -> np.ndarray:
        """The histograms of (n, length) features (the SVC's input), standardised, clipped.
        StandardScaler.transform's arithmetic on its fitted arrays (checked on load), without
        its input validation, which costs twenty times the arithmetic on a frame's clusters."""
        z = np.asarray(features, np.float64)[:, :self.feature_config.appearance_length]
        if self.scaler.with_mean:
            z = z - self.scaler.mean_
        if self.scaler.with_std:
            z = z / self.scaler.scale_
        return z if self.clip is None else np.clip(z, -self.clip, self.clip)


# The 99th, not the largest: a class's one capture in a view no other capture has would
# otherwise set its thresholds alone.
DEFAULT_PERCENTILE = 99.0
# Held-out captures are whole objects, alone: known objects partly hidden in a scene or
# under a light no capture had lie farther from the references than they do, and objects
# left out of training lie much farther still (measured: docs/performance.md,
# "Recognition").
DEFAULT_TOLERANCE = 2.0
DEFAULT_SHORTFALL_WEIGHT = 0.3


def open_set_columns(config: FeatureConfig) -> int:
    """How many leading feature values the colour test compares: the hue and saturation
    histograms of HSV features (a light's intensity and the exposure move the value
    histogram, not these), every colour histogram of RGB ones."""
    bins = config.colour_bins
    return 2 * bins if config.colour_space == "hsv" else 3 * bins


def calibrate_open_set(model: TrainedClassifier, features, labels, groups=None,
                       percentile: float = DEFAULT_PERCENTILE,
                       tolerance: float = DEFAULT_TOLERANCE,
                       shortfall_weight: float = DEFAULT_SHORTFALL_WEIGHT) -> TrainedClassifier:
    """``model`` with an OpenSet fitted on its training ``features`` and ``labels``.

    Each class's two thresholds are ``tolerance`` times the ``percentile`` of its
    captures' held-out distances: of each capture to the nearest other capture of its
    class, and with ``groups`` (one value per row, e.g. the light it was captured under)
    to the nearest capture of its class in another group, so that the threshold covers a
    light the references never had.
    """
    features = np.asarray(features, np.float64)
    labels = np.asarray([str(label) for label in labels])
    if not 0.0 < percentile <= 100.0:
        raise ValueError(f"percentile must be within (0, 100], got {percentile!r}")
    if not tolerance >= 1.0:
        raise ValueError(f"tolerance must be >= 1, got {tolerance!r}")
    if not 0.0 <= shortfall_weight <= 1.0:
        raise ValueError(f"shortfall_weight must be within [0, 1], got {shortfall_weight!r}")
    columns = open_set_columns(model.feature_config)
    standardised = model.standardise(features)[:, :columns]
    sizes = log_sizes(features)
    classes = np.array([model.labels.index(label) for label in labels], np.int64)
    group = None if groups is None else np.asarray(groups)
    if group is not None and len(group) != len(labels):
        raise ValueError(f"groups ({len(group)}) must match labels ({len(labels)})")
    thresholds = np.empty((len(model.labels), 2))
    for c in range(len(model.labels)):
        rows = np.flatnonzero(classes == c)
        if len(rows) < 2:
            raise ValueError(f"open-set calibration needs two captures of "
                             f"'{model.labels[c]}', got {len(rows)}")
        held_out = np.eye(len(rows), dtype=bool)
        if group is not None and len(np.unique(group[rows])) > 1:
            held_out |= group[rows][:, None] == group[rows][None, :]
        for test, squared in enumerate((
                _squared_distances(standardised[rows], standardised[rows]),
                size_distances(sizes[rows], sizes[rows], shortfall_weight))):
            squared[held_out] = np.inf
            nearest = np.sqrt(squared.min(axis=1))
            thresholds[c, test] = max(tolerance * float(np.percentile(nearest, percentile)),
                                      1e-6)
    open_set = OpenSet(columns, np.ascontiguousarray(standardised), np.ascontiguousarray(sizes),
                       classes, thresholds, float(percentile), float(tolerance),
                       float(shortfall_weight))
    return TrainedClassifier(model.classifier, model.scaler, model.labels,
                             model.feature_config, model.metadata, model.clip, open_set)


def fit_classifier(features, labels, feature_config: FeatureConfig, *, kernel: str = "rbf",
                   C: float = 10.0, gamma="scale", clip: float | None = 3.0,
                   metadata: dict | None = None) -> TrainedClassifier:
    """Standardise the histograms of ``features`` (n_samples, feature_config.length), clip,
    and fit an SVC on them (the size columns are for the open set, calibrate_open_set)."""
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    features = np.asarray(features, np.float64)
    labels = np.asarray([str(label) for label in labels])
    if features.ndim != 2 or features.shape[1] != feature_config.length:
        raise ValueError(
            f"features must have shape (n_samples, {feature_config.length}), got {features.shape}"
        )
    if len(labels) != len(features):
        raise ValueError(f"labels ({len(labels)}) must match features ({len(features)})")
    if len(set(labels)) < 2:
        raise ValueError("a classifier needs at least two different labels")
    if clip is not None and not clip > 0:
        raise ValueError(f"clip must be > 0 or None, got {clip!r}")
    scaler = StandardScaler().fit(features[:, :feature_config.appearance_length])
    svc = SVC(kernel=kernel, C=C, gamma=gamma, decision_function_shape="ovr")
    model = TrainedClassifier(svc, scaler, (), feature_config, dict(metadata or {}),
                              None if clip is None else float(clip))
    svc.fit(model.standardise(features), labels)
    return TrainedClassifier(svc, scaler, tuple(str(c) for c in svc.classes_), feature_config,
                             model.metadata, model.clip)


def fit_open_set(features, labels, feature_config, groups=None,
                 percentile: float = DEFAULT_PERCENTILE, tolerance: float = DEFAULT_TOLERANCE,
                 **svc) -> TrainedClassifier:
    """``fit_classifier`` then, with a percentile > 0, ``calibrate_open_set`` on the same rows."""
    model = fit_classifier(features, labels, feature_config, **svc)
    if percentile > 0:
        model = calibrate_open_set(model, features, labels, groups, percentile, tolerance)
    return model


def save_model(path, model: TrainedClassifier) -> None:
    """Write the model file atomically: a running node never reads half a model."""
    import skops.io as sio

    from .atomic import write_bytes_atomic

    write_bytes_atomic(path, sio.dumps({
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "classifier": model.classifier,
        "scaler": model.scaler,
        "labels": list(model.labels),
        "feature_config": model.feature_config.to_dict(),
        "metadata": dict(model.metadata),
        "clip": model.clip,
        "open_set": None if model.open_set is None else model.open_set.to_dict(),
    }))


def load_model(path, runtime_feature_config: FeatureConfig | None = None) -> TrainedClassifier:
    """Load and check a model file; see the module docstring for what is refused.

    Raises ModelNotFoundError (missing file), ModelError (not a valid or
    trusted model) or FeatureConfigMismatch (a ModelError).
    """
    import skops.io as sio
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    path = Path(path)
    if not path.is_file():
        raise ModelNotFoundError(
            f"no classifier model at {path}; train one with `{TRAIN_COMMAND}` "
            f"(or set the classifier_node parameter model_path)"
        )
    try:
        refused = _untrusted_types(path)
    except (zipfile.BadZipFile, KeyError, ValueError, TypeError) as error:
        raise ModelError(
            f"{path} is not a valid model file (expected a skops archive written by "
            f"`{TRAIN_COMMAND}`): {error}"
        ) from None
    if refused:
        raise ModelError(f"{path} contains untrusted types {refused}; refusing to load it")
    try:
        content = sio.load(path, trusted=TRUSTED_TYPES)
    except Exception as error:  # skops raises many kinds on a damaged archive
        raise ModelError(f"{path} is not a valid model file: {error}") from None

    def invalid(problem):
        return ModelError(f"{path} is not a valid pr2_perception classifier: {problem}")

    if not isinstance(content, dict) or content.get("format") != FORMAT:
        raise invalid(f"missing format marker {FORMAT!r}")
    if content.get("format_version") != FORMAT_VERSION:
        raise invalid(f"format_version {content.get('format_version')!r}, this code reads "
                      f"{FORMAT_VERSION}")
    svc, scaler, labels = content.get("classifier"), content.get("scaler"), content.get("labels")
    if not isinstance(svc, SVC) or not hasattr(svc, "classes_"):
        raise invalid("'classifier' is not a fitted SVC")
    if not isinstance(scaler, StandardScaler) or not hasattr(scaler, "mean_"):
        raise invalid("'scaler' is not a fitted StandardScaler")
    try:
        config = FeatureConfig.from_dict(dict(content.get("feature_config") or {}))
    except (TypeError, ValueError) as error:
        raise invalid(f"bad feature_config: {error}") from None
    histograms = config.appearance_length
    if scaler.n_features_in_ != histograms or svc.n_features_in_ != histograms:
        raise invalid(f"it expects {svc.n_features_in_} features, its feature_config gives "
                      f"{histograms} histogram values")
    problem = _fitted_problem(svc, scaler, histograms)
    if problem:
        raise invalid(problem)
    if not isinstance(labels, list) or [str(c) for c in svc.classes_] != labels:
        raise invalid("'labels' do not match the classifier's classes")
    if runtime_feature_config is not None:
        differences = config.differences(runtime_feature_config)
        if differences:
            raise FeatureConfigMismatch(path, differences)
    clip = content.get("clip")
    if clip is not None and not (isinstance(clip, float) and clip > 0):
        raise invalid(f"'clip' must be a positive float or None, got {clip!r}")
    try:
        open_set = _open_set(content.get("open_set"), len(labels), config)
    except ValueError as error:
        raise invalid(f"open_set: {error}") from None
    metadata = content.get("metadata") or {}
    return TrainedClassifier(svc, scaler, tuple(labels), config, dict(metadata), clip, open_set)


def _open_set(values, n_classes: int, config: FeatureConfig) -> OpenSet | None:
    """The OpenSet of a file's ``open_set`` entry, checked field by field (ValueError)."""
    if values is None:
        return None
    expected = {"columns", "references", "sizes", "reference_classes", "thresholds",
                "percentile", "tolerance", "shortfall_weight"}
    if not isinstance(values, dict) or set(values) != expected:
        raise ValueError(f"must be a dict with exactly the keys {sorted(expected)}")
    columns = values["columns"]
    if not isinstance(columns, int) or isinstance(columns, bool) \
            or not 1 <= columns <= config.appearance_length:
        raise ValueError(f"columns must be a whole number within "
                         f"[1, {config.appearance_length}], got {columns!r}")
    for name, low, high in (("percentile", 0.0, 100.0), ("tolerance", 1.0, np.inf),
                            ("shortfall_weight", 0.0, 1.0)):
        value = values[name]
        if not isinstance(value, float) or not low <= value <= high \
                or (name == "percentile" and value == 0.0):
            raise ValueError(f"{name} must be a float within [{low}, {high}], got {value!r}")
    references, sizes, classes, thresholds = (values["references"], values["sizes"],
                                              values["reference_classes"], values["thresholds"])
    for name, value, dtype, ndim in (("references", references, np.float64, 2),
                                     ("sizes", sizes, np.float64, 2),
                                     ("reference_classes", classes, np.int64, 1),
                                     ("thresholds", thresholds, np.float64, 2)):
        if not isinstance(value, np.ndarray) or value.dtype != dtype or value.ndim != ndim:
            raise ValueError(f"{name} must be a {ndim}-D {np.dtype(dtype)} array")
        if not value.flags.c_contiguous or not np.isfinite(value).all():
            raise ValueError(f"{name} must be C-ordered and finite")
    n = len(references)
    if references.shape[1] != columns or sizes.shape != (n, SHAPE_LENGTH) \
            or classes.shape != (n,):
        raise ValueError(f"references has shape {references.shape}, sizes {sizes.shape}, "
                         f"reference_classes {classes.shape}; expected (n, {columns}), "
                         f"(n, {SHAPE_LENGTH}) and (n,)")
    if thresholds.shape != (n_classes, 2) or not (thresholds > 0).all():
        raise ValueError(f"thresholds must be {n_classes} pairs of values > 0")
    if len(classes) and (classes.min() < 0 or classes.max() >= n_classes):
        raise ValueError(f"reference_classes must index the {n_classes} labels")
    if len(np.unique(classes)) != n_classes:
        raise ValueError("every class needs at least one reference")
    return OpenSet(columns, references, sizes, classes, thresholds, values["percentile"],
                   values["tolerance"], values["shortfall_weight"])


def _untrusted_types(path) -> list[str]:
    """Every type in the archive's schema outside TRUSTED_TYPES / DATA_TYPES (or built
    by a node kind that is not for plain data), read before skops builds anything."""
    import json

    with zipfile.ZipFile(path) as archive:
        schema = json.loads(archive.read("schema.json"))
    refused, pending = set(), [schema]
    while pending:
        node = pending.pop()
        if isinstance(node, list):
            pending.extend(node)
            continue
        if not isinstance(node, dict):
            continue
        pending.extend(node.values())
        if "__class__" not in node:
            continue
        name = f"{node.get('__module__')}.{node['__class__']}"
        loader = node.get("__loader__")
        allowed = (name in TRUSTED_TYPES if loader == "ObjectNode"
                   else loader in _DATA_LOADERS and name in DATA_TYPES)
        if not allowed:
            refused.add(name)
    return sorted(refused)


def _fitted_problem(svc, scaler, n_features: int) -> str | None:
    """What is wrong with the fitted arrays, naming the field; None when all make sense.

    libsvm indexes support vectors by the class counts and pair coefficients it
    is given without checking them, so a cut-short array is an out-of-bounds
    read, not an error; NaN parameters and zero scales give silent garbage.
    """
    def array(owner, name, dtype, shape, finite=True):
        value = getattr(owner, name, None)
        label = f"{'classifier' if owner is svc else 'scaler'}.{name}"
        if not isinstance(value, np.ndarray) or value.dtype != dtype:
            return None, f"{label} must be a {np.dtype(dtype)} array, got {type(value).__name__}"
        if value.shape != shape or not value.flags.c_contiguous:
            return None, f"{label} has shape {value.shape}, expected {shape} (C order)"
        if finite and not np.isfinite(value).all():
            return None, f"{label} has non-finite values"
        return value, None

    if getattr(svc, "_impl", None) != _SVC_IMPL:
        return f"classifier._impl is {getattr(svc, '_impl', None)!r}, expected {_SVC_IMPL!r}"
    if getattr(svc, "kernel", None) not in KERNELS:
        return f"classifier.kernel is {svc.kernel!r}, expected one of {KERNELS}"
    if getattr(svc, "_sparse", None) is not False:
        return "classifier._sparse must be False (a dense model)"
    if getattr(svc, "decision_function_shape", None) != "ovr":
        return "classifier.decision_function_shape must be 'ovr'"
    classes = svc.classes_
    if not isinstance(classes, np.ndarray) or classes.ndim != 1 or len(classes) < 2 \
            or len(np.unique(classes)) != len(classes):
        return "classifier.classes_ must list two or more different classes"
    n_classes = len(classes)
    n_pairs = n_classes * (n_classes - 1) // 2
    counts, problem = array(svc, "_n_support", np.int32, (n_classes,))
    if problem:
        return problem
    if (counts < 1).any():
        return f"classifier._n_support has a class without support vectors: {counts.tolist()}"
    vectors = getattr(svc, "support_vectors_", None)
    n_sv = int(counts.sum())
    if not isinstance(vectors, np.ndarray) or vectors.ndim != 2 or len(vectors) != n_sv:
        rows = len(vectors) if isinstance(vectors, np.ndarray) and vectors.ndim == 2 else "no"
        return (f"classifier._n_support sums to {n_sv} support vectors, but "
                f"classifier.support_vectors_ has {rows} rows")
    checks = [(svc, "support_", np.int32, (n_sv,)),
              (svc, "support_vectors_", np.float64, (n_sv, n_features)),
              (svc, "_dual_coef_", np.float64, (n_classes - 1, n_sv)),
              (svc, "_intercept_", np.float64, (n_pairs,))]
    # Platt-scaling pairs: empty unless the model was fitted with probability=True.
    n_prob = n_pairs if len(getattr(svc, "_probA", ())) == n_pairs else 0
    checks += [(svc, "_probA", np.float64, (n_prob,)), (svc, "_probB", np.float64, (n_prob,))]
    if scaler.with_mean:
        checks.append((scaler, "mean_", np.float64, (n_features,)))
    if scaler.with_std:
        checks.append((scaler, "scale_", np.float64, (n_features,)))
    for owner, name, dtype, shape in checks:
        value, problem = array(owner, name, dtype, shape)
        if problem:
            return problem
        if name == "scale_" and (value <= 0).any():
            return f"scaler.scale_ must be > 0, got {value.min()} (a feature would be divided by it)"
    def number(value):
        return isinstance(value, (int, float, np.integer, np.floating)) \
            and not isinstance(value, bool) and bool(np.isfinite(value))

    if not (number(svc._gamma) and svc._gamma > 0):
        return f"classifier._gamma is {svc._gamma!r}, expected a finite number > 0"
    if not number(svc.coef0):
        return f"classifier.coef0 is {svc.coef0!r}, expected a finite number"
    if not (number(svc.degree) and svc.degree >= 0 and float(svc.degree).is_integer()):
        return f"classifier.degree is {svc.degree!r}, expected a whole number >= 0"
    if not (number(svc.cache_size) and svc.cache_size > 0):
        return f"classifier.cache_size is {svc.cache_size!r}, expected a number > 0"
    return None


def predict(model: TrainedClassifier, features) -> tuple[list[str], np.ndarray]:
    """``(labels, confidences)`` for (n, length) or (length,) features; see module docstring.
    Closed set: every row gets one of the model's labels (``predict_open_set`` adds the
    novelty test)."""
    features = _feature_rows(model, features)
    return _predict_standardised(model, model.standardise(features))


def _feature_rows(model: TrainedClassifier, features) -> np.ndarray:
    """(n, length) float64 features of one row or many; ValueError for another length."""
    features = np.asarray(features, np.float64)
    if features.ndim == 1:
        features = features[None, :]
    length = model.feature_config.length
    if features.ndim != 2 or features.shape[1] != length:
        raise ValueError(f"features must have shape (n, {length}), got {features.shape}")
    return features


def _predict_standardised(model: TrainedClassifier, standardised: np.ndarray
                          ) -> tuple[list[str], np.ndarray]:
    if len(standardised) == 0:
        return [], np.zeros(0)
    scores = np.asarray(model.decision(standardised))
    if scores.ndim == 1:  # two classes: one signed score for the second class
        scores = np.stack([-scores, scores], axis=1)
    scores = scores - scores.max(axis=1, keepdims=True)
    weights = np.exp(scores)
    probabilities = weights / weights.sum(axis=1, keepdims=True)
    best = probabilities.argmax(axis=1)
    labels = [model.labels[i] for i in best]
    return labels, probabilities[np.arange(len(best)), best]


def _occluded_rows(occluded, n: int) -> np.ndarray | None:
    """``occluded`` as an (n,) bool array (None stays None: no row is)."""
    if occluded is None:
        return None
    rows = np.asarray(occluded)
    if rows.shape != (n,) or rows.dtype != bool:
        raise ValueError(f"occluded must be an ({n},) bool array, one flag per row of the "
                         f"features, got {rows.dtype} {rows.shape}")
    return rows


def novelties(model: TrainedClassifier, features, labels, occluded=None, *,
              standardised: np.ndarray | None = None) -> np.ndarray:
    """(n, 2): per row, the colour and the size test's distance over its class's threshold
    (see the module docstring); zeros for a model without an open set. ``labels`` are the
    rows' classes (``predict``'s); ``occluded``: None or (n,) bool, the rows that may be
    partly hidden in their view (``occlusion.occluded``), whose size is only a lower
    bound; ``standardised``: ``model.standardise(features)`` when the caller has it."""
    features = _feature_rows(model, features)
    occluded = _occluded_rows(occluded, len(features))
    if model.open_set is None or not len(features):
        return np.zeros((len(features), 2))
    classes = np.array([model.labels.index(label) for label in labels], np.int64)
    if standardised is None:
        standardised = model.standardise(features)
    return model.open_set.novelties(standardised, log_sizes(features), classes, occluded)


def novelty(model: TrainedClassifier, features, labels, occluded=None, *,
            standardised: np.ndarray | None = None) -> np.ndarray:
    """Per row, the larger of ``novelties``: above 1 is unknown."""
    return novelties(model, features, labels, occluded, standardised=standardised).max(axis=1)


def predict_open_set(model: TrainedClassifier, features, occluded=None
                     ) -> tuple[list[str], np.ndarray, list[str], np.ndarray]:
    """``(labels, confidences, guesses, novelties)``: ``guesses`` are ``predict``'s labels,
    ``labels`` the same with UNKNOWN_LABEL where the novelty exceeds 1 (see ``novelty``;
    ``occluded`` as there); confidences are the guesses'."""
    features = _feature_rows(model, features)
    standardised = model.standardise(features)
    guesses, confidences = _predict_standardised(model, standardised)
    novelties = novelty(model, features, guesses, occluded, standardised=standardised)
    return open_set_labels(guesses, novelties), confidences, guesses, novelties


def open_set_labels(guesses, novelties) -> list[str]:
    """The guesses, with UNKNOWN_LABEL where the novelty exceeds 1."""
    return [UNKNOWN_LABEL if n > 1.0 else g for g, n in zip(guesses, novelties)]
