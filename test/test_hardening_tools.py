"""Issue 18, the tools (items 6, 10, 11, 13, 16, 18): where a run's outputs go and how to watch
it; no ANSI codes in node logs; a sweep never over an earlier one; base scenarios checked as
ridc-sim checks them; one line, never a traceback, for Ctrl-C, bad output paths, a bad domain
and an unwritable ROS log directory; compact sample storage; service calls that survive a lost
response."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import ROOT

from ridc_control.runplan import (
    ExperimentConfig,
    ExperimentError,
    check_domain_id,
    check_outputs,
    plan_run,
    ros_environment,
    watch_command,
)

BIN = Path(sys.prefix) / "bin"
SWEEP = {"scenario": "study", "laws": ["idc"], "samples": 2, "seed": 1, "duration": 0.2,
         "parameters": {"plant.arm.m1": {"dist": "uniform", "low": 0.9, "high": 1.1,
                                         "relative": True}}}


def _one_line(err, *words):
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


# --- 6. where a run goes, how to watch it, plain logs -----------------------------------------

def test_node_logs_get_no_colour_codes_even_where_the_shell_asks_for_them(monkeypatch):
    monkeypatch.setenv("RCUTILS_COLORIZED_OUTPUT", "1")
    assert ros_environment(7)["RCUTILS_COLORIZED_OUTPUT"] == "0"


def test_a_run_says_where_its_bag_and_logs_go_and_how_to_watch_it(tmp_path, capsys):
    from ridc_control.tools import experiment, launcher
    cfg = ExperimentConfig(record=True, bag=str(tmp_path / "bag"), log_dir=str(tmp_path / "logs"),
                           domain_id=42, namespace="arm1")
    plan = plan_run(cfg)
    launcher._print_where(plan)
    err = capsys.readouterr().err
    assert f"bag {tmp_path / 'bag'}; node logs and parameter file in {tmp_path / 'logs'}" in err
    assert ("ROS_DOMAIN_ID=42 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ros2 topic echo "
            "/arm1/joint_states") in err
    assert watch_command({"ROS_DOMAIN_ID": "3"}) == (
        "ROS_DOMAIN_ID=3 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ros2 topic echo /joint_states")
    summary = {**plan.summary(), "bag": str(plan.bag), "E_p": [1.0, 2.0], "E_p_steady": None,
               "steady_note": "steady window t >= 6.283 s not reached: data ends at 0.5 s"}
    experiment._print_summary(summary)
    out = capsys.readouterr().out
    assert f"  bag              {tmp_path / 'bag'}" in out
    assert f"  node logs        {tmp_path / 'logs'}" in out
    assert "E_p_steady   - (steady window t >= 6.283 s not reached" in out


# --- 13. domain ids, the ROS log directory ----------------------------------------------------

@pytest.mark.parametrize("bad", [-1, 233, 300, True, 1.5])
def test_a_domain_id_outside_0_to_232_is_refused(bad):
    with pytest.raises(ExperimentError, match=r"--domain-id must be an integer in 0..232"):
        check_domain_id(bad)


def test_domain_ids_that_may_collide_with_ephemeral_ports_warn():
    assert check_domain_id(None) == check_domain_id(0) == check_domain_id(101) == ""
    assert check_domain_id(232) == ""
    if sys.platform.startswith("linux"):
        assert "ephemeral ports" in check_domain_id(150)


def test_the_cli_refuses_a_bad_domain_in_one_line():
    p = subprocess.run([str(BIN / "ridc-experiment"), "--domain-id", "300", "--no-record"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 1
    _one_line(p.stderr, "--domain-id must be an integer in 0..232", "got 300")


def test_an_unwritable_ros_log_dir_is_refused_before_the_nodes_start(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_LOG_DIR", "/proc/x")
    with pytest.raises(ExperimentError, match=r"^ROS_LOG_DIR /proc/x: cannot create it .*set "
                                              r"ROS_LOG_DIR to a writable directory$"):
        check_outputs(ExperimentConfig(log_dir=str(tmp_path)))
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "roslogs"))
    check_outputs(ExperimentConfig(log_dir=str(tmp_path)))
    assert (tmp_path / "roslogs").is_dir()


# --- 13. ridc-sim outputs ---------------------------------------------------------------------

def test_ridc_sim_refuses_an_unwritable_json_before_the_run(capsys):
    from ridc_control.tools.sim import main
    assert main(["--duration", "0.05", "--no-progress", "--json", "/proc/x/o.json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    _one_line(captured.err, "--json /proc/x/o.json: the directory /proc/x does not exist")


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_ridc_sim_prints_the_metrics_before_a_write_that_fails(capsys):
    from ridc_control.tools.sim import main
    assert main(["--duration", "0.05", "--no-progress", "--json", "/dev/full"]) == 1
    captured = capsys.readouterr()
    assert "E_p " in captured.out and "tau_max" in captured.out
    _one_line(captured.err, "cannot write /dev/full: No space left on device")


# --- 10, 13. sweep and tuning run directories -------------------------------------------------

def _spec(tmp_path, raw=SWEEP, name="spec.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(raw))
    return path


def test_a_sweep_refuses_an_earlier_sweeps_directory(tmp_path, capsys):
    from ridc_control.tools import sweep
    out = tmp_path / "run"
    out.mkdir()
    (out / "runs.csv").write_text("earlier\n")
    assert sweep.main([str(_spec(tmp_path)), "--out", str(out), "--workers", "1"]) == 2
    _one_line(capsys.readouterr().err, f"--out {out} is not empty (runs.csv)", "--report")
    assert (out / "runs.csv").read_text() == "earlier\n"
    fresh = tmp_path / "empty"
    fresh.mkdir()   # an empty directory is as good as a new one
    assert sweep.main([str(_spec(tmp_path)), "--out", str(fresh), "--workers", "1",
                       "--no-plot"]) == 0
    assert (fresh / "runs.csv").is_file()


def _tune_spec(tmp_path, trials=1, duration=0.2):
    raw = {"scenario": "study", "laws": ["idc"], "trials": trials, "samples": 1, "seed": 1,
           "duration": duration, "uncertainty": str(_spec(tmp_path, name="sweep.yaml")),
           "search_space": {"controller.kp": {"low": 50.0, "high": 200.0}},
           "heldout": {"samples": 0, "seed": 2}}
    return _spec(tmp_path, raw, "tune.yaml")


@pytest.mark.parametrize("tool", ["sweep", "tune"])
def test_an_out_that_cannot_be_a_directory_is_one_line(tool, tmp_path, capsys, monkeypatch):
    from ridc_control.tools import sweep, tune
    main = sweep.main if tool == "sweep" else tune.main
    spec = str(_spec(tmp_path) if tool == "sweep" else _tune_spec(tmp_path))
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert main([spec, "--out", str(a_file), "--workers", "1"]) == 2
    _one_line(capsys.readouterr().err, f"--out {a_file}: is a file, not a directory")
    assert main([spec, "--out", "/proc/x", "--workers", "1"]) == 2
    _one_line(capsys.readouterr().err, "--out /proc/x: cannot create it")
    # the default run directory under a working directory where runs/ cannot be made
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs").write_text("not a directory")
    assert main([spec, "--workers", "1"]) == 2
    _one_line(capsys.readouterr().err, f"--out runs/{tool}-", "cannot create it (runs is a file)")
    (tmp_path / "runs").unlink()

    def refused(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(Path, "mkdir", refused)   # a read-only working directory
    assert main([spec, "--workers", "1"]) == 2
    _one_line(capsys.readouterr().err, "cannot create it (Permission denied)")


# --- 11. the base scenario, checked as ridc-sim checks it -------------------------------------

def test_sweep_and_tuning_check_the_base_scenario(tmp_path, capsys):
    from ridc_control.sweep import SweepSpecError, parse_spec
    from ridc_control.tools import tune
    from ridc_control.tune import TuneSpecError, parse_tune_spec
    raw = yaml.safe_load((ROOT / "config" / "study.yaml").read_text())
    raw["controller"]["ros__parameters"]["kp"] = [100, 100, 100]
    bad = tmp_path / "kp3.yaml"
    bad.write_text(yaml.safe_dump(raw))
    want = rf"scenario: {bad}: /controller: kp must have 2 entries, got 3"
    with pytest.raises(SweepSpecError, match=want):
        parse_spec({**SWEEP, "scenario": str(bad)})
    tiny = yaml.safe_load(_tune_spec(tmp_path).read_text())
    with pytest.raises(TuneSpecError, match=want):
        parse_tune_spec({**tiny, "scenario": str(bad)})
    spec = _spec(tmp_path, {**tiny, "scenario": str(bad)}, "bad_tune.yaml")
    assert tune.main([str(spec), "--out", str(tmp_path / "t"), "--workers", "1"]) == 2
    _one_line(capsys.readouterr().err, "kp must have 2 entries, got 3")


# --- 13. Ctrl-C in ridc-tune ------------------------------------------------------------------

def _wait_for_a_trial(db, timeout=300.0):
    """Poll the optuna storage ``db`` (sqlite) until it holds a completed trial (the interrupt
    then comes while trials are stored: where Python once dropped one, see
    ridc_control/interrupts.py); fail after ``timeout``."""
    import sqlite3
    end = time.monotonic() + timeout
    while True:
        if db.is_file():
            con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1.0)
            try:
                if con.execute("SELECT COUNT(*) FROM trials WHERE state = 'COMPLETE'"
                               ).fetchone()[0] > 0:
                    return
            except sqlite3.OperationalError:   # the tables are not created yet, or locked
                pass
            finally:
                con.close()
        assert time.monotonic() < end, f"no trial in {db} within {timeout:g} s"
        time.sleep(0.05)


def test_ctrl_c_in_ridc_tune_is_one_line_and_exit_130(tmp_path):
    spec = _tune_spec(tmp_path, trials=200, duration=0.5)
    out = tmp_path / "t"
    p = subprocess.Popen([str(BIN / "ridc-tune"), str(spec), "--out", str(out), "--workers", "2",
                          "--no-plot"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, cwd=tmp_path)
    try:
        first = p.stderr.readline()   # "ridc-tune: 1 laws ...": the trials are running
        assert first.startswith("ridc-tune: 1 laws"), first
        _wait_for_a_trial(out / "study.db")   # interrupted with trials in the study, not before
        os.killpg(p.pid, signal.SIGINT)   # as a terminal's Ctrl-C: the whole process group
        try:
            _, err = p.communicate(timeout=60)
        except subprocess.TimeoutExpired:   # who is left, and what it said, before they go
            left = subprocess.run(["ps", "-o", "pid,stat,wchan:20,args", "-g", str(p.pid)],
                                  capture_output=True, text=True).stdout
            os.killpg(p.pid, signal.SIGKILL)
            pytest.fail(f"ridc-tune alive 60 s after Ctrl-C (exit status {p.poll()}):\n{left}"
                        f"stderr: {p.communicate(timeout=10)[1][-2000:]}")
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)
    assert p.returncode == 130, err
    _one_line(err, "ridc-tune: interrupted; rerun the same command to resume")
    assert (out / "study.db").is_file()


def test_an_interrupted_executor_stops_its_workers_at_once():
    from ridc_control.executor import Executor
    ex = Executor(workers=2)
    futures = [ex.pool.submit(time.sleep, 30) for _ in range(2)]
    end = time.monotonic() + 30.0   # both tasks handed to live workers, however loaded the machine
    while not (all(f.running() for f in futures) and len(ex.pool._processes) == 2
               and all(w.is_alive() for w in ex.pool._processes.values())):
        assert time.monotonic() < end, "the two tasks did not start within 30 s"
        time.sleep(0.01)
    pids = [w.pid for w in ex.pool._processes.values()]
    t0 = time.monotonic()
    ex.close(abort=True)
    # gone or a zombie, by pid: the pool's own thread may reap a worker first, after which
    # Process.is_alive() of our handle can still say True (its waitpid finds no child)
    # the futures are failed by the pool's own thread once it sees the workers gone
    while not (all(_ended(pid) for pid in pids) and all(f.done() for f in futures)) \
            and time.monotonic() - t0 < 10:
        time.sleep(0.01)
    assert time.monotonic() - t0 < 5, [(pid, _ended(pid)) for pid in pids] + futures


def _ended(pid) -> bool:
    """The process ``pid`` has exited (no such process, or a zombie not reaped yet)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except (FileNotFoundError, ProcessLookupError):
        return True


# --- 16. the launcher's samples, compact ------------------------------------------------------

def test_samples_are_kept_compactly_and_the_last_of_a_stamp_counts():
    from array import array

    from ridc_control.run_record import SampleLog
    log = SampleLog()
    log.append(2, array("d", [1.0, 2.0]), array("d", [3.0, 4.0]))
    log.append(1, [5.0, 6.0], [7.0, 8.0])
    log.append(2, [9.0, 9.5], [9.75, 9.875])   # a republished state: the newer one counts
    log.append(3, [1.0], [2.0])                # another width: refused, counted
    stamps, values = log.columns(unique=True)
    assert stamps.tolist() == [1, 2] and values.tolist() == [[5, 6, 7, 8], [9, 9.5, 9.75, 9.875]]
    assert len(log) == 3 and log.refused == 1
    assert log.values.itemsize == 8 and len(log.values) == 12   # 8 bytes a number, no objects


# --- 18. service calls that survive a lost response -------------------------------------------

class _Future:
    def __init__(self):
        self._result = None

    def done(self):
        return self._result is not None

    def result(self):
        return self._result


class _Client:
    """A client whose first ``lose`` requests are taken but never answered (the DDS race)."""

    def __init__(self, lose):
        self.lose, self.sent, self.removed = lose, [], []

    def wait_for_service(self, timeout_sec):
        return True

    def call_async(self, request):
        f = _Future()
        self.sent.append(f)
        if len(self.sent) > self.lose:
            f._result = f"answer {len(self.sent)}"
        return f

    def remove_pending_request(self, future):
        self.removed.append(future)


class _Node:
    def __init__(self, client):
        self.client, self.destroyed = client, False

    def create_client(self, srv_type, name):
        return self.client

    def destroy_client(self, client):
        self.destroyed = True


def test_a_lost_response_is_followed_by_a_fresh_request(monkeypatch):
    from ridc_control.tools import services
    monkeypatch.setattr(services, "FIRST_RESEND_S", 0.05)
    client = _Client(lose=2)
    node = _Node(client)
    res = services.call_service(node, time.sleep, object, "/plant/ready", object(), timeout=5.0)
    assert res == "answer 3" and len(client.sent) == 3
    assert client.removed == client.sent[:2] and node.destroyed   # the unanswered ones dropped


def test_a_call_that_is_not_safe_to_repeat_is_not_repeated(monkeypatch):
    from ridc_control.tools import services
    monkeypatch.setattr(services, "FIRST_RESEND_S", 0.05)
    client = _Client(lose=1)
    with pytest.raises(RuntimeError, match=r"service /plant/start did not answer within 0.5 s"):
        services.call_service(_Node(client), time.sleep, object, "/plant/start", object(),
                              timeout=0.5, may_resend=lambda: False)
    assert len(client.sent) == 1


def test_set_takes_exponent_numbers_as_numbers():
    """YAML 1.1 reads 1e4 as text; on the command line (--set, --param) it is the number."""
    from ridc_control.scenario import ScenarioError
    from ridc_control.tools.sim import parse_overrides
    got = parse_overrides(["controller.adaptation.theta_max=1e4", "controller.kp=[1e2, 50]",
                           "controller.law=fbc"])
    assert got == {"controller": {"adaptation.theta_max": 10000.0, "kp": [100.0, 50],
                                  "law": "fbc"}}
    with pytest.raises(ScenarioError, match="is not a YAML value"):
        parse_overrides(["controller.kp=[1, 2"])
