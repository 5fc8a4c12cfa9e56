"""Helpers for the multi-process node tests (test_nodes.py): private ROS environments, node
processes that never outlive a test, /proc scans for leftovers, and a small rclpy client that
runs in the test process on its own context.

Network rule: every process started from here gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
the test's private ROS_DOMAIN_ID (taken from conftest.private_ros_env()).
"""
from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

from conftest import ROOT, private_ros_env

NODE_EXES = ("plant_node", "controller_node", "trajectory_node")
SUITE_EXES = NODE_EXES + ("recorder_node", "foxglove_bridge_node")   # what a launcher run may start
LIB = Path(sys.prefix) / "lib" / "ridc_control"
BIN = Path(sys.prefix) / "bin"


# --- processes ------------------------------------------------------------------------------

def _read(path, mode="rb"):
    try:
        with open(path, mode) as fh:
            return fh.read()
    except OSError:
        return None


def proc_info(pid):
    """(cmdline list, environ dict, state letter, ppid) of a live process, or None."""
    stat = _read(f"/proc/{pid}/stat", "r")
    cmd = _read(f"/proc/{pid}/cmdline")
    env = _read(f"/proc/{pid}/environ")
    if stat is None or cmd is None:
        return None
    # state and ppid follow the parenthesised command name
    rest = stat[stat.rfind(")") + 2:].split()
    state, ppid = rest[0], int(rest[1])
    environ = {}
    for item in (env or b"").split(b"\0"):
        k, sep, v = item.partition(b"=")
        if sep:
            environ[k.decode(errors="replace")] = v.decode(errors="replace")
    return [a.decode(errors="replace") for a in cmd.split(b"\0") if a], environ, state, ppid


def node_processes(domain_id, names=SUITE_EXES):
    """{pid: exe name} of the live (non-zombie) suite processes running on ``domain_id``."""
    out = {}
    me = os.getpid()
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == me:
            continue
        info = proc_info(int(entry))
        if info is None:
            continue
        cmd, environ, state, _ = info
        if state in ("Z", "X") or environ.get("ROS_DOMAIN_ID") != str(domain_id):
            continue
        for arg in cmd[:3]:
            base = os.path.basename(arg)
            if base in names:
                out[int(entry)] = base
                break
    return out


def descendants_of(pid, name=None):
    """PIDs of the live descendants of ``pid`` (whose command line names ``name``, if given):
    a launcher's nodes are its children, or its grandchildren under ``ros2 run`` (the launcher
    starts them through it where ``ros2`` is on PATH, as in an activated venv)."""
    live = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            info = proc_info(int(entry))
            if info is not None and info[2] not in ("Z", "X"):
                live[int(entry)] = info
    below, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, info in live.items() if info[3] in frontier} - below
        below |= frontier
    return sorted(p for p in below
                  if name is None or any(os.path.basename(a) == name for a in live[p][0][:3]))


def domains_in_use():
    """ROS_DOMAIN_IDs of every readable process of this machine (others may be running suites)."""
    used = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            env = _read(f"/proc/{entry}/environ")
            if env:
                m = re.search(rb"(?:^|\0)ROS_DOMAIN_ID=(\d+)", env)
                if m:
                    used.add(int(m.group(1)))
    return used


def no_leftovers(domain_id):
    """Kill the suite processes still running on ``domain_id``; returns what was left."""
    left = node_processes(domain_id)
    if left:
        kill_pids(list(left))
    return left


def fresh_ros_env():
    """private_ros_env() whose domain no process of this machine uses right now (a concurrent
    benchmark picks random domains in the same range), plus the launcher's publication mode."""
    used = domains_in_use()
    for _ in range(200):
        env = private_ros_env()
        if int(env["ROS_DOMAIN_ID"]) not in used:
            break
    env["RMW_FASTRTPS_PUBLICATION_MODE"] = "SYNCHRONOUS"
    return env


def stop_process(popen, sigint_wait=8.0, kill_wait=5.0):
    """SIGINT the process group, then SIGKILL it; returns the exit status."""
    if popen.poll() is None:
        for sig, wait in ((signal.SIGINT, sigint_wait), (signal.SIGKILL, kill_wait)):
            try:
                os.killpg(popen.pid, sig)
            except (ProcessLookupError, PermissionError):
                pass
            try:
                popen.wait(wait)
                break
            except subprocess.TimeoutExpired:
                continue
    else:  # the leader is gone; its group may not be
        try:
            os.killpg(popen.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    return popen.poll()


def kill_pids(pids, wait=5.0):
    """SIGINT, then SIGKILL, processes by id (leftovers of a launcher)."""
    for sig in (signal.SIGINT, signal.SIGKILL):
        alive = []
        for pid in pids:
            try:
                os.kill(pid, sig)
                alive.append(pid)
            except (ProcessLookupError, PermissionError):
                pass
        end = time.monotonic() + wait
        while alive and time.monotonic() < end:
            alive = [p for p in alive if proc_info(p) is not None
                     and proc_info(p)[2] not in ("Z", "X")]
            time.sleep(0.05)
        if not alive:
            return
        pids = alive


class NodeProcess:
    """One started process with its combined stdout/stderr in a log file."""

    def __init__(self, name, cmd, env, log_path, separate_stderr=False):
        self.name = name
        self.cmd = cmd
        self.log_path = Path(log_path)
        self.err_path = self.log_path.with_suffix(".stderr") if separate_stderr else None
        self._log = open(self.log_path, "wb")
        self._err = open(self.err_path, "wb") if separate_stderr else None
        self.popen = subprocess.Popen(cmd, env=env, stdout=self._log,
                                      stderr=self._err if separate_stderr else subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, start_new_session=True, cwd=ROOT)

    @property
    def pid(self):
        return self.popen.pid

    def text(self):
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def stderr(self):
        if not (self.err_path and self.err_path.exists()):
            return ""
        return self.err_path.read_text(errors="replace")

    def wait_for_output(self, pattern, timeout=30.0):
        """Wait until the log matches ``pattern`` (regex); returns the match or None."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = rx.search(self.text())
            if m:
                return m
            if self.popen.poll() is not None:
                return rx.search(self.text())
            time.sleep(0.05)
        return None

    def wait(self, timeout):
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self):
        code = stop_process(self.popen)
        self._log.close()
        if self._err is not None:
            self._err.close()
        return code


class ProcessSet:
    """Processes of one test; ``close()`` (a finalizer) stops every one of them and any suite
    process left on the test's domain (e.g. by a launcher that was killed)."""

    def __init__(self, env, tmp_path):
        self.env = env
        self.domain = int(env["ROS_DOMAIN_ID"])
        self.tmp = Path(tmp_path)
        self.procs: list[NodeProcess] = []

    def start(self, name, cmd, log_name=None, separate_stderr=False):
        p = NodeProcess(name, cmd, self.env, self.tmp / (log_name or f"{name}.log"),
                        separate_stderr)
        self.procs.append(p)
        return p

    def node(self, exe, params_file=None, *ros_args, sim_time=False, log_name=None):
        """Start a suite executable from <prefix>/lib/ridc_control, as ``ros2 run`` would."""
        cmd = [str(LIB / exe), "--ros-args"]
        if params_file is not None:
            cmd += ["--params-file", str(params_file)]
        if sim_time:
            cmd += ["-p", "use_sim_time:=true"]
        cmd += list(ros_args)
        return self.start(exe, cmd, log_name)

    def close(self):
        for p in reversed(self.procs):
            p.stop()
        left = node_processes(self.domain)
        if left:
            kill_pids(list(left))
        return left


# --- parameter files --------------------------------------------------------------------------

def study_params():
    """config/study.yaml as a {node: {ros__parameters: {...}}} dict (nested, as on disk)."""
    return yaml.safe_load((ROOT / "config" / "study.yaml").read_text())


def _set_nested(d, dotted, value):
    parts = dotted.split(".")
    for part in parts[:-1]:
        d = d.setdefault(part, {})
    d[parts[-1]] = value


def write_params(path, overrides):
    """Write study.yaml with ``overrides`` {node: {dotted.param: value}} to ``path``."""
    raw = study_params()
    for node, values in overrides.items():
        section = raw.setdefault(node, {}).setdefault("ros__parameters", {})
        for k, v in values.items():
            _set_nested(section, k, v)
    Path(path).write_text(yaml.safe_dump(raw, sort_keys=False))
    return Path(path)


# --- an rclpy client in the test process --------------------------------------------------------

class RosClient:
    """A node on its own rclpy context (the test's private domain) with message logs and
    blocking service calls; spun only inside spin_until / call."""

    def __init__(self, env, name="ridc_test_client"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context, start_parameter_services=False,
                                      enable_rosout=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.logs: dict[str, list] = {}
        self.fields: dict[str, list] = {}
        self._subs = {}

    def subscribe(self, topic, msg_type, qos=None):
        from ridc_control.nodes.base_node import RELIABLE_1K
        log = self.logs.setdefault(topic, [])

        def cb(msg):
            if hasattr(msg, "layout") and msg.layout.dim and topic not in self.fields:
                self.fields[topic] = msg.layout.dim[0].label.split(",")
            log.append(msg)
        self._subs[topic] = self.node.create_subscription(msg_type, topic, cb, qos or RELIABLE_1K)
        return log

    def matched_publishers(self, topic):
        """How many publishers the reader of ``topic`` (from :meth:`subscribe`) is matched with."""
        return self._subs[topic].get_publisher_count()

    def records(self, topic):
        """The Float64MultiArray log of ``topic`` as a list of {field: value} dicts."""
        f = self.fields.get(topic)
        return [dict(zip(f, m.data)) for m in self.logs.get(topic, [])] if f else []

    def publisher(self, topic, msg_type, qos=None):
        from ridc_control.nodes.base_node import RELIABLE_1K
        return self.node.create_publisher(msg_type, topic, qos or RELIABLE_1K)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.02, max(end - time.monotonic(), 0.0)))

    def spin_until(self, predicate, timeout, procs=()):
        """Spin until ``predicate()`` is true; False on timeout or when one of ``procs`` died."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            for p in procs:
                if p.popen.poll() is not None:
                    return bool(predicate())
            self.executor.spin_once(timeout_sec=0.02)
        return bool(predicate())

    def call(self, srv_type, name, request, timeout=15.0, may_resend=None):
        """The service's response; the request is sent again where its answer is lost right
        after discovery (ridc_control.tools.services: every service the tests call is
        idempotent, except a plant/start that resumes, which passes ``may_resend``)."""
        from ridc_control.tools.services import call_service
        return call_service(self.node, lambda s: self.executor.spin_once(timeout_sec=s), srv_type,
                            name, request, timeout, AssertionError, may_resend=may_resend)

    def trigger(self, name, timeout=15.0, may_resend=None):
        from std_srvs.srv import Trigger
        return self.call(Trigger, name, Trigger.Request(), timeout, may_resend)

    def writers_matched(self, need) -> bool:
        """Whether each suite node's publishers have matched the readers ``need`` asks for,
        ``{node: {topic: count}}``, as the node reports them on ``~/ready`` (DDS-level matches
        of its writers: what the launcher checks before its plant/start)."""
        from ridc_control.nodes.base_node import ready_counts
        for node, topics in need.items():
            counts = ready_counts(self.trigger(f"/{node}/ready").message)
            if any(counts.get(topic, 0) < k for topic, k in topics.items()):
                return False
        return True

    def set_parameters(self, node, values: dict):
        """/<node>/set_parameters with one rcl_interfaces/Parameter per entry, as ``ros2 param
        set`` sends it (the value's Python type picks the parameter type). Returns the results."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        req = SetParameters.Request()
        for name, value in values.items():
            req.parameters.append(Parameter(name, value=value).to_parameter_msg())
        return list(self.call(SetParameters, f"/{node}/set_parameters", req).results)

    def get_parameters(self, node, names):
        """{name: python value} via /<node>/get_parameters (missing names are absent)."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        res = self.call(GetParameters, f"/{node}/get_parameters",
                        GetParameters.Request(names=list(names)))
        out = {}
        for name, v in zip(names, res.values):
            val = parameter_value_to_python(v)
            out[name] = list(val) if hasattr(val, "__len__") and not isinstance(val, str) else val
        return out

    def node_names(self):
        return set(self.node.get_node_names())

    def close(self):
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self.rclpy.try_shutdown(context=self.context)


def finite(values):
    return all(math.isfinite(v) for v in values)


# --- CPU contention (for the one inherently timed test) ---------------------------------------

def _cpu_totals():
    """(total, idle, steal, irq) jiffies of all CPUs from /proc/stat."""
    fields = [int(x) for x in _read("/proc/stat", "r").splitlines()[0].split()[1:9]]
    user, nice, system, idle, iowait, irq, softirq, steal = fields
    return sum(fields), idle + iowait, steal, irq + softirq


def _proc_jiffies(pid):
    stat = _read(f"/proc/{pid}/stat", "r")
    if stat is None:
        return None
    rest = stat[stat.rfind(")") + 2:].split()
    return int(rest[11]) + int(rest[12])  # utime + stime


class CpuMeter:
    """How much of the machine went elsewhere (other processes, hypervisor steal) while a run's
    own processes were working: sample() it during the run (e.g. from a progress callback)."""

    def __init__(self, domain_id):
        self.domain = domain_id
        self.first = self.last = None

    def sample(self):
        pids = list(node_processes(self.domain)) + [os.getpid()]
        own = {p: _proc_jiffies(p) for p in pids}
        snap = (_cpu_totals(), {p: j for p, j in own.items() if j is not None})
        if self.first is None:
            self.first = snap
        self.last = snap

    def report(self):
        """{'own', 'other', 'steal', 'irq', 'idle'}: fractions of the machine's CPU time between the
        first and the last sample ('other': other processes), or None with fewer than two
        samples."""
        if self.first is None or self.last is self.first:
            return None
        (t0, i0, s0, q0), own0 = self.first
        (t1, i1, s1, q1), own1 = self.last
        total = t1 - t0
        if total <= 0:
            return None
        own = sum(own1[p] - own0[p] for p in own1 if p in own0)
        busy = total - (i1 - i0)
        steal, irq = s1 - s0, q1 - q0
        return {k: round(v / total, 3) for k,
                v in (("own", own), ("other", max(busy - own - steal - irq, 0)),
                                                    ("steal", steal), ("irq", irq),
                      ("idle", i1 - i0))}
