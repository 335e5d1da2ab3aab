"""Training datasets: feature vectors captured by ``capture_features``, read by ``train_svm``.

A dataset is an ``.npz`` archive (NumPy arrays only, read without pickle) holding

    features        (n, length) float64, one row per capture
    labels          (n,) str, the object of each row
    feature_config  JSON of the FeatureConfig the rows were computed with
    params          JSON of the perception parameters (ROS params-file structure) used
    capture         JSON of where the rows came from: ``source`` "simulator" with the capture
                    settings (resolution, poses, seed, objects, ...), or "recorded clouds"
                    with the folder, each row's file (bag, topic, message) and the clouds
                    skipped
    counts          JSON {object: rows}
    seed            int

Written deterministically (fixed zip timestamps, a fixed member order), so the same
capture settings and seed give a byte-identical file, and atomically.
"""
from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pr2_perception.atomic import write_bytes_atomic
from pr2_perception.features import FeatureConfig

CAPTURE_COMMAND = "capture_features"
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)  # the earliest time a zip entry can carry
_MEMBERS = ("features", "labels", "feature_config", "params", "capture", "counts", "seed")


class DatasetError(ValueError):
    """A file that is not a usable training dataset."""


class DatasetFeatureMismatch(DatasetError):
    """The dataset's features were computed differently from the runtime's."""

    def __init__(self, path, differences: dict):
        self.differences = differences
        listed = ", ".join(f"{k}: dataset {a!r} vs runtime {b!r}"
                           for k, (a, b) in differences.items())
        super().__init__(
            f"{path}: the dataset's feature configuration differs from the runtime's "
            f"({listed}); a model trained on it would be refused at run time. Recapture with "
            f"`{CAPTURE_COMMAND} --params <the runtime params file>`, or set the "
            f"classifier_node feature_* parameters to the dataset's values")


@dataclass(frozen=True)
class Dataset:
    features: np.ndarray
    labels: np.ndarray
    feature_config: FeatureConfig
    seed: int
    params: dict = field(default_factory=dict)
    capture: dict = field(default_factory=dict)

    def __post_init__(self):
        features = np.asarray(self.features, np.float64)
        labels = np.asarray([str(label) for label in self.labels], dtype=str)
        if features.ndim != 2 or features.shape[1] != self.feature_config.length:
            raise DatasetError(f"features must have shape (n, {self.feature_config.length}), "
                               f"got {features.shape}")
        if len(labels) != len(features):
            raise DatasetError(f"{len(labels)} labels for {len(features)} feature rows")
        object.__setattr__(self, "features", features)
        object.__setattr__(self, "labels", labels)

    @property
    def counts(self) -> dict[str, int]:
        names, counts = np.unique(self.labels, return_counts=True)
        return {str(n): int(c) for n, c in zip(names, counts)}

    def check_feature_config(self, runtime: FeatureConfig, path="dataset") -> None:
        """Raise DatasetFeatureMismatch unless the rows were computed as ``runtime`` computes."""
        differences = self.feature_config.differences(runtime)
        if differences:
            raise DatasetFeatureMismatch(path, differences)


def point_summary(sizes) -> dict:
    """``{min, median, max}`` of one object's cluster sizes, as ``capture["cluster_points"]``
    records them."""
    return {"min": int(np.min(sizes)), "median": float(np.median(sizes)),
            "max": int(np.max(sizes))}


def _json(value) -> np.ndarray:
    return np.array(json.dumps(value, sort_keys=True))


def dataset_bytes(dataset: Dataset) -> bytes:
    arrays = {
        "features": dataset.features,
        "labels": dataset.labels,
        "feature_config": _json(dataset.feature_config.to_dict()),
        "params": _json(dataset.params),
        "capture": _json(dataset.capture),
        "counts": _json(dataset.counts),
        "seed": np.array(int(dataset.seed), np.int64),
    }
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name in _MEMBERS:
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, member.getvalue())
    return buffer.getvalue()


def write_dataset(path, dataset: Dataset) -> Path:
    return write_bytes_atomic(path, dataset_bytes(dataset))


def read_dataset(path) -> Dataset:
    """Load a dataset file; DatasetError (naming the file) when it is not one."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"no dataset at {path}; capture one with `{CAPTURE_COMMAND}`")
    try:
        with np.load(path, allow_pickle=False) as archive:
            missing = [name for name in _MEMBERS if name not in archive.files]
            if missing:
                raise DatasetError(f"{path} is not a training dataset: missing {missing}")
            content = {name: archive[name] for name in _MEMBERS}
    except DatasetError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise DatasetError(f"{path} is not a readable .npz dataset: {error}") from None
    try:
        config = FeatureConfig.from_dict(json.loads(str(content["feature_config"])))
        params = json.loads(str(content["params"]))
        capture = json.loads(str(content["capture"]))
    except (TypeError, ValueError) as error:
        raise DatasetError(f"{path}: bad metadata: {error}") from None
    return Dataset(content["features"], content["labels"], config, int(content["seed"]),
                   params, capture)


def light_groups(dataset) -> np.ndarray | None:
    """Each row's light number when the dataset was captured under several lights, else None."""
    light = dataset.capture.get("light")
    if not light or len(light) != len(dataset.labels) or len(set(light)) < 2:
        return None
    return np.asarray(light, np.int64)
