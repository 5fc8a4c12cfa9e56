"""Shared fixtures. Every ROS process a test starts runs on its own ROS_DOMAIN_ID with
localhost-only discovery (the project's network rule)."""
import itertools
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_domains = itertools.count()


def private_ros_env(domain_id=None) -> dict:
    """os.environ plus a test-private ROS_DOMAIN_ID and localhost-only discovery."""
    env = dict(os.environ)
    if domain_id is None:
        # 1..100 are valid on every machine; spread by pid so parallel runs do not collide.
        domain_id = 1 + (os.getpid() * 7 + next(_domains) * 13) % 100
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
