"""Training samples from recorded clouds of real objects: one folder per label.

    DIR/
      mug/               a label folder: its name is the label of every cloud under it
        scan_01.pcd      cloud files: .pcd, .ply, .npz (save_cloud writes PCD)
        turntable/       a bag folder (metadata.yaml + MCAP) from `ros2 bag record`
        monday/*.pcd     sub-folders are searched too; other files are ignored
      soap/              a label folder that is itself a bag: `ros2 bag record T -o DIR/soap`

Every message of a bag's PointCloud2 topic is one cloud (``topic``; without one, the bag's
only PointCloud2 topic). Each cloud should hold one object standing on a support surface.
It goes through the runtime's path: ``filter_scene`` and ``cluster_objects`` with the given
parameters; its largest cluster is featurised with the runtime's feature configuration,
normals facing the viewpoint in the working frame as detect_cloud has them
(``pipeline.in_working_frame``). A cloud with no cluster is skipped, and one whose second
cluster is nearly as large as the first is used (the largest) but named, since it
probably shows two objects.

Every problem is one line naming the file or folder and the fix: the layout is checked
before any cloud is read (:func:`plan`), so a mistake costs no processing time.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from pr2_perception.cloud import DEFAULT_GREY, Cloud
from pr2_perception.cloud_io import read_cloud_arrays
from pr2_perception.pipeline import (PerceptionParams, cluster_objects, featurise, filter_scene,
                                     in_working_frame)
from ros2_subset._rosbag2 import METADATA_FILE, STORAGE_ID, iter_messages, read_metadata
from . import defaults
from .dataset import Dataset, point_summary
from .ground_truth import select_objects

CLOUD_SUFFIXES = (".pcd", ".ply", ".npz")
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
# A second cluster with at least this share of the largest one's points is another object
# in view (or the object broken in two), not the crumbs a real scan leaves beside it.
RIVAL_SHARE = 0.5
SOURCE = "recorded clouds"
"""The dataset's ``capture["source"]`` for datasets made here."""


class RecordedCloudError(ValueError):
    """A folder or file that cannot be trained on: one line naming it and the fix."""


@dataclass(frozen=True)
class Source:
    """One cloud file, or one bag topic's messages, of a label."""

    label: str
    path: Path
    topic: str | None = None
    """A bag's PointCloud2 topic; None for a cloud file."""
    clouds: int = 1


@dataclass(frozen=True)
class RecordedCloud:
    label: str
    name: str
    """How warnings name it: the file, or the bag, topic and message number."""
    origin: dict
    """Where it came from, relative to DIR, as the dataset records it."""
    cloud: Cloud
    has_colour: bool


@dataclass(frozen=True)
class Sample:
    """What the runtime path made of one cloud."""

    features: np.ndarray | None
    """The largest cluster's features; None when there is no cluster."""
    sizes: list[int]
    """Points of every cluster, largest first."""
    problem: str | None

    @property
    def rivals(self) -> list[int]:
        return [n for n in self.sizes[1:] if n >= RIVAL_SHARE * self.sizes[0]]


# --------------------------------------------------------------------------- the layout

def _is_bag(folder: Path) -> bool:
    return (folder / METADATA_FILE).is_file()


def _visible(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if not p.name.startswith("."))


def label_folders(root: Path, objects=None) -> dict[str, Path]:
    """``{label: folder}`` of ``root``'s label folders (``objects``: comma-separated labels)."""
    layout = (f"put each object's clouds in a folder named after it ({root}/<label>/*.pcd, "
              f"or a bag recorded with `ros2 bag record <topic> -o {root}/<label>`)")
    if not root.is_dir():
        raise RecordedCloudError(f"{root} is not a folder; {layout}")
    if _is_bag(root):
        raise RecordedCloudError(f"{root} is a bag, so it names no object; {layout}")
    folders = {p.name: p for p in _visible(root) if p.is_dir()}
    if not folders:
        raise RecordedCloudError(f"{root} holds no label folders; {layout}")
    return select_objects(folders, objects, f"the label folders in {root} are")


def _bag_topic(bag: Path, topic: str | None) -> tuple[str, int]:
    """The bag's PointCloud2 topic to train on and its message count."""
    try:
        metadata = read_metadata(str(bag))
        entries = {entry["topic_metadata"]["name"]: entry
                   for entry in metadata["topics_with_message_count"]}
        storage = metadata.get("storage_identifier")
        compression = metadata.get("compression_format")
    except (OSError, ValueError, KeyError, TypeError, yaml.YAMLError) as error:
        raise RecordedCloudError(f"{bag}: unreadable bag metadata ({error}); record the bag "
                                 f"again with `ros2 bag record`") from None
    if storage != STORAGE_ID:
        raise RecordedCloudError(f"{bag} is a {storage!r} bag and only {STORAGE_ID} bags are "
                                 f"read; convert it with `ros2 bag convert` on a ROS install, or "
                                 f"record with `-s {STORAGE_ID}`")
    if compression:
        raise RecordedCloudError(f"{bag} is {compression}-compressed; convert it to an "
                                 f"uncompressed bag with `ros2 bag convert`")
    clouds = sorted(name for name, entry in entries.items()
                    if entry["topic_metadata"].get("type") == POINTCLOUD2)
    listed = ", ".join(clouds) or "none"
    if topic is None:
        if len(clouds) != 1:
            raise RecordedCloudError(f"{bag} has {len(clouds)} PointCloud2 topics ({listed}); "
                                     f"name one with --topic")
        topic = clouds[0]
    elif topic not in clouds:
        raise RecordedCloudError(f"{bag} has no PointCloud2 topic {topic} (its PointCloud2 "
                                 f"topics: {listed}); give one of them with --topic")
    return topic, int(entries[topic].get("message_count", 0))


def _cloud_entries(folder: Path) -> list[Path]:
    """The cloud files and bag folders in ``folder`` and its sub-folders, in name order; a
    bag's own folder is not searched further."""
    if _is_bag(folder):
        return [folder]
    found = []
    for path in _visible(folder):
        if path.is_dir():
            found += _cloud_entries(path)
        elif path.suffix.lower() in CLOUD_SUFFIXES:
            found.append(path)
    return found


def plan(root, topic: str | None = None, objects=None) -> list[Source]:
    """Every label's cloud files and bag topics, the layout checked (RecordedCloudError; a
    ValueError for an ``objects`` name with no folder). ``topic`` is made absolute, as
    ``ros2 bag record`` stores topic names."""
    root = Path(root)
    topic = None if topic is None else "/" + topic.lstrip("/")
    sources = []
    for label, folder in label_folders(root, objects).items():
        entries = _cloud_entries(folder)
        if not entries:
            raise RecordedCloudError(
                f"{folder}: no cloud for label '{label}': no {', '.join(CLOUD_SUFFIXES)} file and "
                f"no bag; save {label}'s clouds there (save_cloud {folder}/scan_01.pcd) or remove "
                f"the folder")
        found = [Source(label, path, *_bag_topic(path, topic)) if path.is_dir()
                 else Source(label, path) for path in entries]
        if not any(source.clouds for source in found):
            raise RecordedCloudError(f"{folder}: its bags hold no message on "
                                     f"{found[0].topic}; record the object again")
        sources += found
    return sources


# --------------------------------------------------------------------------- reading

def _unreadable(path, error) -> RecordedCloudError:
    problem = str(error) if str(path) in str(error) else f"{path}: {error}"
    return RecordedCloudError(f"{problem}; save the cloud again (save_cloud) or move the file "
                              f"out of the label folder")


def _file_cloud(source: Source, root: Path) -> RecordedCloud:
    try:
        xyz, rgb = read_cloud_arrays(source.path)
    except (OSError, ValueError) as error:
        raise _unreadable(source.path, error) from None
    has_colour = rgb is not None
    if not has_colour:
        rgb = np.broadcast_to(np.asarray(DEFAULT_GREY, np.uint8), xyz.shape)
    return RecordedCloud(source.label, str(source.path),
                         {"file": source.path.relative_to(root).as_posix()},
                         Cloud(xyz, rgb), has_colour)


def _bag_clouds(source: Source, root: Path, warn) -> Iterator[RecordedCloud]:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2

    from pr2_perception.ros.pointcloud2 import has_colour, msg_to_cloud

    bag = source.path

    def cut(file_name, count):
        warn(f"{bag}: {file_name} ends early after {count} messages (the recording was cut "
             f"off); training on those")

    messages = iter_messages(str(bag), read_metadata(str(bag)), topics=[source.topic],
                             on_cut=cut)
    number = 0
    while True:
        # next() alone in the try: only the reader runs there. A damaged file raises the mcap
        # library's McapError or struct, EOF and OS errors, which share no base but Exception.
        try:
            _, data, _ = next(messages)
        except StopIteration:
            return
        except Exception as error:
            raise RecordedCloudError(f"{bag}: unreadable after {number} messages of "
                                     f"{source.topic} ({error}); record it again, or move it "
                                     f"out of the label folder") from None
        number += 1
        name = f"{bag}: {source.topic} message {number}"
        try:
            msg = deserialize_message(data, PointCloud2)
            cloud = msg_to_cloud(msg)
        except (RuntimeError, ValueError) as error:  # rclpy: RuntimeError for bytes not CDR
            raise RecordedCloudError(f"{name} is no readable PointCloud2 ({error}); record the "
                                     f"bag again, or move it out of the label folder") from None
        yield RecordedCloud(source.label, name,
                            {"file": bag.relative_to(root).as_posix(), "topic": source.topic,
                             "message": number, "frame_id": msg.header.frame_id},
                            cloud, has_colour(msg))


def read_clouds(source: Source, root, warn) -> Iterator[RecordedCloud]:
    """The clouds of ``source`` (RecordedCloudError naming an unreadable one)."""
    root = Path(root)
    if source.topic is None:
        yield _file_cloud(source, root)
    else:
        yield from _bag_clouds(source, root, warn)


# --------------------------------------------------------------------------- the runtime path

def sample(cloud: Cloud, params: PerceptionParams) -> Sample:
    """The features of ``cloud``'s largest cluster, as the runtime filters, clusters and
    featurises a cloud file (detect_cloud)."""
    result = filter_scene(cloud, params)
    clusters, _ = cluster_objects(result.objects, params)
    if not clusters:
        return Sample(None, [], result.problem)
    working = in_working_frame(params, result)
    features = featurise(clusters[0], working.classifier.feature_config,
                         working.classifier.viewpoint)
    return Sample(features, [len(c) for c in clusters], None)


def _no_cluster(sample_: Sample, params: PerceptionParams) -> str:
    if sample_.problem:
        return sample_.problem
    c, f = params.cluster, params.filter
    return (f"nothing of at least cluster_min_size {c.cluster_min_size} points stands "
            f"{f.min_height:g} to {f.max_height:g} m above the support surface")


def build_dataset(root, sources: list[Source], params: PerceptionParams, *, params_file=None,
                  warn: Callable[[str], None] = print,
                  progress: Callable[[], None] = lambda: None) -> Dataset:
    """The training set of ``sources`` (from :func:`plan`): one row per cloud with a
    cluster, in label, file and message order; ``warn`` gets one line per skipped or
    doubtful cloud, ``progress`` a call per cloud. RecordedCloudError for an unreadable
    cloud, or a label none of whose clouds gives a cluster."""
    root = Path(root)
    labels = list(dict.fromkeys(source.label for source in sources))
    rows, row_labels, origins, skipped, reasons = [], [], [], [], set()
    clouds = dict.fromkeys(labels, 0)
    sizes: dict[str, list[int]] = {label: [] for label in labels}
    last = {source.label: source for source in sources}
    for source in sources:  # plan() lists each label's sources together
        for recorded in read_clouds(source, root, warn):
            clouds[recorded.label] += 1
            if not recorded.has_colour:
                warn(f"{recorded.name}: no colour, so its colour histograms are of grey; record "
                     f"the camera's coloured cloud (recognition needs colour)")
            result = sample(recorded.cloud, params)
            progress()
            if result.features is None:
                reason = _no_cluster(result, params)
                # Each cloud is named, but a cause shared by many (a bag's frames) is said once.
                said = "as above" if reason in reasons else reason
                reasons.add(reason)
                warn(f"{recorded.name}: no object cluster ({said}); skipped")
                skipped.append({"label": recorded.label, **recorded.origin, "reason": reason})
                continue
            if result.rivals:
                warn(f"{recorded.name}: {1 + len(result.rivals)} clusters of similar size "
                     f"({', '.join(map(str, result.sizes[:1 + len(result.rivals)]))} points); "
                     f"training on the largest. Keep one object in view, or raise "
                     f"cluster_tolerance if the object falls apart")
            rows.append(result.features)
            row_labels.append(recorded.label)
            origins.append(recorded.origin)
            sizes[recorded.label].append(result.sizes[0])
        # After a label's last source: a label without rows stops the run there.
        label = source.label
        if source is last[label] and not sizes[label]:
            raise RecordedCloudError(
                f"{root / label}: none of its {clouds[label]} cloud(s) gave an object cluster (see "
                f"the warnings); check them with detect_cloud, or change the parameters the "
                f"warnings name (--params)")
    capture = {
        "source": SOURCE,
        "clouds_dir": str(root.resolve()),
        "objects": labels,
        "topics": sorted({s.topic for s in sources if s.topic}),
        "params_file": str(params_file) if params_file else None,
        "clouds": clouds,
        "rows": origins,
        "skipped": skipped,
        "cluster_points": {label: point_summary(n) for label, n in sizes.items()},
    }
    # Nothing here is drawn at random (RANSAC has its own plane_seed): the seed is the default.
    return Dataset(np.stack(rows), row_labels, params.classifier.feature_config, defaults.SEED,
                   params.to_yaml_dict(), capture)
