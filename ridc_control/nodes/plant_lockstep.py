"""The plant's lockstep mode: it owns simulated time. It publishes the state of step k (and
/clock), waits for the command, advances one period, publishes step k+1: deterministic, the
offline simulator's arithmetic (``t_k = k * dt_ns * 1e-9``). No command within
``command_timeout`` ends the node with an error naming the step; the state is republished
every ``republish_period`` while it waits (readers drop duplicates by stamp).

The nodes named in ``collectors`` pace it too (:mod:`ridc_control.collectors`): step k is held,
unpublished, while one of them has taken no state after step ``k - collect_window``, and it is
published when their acknowledgement comes. Held longer than ``collect_timeout`` ends the node
with an error naming them; ``exit_when_done`` also waits until they have taken the last step.
"""
from __future__ import annotations

import time

from ridc_sim.plant import PlantDivergedError

from ..collectors import CollectorWatermarks
from ..topics import TOPICS
from .loops import HotLoop
from .plant_run import PlantMode

__all__ = ["LockstepStepper"]


class LockstepStepper(PlantMode):
    """Lockstep stepping for the plant node ``host`` (see :class:`~.plant_run.PlantMode`)."""

    def __init__(self, host):
        self.host = host
        # monotonic [s] at which step k was published; None: no step waits for a command
        self.waiting_since = None
        self.last_republish = 0.0   # monotonic [s] of the last republish of the waiting step
        self.held_since = None      # monotonic [s] since step k waits for a collector, or None
        self.done_since = None      # monotonic [s] at which the run completed
        self.marks = CollectorWatermarks((), 1, host.run.dt_ns)

    def begin(self):
        s = self.host.settings
        self.marks = CollectorWatermarks(s.collectors, s.collect_window, self.host.run.dt_ns)
        self.held_since = self.done_since = None
        self.publish_step()

    def on_command(self, tau):
        host, run = self.host, self.host.run
        if not run.started or run.done or self.waiting_since is None:
            return  # a command for no pending step (e.g. a duplicate): nothing to advance
        try:
            run.step(tau, run.k * run.dt_ns * 1e-9)
        except PlantDivergedError as exc:
            host.publish_status()
            host.fail(str(exc))
        if self._pause_due():
            run.paused = True
            self.waiting_since = None
            host.publish_status()
            host.get_logger().info(f"paused before step {run.k} (t = {run.k * run.dt:.3f} s) "
                                   "until ~/start")
            return
        self._publish_next()

    def resume(self):
        self.host.run.paused = False
        self._publish_next()

    def on_collected(self, name, stamp_ns):
        """A collector's acknowledgement: it has taken the state stamped ``stamp_ns`` [ns]."""
        if (self.marks.acknowledge(name, stamp_ns) and self.held_since is not None
                and self.marks.may_publish(self.host.run.k)):
            self._publish_next()

    def reset(self):
        self.held_since = self.done_since = self.waiting_since = None

    def collected(self) -> bool:
        return self.marks.have_taken(self.host.run.k)

    def _publish_next(self):
        """Publish step k, or hold it (unpublished, no command awaited) while a collector is
        more than collect_window steps behind."""
        if not self.marks.may_publish(self.host.run.k):
            self.waiting_since = None
            if self.held_since is None:
                self.held_since = time.monotonic()
            return
        self.held_since = None
        self.publish_step()
        n = self.host.settings.n_steps
        if n is not None and self.host.run.k >= n:
            self.waiting_since = None
            self.done_since = time.monotonic()
            self.host.finish()

    def _pause_due(self) -> bool:
        """Whether a ``pause_at`` time lies in the period that just ended (k-1, k]."""
        run = self.host.run
        t_prev, t_now = (run.k - 1) * run.dt_ns, run.k * run.dt_ns
        for t in self.host.settings.pause_at:
            if t >= 0 and t_prev < round(t * 1e9) <= t_now:
                return True
        return False

    def publish_step(self, republish=False):
        """Publish /joint_states and /clock of step k and wait for its command."""
        ns = self.host.run.k * self.host.run.dt_ns
        # the state first: the controller waits for it; /clock only paces the trajectory node,
        # which is one step ahead
        self.host.publish_state(ns)
        self.host.publish_clock(ns)
        if not republish:
            self.waiting_since = time.monotonic()
            self.last_republish = self.waiting_since

    def housekeeping(self, now):
        run, s = self.host.run, self.host.settings
        self._check_collectors(now)
        if not run.started or run.done or self.waiting_since is None:
            return
        waited = now - self.waiting_since
        if waited > s.command_timeout:
            self.host.publish_status()
            self.host.fail(f"lockstep: no valid command for step {run.k} (t = {run.k * run.dt:.3f} "
                           f"s) within {waited:.1f} s; is controller_node running and subscribed "
                           f"to {TOPICS['joint_states']}?")
        if waited > s.republish_period and now - self.last_republish > s.republish_period:
            self.last_republish = now
            self.publish_step(republish=True)

    def _check_collectors(self, now):
        """Fail when a held step, or a finished run's last steps, waited collect_timeout."""
        s, run = self.host.settings, self.host.run
        if self.held_since is not None and now - self.held_since > s.collect_timeout:
            what = f"step {run.k} (t = {run.k * run.dt:.3f} s) held"
        elif (self.done_since is not None and s.exit_when_done and not self.collected()
              and now - self.done_since > s.collect_timeout):
            what = "the run's last steps not taken"
        else:
            return
        self.host.publish_status()
        self.host.fail(f"lockstep: {what} for {s.collect_timeout:g} s by the collectors "
                       f"({self.marks.describe()}; window {s.collect_window} steps); is each "
                       f"running and acknowledging on {TOPICS['collected']}?")

    def spin(self):
        HotLoop(self.host, [self.host.cmd_sub, self.host.collected_sub]).spin(
            should_stop=self.host.exit_due)
