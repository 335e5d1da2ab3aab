"""size_study: the open set's size test calibrated on whole captures or on partial views,
compared on captures only.

    python -m pr2_tools.size_study CLUSTERS.npz [--dataset training_set.npz]
        [--views 8] [--keep 0.3,0.9] [--seed 0]

CLUSTERS.npz is what ``capture_features --clusters`` wrote beside the dataset. In clutter a
known object is seen in part, and its extents are smaller than any whole capture's. Each
capture's cluster is therefore cut ``--views`` times, as an occluder would hide it: the
points beyond a random vertical plane (random heading) are dropped, keeping a random share
within ``--keep`` of them (seeded). Three size tests are compared (the colour test stays as
``train_svm`` calibrates it):

* ``whole``: references and thresholds from the whole captures (the shipped test);
* ``references``: the partial views are references too, thresholds as ``whole``;
* ``thresholds``: whole references, thresholds from the partial views' distances.

Two figures each, both of which the open set needs: per object, the share of its whole
captures labelled unknown by a model trained without it (``train_svm``'s leave-one-object-out;
goal >= 90 %), and the share of partial views over the size threshold, each against the
references of the other lights (the false unknowns clutter makes; goal <= 1 %).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from pr2_perception.classifier import (DEFAULT_PERCENTILE, DEFAULT_SHORTFALL_WEIGHT,
                                       DEFAULT_TOLERANCE, calibrate_open_set, fit_classifier,
                                       novelties, predict, size_distances)
from pr2_perception.features import shape_features
from pr2_perception.pipeline import load_params
from . import defaults
from .colour_study import read_clusters
from .dataset import light_groups, read_dataset

VARIANTS = ("whole", "references", "thresholds")


def partial_sizes(clusters, views: int, keep: tuple[float, float], seed: int) -> np.ndarray:
    """(len(clusters), views, 3) log extents of each cluster cut ``views`` times: the points
    on one side of a vertical plane at a random heading, a random share within ``keep``."""
    rng = np.random.default_rng(seed)
    headings = rng.uniform(0.0, 2.0 * np.pi, (len(clusters), views))
    shares = rng.uniform(keep[0], keep[1], (len(clusters), views))
    result = np.empty((len(clusters), views, 3))
    for i, cluster in enumerate(clusters):
        xyz = np.asarray(cluster.xyz, np.float64)
        directions = np.stack([np.cos(headings[i]), np.sin(headings[i]),
                               np.zeros(views)], axis=1)
        along = xyz @ directions.T  # (points, views)
        ranks = along.argsort(axis=0).argsort(axis=0)
        kept = ranks < np.maximum(np.round(shares[i] * len(xyz)), 3)[None, :]
        result[i] = np.log([shape_features(xyz[kept[:, v]]) for v in range(views)])
    return result


def nearest_size(sizes, groups, references, reference_groups, weight: float) -> np.ndarray:
    """Each row's size distance to the nearest reference of another group (all references
    when ``groups`` is None)."""
    squared = size_distances(sizes, references, weight)
    if groups is not None:
        squared[groups[:, None] == reference_groups[None, :]] = np.inf
    return np.sqrt(squared.min(axis=1))


def size_test(variant: str, whole, partial, classes, groups, n_classes: int,
              weight: float = DEFAULT_SHORTFALL_WEIGHT, percentile: float = DEFAULT_PERCENTILE,
              tolerance: float = DEFAULT_TOLERANCE):
    """``(references, reference_classes, reference_groups, thresholds)`` of one of VARIANTS:
    ``whole`` (n, 3) and ``partial`` (n, views, 3) log extents of captures of ``classes``
    under lights ``groups``; each class's threshold is ``tolerance`` times the
    ``percentile`` of its calibration rows' distances to the references of other lights."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown size test {variant!r}; known: {', '.join(VARIANTS)}")
    views = partial.shape[1]
    flat, flat_classes = partial.reshape(-1, 3), np.repeat(classes, views)
    flat_groups = np.repeat(groups, views)
    references, reference_classes, reference_groups = whole, classes, groups
    if variant == "references":
        references = np.vstack([whole, flat])
        reference_classes = np.concatenate([classes, flat_classes])
        reference_groups = np.concatenate([groups, flat_groups])
    queries = (flat, flat_classes, flat_groups) if variant == "thresholds" else (
        whole, classes, groups)
    thresholds = np.empty(n_classes)
    for c in range(n_classes):
        mine, theirs = queries[1] == c, reference_classes == c
        nearest = nearest_size(queries[0][mine], queries[2][mine], references[theirs],
                               reference_groups[theirs], weight)
        thresholds[c] = max(tolerance * float(np.percentile(nearest, percentile)), 1e-6)
    return references, reference_classes, reference_groups, thresholds


def size_novelties(sizes, classes, groups, test, weight: float = DEFAULT_SHORTFALL_WEIGHT
                   ) -> np.ndarray:
    """Each row's size distance over its class's threshold (references of other groups
    only, unless ``groups`` is None)."""
    references, reference_classes, reference_groups, thresholds = test
    result = np.empty(len(sizes))
    for c in np.unique(classes):
        mine, theirs = classes == c, reference_classes == c
        result[mine] = nearest_size(sizes[mine], None if groups is None else groups[mine],
                                    references[theirs], reference_groups[theirs], weight)
    return result / thresholds[classes]


def compare(features, labels, groups, clusters, feature_config, views: int,
            keep: tuple[float, float], seed: int) -> dict[str, tuple[dict[str, float], float]]:
    """Per variant ``({object: share of its captures unknown when left out}, share of
    partial views over the size threshold)``. The thresholds' partial views come from
    ``seed``, the measured ones from ``seed + 1``."""
    whole = np.log(np.stack([shape_features(np.asarray(c.xyz, np.float64))
                             for c in clusters]))
    calibration = partial_sizes(clusters, views, keep, seed)
    measured = partial_sizes(clusters, views, keep, seed + 1).reshape(-1, 3)
    names = sorted(set(labels))
    left_out: dict[str, dict[str, float]] = {v: {} for v in VARIANTS}
    for name in names:
        others = labels != name
        model = calibrate_open_set(fit_classifier(features[others], labels[others],
                                                  feature_config),
                                   features[others], labels[others], groups[others])
        guesses, _ = predict(model, features[~others])
        colour = novelties(model, features[~others], guesses)[:, 0]
        guessed = np.array([model.labels.index(g) for g in guesses], np.int64)
        trained = np.array([model.labels.index(n) for n in labels[others]], np.int64)
        for variant in VARIANTS:
            test = size_test(variant, whole[others], calibration[others], trained,
                             groups[others], len(model.labels))
            size = size_novelties(whole[~others], guessed, None, test)
            left_out[variant][name] = float(np.mean(np.maximum(colour, size) > 1.0))
    classes = np.array([names.index(n) for n in labels], np.int64)
    results = {}
    for variant in VARIANTS:
        test = size_test(variant, whole, calibration, classes, groups, len(names))
        over = size_novelties(measured, np.repeat(classes, views), np.repeat(groups, views),
                              test) > 1.0
        results[variant] = (left_out[variant], float(np.mean(over)))
    return results


def _keep(text: str) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--keep {text!r}: give two shares, e.g. 0.3,0.9") from None
    if not 0.0 < low <= high <= 1.0:
        raise ValueError(f"--keep {text!r}: the shares must satisfy 0 < low <= high <= 1")
    return low, high


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="size_study", description=__doc__.splitlines()[0])
    parser.add_argument("clusters", help="the .npz capture_features --clusters wrote")
    parser.add_argument("--dataset", help="the dataset the clusters came with (default "
                                          "models/classifier/training_set.npz)")
    parser.add_argument("--params", help="perception params file (default: config/perception.yaml)")
    parser.add_argument("--views", type=int, default=8, help="partial views per capture")
    parser.add_argument("--keep", default="0.3,0.9",
                        help="range of the share of a cluster's points a view keeps")
    parser.add_argument("--seed", type=int, default=defaults.SEED)
    args = parser.parse_args(argv)
    try:
        keep = _keep(args.keep)
        if args.views < 1:
            raise ValueError(f"--views must be at least 1, got {args.views}")
        params = load_params(args.params or defaults.params_file())
        dataset = read_dataset(args.dataset or defaults.dataset_path())
        clusters, labels, lights, _ = read_clusters(args.clusters)
        if list(dataset.labels) != list(labels):
            raise ValueError(f"{args.clusters}: its rows are not the dataset's rows; pass the "
                             f"dataset captured with it (--dataset)")
        groups = light_groups(dataset)
        if groups is None:
            raise ValueError("the dataset was captured under one light; the study holds "
                             "lights out, capture under several (capture_features --lights)")
    except (OSError, ValueError, KeyError) as error:
        print(f"size_study: error: {error}", file=sys.stderr)
        return 2
    results = compare(dataset.features, np.asarray(labels), groups, clusters,
                      params.classifier.feature_config, args.views, keep, args.seed)
    print(f"size_study: {len(labels)} captures, {args.views} partial views each keeping "
          f"{keep[0]:g}-{keep[1]:g} of the points, seed {args.seed}")
    print("| size test | left-out objects unknown (lowest) | partial views over the size "
          "threshold |")
    print("|---|---|---|")
    for variant, (left_out, over) in results.items():
        lowest = min(left_out, key=left_out.get)
        print(f"| {variant} | {100 * left_out[lowest]:.1f} % ({lowest}) | "
              f"{100 * over:.2f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
