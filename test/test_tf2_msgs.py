"""tf2_msgs, as real robots publish /tf and /tf_static: from a ROS install, or
else the package scripts/setup.sh builds from interfaces/tf2_msgs."""
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TF2Error, TFMessage


def head_camera_transform():
    transform = TransformStamped()
    transform.header.stamp = Time(sec=12, nanosec=345_000_000)
    transform.header.frame_id = "torso_lift_link"
    transform.child_frame_id = "head_mount_kinect_rgb_optical_frame"
    transform.transform.translation.x = 0.1
    transform.transform.translation.y = -0.02
    transform.transform.translation.z = 0.75
    transform.transform.rotation.x = -0.5
    transform.transform.rotation.y = 0.5
    transform.transform.rotation.z = -0.5
    transform.transform.rotation.w = 0.5
    return transform


def test_tfmessage_round_trips_through_rclpy_serialisation():
    message = TFMessage(transforms=[head_camera_transform()])
    data = serialize_message(message)
    assert len(data) > len(serialize_message(TFMessage()))  # the transform is in it
    restored = deserialize_message(data, TFMessage)
    assert restored == message
    (transform,) = restored.transforms
    assert transform.child_frame_id == "head_mount_kinect_rgb_optical_frame"
    assert transform.header.stamp == Time(sec=12, nanosec=345_000_000)
    assert transform.transform.rotation.w == 0.5


@pytest.mark.dds
def test_tf_travels_over_dds_as_tf2_msgs_msg_TFMessage(ros):
    """The type name a robot's /tf publisher advertises is what a subscriber built
    from this package must match; and the message arrives whole."""
    import rclpy
    from rclpy.qos import QoSProfile

    node = ros.add(rclpy.create_node("test_tf2_msgs", context=ros.context))
    received = []
    node.create_subscription(TFMessage, "/tf", received.append, QoSProfile(depth=10))
    publisher = node.create_publisher(TFMessage, "/tf", QoSProfile(depth=10))
    message = TFMessage(transforms=[head_camera_transform()])

    def arrived():
        publisher.publish(message)
        return received

    assert ros.spin_until(arrived), "no TFMessage came back"
    assert received[0] == message
    topics = dict(node.get_topic_names_and_types())
    assert topics["/tf"] == ["tf2_msgs/msg/TFMessage"]


def test_tf2error_constants():
    assert (TF2Error.NO_ERRORS, TF2Error.LOOKUP_ERROR, TF2Error.CONNECTIVITY_ERROR,
            TF2Error.EXTRAPOLATION_ERROR, TF2Error.INVALID_ARGUMENT_ERROR,
            TF2Error.TIMEOUT_ERROR, TF2Error.TRANSFORM_ERROR) == (0, 1, 2, 3, 4, 5, 6)
    error = TF2Error(error=TF2Error.LOOKUP_ERROR, error_string="frame does not exist")
    assert deserialize_message(serialize_message(error), TF2Error) == error
