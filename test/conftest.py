"""Suite-wide set-up: every test run talks DDS on a domain of its own."""
import os

import pytest

from pr2_perception.ros.process import isolate_graph

# Set before anything imports rclpy, and inherited by every subprocess a test
# starts: a domain claimed for this run alone (a lock file per domain id), so
# parallel runs never see each other's nodes nor a user's live graph.
isolate_graph(private=True)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def ros():
    """A private rclpy context and executor for node tests (see rosutil.RosHarness)."""
    from rosutil import RosHarness

    harness = RosHarness()
    yield harness
    harness.close()


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    """A tiny model of scene 1's objects (perception_fixtures.write_tiny_model), per module."""
    from perception_fixtures import write_tiny_model

    return write_tiny_model(tmp_path_factory.mktemp("model") / "model.skops")
