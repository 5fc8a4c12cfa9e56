"""One experiment through the node suite: start the nodes as separate processes, wait until the
graph is connected, run with the schedule of parameter changes, stop every process, report.

The plan (every setting checked, the parameter file written) comes from
:mod:`ridc_control.runplan`; the processes are :class:`ridc_control.processes.NodeProcess`; the
launcher's own ROS node is :class:`.launcher_node.LauncherNode`; the metrics are those of the
run's :class:`~ridc_control.run_record.RunRecord` (the bag's, or the samples collected).
"""
from __future__ import annotations

import math
import os
import signal
import sys
import time

import numpy as np

from ..processes import NodeProcess, StopSignals
from ..run_record import loop_fields, loop_stats, pair_samples, realtime_start_ns
from ..runplan import (ExperimentConfig, ExperimentError, ExperimentInterrupted, RunPlan,
                       node_env, plan_run, watch_command)

__all__ = ["run_experiment", "summarize", "metrics_from_bag"]

EPOCH_MARGIN = 2.0   # s from the realtime set-up to t = 0


class _Run:
    """The processes and the launcher's node of one run, and the run's phases."""

    def __init__(self, plan: RunPlan, stop: StopSignals):
        self.plan, self.cfg, self.stop_signals = plan, plan.cfg, stop
        self.procs: list[NodeProcess] = []
        self.monitor = None
        self.summary = plan.summary()

    def check(self, phase):
        """Between two steps of a phase: a stop signal ends the run, and so does a node that
        exited."""
        if self.stop_signals.signum is not None:
            raise ExperimentInterrupted(self.stop_signals.signum, self.plan.bag)
        for p in self.procs:
            code = p.popen.poll()
            if code is not None:
                raise ExperimentError(f"{p.node} ({p.exe}) exited with status {code} during "
                                      f"{phase}:\n{p.tail()}")

    # -- 1. start ------------------------------------------------------------------------------
    def start(self):
        """Start every node, then the launcher's own node (its rclpy reads the suite's domain
        from os.environ)."""
        from .launcher_node import LauncherNode
        plan = self.plan
        for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "AMENT_PREFIX_PATH"):
            os.environ[key] = plan.env[key]
        for node, exe in plan.suite():
            self.procs.append(NodeProcess(node, exe, plan.command(node, exe),
                                          node_env(plan.env, node, self.cfg.mode),
                                          plan.log_dir / f"{node}.log"))
        self.monitor = LauncherNode(self.cfg.mode, plan.collect, plan.namespace)

    # -- 2. wait for the graph -----------------------------------------------------------------
    def wait_for_graph(self):
        """Until every node is up and the plant's readers are matched; then check that the nodes
        took the run's parameters and start the plant (ExperimentError after the start-up
        timeout, naming the nodes missing)."""
        monitor, cfg = self.monitor, self.cfg
        t_end = time.monotonic() + cfg.startup_timeout
        want = {node for node, _ in self.plan.suite()}
        need = self.plan.readers_needed()
        while True:
            self.check("start-up")
            if time.monotonic() > t_end:
                missing = want - monitor.node_names()
                raise ExperimentError(f"the graph did not connect within {cfg.startup_timeout:g} s"
                                      + (f"; missing nodes: {sorted(missing)}" if missing else ""))
            monitor.spin_once(0.05)
            if want <= monitor.node_names() and monitor.readers_matched(need):
                self.check_parameters_taken()
                if self.start_plant():
                    return
                time.sleep(0.05)

    # -- 3. check the parameters taken, start --------------------------------------------------
    def check_parameters_taken(self):
        """The nodes run with the run's parameter file (not, say, their defaults because a section
        name did not match their fully qualified names): a few telling values, read back."""
        for node, names in (("plant", ("duration", "mode")), ("controller", ("law", "mode"))):
            got = self.monitor.get_parameters(node, names)
            want = {n: self.plan.params[node][n] for n in names}
            if any(got[n] != want[n] for n in names):
                raise ExperimentError(f"/{node} did not take the run's parameter file: {got} "
                                      f"instead of {want}")

    def start_plant(self) -> bool:
        """Realtime: one time origin for the plant and the trajectory, and Theta^ = 0 at the
        start. Then ask the plant to start; True when it did."""
        monitor = self.monitor
        if self.cfg.mode == "realtime":
            # the plant refuses a start after t = 0 (realtime_start.late_start): the six service
            # calls before it must fit in this margin on a loaded machine too
            epoch = time.time() + EPOCH_MARGIN
            for node in ("trajectory", "plant"):
                ok, reason = monitor.set_parameters(node, {"epoch": epoch})
                if not ok:
                    raise ExperimentError(f"/{node} refused the epoch: {reason}")
            # the realtime plant publishes its held state before the run, so the controller
            # may already have adapted to it: the run starts from Theta^ = 0 as in lockstep
            monitor.trigger("controller/reset_adaptation")
        return monitor.start_plant().success

    # -- 4. run with the schedule --------------------------------------------------------------
    def run(self, progress=None):
        """Until the plant reports the run done: apply each scheduled change when it is due (in
        lockstep, the plant pauses at that step), call ``progress(t, duration)`` twice a second."""
        cfg, dt, monitor = self.cfg, self.plan.dt, self.monitor
        t_start = time.monotonic()
        pending = list(self.plan.sets)
        applied = self.summary["schedule"] = []
        last_progress = last_step = 0.0
        resumed = None   # the step of the last pause resumed
        while True:
            self.check("the run")
            monitor.spin(0.02)
            st = monitor.status or {}
            if st.get("step", 0) < last_step:
                raise ExperimentError(f"the plant was reset during the run (step {last_step:g} -> "
                                      f"{st['step']:g}): the run is void; all nodes stopped")
            last_step = st.get("step", last_step)
            # one resume per pause: a status of the pause that arrives after the resume (late,
            # or republished) must not resume the run a second time, past the next pause
            if cfg.mode == "lockstep" and st.get("paused") and pending and st["step"] != resumed:
                pending, due = _split_due(pending, st["step"] * dt + 1e-9)
                applied += _apply_sets(monitor, due, cfg.quiet, st["step"] * dt)
                resumed = st["step"]
                res = monitor.start_plant()
                if not res.success:
                    raise ExperimentError(f"could not resume the plant: {res.message}")
            if cfg.mode == "realtime" and pending:
                t_now = time.monotonic() - t_start
                pending, due = _split_due(pending, t_now)
                if due:
                    applied += _apply_sets(monitor, due, cfg.quiet, t_now)
            if st.get("done"):
                break
            if progress is not None and time.monotonic() - last_progress > 0.5 and st:
                last_progress = time.monotonic()
                progress(st.get("step", 0) * dt, cfg.duration)
        self.finish(t_start, time.monotonic())

    def finish(self, t_start, t_done):
        """After the run: :func:`summarize` it."""
        summarize(self.plan, self.monitor, self.summary, t_start, t_done)

    # -- 5. stop -------------------------------------------------------------------------------
    def stop(self):
        """Stop every process (the last started first) and the launcher's node."""
        codes = {}
        for p in reversed(self.procs):
            codes[p.node] = p.stop()
        self.summary["exit_codes"] = codes
        if self.monitor is not None:
            self.monitor.close()


def summarize(plan: RunPlan, monitor, summary: dict, t_start, t_done):
    """After the run (the plant done; ``t_start``, ``t_done``: monotonic [s] of its start and
    end): take the samples still in flight, add the run's speed and, where ``monitor`` (the
    :class:`.launcher_node.LauncherNode`) collected the samples, their metrics to ``summary``
    (a recorder's bag is analysed once it is closed: :func:`metrics_from_bag`)."""
    cfg = plan.cfg
    _wait_collected(plan, monitor)
    monitor.drain()
    summary["dropped_commands"] = int(monitor.status.get("dropped_commands", 0))
    summary["wall_time_s"] = t_done - t_start
    if cfg.mode == "lockstep":
        summary["steps_per_s"] = int(round(cfg.duration / plan.dt)) / (t_done - t_start)
    if plan.collect:
        summary.update(_metrics_from_samples(monitor, plan.trajectory, summary))
    elif cfg.record:
        time.sleep(0.3)  # the recorder's last poll; SIGINT then drains and closes the bag
    if cfg.mode == "realtime" and len(monitor.internals) and monitor.internals_fields:
        summary.update(_loop_stats(monitor, summary))


def _wait_collected(plan: RunPlan, monitor):
    """In lockstep, until the run's collector (this launcher, or the recorder) has taken the last
    joint state: the plant held it no further ahead than its window, and the rest is in flight."""
    if plan.collector is None or plan.cfg.duration <= 0:
        return
    dt_ns = int(round(plan.dt * 1e9))
    last = int(round(plan.cfg.duration * 1e9 / dt_ns)) * dt_ns
    if not monitor.wait_collected(plan.collector, last, plan.params["plant"]["collect_timeout"]):
        print(f"ridc-experiment: warning: {plan.collector} did not acknowledge the run's last "
              "joint state", file=sys.stderr)


def _split_due(pending, t_now):
    """(the changes of ``pending`` still to come after ``t_now`` [s], those due by then)."""
    return [s for s in pending if s.time > t_now], [s for s in pending if s.time <= t_now]


def _apply_sets(monitor, due, quiet, t_now) -> list:
    """Apply the scheduled changes ``due``, one atomic set per node (validated together, so that
    e.g. ``hinf.r`` and ``hinf.rho2`` may change at once). Returns one record per node:
    ``{"t", "node", "values", "successful", "reason"}``."""
    by_node: dict = {}
    for s in due:
        by_node.setdefault(s.node, {})[s.param] = s.value
    out = []
    for node, values in by_node.items():
        ok, reason = monitor.set_parameters(node, values)
        text = ", ".join(f"{k} = {v!r}" for k, v in values.items())
        if not ok:
            print(f"ridc-experiment: /{node} rejected {text}: {reason}", file=sys.stderr)
        elif not quiet:
            print(f"ridc-experiment: set /{node} {text}", file=sys.stderr)
        out.append({"t": t_now, "node": node, "values": values, "successful": bool(ok),
                    "reason": reason})
    return out


def run_experiment(cfg: ExperimentConfig, progress=None) -> dict:
    """Run one experiment; returns the summary (and ``"arrays"`` of the collected samples).

    ``progress(t, duration)`` [s] is called about twice a second while it runs. Raises
    ExperimentError naming the failed node, ExperimentInterrupted on a stop signal. No process
    outlives this call.
    """
    plan = plan_run(cfg)
    if not cfg.quiet:
        _print_where(plan)
    with StopSignals() as stop:
        run = _Run(plan, stop)
        try:
            run.start()
            run.wait_for_graph()
            run.run(progress)
        except KeyboardInterrupt:
            raise ExperimentInterrupted(stop.signum or signal.SIGINT, plan.bag) from None
        finally:
            run.stop()
    summary = run.summary
    if plan.bag is not None:
        summary["bag"] = str(plan.bag)
        failed = {n: c for n, c in summary["exit_codes"].items() if c not in (0, None)}
        if failed.get("recorder"):
            raise ExperimentError(f"the recorder exited with status {failed['recorder']}; bag "
                                  f"{plan.bag} may be incomplete:\n{run.procs[0].tail()}")
        summary.update(metrics_from_bag(plan.bag, summary))
    return summary


def _print_where(plan: RunPlan):
    """Where the run's outputs go and how to watch it (its domain is private), before it starts."""
    bag = f"bag {plan.bag}" if plan.bag is not None else "no bag (--no-record)"
    print(f"ridc-experiment: {bag}; node logs and parameter file in {plan.log_dir}\n"
          f"ridc-experiment: on ROS_DOMAIN_ID {plan.env['ROS_DOMAIN_ID']}, localhost only; to "
          f"watch: {watch_command(plan.env, plan.namespace)}", file=sys.stderr, flush=True)


# -- metrics -----------------------------------------------------------------------------------

def metrics_from_bag(bag, summary) -> dict:
    """The metrics and loop statistics of the run's bag, as ``ridc-analyze`` gives them."""
    from .analyze import AnalysisError, analyze_run, load_run
    try:
        rec = load_run(bag)
        result = analyze_run(rec)
    except (AnalysisError, ValueError) as exc:
        raise ExperimentError(f"the run finished but its bag could not be analysed: {exc}") from exc
    keep = ("E_p", "E_v", "E_p_steady", "E_v_steady", "steady_start", "steady_note", "tau_rms",
            "tau_max", "samples", "messages", "rate_achieved_hz", "period_p50_us", "period_p99_us",
            "period_max_us", "overruns", "latency_p50_us", "latency_p99_us", "latency_max_us",
            "compute_p50_us", "compute_p99_us", "compute_max_us", "control_steps")
    out = {k: result[k] for k in keep if k in result}
    out.update(_coverage(rec, f"bag {bag}"))
    expected = int(round(summary["duration"] / summary["dt"])) + 1
    if out["complete"] and summary["mode"] == "lockstep" and out.get("samples") != expected:
        print(f"ridc-experiment: warning: the bag pairs {out.get('samples')} samples, "
              f"expected {expected}", file=sys.stderr)
    return out


def _metrics_from_samples(monitor, trajectory, summary) -> dict:
    """The metrics of the samples the launcher collected, paired as ``ridc-analyze`` pairs a
    bag's (the true state's, where the plant publishes it); ``arrays``: the paired samples
    (``tau`` (N, n): the torque applied after each but the last; ``q_meas``, ``qd_meas``: the
    measured ones of the same stamps, where the true state is published)."""
    if not len(monitor.states):
        raise ExperimentError("no /joint_states samples were received")
    if not len(monitor.desired):
        raise ExperimentError("no /desired_state samples were received")
    true = len(monitor.true_states) > 0
    a_ns, state = (monitor.true_states if true else monitor.states).columns(unique=True)
    start_ns = _realtime_start(monitor, summary)
    if start_ns is not None:   # the held state a realtime plant publishes before the run
        keep = a_ns >= start_ns - int(summary["dt"] * 5e8)
        a_ns, state = a_ns[keep], state[keep]
    q, qd, eff = np.hsplit(state, 3)
    d_ns, desired = monitor.desired.columns(unique=True)
    q_des, qd_des = np.hsplit(desired, 2)
    try:
        rec = pair_samples(a_ns, q, qd, eff, d_ns, q_des, qd_des, summary["mode"])
    except ValueError as exc:
        raise ExperimentError(str(exc)) from None
    rec.info.update(duration=summary["duration"], dt=summary["dt"])
    out = rec.metrics(trajectory.period or 0.0)
    out.update(_coverage(rec, "the samples collected"))
    out["samples"] = len(rec.t)
    out["arrays"] = {"t": rec.t, "q": rec.q, "qd": rec.qd, "q_des": rec.q_des, "qd_des": rec.qd_des,
                     "tau": rec.tau[:-1]}
    if true:   # the measured samples of the same stamps (NaN where one is missing)
        m_ns, measured = monitor.states.columns(unique=True)
        want = np.round(rec.t * 1e9).astype(np.int64) + rec.info["t0_ns"]
        at = np.minimum(np.searchsorted(m_ns, want), len(m_ns) - 1)
        rows = np.where((m_ns[at] == want)[:, None], measured[at], math.nan)
        out["arrays"]["q_meas"], out["arrays"]["qd_meas"], _ = np.hsplit(rows, 3)
    return out


def _coverage(rec, where) -> dict:
    """``complete`` and ``covered_s`` of the run's record, with a warning where the data ends
    before the run's duration."""
    if rec.incomplete_note():
        print(f"ridc-experiment: warning: {where}: {rec.incomplete_note()}", file=sys.stderr)
    return {"complete": rec.complete, "covered_s": rec.covered_s}


def _realtime_start(monitor, summary):
    """t = 0 of a realtime run [ns] from the plant's last status (None in lockstep)."""
    st = monitor.status or {}
    if summary["mode"] != "realtime" or "stamp" not in st:
        return None
    return realtime_start_ns([st["stamp"]], [st["step"]], summary["dt"])


def _loop_stats(monitor, summary) -> dict:
    """The loop statistics of a realtime run from the /controller/internals rows collected."""
    data = monitor.internals.columns()[1]
    fields = monitor.internals_fields
    start_ns = _realtime_start(monitor, summary)
    columns = {name: data[:, i] for i, name in enumerate(fields)}
    start_s = start_ns * 1e-9 if start_ns is not None else None
    return loop_fields(loop_stats(columns, data.shape[0], start_s, summary["dt"]))
