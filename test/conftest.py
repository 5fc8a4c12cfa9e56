"""Shared fixtures. Every ROS process a test starts runs on its own ROS_DOMAIN_ID with
localhost-only discovery (the project's network rule)."""
import itertools
import os
import re
import signal
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_domains = itertools.count()
_given = set()  # handed out by this test run (some are not yet in a process's environment)


def private_ros_env(domain_id=None) -> dict:
    """os.environ plus a test-private ROS_DOMAIN_ID and localhost-only discovery."""
    env = dict(os.environ)
    if domain_id is None:
        # 1..100 are valid on every machine; one that no process here uses now, so that parallel
        # test runs and suites on this machine do not see each other.
        from ridc_control.runplan import domains_in_use
        used = domains_in_use() | _given
        for _ in range(100):
            domain_id = 1 + (os.getpid() * 7 + next(_domains) * 13) % 100
            if domain_id not in used:
                break
        _given.add(domain_id)
        if len(_given) > 40:  # old ones are either in a live process's environment or free again
            _given.clear()
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def ros_env(monkeypatch):
    """Apply a private ROS environment to this test process too (for in-process rclpy)."""
    env = private_ros_env()
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "AMENT_PREFIX_PATH"):
        monkeypatch.setenv(key, env[key])
    return env


@pytest.fixture
def rclpy_on(ros_env):
    """rclpy initialised for the test (no signal handlers); the nodes the test appends to the
    list are destroyed afterwards (a realtime controller's executor shut down first)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    yield nodes
    for node in nodes:
        hot = getattr(getattr(node, "loop", None), "hot", None)
        if hot is not None:   # a realtime controller's loop owns an executor
            hot.executor.shutdown(timeout_sec=0)
        node.destroy_node()
    rclpy.try_shutdown()


def published_data(published):
    """The values of a Float64MultiArray as a node published it (serialized, or a message)."""
    import numpy as np
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray
    if isinstance(published, bytes):
        published = deserialize_message(published, Float64MultiArray)
    return np.array(published.data)


@pytest.fixture(scope="session")
def ros_user(tmp_path_factory):
    """A ROS user's machine: a Python without the editable install or the source tree, and a
    colcon build of a copy of this repository (test/ros_user.py)."""
    from ros_user import RosUser
    user = RosUser(tmp_path_factory.mktemp("ros-user"))
    user.build()
    return user


@pytest.fixture
def node_env(monkeypatch):
    """A private ROS environment (private_ros_env, on a domain nothing else on this machine uses
    now), applied to the test process too: run_experiment and the in-process client read it from
    os.environ; monkeypatch restores it afterwards."""
    from nodes_helpers import fresh_ros_env
    env = fresh_ros_env()
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "AMENT_PREFIX_PATH"):
        monkeypatch.setenv(key, env[key])
    return env


@pytest.fixture
def procs(node_env, tmp_path):
    """The test's processes; every one is stopped afterwards, and none may be left behind."""
    from nodes_helpers import ProcessSet
    ps = ProcessSet(node_env, tmp_path)
    yield ps
    left = ps.close()
    assert not left, f"processes left on domain {ps.domain} after the test (killed now): {left}"


@pytest.fixture
def ros(node_env):
    """An rclpy client node on the test's domain."""
    from nodes_helpers import RosClient
    client = RosClient(node_env)
    yield client
    client.close()


# --- every log and temporary file of the session under pytest's tmp directory ------------------

# names of what the suite's code leaves in a temporary directory or the ROS log directory when a
# test forgets to give it a place (runplan's default log dir, launch's parameter files, Dask's
# scratch space, rcl's node logs, numbered by pid)
SUITE_PATTERNS = re.compile(r"^(ridc-|launch_params_|dask-scratch-space|dask-worker-space|"
                            r"(plant|controller|trajectory|recorder|foxglove_bridge|bench|launcher)"
                            r"_node_|ridc_test_client_|python3?(\.\d+)?_\d+_)")
_LEFTOVERS = []


def _entries(path) -> set:
    try:
        return set(os.listdir(path))
    except OSError:
        return set()


@pytest.fixture(scope="session", autouse=True)
def no_leftovers(tmp_path_factory):
    """The session runs with TMPDIR and ROS_LOG_DIR under pytest's base temp directory (every
    process a test starts inherits them): what is left in that TMPDIR at the end was left by the
    code under test and fails the session. New entries of the suite's kinds in /tmp and
    ~/.ros/log are reported at the end, and fail it under CI (CI=true: the only run on its
    machine; on a shared machine other runs may have made them)."""
    import tempfile
    base = tmp_path_factory.getbasetemp()
    private_tmp, ros_log = base / "TMPDIR", base / "ros-log"
    private_tmp.mkdir()
    home_log = Path(os.path.expanduser("~/.ros/log"))
    before = {"/tmp": _entries("/tmp"), str(home_log): _entries(home_log)}
    saved = {k: os.environ.get(k) for k in ("TMPDIR", "ROS_LOG_DIR")}
    os.environ["TMPDIR"], os.environ["ROS_LOG_DIR"] = str(private_tmp), str(ros_log)
    tempfile.tempdir = None   # gettempdir() reads TMPDIR again
    yield
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value
    tempfile.tempdir = None
    new = {where: sorted(n for n in _entries(where) - names if SUITE_PATTERNS.match(n))
           for where, names in before.items()}
    _LEFTOVERS.extend(f"{where}/{n}" for where, names in new.items() for n in names)
    left = sorted(_entries(private_tmp))
    assert not left, (f"the code under test left {left} in its temporary directory {private_tmp}: "
                      "give it a place under tmp_path, or make it clean up")
    assert not (_LEFTOVERS and os.environ.get("CI") == "true"), \
        f"the suite left {_LEFTOVERS} (set ROS_LOG_DIR / a tmp_path for what made them)"


def pytest_terminal_summary(terminalreporter):
    if _LEFTOVERS:
        terminalreporter.section("leftovers in /tmp and ~/.ros/log", sep="!", red=True)
        terminalreporter.line("new during this session, of the kinds the suite makes (on a shared "
                              "machine other runs may have made some):")
        for path in _LEFTOVERS:
            terminalreporter.line(f"  {path}")


def pytest_configure(config):
    """A test run started as a shell's background job inherits SIGINT ignored, and so would
    every program a test starts: the Ctrl-C tests would then test nothing. The run takes Python's
    own handler, as from a terminal (tests of an ignored SIGINT set it themselves)."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
