"""train_svm: cross-validate and train the object classifier on a captured dataset.

    train_svm [DATASET] [--model models/classifier/model.skops] [--report-dir docs/images]

DATASET (default models/classifier/training_set.npz) is written by ``capture_features``.
A dataset whose feature configuration differs from the runtime's (the params file's
classifier_node feature_* parameters) is refused: its model would be refused on load.

Prints the stratified k-fold cross-validated accuracy (seeded), a classification report
and the most confused pairs; writes the confusion matrix, raw and row-normalised, as PNG
images to the report folder. A dataset captured under several lights (capture_features
--lights) is also cross-validated by light: each fold's lights are held out of its
training, the test a new room puts the model to. Then the classifier is fitted on the
whole dataset, its open-set test calibrated (pr2_perception.classifier.calibrate_open_set:
colour and size thresholds at a tolerance times a percentile of held-out distances, across
lights when there are several) and checked leaving each object out (the share of an object
never trained on that comes out unknown), and the model file is written (skops, see pr2_perception.classifier). ``--check-scenes`` finally
recognises the simulator's test scenes with the new model.
"""
from __future__ import annotations

import argparse
import io
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pr2_perception.atomic import write_bytes_atomic
from pr2_perception.classifier import (DEFAULT_PERCENTILE, DEFAULT_TOLERANCE, UNKNOWN_LABEL,
                                       TrainedClassifier, fit_classifier, fit_open_set,
                                       predict, predict_open_set, save_model)
from pr2_perception.pipeline import load_params
from . import defaults
from .dataset import DatasetError, light_groups, read_dataset
from .ground_truth import select_catalogue
from .scene_check import check_scenes, report, scene_names

DEFAULT_FOLDS = 5
DEFAULT_KERNEL = "rbf"
DEFAULT_C = 10.0
DEFAULT_GAMMA = "scale"
DEFAULT_CLIP = 3.0
# The open set is on: --open-set-percentile 0 turns it off.
DEFAULT_OPEN_SET_PERCENTILE = DEFAULT_PERCENTILE


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="train_svm",
                                     description="Train the object classifier on a dataset.")
    parser.add_argument("dataset", nargs="?",
                        help="dataset file (default models/classifier/training_set.npz)")
    parser.add_argument("--params", help="perception params file (default: config/perception.yaml)")
    parser.add_argument("--model", help="model file to write (default: the params file's "
                                        "model_path, models/classifier/model.skops)")
    parser.add_argument("--report-dir", help="folder for the confusion matrix images "
                                             "(default docs/images)")
    parser.add_argument("--folds", type=int, default=DEFAULT_FOLDS,
                        help=f"cross-validation folds (default {DEFAULT_FOLDS})")
    parser.add_argument("--seed", type=int, default=defaults.SEED,
                        help=f"fold shuffling seed (default {defaults.SEED})")
    parser.add_argument("--kernel", default=DEFAULT_KERNEL,
                        choices=("rbf", "linear", "poly", "sigmoid"))
    parser.add_argument("--C", type=float, default=DEFAULT_C,
                        help=f"SVC regularisation (default {DEFAULT_C:g})")
    parser.add_argument("--gamma", default=DEFAULT_GAMMA,
                        help=f"RBF gamma: 'scale', 'auto' or a number (default {DEFAULT_GAMMA})")
    parser.add_argument("--clip", type=float, default=DEFAULT_CLIP,
                        help="clip standardised features to +-clip; 0 = no clipping "
                             f"(default {DEFAULT_CLIP:g})")
    parser.add_argument("--open-set-percentile", type=float, default=DEFAULT_OPEN_SET_PERCENTILE,
                        metavar="P",
                        help="label clusters unlike every training capture 'unknown', with "
                             "thresholds at this percentile of each class's held-out distances; "
                             "0: no open set (default "
                             f"{DEFAULT_OPEN_SET_PERCENTILE:g})")
    parser.add_argument("--open-set-tolerance", type=float, default=DEFAULT_TOLERANCE,
                        metavar="T",
                        help="the open set's thresholds are T times that percentile: room for "
                             "a known object partly hidden or under a new light (default "
                             f"{DEFAULT_TOLERANCE:g})")
    parser.add_argument("--check-scenes", nargs="?", const=",".join(defaults.TEST_SCENES),
                        help="afterwards recognise these simulator scenes with the new model "
                             f"(default {','.join(defaults.TEST_SCENES)})")
    parser.add_argument("--models-dir", action="append", metavar="DIR",
                        help="with --check-scenes: object model folder(s), as for "
                             "capture_features (default: the simulator's catalogue)")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bar (there is none when stderr is not a terminal)")
    return parser


def _gamma(value: str):
    if value in ("scale", "auto"):
        return value
    try:
        gamma = float(value)
    except ValueError:
        raise ValueError(f"--gamma must be 'scale', 'auto' or a positive number, got {value!r}")
    if gamma <= 0:
        raise ValueError(f"--gamma must be positive, got {gamma}")
    return gamma


def cross_validate(features, labels, feature_config, folds: int, seed: int, quiet: bool = False, **svc):
    """Out-of-fold predictions ``(predicted, fold_accuracies)`` of stratified k-fold CV,
    each fold trained exactly as the shipped model is (``fit_classifier``); a progress bar
    of the folds on a terminal unless ``quiet``."""
    from sklearn.model_selection import StratifiedKFold
    from tqdm import tqdm

    splitter = StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed)
    predicted = np.empty(len(labels), dtype=labels.dtype)
    accuracies = []
    # disable=None: tqdm shows the bar on a terminal only, so logs and CI stay clean.
    for train, test in tqdm(splitter.split(features, labels), total=folds, desc="cross-validation",
                            unit="fold", file=sys.stderr, leave=False, disable=True if quiet else None):
        model = fit_classifier(features[train], labels[train], feature_config, **svc)
        fold_labels, _ = predict(model, features[test])
        predicted[test] = fold_labels
        accuracies.append(float(np.mean(predicted[test] == labels[test])))
    return predicted, accuracies


def cross_validate_by_light(features, labels, groups, feature_config, folds: int,
                            percentile: float = DEFAULT_PERCENTILE,
                            tolerance: float = DEFAULT_TOLERANCE, quiet: bool = False, **svc):
    """Out-of-fold ``(guesses, open-set labels)`` of a k-fold split by light (GroupKFold on
    ``groups``): no capture under a fold's lights is in its training, threshold
    calibration included."""
    from sklearn.model_selection import GroupKFold
    from tqdm import tqdm

    guesses = np.empty(len(labels), dtype=object)
    open_labels = np.empty(len(labels), dtype=object)
    splits = GroupKFold(n_splits=folds).split(features, labels, groups)
    for train, test in tqdm(splits, total=folds, desc="cross-validation by light", unit="fold",
                            file=sys.stderr, leave=False, disable=True if quiet else None):
        model = fit_open_set(features[train], labels[train], feature_config, groups[train],
                             percentile, tolerance, **svc)
        fold_labels, _, fold_guesses, _ = predict_open_set(model, features[test])
        guesses[test], open_labels[test] = fold_guesses, fold_labels
    return guesses.astype(str), open_labels.astype(str)


def leave_one_object_out(features, labels, groups, feature_config,
                         percentile: float = DEFAULT_PERCENTILE,
                         tolerance: float = DEFAULT_TOLERANCE, **svc) -> dict[str, float]:
    """Per object, the share of its rows labelled unknown by a model trained (and
    calibrated) on the other objects only: how well the open set rejects the unseen."""
    shares = {}
    for name in sorted(set(labels)):
        others = labels != name
        model = fit_open_set(features[others], labels[others], feature_config,
                             None if groups is None else groups[others], percentile, tolerance,
                             **svc)
        open_labels, _, _, _ = predict_open_set(model, features[~others])
        shares[str(name)] = float(np.mean(np.asarray(open_labels) == UNKNOWN_LABEL))
    return shares


def confused_pairs(matrix: np.ndarray, names) -> list[tuple[str, str, int, float]]:
    """Off-diagonal entries ``(true, predicted, count, share of true)``, largest first."""
    totals = matrix.sum(axis=1)
    pairs = [(names[i], names[j], int(matrix[i, j]), matrix[i, j] / max(totals[i], 1))
             for i in range(len(names)) for j in range(len(names)) if i != j and matrix[i, j]]
    return sorted(pairs, key=lambda p: (-p[2], p[0], p[1]))


def confusion_png(matrix: np.ndarray, names, normalised: bool, title: str) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.metrics import ConfusionMatrixDisplay

    values = matrix / np.maximum(matrix.sum(axis=1, keepdims=True), 1) if normalised else matrix
    figure, axes = plt.subplots(figsize=(7.5, 6.5), dpi=110)
    display = ConfusionMatrixDisplay(values, display_labels=list(names))
    display.plot(ax=axes, cmap="Blues", colorbar=True, xticks_rotation=45,
                 values_format=".2f" if normalised else "d")
    if normalised:
        display.im_.set_clim(0.0, 1.0)
    axes.set_title(title)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    return buffer.getvalue()


@dataclass(frozen=True)
class TrainingResult:
    model: TrainedClassifier
    """Fitted on the whole dataset, and saved to ``model_path``."""
    model_path: Path
    accuracy: float
    """Cross-validated (out-of-fold) accuracy."""
    fold_accuracies: list[float]
    names: list[str]
    matrix: np.ndarray
    """Confusion matrix of the out-of-fold predictions; rows true, columns predicted."""
    images: list[Path]
    """The confusion matrix images, raw and row-normalised."""


def train(dataset_path=None, params=None, *, model_path=None, report_dir=None,
          folds: int = DEFAULT_FOLDS, seed: int = defaults.SEED, kernel: str = DEFAULT_KERNEL,
          C: float = DEFAULT_C, gamma=DEFAULT_GAMMA, clip: float = DEFAULT_CLIP,
          open_set_percentile: float = DEFAULT_OPEN_SET_PERCENTILE,
          open_set_tolerance: float = DEFAULT_TOLERANCE, log=print,
          quiet: bool = False) -> TrainingResult:
    """Cross-validate, write the confusion matrices, fit on all rows and save the model.

    Every argument defaults as the command's option does (``params``: those of
    config/perception.yaml). The report goes to ``log`` line by line, and a progress bar to
    a terminal's stderr unless ``quiet``. Raises
    ValueError (DatasetError included) for an unusable request before anything is written,
    OSError when writing.
    """
    params = load_params(defaults.params_file()) if params is None else params
    dataset_path = Path(dataset_path) if dataset_path else defaults.dataset_path()
    if folds < 2:
        raise ValueError(f"--folds must be at least 2, got {folds}")
    if C <= 0:
        raise ValueError(f"--C must be positive, got {C}")
    if not 0 <= open_set_percentile <= 100:
        raise ValueError(f"--open-set-percentile must be within [0, 100], got "
                         f"{open_set_percentile}")
    if not open_set_tolerance >= 1:
        raise ValueError(f"--open-set-tolerance must be at least 1, got {open_set_tolerance}")
    dataset = read_dataset(dataset_path)
    runtime = params.classifier.feature_config
    dataset.check_feature_config(runtime, dataset_path)
    counts = dataset.counts
    if len(counts) < 2:
        raise DatasetError(f"{dataset_path}: a classifier needs at least two objects, "
                           f"the dataset has {sorted(counts)}")
    scarce = {n: c for n, c in counts.items() if c < folds}
    if scarce:
        raise DatasetError(f"{dataset_path}: {folds}-fold cross-validation needs at "
                           f"least {folds} rows per object; too few for {scarce}")

    from sklearn.metrics import classification_report, confusion_matrix

    svc = {"kernel": kernel, "C": C, "gamma": gamma, "clip": clip if clip > 0 else None}
    features, labels = dataset.features, dataset.labels
    names = sorted(counts)
    log(f"train_svm: {len(labels)} rows, {len(names)} objects, {runtime.length} features "
        f"({dataset_path})")
    start = time.monotonic()
    predicted, fold_accuracies = cross_validate(features, labels, runtime, folds, seed, quiet=quiet, **svc)
    cv_time = time.monotonic() - start
    accuracy = float(np.mean(predicted == labels))
    matrix = confusion_matrix(labels, predicted, labels=names)
    log(f"{folds}-fold cross-validated accuracy: {accuracy:.4f} "
        f"(folds: {', '.join(f'{a:.3f}' for a in fold_accuracies)}; "
        f"std {np.std(fold_accuracies):.4f}; {cv_time:.1f} s)")
    log(classification_report(labels, predicted, labels=names, digits=3, zero_division=0))
    log("confusion matrix (rows: true, columns: predicted; " + ", ".join(names) + "):")
    log(str(matrix))
    pairs = confused_pairs(matrix, names)
    if pairs:
        log("confused pairs (true -> predicted):")
        for true, guess, count, share in pairs:
            log(f"  {true} -> {guess}: {count} ({100 * share:.1f} % of {true})")
    else:
        log("confused pairs: none")

    report_dir = Path(report_dir) if report_dir else defaults.report_dir()
    model_path = Path(model_path) if model_path else defaults.model_path(params)
    title = f"{folds}-fold CV, accuracy {accuracy:.3f}, {len(labels)} captures"
    images = []
    for name, normalised, suffix in (("confusion_matrix.png", False, ""),
                                     ("confusion_matrix_normalised.png", True,
                                      " (row-normalised)")):
        png = confusion_png(matrix, names, normalised, title + suffix)
        images.append(write_bytes_atomic(report_dir / name, png))
    groups = light_groups(dataset)
    light_cv = None
    if groups is not None and len(set(groups)) >= folds:
        start = time.monotonic()
        guesses, open_labels = cross_validate_by_light(
            features, labels, groups, runtime, folds, open_set_percentile, open_set_tolerance,
            quiet, **svc)
        light_cv = float(np.mean(guesses == labels))
        false_unknown = float(np.mean(open_labels == UNKNOWN_LABEL))
        with_open_set = (f"; with the open set {np.mean(open_labels == labels):.4f}, "
                         f"{100 * false_unknown:.2f} % labelled unknown"
                         if open_set_percentile > 0 else "")
        log(f"{folds}-fold cross-validation by light ({len(set(groups))} lights, each fold's "
            f"held out of its training): accuracy {light_cv:.4f}{with_open_set} "
            f"({time.monotonic() - start:.1f} s)")
        for true, guess, count, share in confused_pairs(
                confusion_matrix(labels, guesses, labels=names), names):
            log(f"  by light: {true} -> {guess}: {count} ({100 * share:.1f} % of {true})")
    leave_out = None
    if open_set_percentile > 0 and len(names) >= 3:
        leave_out = leave_one_object_out(features, labels, groups, runtime,
                                         open_set_percentile, open_set_tolerance, **svc)
        log("open set, each object left out of training: share labelled unknown: "
            + ", ".join(f"{n} {100 * v:.1f} %" for n, v in leave_out.items()))
    start = time.monotonic()
    metadata = {
        "dataset": dataset_path.name, "samples": int(len(labels)),
        "counts": {n: int(c) for n, c in counts.items()}, "dataset_seed": int(dataset.seed),
        "cv_folds": int(folds), "cv_seed": int(seed), "cv_accuracy": accuracy,
        "kernel": kernel, "C": float(C), "gamma": str(gamma),
        "capture": {k: dataset.capture[k] for k in ("source", "clouds_dir", "width", "height",
                                                      "per_object", "lying_share", "tilt",
                                                      "lights")
                    if k in dataset.capture},
        "open_set_percentile": float(open_set_percentile),
        "open_set_tolerance": float(open_set_tolerance),
    }
    if light_cv is not None:
        metadata["light_cv_accuracy"] = light_cv
    if leave_out is not None:
        metadata["leave_one_object_out_unknown"] = leave_out
    model = fit_open_set(features, labels, runtime, groups, open_set_percentile,
                         open_set_tolerance, metadata=metadata, **svc)
    save_model(model_path, model)
    fit_time = time.monotonic() - start
    log(f"confusion matrices: {images[0]}, {images[1]}")
    log(f"model: {model_path} (fitted on all {len(labels)} rows in {fit_time:.1f} s)")
    return TrainingResult(model, model_path, accuracy, fold_accuracies, names, matrix, images)


def train_and_check(dataset_path, params, *, scenes=None, models_dir=None, **options) -> int:
    """The train_svm command once its arguments are read (capture_features --train runs it
    too): ``train`` with ``options``, then, with ``scenes`` (comma-separated), recognise
    those simulator scenes with the new model (``models_dir``: catalogue folders added).
    Errors are printed; returns the exit status."""
    try:
        result = train(dataset_path, params, **options)
    except (OSError, ValueError) as error:
        print(f"train_svm: error: {error}", file=sys.stderr)
        return 2
    if scenes:
        try:
            catalogue = select_catalogue(models_dir, None) if models_dir else None
            results = check_scenes(scene_names(scenes), result.model, params, catalogue)
        except ValueError as error:
            print(f"train_svm: error: scene check: {error}", file=sys.stderr)
            return 2
        print(report(results))
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        params = load_params(args.params or defaults.params_file())
        gamma = _gamma(args.gamma)
    except (OSError, ValueError) as error:
        print(f"train_svm: error: {error}", file=sys.stderr)
        return 2
    return train_and_check(args.dataset, params, scenes=args.check_scenes,
                           models_dir=args.models_dir, model_path=args.model,
                           report_dir=args.report_dir, folds=args.folds, seed=args.seed,
                           kernel=args.kernel, C=args.C, gamma=gamma, clip=args.clip,
                           open_set_percentile=args.open_set_percentile,
                           open_set_tolerance=args.open_set_tolerance, quiet=args.quiet)


if __name__ == "__main__":
    sys.exit(main())
