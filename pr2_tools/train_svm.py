"""train_svm: cross-validate and train the object classifier on a captured dataset.

    train_svm [DATASET] [--model models/classifier/model.skops] [--report-dir docs/images]

DATASET (default models/classifier/training_set.npz) is written by ``capture_features``.
A dataset whose feature configuration differs from the runtime's (the params file's
classifier_node feature_* parameters) is refused: its model would be refused on load.

Prints the stratified k-fold cross-validated accuracy (seeded), a classification report
and the most confused pairs; writes the confusion matrix, raw and row-normalised, as PNG
images to the report folder; then fits the classifier on the whole dataset and writes
the model file (skops, see pr2_perception.classifier). ``--check-scenes`` finally
recognises the simulator's test scenes with the new model.
"""
from __future__ import annotations

import argparse
import io
import sys
import time
from pathlib import Path

import numpy as np

from pr2_perception import paths
from pr2_perception.atomic import write_bytes_atomic
from pr2_perception.classifier import fit_classifier, predict, save_model
from pr2_perception.pipeline import load_params
from .dataset import DatasetError, read_dataset

DEFAULT_FOLDS = 5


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
    parser.add_argument("--seed", type=int, default=0, help="fold shuffling seed (default 0)")
    parser.add_argument("--kernel", default="rbf", choices=("rbf", "linear", "poly", "sigmoid"))
    parser.add_argument("--C", type=float, default=10.0, help="SVC regularisation (default 10)")
    parser.add_argument("--gamma", default="scale",
                        help="RBF gamma: 'scale', 'auto' or a number (default scale)")
    parser.add_argument("--clip", type=float, default=3.0,
                        help="clip standardised features to +-clip; 0 = no clipping (default 3)")
    parser.add_argument("--check-scenes", nargs="?", const="test1,test2,test3",
                        help="afterwards recognise these simulator scenes with the new model "
                             "(default test1,test2,test3)")
    parser.add_argument("--models-dir", action="append", metavar="DIR",
                        help="with --check-scenes: object model folder(s), as for "
                             "capture_features (default: the simulator's catalogue)")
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


def cross_validate(features, labels, feature_config, folds: int, seed: int, **svc):
    """Out-of-fold predictions ``(predicted, fold_accuracies)`` of stratified k-fold CV,
    each fold trained exactly as the shipped model is (``fit_classifier``)."""
    from sklearn.model_selection import StratifiedKFold

    splitter = StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed)
    predicted = np.empty(len(labels), dtype=labels.dtype)
    accuracies = []
    for train, test in splitter.split(features, labels):
        model = fit_classifier(features[train], labels[train], feature_config, **svc)
        fold_labels, _ = predict(model, features[test])
        predicted[test] = fold_labels
        accuracies.append(float(np.mean(predicted[test] == labels[test])))
    return predicted, accuracies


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


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from .capture_features import default_dataset_path, default_params_file

    dataset_path = Path(args.dataset) if args.dataset else default_dataset_path()
    params_file = args.params or default_params_file()
    try:
        params = load_params(params_file)
        gamma = _gamma(args.gamma)
        if args.folds < 2:
            raise ValueError(f"--folds must be at least 2, got {args.folds}")
        if args.C <= 0:
            raise ValueError(f"--C must be positive, got {args.C}")
        dataset = read_dataset(dataset_path)
        runtime = params.classifier.feature_config
        dataset.check_feature_config(runtime, dataset_path)
        counts = dataset.counts
        if len(counts) < 2:
            raise DatasetError(f"{dataset_path}: a classifier needs at least two objects, "
                               f"the dataset has {sorted(counts)}")
        scarce = {n: c for n, c in counts.items() if c < args.folds}
        if scarce:
            raise DatasetError(f"{dataset_path}: {args.folds}-fold cross-validation needs at "
                               f"least {args.folds} rows per object; too few for {scarce}")
    except (OSError, ValueError) as error:
        print(f"train_svm: error: {error}", file=sys.stderr)
        return 2

    from sklearn.metrics import classification_report, confusion_matrix

    svc = {"kernel": args.kernel, "C": args.C, "gamma": gamma,
           "clip": args.clip if args.clip > 0 else None}
    features, labels = dataset.features, dataset.labels
    names = sorted(counts)
    print(f"train_svm: {len(labels)} rows, {len(names)} objects, {runtime.length} features "
          f"({dataset_path})")
    start = time.monotonic()
    predicted, fold_accuracies = cross_validate(features, labels, runtime, args.folds,
                                                args.seed, **svc)
    cv_time = time.monotonic() - start
    accuracy = float(np.mean(predicted == labels))
    matrix = confusion_matrix(labels, predicted, labels=names)
    print(f"{args.folds}-fold cross-validated accuracy: {accuracy:.4f} "
          f"(folds: {', '.join(f'{a:.3f}' for a in fold_accuracies)}; "
          f"std {np.std(fold_accuracies):.4f}; {cv_time:.1f} s)")
    print(classification_report(labels, predicted, labels=names, digits=3, zero_division=0))
    print("confusion matrix (rows: true, columns: predicted; " + ", ".join(names) + "):")
    print(matrix)
    pairs = confused_pairs(matrix, names)
    if pairs:
        print("confused pairs (true -> predicted):")
        for true, guess, count, share in pairs:
            print(f"  {true} -> {guess}: {count} ({100 * share:.1f} % of {true})")
    else:
        print("confused pairs: none")

    report_dir = Path(args.report_dir) if args.report_dir else paths.data_root() / "docs" / "images"
    model_path = Path(args.model) if args.model else paths.resolve_data_path(
        params.classifier.model_path)
    title = f"{args.folds}-fold CV, accuracy {accuracy:.3f}, {len(labels)} captures"
    try:
        images = []
        for name, normalised, suffix in (("confusion_matrix.png", False, ""),
                                         ("confusion_matrix_normalised.png", True,
                                          " (row-normalised)")):
            png = confusion_png(matrix, names, normalised, title + suffix)
            images.append(write_bytes_atomic(report_dir / name, png))
        start = time.monotonic()
        metadata = {
            "dataset": dataset_path.name, "samples": int(len(labels)),
            "counts": {n: int(c) for n, c in counts.items()}, "dataset_seed": int(dataset.seed),
            "cv_folds": int(args.folds), "cv_seed": int(args.seed), "cv_accuracy": accuracy,
            "kernel": args.kernel, "C": float(args.C), "gamma": str(gamma),
            "capture": {k: dataset.capture[k] for k in ("width", "height", "per_object",
                                                          "lying_share", "tilt")
                        if k in dataset.capture},
        }
        model = fit_classifier(features, labels, runtime, metadata=metadata, **svc)
        save_model(model_path, model)
        fit_time = time.monotonic() - start
    except OSError as error:
        print(f"train_svm: error: {error}", file=sys.stderr)
        return 2
    print(f"confusion matrices: {images[0]}, {images[1]}")
    print(f"model: {model_path} (fitted on all {len(labels)} rows in {fit_time:.1f} s)")

    if args.check_scenes:
        from .scene_check import check_scene, report

        from .capture_features import select_catalogue

        try:
            catalogue = select_catalogue(args.models_dir, None) if args.models_dir else None
            results = [check_scene(s.strip(), model, params, catalogue)
                       for s in args.check_scenes.split(",") if s.strip()]
        except ValueError as error:
            print(f"train_svm: error: scene check: {error}", file=sys.stderr)
            return 2
        print(report(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
