"""The object classifier: an SVC on standardised feature vectors, and its model file.

A model file is a skops archive (never a pickle): skops rebuilds only the
types it is told to trust, so loading a file cannot run code. The file holds
one dict::

    format: "pr2_perception.classifier", format_version: 1,
    classifier: sklearn SVC, scaler: sklearn StandardScaler,
    labels: [str, ...], feature_config: {FeatureConfig fields}, metadata: {...},
    clip: float or None (standardised features are clipped to +-clip)

``load_model`` refuses files with any type outside :data:`TRUSTED_TYPES`,
files of another structure, and models whose feature configuration differs
from the runtime's (naming the fields).

Confidences: scikit-learn 1.9 deprecates ``SVC(probability=True)``, and its
Platt scaling could disagree with ``predict`` anyway. ``predict`` therefore
takes the softmax of the SVC's one-vs-rest decision values; the label is
their argmax, so label and confidence always agree. The confidence is a
relative score in (0, 1] (1/n_classes when undecided), not a calibrated
probability.
"""
from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .features import FeatureConfig

FORMAT = "pr2_perception.classifier"
FORMAT_VERSION = 1
UNKNOWN_LABEL = "unknown"
TRAIN_COMMAND = "train_svm"
# Types a model file may contain beyond skops' always-safe built-ins
# (dict, list, str, numbers, NumPy arrays).
TRUSTED_TYPES = [
    "sklearn.svm._classes.SVC",
    "sklearn.preprocessing._data.StandardScaler",
]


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

    def standardise(self, features: np.ndarray) -> np.ndarray:
        z = self.scaler.transform(features)
        return z if self.clip is None else np.clip(z, -self.clip, self.clip)


def fit_classifier(features, labels, feature_config: FeatureConfig, *, kernel: str = "rbf",
                   C: float = 10.0, gamma="scale", clip: float | None = 3.0,
                   metadata: dict | None = None) -> TrainedClassifier:
    """Standardise ``features`` (n_samples, feature_config.length), clip, and fit an SVC."""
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
    scaler = StandardScaler().fit(features)
    svc = SVC(kernel=kernel, C=C, gamma=gamma, decision_function_shape="ovr")
    model = TrainedClassifier(svc, scaler, (), feature_config, dict(metadata or {}),
                              None if clip is None else float(clip))
    svc.fit(model.standardise(features), labels)
    return TrainedClassifier(svc, scaler, tuple(str(c) for c in svc.classes_), feature_config,
                             model.metadata, model.clip)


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
        untrusted = sio.get_untrusted_types(file=path)
    except (zipfile.BadZipFile, KeyError, ValueError, TypeError) as error:
        raise ModelError(
            f"{path} is not a valid model file (expected a skops archive written by "
            f"`{TRAIN_COMMAND}`): {error}"
        ) from None
    refused = sorted(set(untrusted) - set(TRUSTED_TYPES))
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
    if not isinstance(labels, list) or [str(c) for c in svc.classes_] != labels:
        raise invalid("'labels' do not match the classifier's classes")
    try:
        config = FeatureConfig.from_dict(dict(content.get("feature_config") or {}))
    except (TypeError, ValueError) as error:
        raise invalid(f"bad feature_config: {error}") from None
    if scaler.n_features_in_ != config.length or svc.n_features_in_ != config.length:
        raise invalid(f"it expects {svc.n_features_in_} features, its feature_config gives "
                      f"{config.length}")
    if runtime_feature_config is not None:
        differences = config.differences(runtime_feature_config)
        if differences:
            raise FeatureConfigMismatch(path, differences)
    clip = content.get("clip")
    if clip is not None and not (isinstance(clip, float) and clip > 0):
        raise invalid(f"'clip' must be a positive float or None, got {clip!r}")
    metadata = content.get("metadata") or {}
    return TrainedClassifier(svc, scaler, tuple(labels), config, dict(metadata), clip)


def predict(model: TrainedClassifier, features) -> tuple[list[str], np.ndarray]:
    """``(labels, confidences)`` for (n, length) or (length,) features; see module docstring."""
    features = np.asarray(features, np.float64)
    if features.ndim == 1:
        features = features[None, :]
    length = model.feature_config.length
    if features.ndim != 2 or features.shape[1] != length:
        raise ValueError(f"features must have shape (n, {length}), got {features.shape}")
    if len(features) == 0:
        return [], np.zeros(0)
    scores = np.asarray(model.classifier.decision_function(model.standardise(features)))
    if scores.ndim == 1:  # two classes: one signed score for the second class
        scores = np.stack([-scores, scores], axis=1)
    scores = scores - scores.max(axis=1, keepdims=True)
    weights = np.exp(scores)
    probabilities = weights / weights.sum(axis=1, keepdims=True)
    best = probabilities.argmax(axis=1)
    labels = [model.labels[i] for i in best]
    return labels, probabilities[np.arange(len(best)), best]
