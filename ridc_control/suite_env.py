"""The environment of a suite's processes (ROS-free): a private ROS domain with localhost-only
discovery (:func:`ros_environment`, choosing a domain no process here uses), Fast DDS's
publication mode per timing mode (:func:`node_env`) and the simulated clock's arguments
(:func:`sim_time_args`). :mod:`ridc_control.runplan` plans runs with them."""
from __future__ import annotations

import os
import random
import sys
from pathlib import Path

__all__ = ["domains_in_use", "free_domain_id", "ros_environment", "node_env", "sim_time_args"]


def domains_in_use() -> set:
    """ROS_DOMAIN_IDs in the environment of any readable process of this machine."""
    used = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/environ", "rb") as f:
                    env = f.read()
            except OSError:
                continue
            for item in env.split(b"\0"):
                if item.startswith(b"ROS_DOMAIN_ID="):
                    try:
                        used.add(int(item[14:]))
                    except ValueError:
                        pass
    return used


def free_domain_id() -> int:
    """A random ROS_DOMAIN_ID in 1..100 that no process here uses now (concurrent suites and tests
    on one machine must not see each other); random among all when every one is taken."""
    rng = random.SystemRandom()
    free = sorted(set(range(1, 101)) - domains_in_use())
    return rng.choice(free) if free else rng.randint(1, 100)


def ros_environment(domain_id=None) -> dict:
    """os.environ plus a private domain, localhost-only discovery and this package's prefix."""
    env = dict(os.environ)
    if domain_id is None:
        domain_id = free_domain_id()
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    prefixes = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if sys.prefix not in prefixes and (Path(sys.prefix) / "lib" / "ridc_control").is_dir():
        prefixes.append(sys.prefix)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(prefixes)
    env["PYTHONUNBUFFERED"] = "1"
    # the nodes' output goes to log files: no ANSI colour codes there, even where the user's
    # shell asks rcutils for colours (RCUTILS_COLORIZED_OUTPUT=1, meant for a terminal)
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    # Fast DDS publishes from the caller's thread, which makes lockstep faster than the
    # asynchronous default (ridc-bench lockstep measures both).
    env.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
    return env


def node_env(env, node, mode) -> dict:
    """The environment of one node. Realtime: asynchronous publishing (unless the user set
    RMW_FASTRTPS_PUBLICATION_MODE): under SCHED_FIFO a synchronous publish now and then blocks
    a loop for more than a period (Fast DDS's periodic writer work), which asynchronous
    publishing avoids (ridc-bench realtime). Lockstep keeps synchronous publishing, which is
    faster there (ros_environment)."""
    if mode != "realtime" or "RMW_FASTRTPS_PUBLICATION_MODE" in os.environ:
        return env
    return dict(env, RMW_FASTRTPS_PUBLICATION_MODE="ASYNCHRONOUS")


def sim_time_args(node, mode) -> list:
    """The ROS arguments that put ``node`` on the plant's simulated clock: every node but the
    plant in lockstep (the plant publishes /clock)."""
    return ["-p", "use_sim_time:=true"] if mode == "lockstep" and node != "plant" else []
