"""DDS isolation of the project's entry points: localhost-only, off domain 0,
and a domain of its own for every test or benchmark run."""
import fcntl
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pr2_perception.ros import process
from pr2_perception.ros.process import DEFAULT_DOMAIN_ID, PRIVATE_DOMAIN_IDS, isolate_graph

ROOT = Path(__file__).resolve().parent.parent
# Fast DDS on Linux: domain ids 0-101 keep its UDP ports below the ephemeral range.
VALID_DOMAINS = range(0, 102)


def test_default_domain_is_valid_and_not_the_users_default():
    assert DEFAULT_DOMAIN_ID in VALID_DOMAINS and DEFAULT_DOMAIN_ID != 0
    assert set(PRIVATE_DOMAIN_IDS) <= set(VALID_DOMAINS)
    assert not {0, DEFAULT_DOMAIN_ID} & set(PRIVATE_DOMAIN_IDS)


def test_isolate_graph_sets_defaults_and_keeps_the_users_choice():
    environ = {}
    isolate_graph(environ)
    assert environ == {"ROS_DOMAIN_ID": str(DEFAULT_DOMAIN_ID),
                       "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    mine = {"ROS_DOMAIN_ID": "5", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    assert isolate_graph(dict(mine)) == [] and isolate_graph(mine) == []
    assert mine == {"ROS_DOMAIN_ID": "5", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}


def test_private_domains_are_exclusive(tmp_path):
    first = process.claim_domain_id(lock_dir=tmp_path)
    second = process.claim_domain_id(lock_dir=tmp_path)
    other = subprocess.run(
        [sys.executable, "-c", "import sys; from pr2_perception.ros.process import claim_domain_id;"
         f"print(claim_domain_id(lock_dir={str(tmp_path)!r}))"],
        capture_output=True, text=True, timeout=60, check=True)
    claimed = [first, second, int(other.stdout)]
    assert len(set(claimed)) == 3 and set(claimed) <= set(PRIVATE_DOMAIN_IDS)


def test_private_isolation_replaces_the_users_domain_and_children_inherit_it(tmp_path, monkeypatch):
    monkeypatch.setattr(process, "DOMAIN_LOCK_DIR", str(tmp_path))
    monkeypatch.setattr(process.claim_domain_id, "__defaults__", (str(tmp_path),))
    environ = {"ROS_DOMAIN_ID": str(DEFAULT_DOMAIN_ID)}  # e.g. from the activated venv
    isolate_graph(environ, private=True)
    domain = environ["ROS_DOMAIN_ID"]
    assert int(domain) in PRIVATE_DOMAIN_IDS and environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    child = dict(environ)
    isolate_graph(child, private=True)  # a benchmark started by run_all: same domain
    assert child["ROS_DOMAIN_ID"] == domain


def test_this_test_run_holds_its_domain():
    domain = int(os.environ["ROS_DOMAIN_ID"])
    assert domain in PRIVATE_DOMAIN_IDS
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    lock = Path(process.DOMAIN_LOCK_DIR, f"pr2_perception_domain_{domain}.lock")
    fd = os.open(lock, os.O_RDONLY)
    try:
        with pytest.raises(BlockingIOError):  # held by conftest for this whole run
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)


@pytest.mark.parametrize("tool, argv", [("bringup", ["no_such_argument"]),
                                        ("demo", ["--scenes", "9"])])
def test_bringup_and_demo_isolate_their_graph(monkeypatch, tool, argv):
    import importlib

    monkeypatch.delenv("ROS_DOMAIN_ID")
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE")
    main = importlib.import_module(f"pr2_tools.{tool}").main
    try:
        main(argv)  # a bad argument: stops before starting anything
    except SystemExit:
        pass
    assert os.environ.get("ROS_DOMAIN_ID") == str(DEFAULT_DOMAIN_ID)
    assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"


@pytest.mark.parametrize("bench", ["run_all.py", "bench_latency.py", "bench_transport.py", "soak.py"])
def test_benchmarks_claim_a_private_domain(bench):
    # The benchmarks that start DDS graphs: their main() calls the one function.
    source = (ROOT / "bench" / bench).read_text()
    assert "isolate_graph(private=True)" in source
    assert "os.getpid() % " not in source  # a pid-derived id: two runs can collide


@pytest.mark.parametrize("user, expected", [
    ({}, f"{DEFAULT_DOMAIN_ID} LOCALHOST"),
    ({"ROS_DOMAIN_ID": "7", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, "7 SUBNET"),
])
def test_activated_venv_isolates_unless_the_user_chose(user, expected):
    # The venv's real activate script, as scripts/setup.sh (run by `make test`) left it.
    activate = Path(sys.prefix) / "bin" / "activate"
    assert activate.is_file(), f"run the tests from the venv `make setup` made ({activate} missing)"
    env = {k: v for k, v in os.environ.items()
           if k not in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    env.update(user)
    result = subprocess.run(["bash", "-c", f'. "{activate}"; echo "$ROS_DOMAIN_ID $ROS_AUTOMATIC_DISCOVERY_RANGE"'],
                            env=env, capture_output=True, text=True, timeout=30, check=True)
    assert result.stdout.strip() == expected
