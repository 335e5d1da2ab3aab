"""Running the `ros2` subset from tests: its command line, environment and output."""
import os
import selectors
import subprocess
import sys
import time

COMMAND_TIMEOUT = 30


def cli_env(**extra):
    """The test run's environment (its private DDS domain, set by conftest), with the subset
    forced even if a real ros2cli is installed, and unbuffered output to read it live."""
    env = dict(os.environ)
    env.update(PR2_PERCEPTION_ROS2CLI_SUBSET="1", PYTHONUNBUFFERED="1")
    env.update(extra)
    return env


def ros2_command(*args):
    return [sys.executable, "-m", "ros2_subset", *args]


def ros2(*args, env=None, timeout=COMMAND_TIMEOUT):
    return subprocess.run(ros2_command(*args), capture_output=True, text=True,
                          env=env or cli_env(), timeout=timeout)


def wait_for_output(process, pattern, timeout):
    """Read `process`'s stdout until `pattern` appears; the text read so far."""
    selector = selectors.DefaultSelector()
    selector.register(process.stdout, selectors.EVENT_READ)
    text, deadline = "", time.monotonic() + timeout
    while pattern not in text and time.monotonic() < deadline:
        if selector.select(timeout=0.2):
            chunk = os.read(process.stdout.fileno(), 65536).decode()
            if not chunk:
                break
            text += chunk
    selector.close()
    return text
