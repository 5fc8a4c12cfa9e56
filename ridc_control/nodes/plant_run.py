"""The plant node's run, ROS-free: the arm's state and the run's progress (:class:`PlantRun`),
the run-control parameters as one snapshot (:class:`RunSettings`), and the interface both
timing modes implement (:class:`PlantMode`: :mod:`.plant_lockstep`, :mod:`.plant_realtime`).

The node (``plant_node.PlantNode``) wires them: it owns the ROS entities, turns commands into
arrays, asks its :class:`~.start_gate.StartGate` when to begin, and hands each event to its mode.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..collectors import parse_collectors

__all__ = ["RunSettings", "PlantRun", "PlantMode"]


@dataclass(frozen=True)
class RunSettings:
    """The plant's run-control parameters (the schema's ``_plant_run``), read once per change
    rather than per step (``get_parameter`` costs microseconds). Times in seconds."""

    duration: float
    command_timeout: float
    autostart: bool
    expect_subscribers: int
    exit_when_done: bool
    exit_linger: float
    start_settle: float
    wait_report_period: float
    republish_period: float
    collectors: tuple        # node names the lockstep plant waits for (collectors.py)
    collect_window: int      # steps
    collect_timeout: float
    pause_at: tuple
    epoch: float
    #: steps of the run (duration / dt), None for a run until stopped (duration 0)
    n_steps: int | None

    @classmethod
    def from_params(cls, p: dict, dt_ns: int) -> "RunSettings":
        """The settings in the plant's parameter values ``p``; ``dt_ns``: the period [ns]."""
        duration = p["duration"]
        return cls(duration=duration, command_timeout=p["command_timeout"],
                   autostart=p["autostart"], expect_subscribers=p["expect_subscribers"],
                   exit_when_done=p["exit_when_done"], exit_linger=p["exit_linger"],
                   start_settle=p["start_settle"], wait_report_period=p["wait_report_period"],
                   republish_period=p["republish_period"],
                   collectors=parse_collectors(p["collectors"]),
                   collect_window=p["collect_window"], collect_timeout=p["collect_timeout"],
                   pause_at=tuple(p["pause_at"]),
                   epoch=p["epoch"],
                   n_steps=int(round(duration * 1e9 / dt_ns)) if duration > 0 else None)


class PlantRun:
    """The simulated arm's state and the run's progress.

    ``q`` [rad], ``v`` [rad/s], ``tau_applied`` [N m]: arrays (n,), the true state of step ``k``
    and the torque applied over the period that ended there; ``q_meas``, ``v_meas``: what the
    plant's sensor delivers at step k (``plant.measure``: the true state with the ideal
    hardware). ``started``, ``done``, ``paused``: the run's phase; ``epoch_ns``: wall-clock time
    of t = 0 [ns since 1970] (realtime stamps). ``plant``: the :class:`ridc_sim.plant.Plant`
    that steps (replaced on a parameter change; its hardware settings are read-only, so the
    hardware state ``hs`` carries over).
    """

    def __init__(self, plant, q, v, dt_ns: int):
        self.plant = plant
        self.n = plant.n
        self.dt_ns = int(dt_ns)
        self.dt = self.dt_ns * 1e-9
        self.real = not plant.hardware.ideal
        self.hs = plant.hardware_state()
        self.paused = False
        self.epoch_ns = 0
        self.reset(q, v)

    def reset(self, q, v):
        """Back to the initial state ``q``, ``v``, before any run (``paused`` stays)."""
        self.q, self.v = q, v
        self.tau_applied = np.zeros(self.n)
        self.started = False
        self.done = False
        self.k = 0
        self._measure()

    def start(self, epoch_ns: int):
        """A run starts at step 0 from the current state; t = 0 at ``epoch_ns``."""
        self.started = True
        self.done = False
        self.k = 0
        self.epoch_ns = int(epoch_ns)
        self._measure()

    def step(self, tau, t: float):
        """Advance one period from step k at time ``t`` [s] under the command ``tau`` [N m];
        raises :class:`ridc_sim.plant.PlantDivergedError` (the state is then unchanged). The
        real loop steps on k alone (t_k = k dt_ns, as offline)."""
        if self.real:
            self.q, self.v, self.tau_applied = self.plant.control_step(
                self.k, self.q, self.v, tau, self.hs, self.dt_ns)
        else:
            self.q, self.v, self.tau_applied = self.plant.step(self.q, self.v, tau, t, self.dt)
        self.k += 1
        self._measure()

    def _measure(self):
        """The sensor's reading of step k (step 0 starts the sensor)."""
        self.q_meas, self.v_meas = self.plant.measure(self.k, self.q, self.v, self.hs,
                                                      self.dt_ns)


class PlantMode:
    """What the plant node asks of its timing mode. The mode reads and advances the node's
    :class:`PlantRun` (``host.run``) and publishes through the node (``host.publish_state(ns)``,
    ``host.publish_clock(ns)``, ``host.publish_status()``, ``host.finish()``, ``host.fail()``)."""

    def begin(self):
        """The run has just started (``run.start`` was called): step 0 is due."""
        raise NotImplementedError

    def on_command(self, tau):
        """A valid command arrived: ``tau`` [N m], array (n,)."""
        raise NotImplementedError

    def resume(self):
        """~/start while the run is paused (lockstep ``pause_at``): go on from step k."""

    def reset(self):
        """``~/reset``: the run went back to its initial state."""

    def collected(self) -> bool:
        """Whether every collector has taken the run up to its current step (lockstep)."""
        return True

    def housekeeping(self, now: float):
        """Called ten times a second from the node's timer; ``now``: monotonic [s]."""

    def spin(self):
        """Run the node until a stop is requested or the plant's ``exit_when_done`` is due."""
        raise NotImplementedError
