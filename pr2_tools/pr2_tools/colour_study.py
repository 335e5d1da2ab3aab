"""colour_study: which colour features depend least on the light, by cross-validation on
a split by light.

    python -m pr2_tools.colour_study CLUSTERS.npz [--dataset training_set.npz]
        [--normalisations none,grey_world,...] [--write NORMALISATION --output FILE]

CLUSTERS.npz is what ``capture_features --clusters`` wrote beside a dataset: every
capture's object cluster with its label and light number. For each colour normalisation
(pr2_perception.features.COLOUR_NORMALISATIONS; ``none`` is the course's 32-bin HSV), the
features of every cluster are computed as the classifier would compute them, and an SVC
trained as ``train_svm`` trains it is cross-validated twice: stratified k-fold (captures of
one light in training and test alike) and k-fold by light (GroupKFold: every fold's lights
held out of its training). The second is the one a new room's light puts the model to.

``--write N --output FILE`` writes the dataset (``--dataset``'s capture record, seed and
parameters) with the features of normalisation N, so a choice made here is trained without
capturing again.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

from pr2_perception.cloud import Cloud
from pr2_perception.features import (COLOUR_NORMALISATIONS, colour_histograms, normal_features,
                                     shape_features)
from pr2_perception.pipeline import load_params
from . import defaults, train_svm
from .dataset import Dataset, read_dataset, write_dataset


def read_clusters(path) -> tuple[list[Cloud], np.ndarray, np.ndarray, np.ndarray]:
    """``(clusters, labels, lights, viewpoint)`` of a ``capture_features --clusters`` file."""
    with np.load(path, allow_pickle=False) as archive:
        xyz, rgb, offsets = archive["xyz"], archive["rgb"], archive["offsets"]
        labels, lights, viewpoint = archive["labels"], archive["light"], archive["viewpoint"]
    clusters = [Cloud(xyz[a:b], rgb[a:b]) for a, b in zip(offsets[:-1], offsets[1:])]
    return clusters, labels.astype(str), lights, viewpoint


def features_of(clusters, config, viewpoint, normal_parts=None) -> np.ndarray:
    """Feature rows of ``clusters`` with ``config``; ``normal_parts`` (the normal
    histograms, which no colour normalisation changes) may be passed to save their time."""
    colour = np.stack([colour_histograms(c.rgb, config) for c in clusters])
    sizes = np.stack([shape_features(c.xyz) for c in clusters])
    if not config.use_normals:
        return np.hstack([colour, sizes])
    if normal_parts is None:
        normal_parts = normal_rows(clusters, config, viewpoint)
    return np.hstack([colour, normal_parts, sizes])


def normal_rows(clusters, config, viewpoint) -> np.ndarray:
    return np.stack([normal_features(c, config, viewpoint) for c in clusters])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="colour_study", description=__doc__.splitlines()[0])
    parser.add_argument("clusters", help="the .npz capture_features --clusters wrote")
    parser.add_argument("--params", help="perception params file (default: config/perception.yaml)")
    parser.add_argument("--normalisations", default=",".join(COLOUR_NORMALISATIONS),
                        help="comma-separated normalisations to compare (default: all)")
    parser.add_argument("--folds", type=int, default=train_svm.DEFAULT_FOLDS)
    parser.add_argument("--seed", type=int, default=defaults.SEED)
    parser.add_argument("--write", metavar="NORMALISATION",
                        help="write the dataset with this normalisation's features (--output)")
    parser.add_argument("--dataset", help="with --write: the dataset the clusters came with, "
                                          "whose record is copied (default "
                                          "models/classifier/training_set.npz)")
    parser.add_argument("--output", help="with --write: the dataset file to write")
    args = parser.parse_args(argv)
    try:
        params = load_params(args.params or defaults.params_file())
        clusters, labels, lights, viewpoint = read_clusters(args.clusters)
        names = [n.strip() for n in args.normalisations.split(",") if n.strip()]
        unknown = sorted(set(names) - set(COLOUR_NORMALISATIONS))
        if unknown:
            raise ValueError(f"unknown normalisations {unknown}; known: {COLOUR_NORMALISATIONS}")
        if args.write is not None and (args.output is None
                                       or args.write not in COLOUR_NORMALISATIONS):
            raise ValueError("--write takes one of "
                             f"{COLOUR_NORMALISATIONS} and needs --output")
    except (OSError, ValueError, KeyError) as error:
        print(f"colour_study: error: {error}", file=sys.stderr)
        return 2
    base = params.classifier.feature_config
    normals = normal_rows(clusters, base, viewpoint) if base.use_normals else None
    if args.write is not None:
        config = dataclasses.replace(base, colour_normalisation=args.write)
        original = read_dataset(args.dataset or defaults.dataset_path())
        if list(original.labels) != list(labels):
            print("colour_study: error: the dataset's rows are not the clusters' rows",
                  file=sys.stderr)
            return 2
        params_dict = {node: {"ros__parameters": dict(values["ros__parameters"])}
                       for node, values in original.params.items()}
        params_dict["classifier_node"]["ros__parameters"]["feature_colour_normalisation"] = args.write
        write_dataset(args.output, Dataset(features_of(clusters, config, viewpoint, normals),
                                           labels, config, original.seed, params_dict,
                                           original.capture))
        print(f"colour_study: {len(labels)} rows with colour_normalisation {args.write} -> "
              f"{args.output}")
        return 0
    svc = {"kernel": train_svm.DEFAULT_KERNEL, "C": train_svm.DEFAULT_C,
           "gamma": train_svm.DEFAULT_GAMMA, "clip": train_svm.DEFAULT_CLIP}
    print(f"colour_study: {len(labels)} clusters, {len(set(lights))} lights, "
          f"{args.folds} folds")
    print("| colour features | stratified CV | CV by light | by light, with the open set "
          "(unknown %) |")
    print("|---|---|---|---|")
    for name in names:
        config = dataclasses.replace(base, colour_normalisation=name)
        features = features_of(clusters, config, viewpoint, normals)
        predicted, _ = train_svm.cross_validate(features, labels, config, args.folds,
                                                args.seed, quiet=True, **svc)
        guesses, open_labels = train_svm.cross_validate_by_light(
            features, labels, lights, config, args.folds, quiet=True, **svc)
        print(f"| {name} | {np.mean(predicted == labels):.4f} | {np.mean(guesses == labels):.4f} "
              f"| {np.mean(open_labels == labels):.4f} "
              f"({100 * np.mean(open_labels == 'unknown'):.2f} %) |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
