"""The plan of one ``ridc-experiment`` run, decided and checked before anything starts. ROS-free.

:class:`ExperimentConfig` is what the user asked for; :func:`plan_run` turns it into a
:class:`RunPlan`: every node's parameters (the scenario, the options the launcher sets itself,
the changes at t = 0), the schedule of later changes, the control period, the outputs (bag,
logs, JSON), a private ROS domain with localhost-only discovery, the node parameter file and
the command of each node. Every setting is checked as the nodes will check it
(:func:`prepare_run`, against the parameter schema :mod:`ridc_control.params`), so that a run
never fails half-way for a setting that could have been refused at the start.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .errors import RidcError
from .outputs import ros_log_dir, writable_dir, writable_file
from .params import SCHEMA, coerce_declared, known_parameters, launcher_set
from .processes import LAUNCHER_ENV
from .provenance import git_commit, package_version
from .scenario import (NODES, ScenarioError, arm_joint_names, build_nominal_model, build_plant,
                       build_trajectory, closest, load_scenario, validate_node_params)
from .suite_env import (domains_in_use, free_domain_id, node_env, ros_environment,
                        sim_time_args)
from .topics import suite_topics

__all__ = ["ExperimentConfig", "ExperimentError", "ExperimentInterrupted", "ScheduledSet",
           "RunPlan", "plan_run", "LAUNCHER_NODE", "LAUNCH_MONITOR_NODE", "prepare_run",
           "parse_schedule", "check_outputs",
           "suite_parameters", "recorder_parameters", "write_params_file", "normalize_namespace",
           "suite_clock", "domains_in_use", "free_domain_id", "ros_environment", "node_env",
           "watch_command", "sim_time_args", "plan_outputs",
           "resolve_executable", "SUITE", "check_domain_id", "DOMAIN_IDS"]

# the launcher's own node: ridc-experiment's, and the monitor of ``ros2 launch``
LAUNCHER_NODE, LAUNCH_MONITOR_NODE = "ridc_experiment", "ridc_launch"

# (node, executable) of the suite, in start order (the recorder, when recording, first)
SUITE = (("plant", "plant_node"), ("trajectory", "trajectory_node"),
         ("controller", "controller_node"))


class ExperimentError(RidcError, RuntimeError):
    """The experiment could not run or a node failed; the message says which and why (a
    RuntimeError too, as it was before RidcError)."""


class ExperimentInterrupted(ExperimentError):
    """A stop signal ended the run; ``exit_code`` = 128 + the signal number (shell convention)."""

    def __init__(self, signum, bag=None):
        self.signum = int(signum)
        self.exit_code = 128 + self.signum
        name = signal.Signals(self.signum).name
        what = f"{name}, Ctrl-C" if self.signum == signal.SIGINT else name
        msg = f"interrupted ({what}): all nodes stopped"
        if bag is not None:
            msg += f"; the bag {bag} holds the run up to the stop"
        super().__init__(msg)


def _refuse_launcher_set(option, node, name):
    """ExperimentError where ``name`` is a parameter the launcher sets itself (the schema's
    ``launcher`` role), naming the option that sets it."""
    owned = launcher_set(node)
    if name in owned:
        use = owned[name]
        raise ExperimentError(f"{option} {node}.{name}: the launcher sets {name}"
                              + (f"; use {use}" if use else ""))


# -- what the user asked for -------------------------------------------------------------------

@dataclass
class ScheduledSet:
    """A parameter change at ``time`` [s] of the run: ``node``'s ``param`` to ``value``."""

    time: float
    node: str
    param: str
    value: object


@dataclass
class ExperimentConfig:
    """What to run: the options of ``ridc-experiment`` (``sets``: :class:`ScheduledSet` list,
    ``overrides``: ``--param`` values); :func:`plan_run` checks it."""

    law: str = "ffc"
    scenario: str = "study"
    mode: str = "lockstep"
    duration: float = 20.0
    rate: float | None = None          # Hz; None = the scenario's dt
    sets: list = field(default_factory=list)
    overrides: dict = field(default_factory=dict)   # {node: {param: value}} applied at start
    record: bool = False               # the CLI records by default; the API collects samples
    bag: str | None = None             # default runs/<date>-<time>_<law>
    domain_id: int | None = None
    log_dir: str | None = None
    startup_timeout: float = 60.0
    quiet: bool = False
    namespace: str = ""                # ROS namespace of the whole suite, e.g. /arm1 ("" = root)
    json: str | None = None            # checked before the run; written by main()
    foxglove: bool = False             # also start foxglove_bridge_node (live view, 127.0.0.1)


def parse_schedule(items) -> list:
    """``["10.0:controller.law=fbc"]`` -> [ScheduledSet(10.0, "controller", "law", "fbc")]."""
    out = []
    for item in items or ():
        when, sep, rest = item.partition(":")
        key, eq, value = rest.partition("=")
        node, dot, param = key.partition(".")
        try:
            t = float(when)
        except ValueError:
            t = None
        if not sep or not eq or not dot or not param or t is None or t < 0:
            raise ExperimentError("--set expects TIME:NODE.PARAM=VALUE "
                                  f"(e.g. 10.0:controller.law=fbc), got {item!r}")
        out.append(ScheduledSet(t, node, param, yaml.safe_load(value)))
    return sorted(out, key=lambda s: s.time)


# -- every setting checked before the start ----------------------------------------------------

def _finite_positive(value, what, unit):
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise ExperimentError(f"{what} must be a finite number > 0 {unit}, got {value!r}")
    return v


# ROS_DOMAIN_IDs whose RTPS ports fit a UDP port (ROS 2 docs, "About Domain ID": 0..232 with
# the default port mapping); on Linux those of 102..214 can collide with the ephemeral ports
# (32768-60999) that any program may be handed, so a private suite picks from 1..100
DOMAIN_IDS = range(0, 233)
LINUX_EPHEMERAL_DOMAINS = range(102, 215)


def check_domain_id(domain_id):
    """``domain_id`` (None: a free one is chosen) must be an integer in :data:`DOMAIN_IDS`;
    returns a warning for one in :data:`LINUX_EPHEMERAL_DOMAINS` ("" otherwise)."""
    if domain_id is None:
        return ""
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or domain_id not in DOMAIN_IDS:
        raise ExperimentError(f"--domain-id must be an integer in 0..232 (ROS 2's range for the "
                              f"default port mapping), got {domain_id!r}")
    if domain_id in LINUX_EPHEMERAL_DOMAINS and sys.platform.startswith("linux"):
        return (f"--domain-id {domain_id}: the ports of domains 102..214 may collide with Linux's "
                "ephemeral ports (32768-60999); 0..101 and 215..232 are safe")
    return ""


def _check_options(cfg: ExperimentConfig) -> float:
    """--mode, --duration, --rate and --domain-id; returns the duration [s]."""
    if cfg.mode not in ("lockstep", "realtime"):
        raise ExperimentError(f"--mode must be lockstep or realtime, got {cfg.mode!r}")
    check_domain_id(cfg.domain_id)
    duration = _finite_positive(cfg.duration, "--duration", "s")
    if cfg.rate is not None:
        _finite_positive(cfg.rate, "--rate", "Hz")
    return duration


def _check_names(option, node, name, known):
    if node not in known:
        raise ExperimentError(f"{option}: no node {node!r}{closest(node, known)}; "
                              f"the nodes are {', '.join(known)}")
    if name not in known[node]:
        raise ExperimentError(f"{option}: /{node} has no parameter "
                              f"{name!r}{closest(name, known[node])}")


def _check_schedule_entries(sets, known, duration):
    """Each scheduled change names a node's parameter that may change, at a time of the run."""
    for s in sets:
        what = f"--set {s.time:g}:{s.node}.{s.param}"
        _check_names(what, s.node, s.param, known)
        if s.time >= duration:
            raise ExperimentError(f"{what}: t = {s.time:g} s is not within the run "
                                  f"(--duration {duration:g} s)")
        if s.time == 0 and (s.node, s.param) != ("controller", "law"):
            _refuse_launcher_set(f"--set {s.time:g}:", s.node, s.param)
        if SCHEMA[s.node][s.param].read_only:
            raise ExperimentError(f"{what}: {s.param} is read-only (fixed at start-up); "
                                  f"use --param {s.node}.{s.param}=VALUE")


def _check_overrides(overrides, known):
    for node, values in (overrides or {}).items():
        for name in values:
            _check_names(f"--param {node}.{name}", node, name, known)
            _refuse_launcher_set("--param", node, name)


def _start_values(cfg: ExperimentConfig, known, duration):
    """(the nodes' start parameters: the scenario, the launcher's options and the changes at
    t = 0; the control period [s])."""
    params = load_scenario(cfg.scenario, cfg.overrides, known=known)
    dt = 1.0 / float(cfg.rate) if cfg.rate is not None else float(params["plant"].get("dt", 1e-3))
    params["plant"].update(mode=cfg.mode, dt=dt, duration=duration, autostart=False,
                           expect_subscribers=2)
    params["controller"].update(mode=cfg.mode, dt=dt, law=cfg.law)
    params["trajectory"].update(mode=cfg.mode, dt=dt)
    for s in cfg.sets:
        if s.time == 0:   # "from the start": part of the start values
            params[s.node][s.param] = s.value
    if cfg.mode == "lockstep":
        # who collects the run, and paces the lockstep plant (ridc_control.collectors)
        params["plant"]["collectors"] = "recorder" if cfg.record else LAUNCHER_NODE
        later = {float(s.time) for s in cfg.sets if s.time > 0}
        params["plant"]["pause_at"] = sorted(later) or [-1.0]
    return params, dt


def _validate_start(params, known, cfg: ExperimentConfig, dt, duration):
    """The start values as each node checks them at start-up (coerced in place)."""
    for node in NODES:
        values = {k: v for k, v in params[node].items() if k in known[node]}
        try:
            params[node].update(validate_node_params(node, values))
        except ScenarioError as exc:
            if cfg.rate is not None and "dt " in str(exc):
                raise ExperimentError(f"--rate {cfg.rate:g} Hz (dt = {dt:g} s) is out of range: "
                                      f"{exc}") from None
            if "duration" in str(exc):
                raise ExperimentError(f"--duration {duration:g} s is out of range: {exc}") from None
            raise


def _check_joint_names(params):
    """The three nodes name the same joints: the controller reads its joints by name from the
    plant's joint_states and the trajectory's desired_state (it would refuse every sample at
    run time otherwise)."""
    plant = params["plant"]
    names = {"plant.joint_names": arm_joint_names(build_plant(plant).arm, plant["joint_names"],
                                                  "plant", "joint_names"),
             "trajectory.joint_names": list(params["trajectory"]["joint_names"])}
    ctrl = params["controller"]   # the model alone: the law's design is not needed for names
    joints = arm_joint_names(build_nominal_model(ctrl), ctrl["joints"], "controller", "joints")
    for where, have in names.items():
        missing = [j for j in joints if j not in have]
        if missing:
            raise ExperimentError(f"controller.joints {joints}: {where} {have} lack {missing}; "
                                  "give every node the same joint names")


def _validate_schedule(params, sets, known):
    """The whole schedule, as the nodes will see it: each time's changes together."""
    current = {node: dict(params[node]) for node in NODES}
    for t in sorted({s.time for s in sets}):
        changed = {}
        for s in sets:
            if s.time == t:
                changed.setdefault(s.node, {})[s.param] = s.value
        for node, values in changed.items():
            current[node].update(values)
            try:
                current[node].update(validate_node_params(
                    node, {k: v for k, v in current[node].items() if k in known[node]}))
            except ScenarioError as exc:
                names = ", ".join(f"{node}.{k}" for k in values)
                raise ExperimentError(f"--set at t = {t:g} s ({names}) would be refused: "
                                      f"{exc}") from None


def prepare_run(cfg: ExperimentConfig):
    """Every setting of a run checked as the nodes will check it, before anything starts.

    Returns ``(params {node: {name: value}} to start the nodes with, the scheduled changes
    after t = 0, dt)``. Raises ExperimentError / ScenarioError naming what is wrong: an unknown
    node or parameter (with the closest known name), a value the node would refuse at start-up,
    a scheduled change of an unknown or read-only parameter, at a time the run does not reach,
    or that makes a set the node would refuse. A change at t = 0 is part of the start values.
    """
    duration = _check_options(cfg)
    known = known_parameters()
    _check_schedule_entries(cfg.sets, known, duration)
    _check_overrides(cfg.overrides, known)
    params, dt = _start_values(cfg, known, duration)
    sets = [s for s in cfg.sets if s.time > 0]
    _validate_start(params, known, cfg, dt, duration)
    _check_joint_names(params)
    _validate_schedule(params, sets, known)
    return params, sets, dt


def check_outputs(cfg: ExperimentConfig, bag_option="--bag"):
    """Check that every output can be written before the run starts (a run's figures must not
    be lost to a bad path after it), and the directory where the nodes' rcl writes its logs
    (``ROS_LOG_DIR``: a node that cannot open it fails at start-up). Returns (bag directory or
    None, log directory). ``bag_option``: how the user gives the bag (``--bag``; ``bag:=``
    for the launch file)."""
    bag = None
    if cfg.record:
        bag = Path(cfg.bag or Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}_{cfg.law}")
        if bag.exists():
            raise ExperimentError(f"bag {bag} already exists; choose another {bag_option}")
        writable_dir(bag.parent, f"{bag_option}: the parent directory", ExperimentError)
    if cfg.json is not None:
        writable_file(cfg.json, "--json", ExperimentError)
    try:
        writable_dir(ros_log_dir(), "ROS_LOG_DIR" if os.environ.get("ROS_LOG_DIR")
                     else "the ROS log directory", ExperimentError)
    except ExperimentError as exc:
        raise ExperimentError(f"{exc}; rcl writes every node's log there: set ROS_LOG_DIR to a "
                              "writable directory") from None
    if cfg.log_dir:
        log_dir = writable_dir(cfg.log_dir, "--log-dir", ExperimentError)
    else:
        log_dir = Path(tempfile.mkdtemp(prefix="ridc-experiment-"))
    return bag, log_dir


# -- parameter files ---------------------------------------------------------------------------

def suite_parameters(cfg: ExperimentConfig, launched: bool = False):
    """The parameters of the plant, controller and trajectory nodes for ``cfg`` (checked by
    :func:`prepare_run`), the control period [s] and the trajectory object.

    ``launched``: for a suite without this launcher (``ros2 launch``): the plant starts by itself
    once the loop is connected and exits when the run is done. The numbers are the same."""
    if launched and cfg.sets:
        raise ExperimentError("scheduled changes need ridc-experiment "
                              "(it pauses the plant at their times)")
    params, _sets, dt = prepare_run(cfg)
    trajectory = build_trajectory(params["trajectory"])
    if launched:
        # the controller's reader of joint_states, and the recorder's or (without a bag) that of
        # the launch's monitor, which then collects the samples (tools/launch_monitor.py)
        params["plant"].update(autostart=True, exit_when_done=True, expect_subscribers=2)
        if cfg.mode == "lockstep" and not cfg.record:
            params["plant"]["collectors"] = LAUNCH_MONITOR_NODE
    return params, dt, trajectory


def recorder_parameters(cfg: ExperimentConfig, params: dict, dt: float, trajectory, bag) -> dict:
    """The recorder's parameters: the bag path and the run's configuration as bag metadata."""
    meta = {"law": params["controller"]["law"], "scenario": str(cfg.scenario), "mode": cfg.mode,
            "duration": repr(float(cfg.duration)), "dt": repr(dt),
            "steady_start": repr(trajectory.period or 0.0),
            "trajectory": params["trajectory"]["trajectory"],
            "integrator": str(params["plant"].get("integrator")),
            "substeps": str(params["plant"].get("substeps")),
            "schedule": json.dumps([[s.time, f"{s.node}.{s.param}", s.value] for s in cfg.sets]),
            "parameters": json.dumps({k: params[k] for k in NODES}, default=str),
            **({"namespace": normalize_namespace(cfg.namespace)}
               if cfg.namespace.strip("/") else {}),
            "package_version": package_version(), "git_commit": git_commit()}
    return {"bag": str(bag), "metadata_json": json.dumps(meta)}


def _nest(flat: dict) -> dict:
    """``{"arm.m1": 1.0}`` -> ``{"arm": {"m1": 1.0}}`` (numpy arrays as lists), as a parameter
    file writes dotted names."""
    out: dict = {}
    for key, value in flat.items():
        parts = key.split(".")
        d = out
        for part in parts[:-1]:
            d = d.setdefault(part, {})
        if isinstance(value, np.ndarray):
            value = value.tolist()
        d[parts[-1]] = value
    return out


def write_params_file(params: dict, path, namespace: str = "") -> Path:
    """Write ``params`` ({node: {name: value}}) as a ROS parameter file for the nodes of a suite
    in ``namespace`` (sections are matched against the fully qualified node name); returns the
    path."""
    path = Path(path)
    ns = normalize_namespace(namespace)
    sections = {}
    for node, values in params.items():
        if node in NODES:
            values = _nest(coerce_declared(node, values))
        elif node != "recorder":
            continue
        sections[f"{ns}/{node}" if ns else node] = {"ros__parameters": values}
    path.write_text(yaml.safe_dump(sections, sort_keys=False))
    return path


# -- namespaces and commands (the processes' environment: suite_env) ---------------------------

def normalize_namespace(namespace: str) -> str:
    """``arm1`` or ``/arm1/`` -> ``/arm1``; "" or "/" -> "" (the root namespace)."""
    ns = "/" + (namespace or "").strip().strip("/")
    if ns == "/":
        return ""
    if not re.fullmatch(r"(/[A-Za-z][A-Za-z0-9_]*)+", ns):
        raise ExperimentError(f"--namespace {namespace!r} is not a valid ROS namespace (tokens of "
                              "letters, digits and _, each starting with a letter, separated by /)")
    return ns


def suite_clock(namespace: str) -> str:
    """The simulated clock of a lockstep suite: ``/clock``, or ``<namespace>/clock`` for a suite in
    a namespace, so that two suites on one domain do not tick each other's nodes (the nodes'
    ``/clock`` is remapped to it)."""
    ns = normalize_namespace(namespace)
    return f"{ns}/clock" if ns else "/clock"








def watch_command(env, namespace="") -> str:
    """The shell command that shows a suite's joint states from another terminal: its private
    domain and localhost-only discovery, which a user's own shell does not have."""
    topic = suite_topics(normalize_namespace(namespace))["joint_states"]
    return (f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST "
            f"ros2 topic echo {topic}")






def resolve_executable(name, env=None) -> list:
    """The command that starts ``name``: ``ros2 run`` if available, else the ament-installed
    file."""
    env = env or os.environ
    if shutil.which("ros2", path=env.get("PATH")):
        return ["ros2", "run", "ridc_control", name]
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    old = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = env.get("AMENT_PREFIX_PATH", "")
    try:
        prefix = get_package_prefix("ridc_control")
    except (PackageNotFoundError, OSError) as exc:
        raise ExperimentError(f"ridc_control is not in the ament index ({exc}); run 'make venv' "
                              "or source your colcon workspace's setup script") from exc
    finally:
        if old is None:
            os.environ.pop("AMENT_PREFIX_PATH", None)
        else:
            os.environ["AMENT_PREFIX_PATH"] = old
    path = Path(prefix) / "lib" / "ridc_control" / name
    if not os.access(path, os.X_OK):
        raise ExperimentError(f"{path} is missing or not executable; reinstall the package")
    return [str(path)]


# -- the plan ----------------------------------------------------------------------------------

@dataclass
class RunPlan:
    """Everything decided before a run starts (:func:`plan_run`).

    ``params`` {node: {name: value}} (the recorder's too when recording), ``sets`` the scheduled
    changes after t = 0, ``dt`` [s], ``trajectory`` (its ``period`` [s] starts the steady window),
    ``namespace`` ("" or "/ns"), ``bag`` (None: the launcher collects the samples itself),
    ``log_dir``, ``env`` (the nodes' environment: private domain, localhost-only discovery, the
    launcher's pid) and ``params_file``, the parameter file every node starts with."""

    cfg: ExperimentConfig
    params: dict
    sets: list
    dt: float
    trajectory: object
    namespace: str
    bag: Path | None
    log_dir: Path
    env: dict
    params_file: Path

    @property
    def collect(self) -> bool:
        """True when the launcher collects the samples (no recorder)."""
        return not self.cfg.record

    @property
    def collector(self) -> str | None:
        """The node that collects a lockstep run and paces its plant (None in realtime)."""
        return self.params["plant"]["collectors"] or None

    def suite(self) -> tuple:
        """(node, executable) of every process to start, in start order."""
        return ((("recorder", "recorder_node"),) if self.cfg.record else ()) + SUITE + \
            ((("foxglove_bridge", "foxglove_bridge_node"),) if self.cfg.foxglove else ())

    def command(self, node, exe) -> list:
        """The command line of one node: its executable, the run's parameter file, the simulated
        clock in lockstep, and the suite's namespace and clock when it has one."""
        args = ["--ros-args", "--params-file", str(self.params_file)]
        args += sim_time_args(node, self.cfg.mode)
        if self.namespace:   # a suite of its own: its namespace, and its own simulated clock
            args += ["-r", f"__ns:={self.namespace}", "-r", f"/clock:={self.namespace}/clock"]
        return resolve_executable(exe, self.env) + args

    def readers_needed(self) -> dict:
        """``{node: {topic: DDS-matched readers}}`` each node's publishers need before the start,
        as each node reports them on its ``~/ready`` service (the plant checks /joint_states at
        the DDS level itself): the suite's own readers, one more on every topic for the
        recorder, and one on the sample streams for the launcher when it collects them."""
        rec, col = (1 if self.cfg.record else 0), (1 if self.collect else 0)
        rt = 1 if self.cfg.mode == "realtime" else 0   # the launcher's loop statistics
        topic = suite_topics(self.namespace)
        need = {
            "trajectory": {topic["desired"]: 1 + rec + col},
            "controller": {topic["commands"]: 1 + rec, topic["internals"]: rec + rt},
            "plant": {topic["joint_states"]: 1 + rec + col, topic["plant_status"]: 1 + rec},
        }
        if self.cfg.mode == "lockstep":
            need["plant"][suite_clock(self.namespace)] = 1 + rec
        return need

    def summary(self) -> dict:
        """The head of the run's summary: what ran, where its logs are."""
        return {"law": self.params["controller"]["law"], "scenario": str(self.cfg.scenario),
                "mode": self.cfg.mode, "duration": float(self.cfg.duration), "dt": self.dt,
                "trajectory": self.params["trajectory"]["trajectory"],
                "domain_id": int(self.env["ROS_DOMAIN_ID"]), "log_dir": str(self.log_dir)}


def plan_outputs(cfg, params, sets, dt, trajectory, env, bag_option="--bag") -> RunPlan:
    """The plan of checked start values ``params``: its outputs (bag, log directory: checked),
    the recorder's parameters, the launcher's pid in ``env``, and the parameter file (written
    into the log directory). ``bag_option``: as in :func:`check_outputs`."""
    namespace = normalize_namespace(cfg.namespace)
    bag, log_dir = check_outputs(cfg, bag_option)
    if bag is not None:
        params["recorder"] = recorder_parameters(cfg, params, dt, trajectory, bag)
    env[LAUNCHER_ENV] = str(os.getpid())   # the nodes end by themselves if this process is gone
    params_file = write_params_file(params, log_dir / "params.yaml", namespace)
    return RunPlan(cfg, params, sets, dt, trajectory, namespace, bag, log_dir, env, params_file)


def plan_run(cfg: ExperimentConfig) -> RunPlan:
    """Check ``cfg`` (:func:`prepare_run`, :func:`check_outputs`), choose a private domain, and
    write the nodes' parameter file into the log directory."""
    normalize_namespace(cfg.namespace)
    params, sets, dt = prepare_run(cfg)
    trajectory = build_trajectory(params["trajectory"])
    return plan_outputs(cfg, params, sets, dt, trajectory, ros_environment(cfg.domain_id))
