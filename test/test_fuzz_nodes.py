"""Every node against thousands of randomly corrupted messages of its input types, then one good
message: each must still be alive and answer it, and no NumPy warning may have been raised on
the way (a warning means an unclean value got past a boundary check). Seeded, so every run
sends the same cases; the seed and the count are printed (pytest -s shows them), and
PR2_FUZZ_SEED runs other cases."""
import os
import warnings

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2, PointField

from pr2_perception.nodes.classifier_node import ClassifierNode
from pr2_perception.nodes.cluster_node import ClusterNode
from pr2_perception.nodes.filter_node import FilterNode
from pr2_pick_place.nodes.mover_node import MoverNode
from pr2_pick_place.pick_sequence import Phase
from pr2_perception.ros import qos
from pr2_perception.ros.pointcloud2 import cloud_to_msg
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray
from rosutil import overrides
from std_srvs.srv import Trigger

pytestmark = pytest.mark.dds
CASES_PER_INPUT = 2000
SEED = int(os.environ.get("PR2_FUZZ_SEED", "10"))
SPECIAL = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e38, -1e38, 1e-45], np.float32)


def scene_cloud():
    """The synthetic test scene 1 (three objects on the table), as test_perception_nodes uses it."""
    from pr2_sim.analytic import tabletop_scene

    return tabletop_scene(1, width=512, height=288, seed=0).cloud


def corrupt_cloud(rng, good: PointCloud2) -> PointCloud2:
    """A PointCloud2 broken in one or more random ways: field layout, sizes, values."""
    msg = PointCloud2()
    msg.header.frame_id = str(rng.choice(["world", "", "camera", "x" * 300]))
    kind = rng.integers(8)
    n = int(rng.choice([0, 1, 3, 50, 2000]))
    names = list(rng.choice(["x", "y", "z", "rgb", "rgba", "r", "g", "b", "weight", "", "x"],
                            size=rng.integers(0, 8)))
    if kind < 2:  # the good layout, values replaced by specials / noise
        msg.fields, msg.point_step = good.fields, good.point_step
        block = rng.choice(SPECIAL, size=(n, good.point_step // 4)) if kind == 0 else \
            rng.normal(scale=10.0 ** rng.integers(-3, 30), size=(n, good.point_step // 4))
        data = np.asarray(block, np.float32).tobytes()
    else:  # random fields, offsets, datatypes, counts
        msg.fields = [PointField(name=str(name), offset=int(rng.integers(0, 40)),
                                 datatype=int(rng.integers(0, 10)), count=int(rng.integers(0, 4)))
                      for name in names]
        msg.point_step = int(rng.choice([0, 1, 4, 12, 16, 20, 33, 64]))
        size = max(n * max(msg.point_step, 1) + int(rng.integers(-3, 4)) * (kind == 3), 0)
        data = rng.integers(0, 256, size=size, dtype=np.uint8).tobytes()
    msg.height = int(rng.choice([0, 1, 1, 1, 2, 7]))
    msg.width = n // max(msg.height, 1) if rng.random() < 0.8 else int(rng.integers(0, 5000))
    msg.row_step = msg.width * msg.point_step if rng.random() < 0.8 else int(rng.integers(0, 10**5))
    msg.is_bigendian = bool(rng.random() < 0.2)
    msg.is_dense = bool(rng.random() < 0.5)
    msg.data = data[: max(len(data) - int(rng.integers(0, 3)) * (kind == 4), 0)]
    return msg


def corrupt_detections(rng, good_cloud: PointCloud2) -> DetectedObjectArray:
    """Arrays of objects with random labels, confidences, centroids (NaN, inf, huge) and clouds."""
    array = DetectedObjectArray()
    array.header.frame_id = str(rng.choice(["world", "world", "", "camera"]))
    for _ in range(int(rng.choice([0, 1, 3, 20]))):
        obj = DetectedObject(label=str(rng.choice(["soap", "biscuits", "", "?" * 200, "soap2"])),
                             confidence=float(rng.choice(SPECIAL)) if rng.random() < 0.5 else rng.random())
        obj.centroid.x, obj.centroid.y, obj.centroid.z = (
            float(v) for v in (rng.choice(SPECIAL, 3) if rng.random() < 0.5 else rng.normal(size=3)))
        obj.cloud = corrupt_cloud(rng, good_cloud) if rng.random() < 0.7 else good_cloud
        array.objects.append(obj)
    return array


def test_every_node_survives_corrupted_input_and_answers_a_good_message(ros, tmp_path, capsys):
    ros.add(FilterNode(context=ros.context))
    ros.add(ClusterNode(context=ros.context))
    ros.add(ClassifierNode(context=ros.context,
                           parameter_overrides=overrides(model_path="/nonexistent.skops")))
    mover = ros.add(MoverNode(context=ros.context, parameter_overrides=overrides(
        output_dir=str(tmp_path), model="", stable_frames=2, execute_picks=False, test_scene_num=1,
        pick_list__objects=["soap"], pick_list__groups=["red"], dropbox__arms=["left"],
        dropbox__groups=["red"], dropbox__positions=[0.0, 0.71, 0.605])))
    probe = ros.add(Node("fuzzer", context=ros.context))
    got = {topic: [] for topic in ("/pr2/objects/points", "/pr2/clusters", "/pr2/detected_objects")}
    for topic, kind in (("/pr2/objects/points", PointCloud2), ("/pr2/clusters", DetectedObjectArray),
                        ("/pr2/detected_objects", DetectedObjectArray)):
        probe.create_subscription(kind, topic, got[topic].append,
                                  QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    inputs = {"filter_node": probe.create_publisher(PointCloud2, "/pr2/world/points", qos.CLOUD),
              "cluster_node": probe.create_publisher(PointCloud2, "/pr2/objects/points", qos.CLOUD),
              "classifier_node": probe.create_publisher(DetectedObjectArray, "/pr2/clusters", qos.CLOUD),
              "mover_node": probe.create_publisher(DetectedObjectArray, "/pr2/detected_objects",
                                                   qos.DETECTIONS)}
    assert ros.spin_until(lambda: all(p.get_subscription_count() > 0 for p in inputs.values()), 15)
    good = cloud_to_msg(scene_cloud())
    rng = np.random.default_rng(SEED)
    sent = 0
    # The callbacks run in this thread, so their warnings are recorded here.
    with warnings.catch_warnings(record=True) as raised:
        warnings.simplefilter("always")
        for node_name, publisher in inputs.items():
            make = corrupt_cloud if publisher.msg_type is PointCloud2 else corrupt_detections
            for _ in range(CASES_PER_INPUT):
                publisher.publish(make(rng, good))  # an exception in a callback would end spin_once
                sent += 1
                ros.executor.spin_once(timeout_sec=0.0)
            ros.spin_for(0.2)
    assert [f"{w.filename}:{w.lineno}: {w.message}" for w in raised] == [], f"seed {SEED}"

    # One good message through the pipeline: each node answers it.
    for topic in got:
        got[topic].clear()
    good.header.frame_id = "world"
    good.header.stamp.sec = 12345  # tells its outputs from late answers to the fuzz

    def answers(topic):
        return [m for m in got[topic] if m.header.stamp.sec == 12345]

    inputs["filter_node"].publish(good)
    assert ros.spin_until(lambda: answers("/pr2/detected_objects"), timeout_s=20)
    assert len(answers("/pr2/detected_objects")[0].objects) == 3
    assert answers("/pr2/objects/points") and answers("/pr2/clusters")
    # ... and the mover, started afresh (the fuzz may have given it stable frames), acts on good
    # detections: two stable frames, then output_1.yaml.
    (tmp_path / "output_1.yaml").unlink(missing_ok=True)
    assert mover.on_run(None, Trigger.Response()).success and mover.sequence.phase is Phase.WAITING_FOR_LABELS
    frame = DetectedObjectArray()
    frame.header.frame_id = "world"
    soap = DetectedObject(label="soap", confidence=0.9)
    soap.centroid.x, soap.centroid.y, soap.centroid.z = 0.56, 0.0, 0.66
    frame.objects.append(soap)
    for _ in range(2):
        inputs["mover_node"].publish(frame)
        ros.spin_for(0.1)
    assert ros.spin_until(lambda: mover.sequence.phase is Phase.DONE, timeout_s=10)
    assert (tmp_path / "output_1.yaml").exists() and mover.sequence.missing == []
    with capsys.disabled():
        print(f"\nfuzz (seed {SEED}): {sent} corrupted messages ({CASES_PER_INPUT} per node input) "
              "then one good one")
