"""The simulator's truth as the tools use it: which objects a run works with (the catalogue,
with the user's ``--models-dir`` folders, or the label folders of recorded clouds), and
which true object each perceived cluster is.

capture_features keeps the cluster of the captured object, scene_check names the object
of every cluster; both ask ``match_clusters``.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .defaults import MATCH_DISTANCE

NO_OWNER = -1


def match_clusters(clusters, truth_xyz: np.ndarray, truth_owner: np.ndarray, n_owners: int,
                   match_distance: float = MATCH_DISTANCE) -> tuple[np.ndarray, np.ndarray]:
    """``(owner, matched)`` per cluster, against true points ``truth_xyz`` whose objects are
    ``truth_owner`` (indices below ``n_owners``).

    ``matched`` counts the cluster's points within ``match_distance`` of a true point;
    ``owner`` is the object most of those nearest true points belong to, or NO_OWNER when
    fewer than half of the cluster's points matched (a cluster of haze, or of furniture).
    """
    owner = np.full(len(clusters), NO_OWNER, dtype=np.int64)
    matched = np.zeros(len(clusters), dtype=np.int64)
    if len(clusters) == 0 or len(truth_xyz) == 0:
        return owner, matched
    sizes = np.array([len(cluster) for cluster in clusters])
    # All clusters in one query: each point's nearest true point is the same as per cluster.
    points = np.concatenate([cluster.xyz for cluster in clusters])
    which = np.repeat(np.arange(len(clusters)), sizes)
    distance, nearest = cKDTree(truth_xyz).query(points, distance_upper_bound=match_distance)
    hit = np.isfinite(distance)
    matched = np.bincount(which[hit], minlength=len(clusters))
    votes = np.bincount(which[hit] * n_owners + truth_owner[nearest[hit]],
                        minlength=len(clusters) * n_owners).reshape(len(clusters), n_owners)
    owner = np.where(matched >= sizes / 2, votes.argmax(axis=1), NO_OWNER)
    return owner, matched


def select_catalogue(models_dirs, objects):
    """The simulator's catalogue with the ``--models-dir`` folders added (as the sim node's
    ``objects_dirs`` adds them), optionally narrowed to ``objects`` (comma-separated)."""
    from pr2_sim.objects import load_catalogue
    from pr2_sim.data_dirs import objects_dirs

    folders = objects_dirs(models_dirs or [])
    catalogue = load_catalogue(folders)
    if not catalogue:
        raise ValueError(f"no object models (folders with an object.yaml) in "
                         f"{', '.join(str(f) for f in folders)}")
    return select_objects(catalogue, objects, "the catalogue has")


def select_objects(found: dict, objects, where: str) -> dict:
    """``found`` (``{name: ...}``) narrowed to ``objects``, comma-separated names as
    ``--objects`` gives them, in their order (all when None); ValueError for a name not in
    ``found``, which ``where`` introduces ("the catalogue has")."""
    if not objects:
        return found
    names = list(dict.fromkeys(n.strip() for n in objects.split(",") if n.strip()))
    unknown = [n for n in names if n not in found]
    if unknown:
        raise ValueError(f"unknown object(s) {unknown}; {where} {', '.join(found)}")
    return {n: found[n] for n in names}
