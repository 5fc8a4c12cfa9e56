"""``ros2 launch``'s view of the node suite (``launch/suite.launch.py``): what ``ridc-experiment``
does around the nodes, for a suite that the launch starts.

:class:`SuiteMonitor` follows the plant's status from a thread of the launch process (through
the launcher's own node, :class:`.launcher_node.LauncherNode`, named ``ridc_launch``), logs the
run's progress (simulated and wall time) every ``progress_period`` seconds, tells what each
node's exit means (:meth:`SuiteMonitor.process_exited`) and logs the run's table at the end: the
metrics of the bag once the recorder has closed it (:func:`.launcher.metrics_from_bag`), or,
without a bag, of the samples it collected (:func:`.launcher.summarize`), as
``ridc-experiment`` prints them (:func:`.experiment.summary_lines`).

A node that exits before the plant has completed the run, or with a non-zero status, is a
failure: :class:`SuiteFailure`, raised from the launch's event handler. That is how a launch
ends with a non-zero status: ``LaunchService.run_async`` returns 1 when an exception ends an
event handler (it logs ``Caught exception in launch ...: <the message>`` and shuts down),
whereas a ``Shutdown`` event, whatever its reason, leaves the status 0.
"""
from __future__ import annotations

import atexit
import signal
import threading
import time

from ..runplan import LAUNCH_MONITOR_NODE, ExperimentError, ExperimentInterrupted, RunPlan

__all__ = ["SuiteFailure", "SuiteMonitor", "progress_line", "exit_status", "COMPLETE", "LATER",
           "RECHECK"]

COMPLETE, LATER = "complete", "later"   # what a node's exit means (process_exited)
# s after a clean exit not asked for: then it is a failure (recheck); the launch handles a
# Ctrl-C that reached the node too within this
RECHECK = 1.0


class SuiteFailure(ExperimentError):
    """A node of a launched suite failed; the message names it and its exit status."""


def progress_line(t, duration, wall) -> str:
    """``t = 12.0 of 20 s simulated, 9.8 s wall (1.22x real time)`` (``t``, ``duration`` and
    ``wall`` in seconds)."""
    speed = f" ({t / wall:.2f}x real time)" if wall > 0 else ""
    return f"t = {t:.1f} of {duration:g} s simulated, {wall:.1f} s wall{speed}"


def exit_status(code) -> str:
    """``status 1``, or ``status -9 (SIGKILL)`` for a process ended by a signal."""
    if code is not None and code < 0:
        try:
            return f"status {code} ({signal.Signals(-code).name})"
        except ValueError:
            pass
    return f"status {code}"


class SuiteMonitor:
    """The launch's monitor of one run planned by :func:`ridc_control.launch_plan.plan_launch`.

    ``log``: a :class:`logging.Logger` (the launch's); ``progress_period`` [s] between progress
    lines (0 = none). :meth:`start` starts its node and thread (the launch, as its first
    action); :meth:`close` ends them (called when the launch shuts down, when every node has
    exited, and at exit)."""

    def __init__(self, plan: RunPlan, log, progress_period=5.0):
        self.plan, self.log, self.period = plan, log, float(progress_period)
        self.summary = plan.summary()
        if plan.bag is not None:
            self.summary["bag"] = str(plan.bag.absolute())
        self.running = {node for node, _ in plan.suite()}
        self.node = None
        self.done = threading.Event()   # the plant reported the run complete
        self.t_start = self.t_done = None
        self.error = None               # what ended the thread, if it failed
        self.interrupted = False        # Ctrl-C before the run was complete
        self.failed = False             # a failure has ended the launch
        self._stop = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._follow, name="ridc-launch-monitor",
                                        daemon=True)

    def start(self, node=None):
        """Start following the plant: ``node`` is the monitor's node (default: a new
        :class:`.launcher_node.LauncherNode` in the suite's namespace; a test gives a
        stand-in)."""
        if node is None:
            from .launcher_node import LauncherNode
            plan = self.plan
            node = LauncherNode(plan.cfg.mode, plan.collect, plan.namespace,
                                name=LAUNCH_MONITOR_NODE, realtime=False)
        self.node = node
        self._thread.start()
        atexit.register(self.close)

    # -- the thread ------------------------------------------------------------------------------
    def _follow(self):
        try:
            if self._watch():
                from .launcher import summarize
                summarize(self.plan, self.node, self.summary, self.t_start, self.t_done)
        except Exception as exc:   # said by process_exited, which needs it
            self.error = exc

    def _watch(self) -> bool:
        """Follow the plant's status until the run is done (True) or a stop (False)."""
        dt, duration = self.plan.dt, self.plan.cfg.duration
        last = None
        while not self._stop.is_set():
            self.node.spin(0.05)
            st = self.node.status or {}
            now = time.monotonic()
            if self.t_start is None and (st.get("step", 0) > 0 or st.get("done")):
                self.t_start = last = now
            if st.get("done"):
                self.t_done = now
                self.done.set()
                return True
            if self.t_start is not None and self.period > 0 and now - last >= self.period:
                last = now
                self.log.info(progress_line(st.get("step", 0) * dt, duration, now - self.t_start))
        return False

    # -- what the launch calls -------------------------------------------------------------------
    def process_exited(self, node, exe, code, shutting_down):
        """The process of ``node`` (its executable ``exe``) exited with ``code``; the launch is
        ``shutting_down`` or not. Returns :data:`COMPLETE` when this ends the run as planned
        (the plant, after the run: the launch then stops the others), :data:`LATER` for a clean
        exit that the launch did not ask for (yet: Ctrl-C reaches the nodes as soon as the
        launch, which may handle it later), which :meth:`recheck` judges :data:`RECHECK` s
        later, or None. Raises :class:`SuiteFailure` for a non-zero status."""
        self.running.discard(node)
        try:
            if code != 0:
                self._fail(self._failure(exe, code, shutting_down))
                return None
            if shutting_down:
                if node == "recorder" and self.done.is_set():
                    self._report()
                return None
            if node == "plant" and self.done.is_set():
                return self._complete(exe)
            return LATER
        finally:
            if not self.running:
                self.close()
                if self.interrupted and not self.done.is_set():
                    self.log.warning(str(ExperimentInterrupted(signal.SIGINT, self.plan.bag)))

    def recheck(self, node, exe, shutting_down):
        """:data:`RECHECK` s after a clean exit that :meth:`process_exited` left for later: no
        failure if the launch is stopping by now (a Ctrl-C) or the plant's run is done by now
        (its last status came late); else :class:`SuiteFailure`."""
        if shutting_down:
            return None
        if node == "plant" and self.done.is_set():
            return self._complete(exe)
        self._fail(self._failure(exe, 0, shutting_down))
        return None

    def _fail(self, msg):
        """The first failure ends the launch (SuiteFailure raised: one line, status 1); those
        that follow, while the nodes stop (a plant that waited for the commands of a controller
        gone), are logged after it."""
        if self.failed:
            self.log.error(msg)
            return
        self.failed = True
        raise SuiteFailure(msg)

    def _complete(self, exe):
        if self._thread.is_alive():   # the summary of the samples (without a bag) is made there
            self._thread.join()
        self.log.info(f"the run is complete ({exe} exited)")
        if self.plan.collect:
            self._report()
        return COMPLETE

    def on_shutdown(self, due_to_sigint):
        """The launch is shutting down: before the run is complete, end the thread (and, after
        Ctrl-C, say so once every node has stopped)."""
        if not self.done.is_set():
            self.interrupted = bool(due_to_sigint)
            self.close()

    def close(self):
        """End the thread and the monitor's node. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self.node is not None:
            self._thread.join(30.0)
            self.node.close()

    # -- messages ------------------------------------------------------------------------------
    def _failure(self, exe, code, shutting_down) -> str:
        if self.done.is_set():
            when = "after the run"
        elif shutting_down:
            when = "while the suite was stopping"
        else:   # the plant's status comes 10 times a second: whether it had begun is not known
            when = "before the run was complete"
        msg = f"{exe} exited with {exit_status(code)} {when}"
        if not self.done.is_set() and not shutting_down:
            msg += "; the run is void, stopping the other nodes"
            bag = self.plan.bag
            if bag is not None and exe == "recorder_node":
                msg += f" (the bag {bag} is unfinished: ridc-bag recover {bag} finishes it)"
            elif bag is not None:
                msg += f" (the bag {bag} holds the run up to here)"
        if self.error is not None:
            msg += f"; the launch's monitor failed: {self.error}"
        return msg

    def _report(self):
        """The run's table (from the bag once it is closed), with the wall time, the bag and the
        log directory."""
        from .experiment import summary_lines
        from .launcher import metrics_from_bag
        if self.error is not None:
            raise SuiteFailure(f"the run is complete but its summary failed: {self.error}")
        summary = self.summary
        if self.plan.bag is not None:
            try:
                summary.update(metrics_from_bag(self.plan.bag, summary))
            except ExperimentError as exc:
                raise SuiteFailure(str(exc)) from None
        lines = summary_lines(summary)
        if "wall_time_s" in summary:
            lines.insert(-2 if "bag" in summary else -1,
                         f"  wall time        {summary['wall_time_s']:.1f} s")
        for line in lines:
            self.log.info(line)
