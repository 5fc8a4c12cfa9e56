"""The run plan of ridc-experiment without ROS: schedule parsing, namespaces, the checks before
the start (more of them with the nodes' own messages: test_hardening.py), the parameter file,
the environment, command and readers of each node; and the supervision of its processes."""
import os
import re
import signal
import subprocess
import sys
import time

import pytest
import yaml

from ridc_control.launch_plan import check_start_delay, plan_launch
from ridc_control.params import default
from ridc_control.processes import LAUNCHER_ENV, NodeProcess, StopSignals
from ridc_control.realtime_start import LATE_START_STEPS, late_start
from ridc_control.runplan import (ExperimentConfig, ExperimentError, ExperimentInterrupted,
                                  ScheduledSet, check_outputs, node_env, normalize_namespace,
                                  parse_schedule, plan_run, prepare_run, ros_environment,
                                  sim_time_args, suite_clock, write_params_file)
from ridc_control.scenario import NODES


def test_a_schedule_is_parsed_sorted_by_time_with_yaml_values():
    sets = parse_schedule(["10:controller.law=fbc", "2.5:controller.kp=[50, 60]", "0:plant.x=true"])
    assert sets == [ScheduledSet(0.0, "plant", "x", True),
                    ScheduledSet(2.5, "controller", "kp", [50, 60]),
                    ScheduledSet(10.0, "controller", "law", "fbc")]
    assert parse_schedule(None) == []


@pytest.mark.parametrize("item", ["controller.law=fbc", "x:controller.law=fbc",
                                  "-1:controller.law=fbc", "1:controllerlaw=fbc",
                                  "1:controller.law", "1:controller.=fbc"])
def test_a_malformed_schedule_entry_is_named(item):
    expected = r"--set expects TIME:NODE.PARAM=VALUE .*got " + repr(item)
    with pytest.raises(ExperimentError, match=expected):
        parse_schedule([item])


def test_namespaces_and_the_suites_clock():
    assert normalize_namespace("arm1") == normalize_namespace("/arm1/") == "/arm1"
    assert normalize_namespace("") == normalize_namespace("/") == ""
    assert normalize_namespace("a/b_2") == "/a/b_2"
    for bad in ("1arm", "arm-1", "a//b"):
        with pytest.raises(ExperimentError, match="is not a valid ROS namespace"):
            normalize_namespace(bad)
    assert suite_clock("") == "/clock" and suite_clock("arm1") == "/arm1/clock"


def test_the_parameter_file_has_one_section_per_node_in_the_namespace(tmp_path):
    params = {"plant": {"arm.m1": 2, "dt": 0.001}, "controller": {"kp": [1, 2]},
              "recorder": {"bag": "b", "n": 3}, "other": {"x": 1}}
    raw = yaml.safe_load(write_params_file(params, tmp_path / "p.yaml", "arm1").read_text())
    assert raw == {"/arm1/plant": {"ros__parameters": {"arm": {"m1": 2.0}, "dt": 0.001}},
                   "/arm1/controller": {"ros__parameters": {"kp": [1.0, 2.0]}},
                   "/arm1/recorder": {"ros__parameters": {"bag": "b", "n": 3}}}
    root = yaml.safe_load(write_params_file(params, tmp_path / "q.yaml").read_text())
    assert set(root) == {"plant", "controller", "recorder"}


def test_the_environment_is_private_and_local(monkeypatch):
    monkeypatch.delenv("RMW_FASTRTPS_PUBLICATION_MODE", raising=False)
    env = ros_environment(domain_id=42)
    assert env["ROS_DOMAIN_ID"] == "42" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["RMW_FASTRTPS_PUBLICATION_MODE"] == "SYNCHRONOUS"
    assert 1 <= int(ros_environment()["ROS_DOMAIN_ID"]) <= 100
    assert node_env(env, "plant", "lockstep") is env
    assert node_env(env, "plant", "realtime")["RMW_FASTRTPS_PUBLICATION_MODE"] == "ASYNCHRONOUS"
    monkeypatch.setenv("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")   # the user's choice stays
    assert node_env(env, "plant", "realtime") is env


def test_prepare_run_sets_the_launchers_values_and_takes_t0_as_the_start():
    cfg = ExperimentConfig(law="idc", rate=500.0, duration=3.0,
                           sets=parse_schedule(["0:controller.law=fbc",
                                                "1.5:controller.kp=[70, 80]",
                                                "1.5:controller.kv=[20, 20]",
                                                "2:trajectory.sine.offset=[0, 0]"]))
    params, sets, dt = prepare_run(cfg)
    assert dt == 1 / 500.0
    assert params["controller"]["law"] == "fbc"           # t = 0 is part of the start values
    assert params["plant"]["pause_at"] == [1.5, 2.0] and params["plant"]["duration"] == 3.0
    assert all(params[node]["mode"] == "lockstep" and params[node]["dt"] == dt for node in NODES)
    assert params["plant"]["autostart"] is False and params["plant"]["expect_subscribers"] == 2
    assert [(s.time, s.node, s.param) for s in sets] == [
        (1.5, "controller", "kp"), (1.5, "controller", "kv"), (2.0, "trajectory", "sine.offset")]
    realtime, _, _ = prepare_run(ExperimentConfig(mode="realtime", sets=cfg.sets))   # no pauses
    assert realtime["plant"]["pause_at"] == default("plant", "pause_at") != [1.5, 2.0]


@pytest.mark.parametrize("kw, match", [
    ({"sets": ["1:controller.dt=0.002"]},
     r"--set 1:controller.dt: dt is read-only .*use --param controller.dt="),
    ({"sets": ["1:ctrl.kp=[1,1]"]},
     r"no node 'ctrl' \(did you mean 'controller'\?\); the nodes are plant, "),
    ({"sets": ["0:plant.duration=4"]},
     r"--set 0: plant.duration: the launcher sets duration; use --duration"),
    ({"sets": ["1:controller.kp=[-1,1]"]},
     r"--set at t = 1 s \(controller.kp\) would be refused: "),
    ({"overrides": {"controller": {"law": "fbc"}}},
     r"--param controller.law: the launcher sets law; use --law"),
    ({"overrides": {"plant": {"autostart": True}}},
     r"--param plant.autostart: the launcher sets autostart$"),
    ({"mode": "fast"}, r"--mode must be lockstep or realtime, got 'fast'"),
    ({"duration": float("nan")}, r"--duration must be a finite number > 0 s"),
])
def test_prepare_run_refuses_naming_the_setting(kw, match):
    kw = dict(kw)
    kw["sets"] = parse_schedule(kw.get("sets"))
    with pytest.raises(ExperimentError, match=match):
        prepare_run(ExperimentConfig(**kw))


def test_the_plan_writes_the_parameter_file_and_the_node_commands(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", "/nonexistent")   # no ros2: the ament-installed executables
    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    plan = plan_run(ExperimentConfig(law="ffc", duration=2.0, namespace="arm3",
                                     log_dir=str(tmp_path), domain_id=7))
    assert plan.env["ROS_DOMAIN_ID"] == "7" and plan.env[LAUNCHER_ENV] == str(os.getpid())
    assert [node for node, _ in plan.suite()] == ["plant", "trajectory", "controller"]
    assert plan.collect
    written = yaml.safe_load(plan.params_file.read_text())
    assert written["/arm3/controller"]["ros__parameters"]["law"] == "ffc"
    assert plan.summary()["domain_id"] == 7 and plan.summary()["duration"] == 2.0
    if not os.access(os.path.join(sys.prefix, "lib", "ridc_control", "controller_node"), os.X_OK):
        pytest.skip("the package's executables are not installed in this environment")
    cmd = plan.command("controller", "controller_node")
    assert cmd[1:] == ["--ros-args", "--params-file", str(plan.params_file),
                       "-p", "use_sim_time:=true", "-r", "__ns:=/arm3", "-r", "/clock:=/arm3/clock"]
    assert plan.command("plant", "plant_node")[4] == "-r"   # the plant keeps the wall clock


@pytest.mark.parametrize("record, mode",
                         [(False, "lockstep"), (True, "lockstep"), (True, "realtime")])
def test_the_readers_each_publisher_waits_for(tmp_path, record, mode):
    plan = plan_run(ExperimentConfig(record=record, bag=str(tmp_path / "bag"), mode=mode,
                                     namespace="/a", log_dir=str(tmp_path / "logs")))
    rec, col, rt = int(record), int(not record), int(mode == "realtime")
    want = {"trajectory": {"/a/desired_state": 1 + rec + col},
            "controller": {"/a/effort_controller/commands": 1 + rec,
                           "/a/controller/internals": rec + rt},
            "plant": {"/a/joint_states": 1 + rec + col, "/a/plant/status": 1 + rec}}
    if mode == "lockstep":
        want["plant"]["/a/clock"] = 1 + rec
    assert plan.readers_needed() == want
    assert [node for node, _ in plan.suite()][0] == ("recorder" if record else "plant")


@pytest.mark.parametrize("record, mode, launched, collector", [
    (False, "lockstep", False, "ridc_experiment"), (True, "lockstep", False, "recorder"),
    (False, "lockstep", True, "ridc_launch"), (True, "lockstep", True, "recorder"),
    (False, "realtime", False, None), (True, "realtime", True, None)])
def test_a_lockstep_plant_is_paced_by_the_node_that_collects_the_run(tmp_path, record, mode,
                                                                     launched, collector):
    """ridc_control.collectors: the plant waits for the recorder, or for the launcher's (or the
    launch monitor's) own node when it collects the samples; in realtime for nobody."""
    cfg = ExperimentConfig(record=record, bag=str(tmp_path / "bag"), mode=mode,
                           log_dir=str(tmp_path / "logs"))
    plan = plan_launch(cfg, 0) if launched else plan_run(cfg)
    assert plan.collector == collector
    assert (plan.params["plant"]["collectors"] or None) == collector
    with pytest.raises(ExperimentError, match="the launcher sets collectors"):
        prepare_run(ExperimentConfig(overrides={"plant": {"collectors": "someone"}}))


def test_the_launch_plan_keeps_its_parameter_file_in_the_launch_log_and_one_time_origin(
        tmp_path, monkeypatch):
    """launch/suite.launch.py's plan: ridc-experiment's start values, the plant on its own, the
    launch's domain, realtime t = 0 start_delay from now in both the plant and the trajectory,
    and the parameter file in the log directory given (no temporary file)."""
    monkeypatch.setenv("ROS_DOMAIN_ID", "23")
    before = time.time()
    plan = plan_launch(ExperimentConfig(law="fbc", mode="realtime", duration=2.0, record=True,
                                        bag=str(tmp_path / "bag"), log_dir=str(tmp_path / "log")),
                       "12.5")
    assert plan.params_file == tmp_path / "log" / "params.yaml"
    written = yaml.safe_load(plan.params_file.read_text())
    plant = written["plant"]["ros__parameters"]
    assert (plant["autostart"], plant["exit_when_done"]) == (True, True)
    assert plant["expect_subscribers"] == 2
    assert plant["epoch"] == written["trajectory"]["ros__parameters"]["epoch"]
    assert before + 12.5 <= plant["epoch"] <= time.time() + 12.5
    assert "recorder" in written and written["controller"]["ros__parameters"]["law"] == "fbc"
    assert plan.summary()["domain_id"] == 23 and plan.env[LAUNCHER_ENV] == str(os.getpid())
    with pytest.raises(ExperimentError, match=r"already exists; choose another bag:=$"):
        plan_launch(ExperimentConfig(record=True, bag=str(tmp_path / "log")), 0)
    assert sim_time_args("controller", "lockstep") == ["-p", "use_sim_time:=true"]
    assert sim_time_args("plant", "lockstep") == sim_time_args("controller", "realtime") == []


@pytest.mark.parametrize("value", ["-5", "x", "nan", "inf", ""])
def test_a_start_delay_must_be_a_number_of_seconds_not_below_zero(value):
    with pytest.raises(ExperimentError, match=rf"^start_delay:={value} must be a number of "
                                              r"seconds >= 0 \(from the launch to t = 0"):
        check_start_delay(value)
    assert check_start_delay("0") == 0.0 and check_start_delay(3) == 3.0


def test_a_realtime_start_after_t0_is_refused_saying_by_how_much_and_what_to_change():
    dt = 1e-3
    assert late_start(100.0, 99.0, dt, 20.0) is None             # t = 0 ahead: the plant waits
    assert late_start(100.0, 100.0 + LATE_START_STEPS * dt, dt, 20.0) is None   # caught up
    msg = late_start(100.0, 105.0, dt, 20.0)
    assert msg.startswith("refusing a realtime start 5.00 s after t = 0 (epoch 100.000): "
                          "starting now would skip its first 5.00 s; set t = 0 later: with "
                          "ros2 launch a start_delay at least 6 s longer"), msg
    assert "would skip the whole run (2 s)" in late_start(100.0, 105.0, dt, 2.0)


def test_unwritable_outputs_are_refused(tmp_path):
    (tmp_path / "bag").mkdir()
    with pytest.raises(ExperimentError, match="already exists; choose another --bag"):
        check_outputs(ExperimentConfig(record=True, bag=str(tmp_path / "bag")))
    with pytest.raises(ExperimentError, match="is a directory"):
        check_outputs(ExperimentConfig(json=str(tmp_path)))


def test_an_interruption_says_which_signal_and_where_the_bag_is():
    e = ExperimentInterrupted(signal.SIGINT, "runs/x")
    assert e.exit_code == 130 and isinstance(e, ExperimentError)
    assert str(e) == ("interrupted (SIGINT, Ctrl-C): all nodes stopped; "
                      "the bag runs/x holds the run up to the stop")
    assert str(ExperimentInterrupted(signal.SIGHUP)) == "interrupted (SIGHUP): all nodes stopped"


# -- process supervision ------------------------------------------------------------------------

def test_stop_signals_only_set_a_flag_inside_the_block():
    before = signal.getsignal(signal.SIGHUP)
    with StopSignals() as stop:
        os.kill(os.getpid(), signal.SIGHUP)
        os.kill(os.getpid(), signal.SIGTERM)
        end = time.monotonic() + 10.0   # the handlers run between bytecodes: poll, no guessed delay
        while stop.signum is None and time.monotonic() < end:
            time.sleep(0.001)
        assert stop.signum == signal.SIGHUP   # the first one counts
    assert signal.getsignal(signal.SIGHUP) is before


@pytest.mark.parametrize("launcher_sigint", ["default", "ignored"])
def test_a_node_process_logs_and_stops_by_sigint(tmp_path, launcher_sigint):
    # "ignored": a launcher started as a shell's background job, whose SIGINT is ignored (and
    # would be in its children, but for NodeProcess)
    code = "import sys, time; print('up', flush=True); time.sleep(60)"
    old = signal.signal(signal.SIGINT, signal.SIG_IGN if launcher_sigint == "ignored"
                        else signal.default_int_handler)
    try:
        p = NodeProcess("n", "python", [sys.executable, "-c", code], dict(os.environ),
                        tmp_path / "n.log")
    finally:
        signal.signal(signal.SIGINT, old)
    end = time.monotonic() + 30.0   # started and printed, however loaded the machine
    while "up" not in p.tail() and time.monotonic() < end:
        time.sleep(0.05)
    assert p.tail() == "    up"
    assert os.getpgid(p.popen.pid) == p.popen.pid   # a session of its own: a stop reaches all of it
    assert p.stop() == -signal.SIGINT and p.log.closed   # it ended at the first, gentlest stop


def test_a_child_gets_sigterm_when_its_parent_dies():
    """die_with_parent: a parent that starts a child and exits at once (as a SIGKILLed launcher
    would, without stopping it); the child ends by itself."""
    parent = ("import subprocess, sys, signal\n"
              "from ridc_control.processes import die_with_parent\n"
              "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'],\n"
              "                     preexec_fn=die_with_parent(signal.SIGTERM))\n"
              "print(p.pid, flush=True)\n")
    out = subprocess.run([sys.executable, "-c", parent], capture_output=True, text=True, timeout=60)
    child = int(out.stdout.split()[0])
    for _ in range(200):
        try:
            with open(f"/proc/{child}/stat") as fh:
                if fh.read().rsplit(")", 1)[1].split()[0] in ("Z", "X"):
                    break
        except OSError:
            break
        time.sleep(0.05)
    else:
        os.kill(child, signal.SIGKILL)
        pytest.fail("the child outlived its parent by 10 s")


# -- the launcher's check that the nodes took the run's parameter file ---------------------------

class _Monitor:
    """The launcher's node, answering get_parameters with what the nodes hold."""

    def __init__(self, held):
        self.held = held

    def get_parameters(self, node, names):
        return {n: self.held[node][n] for n in names}


@pytest.mark.parametrize("node,name,value", [
    ("plant", "duration", 20.0), ("plant", "mode", "realtime"), ("controller", "law", "idc"),
    ("controller", "mode", "realtime")])
def test_the_launcher_refuses_a_node_that_did_not_take_the_parameter_file(tmp_path, node, name,
                                                                          value):
    """A node running with its defaults (its section of the file did not match its name) is an
    error naming the node and the values, not a run with the wrong parameters."""
    from ridc_control.tools.launcher import _Run
    plan = plan_run(ExperimentConfig(law="ffc", duration=2.0, log_dir=str(tmp_path), domain_id=7))
    run = _Run.__new__(_Run)
    run.plan = plan
    held = {n: dict(plan.params[n]) for n in ("plant", "controller")}
    run.monitor = _Monitor(held)
    run.check_parameters_taken()          # the file's values: accepted
    held[node][name] = value
    with pytest.raises(ExperimentError, match=rf"^/{node} did not take the run's parameter file: "
                                              rf".*'{name}': {value!r}.* instead of "):
        run.check_parameters_taken()


@pytest.mark.parametrize("override, where", [
    ({"trajectory": {"joint_names": ["a", "b"]}}, "trajectory.joint_names ['a', 'b'] lack"),
    ({"plant": {"joint_names": ["x", "joint2"]}}, "plant.joint_names ['x', 'joint2'] lack"),
])
def test_nodes_that_name_other_joints_are_refused_before_the_start(override, where):
    """The controller reads its joints by name: a plant or trajectory naming others would have
    every sample refused at run time; the launcher refuses the run before anything starts."""
    with pytest.raises(ExperimentError, match=re.escape(where)):
        prepare_run(ExperimentConfig(law="ffc", overrides=override))
    prepare_run(ExperimentConfig(law="ffc", overrides={"controller": {"joints": ["joint2",
                                                                                 "joint1"]}}))
