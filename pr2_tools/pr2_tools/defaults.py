"""What the tools assume when not told: one place, so capture_features, train_svm,
scene_check, bringup and demo agree on where things live and what a plain run does.

Values only (and the paths they name); no tool imports another tool for its defaults.
"""
from __future__ import annotations

from pathlib import Path

from pr2_perception import paths

SEED = 0
"""Every tool's default seed (capture poses and noise, CV folds, a scene's noise), so two
plain runs give the same numbers."""

TEST_SCENE_NUMBERS = (1, 2, 3)
"""The task's test scenes: scene N has config/pick_list_N.yaml, and its mover writes
output_N.yaml."""


def test_scene(number: int) -> str:
    """The simulator's name of test scene ``number`` (config/scenes/test<number>.yaml)."""
    return f"test{number}"


TEST_SCENES = tuple(test_scene(n) for n in TEST_SCENE_NUMBERS)

CHALLENGE_SCENE_NUMBER = 4
"""The course's challenge world (config/scenes/challenge.yaml) runs as scene 4: its pick
list is config/pick_list_4.yaml, its output output_4.yaml."""
SCENE_NUMBERS = {**dict(zip(TEST_SCENES, TEST_SCENE_NUMBERS)), "challenge": CHALLENGE_SCENE_NUMBER}
"""Scenes with a pick list (config/pick_list_N.yaml), by simulator scene name."""


def scene_name(number: int) -> str:
    """The simulator's scene of scene number ``number`` (ValueError for one without)."""
    for name, n in SCENE_NUMBERS.items():
        if n == number:
            return name
    raise ValueError(f"no scene {number}; the scenes are {sorted(SCENE_NUMBERS.values())}")


SCENE_CONFIG = {"challenge": {"perception": "perception_challenge.yaml", "dropboxes": "dropbox_challenge.yaml"}}
"""Per scene, the config files that differ from the test scenes' (config/perception.yaml,
then this file over it; config/dropbox.yaml replaced): the challenge's stepped table and bins."""

OUTPUT_DIR = "outputs"
"""Where the mover's output_N.yaml files (and the demo's pictures and scorecards) go."""

# A voxel centroid lies within half a voxel diagonal (4.3 mm at 5 mm) of a camera point
# of its own object; 1 cm leaves room for the haze the outlier filter keeps.
MATCH_DISTANCE = 0.01
"""How far (m) a cluster point may lie from a true object point and still be that
object's (see ground_truth.match_clusters)."""


def params_file() -> Path | None:
    """config/perception.yaml, the runtime's parameters; None (built-in defaults) if absent."""
    candidate = paths.config_dir() / "perception.yaml"
    return candidate if candidate.is_file() else None


def dataset_path() -> Path:
    """The training set capture_features writes and train_svm reads."""
    return paths.models_dir() / "classifier" / "training_set.npz"


def report_dir() -> Path:
    """Where train_svm writes its confusion matrix images."""
    return paths.CHECKOUT / "docs" / "images"


def model_path(params) -> Path:
    """The classifier model the params name (classifier_node model_path), found as the node
    finds it (inside the package data unless it exists where given)."""
    return paths.resolve_data_path(params.classifier.model_path)
