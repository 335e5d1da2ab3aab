"""Running the `ros2` subset from tests: its command line, environment and output."""
import os
import re
import selectors
import subprocess
import sys
import time
from pathlib import Path

COMMAND_TIMEOUT = 30
BIN = Path(sys.executable).parent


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


def start_tool(executable, module, args, log: Path, pattern: str, timeout: float):
    """Start our `executable` (``python -m module`` where it is not installed) with `args`,
    its output going to the file `log`, and wait for the regex `pattern` in that output.

    Returns (process, the match). Fails with the output, the process killed, when it exits
    or prints no match within `timeout`."""
    script = BIN / executable
    command = [str(script)] if script.is_file() else [sys.executable, "-m", module]
    with open(log, "w") as out:
        process = subprocess.Popen(command + list(args), stdout=out, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + timeout
    while not (found := re.search(pattern, log.read_text())):
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            process.wait()
            raise AssertionError(f"{executable} did not print {pattern!r}:\n{log.read_text()}")
        time.sleep(0.2)
    return process, found
