"""Suite-wide set-up: every test run talks DDS on a domain of its own."""
import os

import pytest

# Set before anything imports rclpy, and inherited by every subprocess a test
# starts, so parallel runs on one machine never see each other's nodes.
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)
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
