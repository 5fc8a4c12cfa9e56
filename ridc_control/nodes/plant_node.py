"""``plant_node``: the simulated arm behind ros2_control's topics.

Publishes ``/joint_states`` (sensor_msgs/JointState: position, velocity, effort = the torque
applied over the period that ended at the sample) and takes ``/effort_controller/commands``
(std_msgs/Float64MultiArray, one effort per joint), like ``joint_state_broadcaster`` and the
effort forward controller, so the controller node drives a ros2_control robot unchanged.
joint_states carry what the plant's sensor measures (``sensor.*``, ``actuator.*``,
``steps_per_command``: README, "The real loop"); where that is not the true state, the true
state of each step is published too, on ``/plant/true_state`` (JointState, the same stamp and
effort), for the analysis (E_p is about the arm, not the sensor).

Modes (read-only ``mode``):

* ``lockstep``: the plant owns simulated time and publishes ``/clock``. It publishes the state of
  step k, waits for the command, advances one period, publishes step k+1. Deterministic.
  No command within ``command_timeout`` ends the node with an error naming the step.
* ``realtime``: integrates against the wall clock at ``dt`` steps, holding the last command;
  no command for ``command_timeout`` -> zero torque and a warning.

Services: ``~/reset`` (std_srvs/Trigger) back to the initial state; ``~/start`` begins a run
when ``autostart`` is false (refused until ``expect_subscribers`` readers are matched, and in
lockstep while more than one node publishes the commands: one controller per plant).
Status: ``/plant/status`` (Float64MultiArray, fields named in layout.dim[0].label);
``/diagnostics`` once per ``diagnostics.period``. A second publisher of the commands during a
run is warned about and counted.

The pieces: the run's state and settings (:mod:`.plant_run`), the start decision
(:mod:`.start_gate`, with the graph it reads: :mod:`.loop_graph`) and one timing mode behind
:class:`~.plant_run.PlantMode` (:mod:`.plant_lockstep`, :mod:`.plant_realtime`). This node owns
the ROS entities, turns messages into arrays and wires the pieces.
"""
from __future__ import annotations

import array
import math
import sys
import time

from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import Trigger

from ..arm_description import arm_urdf
from ..params import default as schema_default
from ..params import specs
from ..scenario import arm_joint_names, build_plant, initial_state
from ..simulation import warm_up
from .base_node import (LATCHED, RELIABLE_1K, TOPICS, SuiteNode, ns_to_stamp, run_node,
                        stamp_ns)
from .diagnostics_pub import DiagnosticsPublisher
from .serialized import Float64ArrayReader, PackedMessage
from .loop_graph import LoopGraphReader
from .plant_lockstep import LockstepStepper
from .plant_realtime import RealtimeTicker
from .plant_run import PlantRun, RunSettings
from .start_gate import StartGate

STATUS_FIELDS = ("stamp", "step", "dropped_commands", "done", "paused")


# realtime mode: SCHED_FIFO priority (the schema's rt.priority default)
RT_PRIORITY = schema_default("plant", "rt.priority")


class PlantNode(SuiteNode):
    def __init__(self, **kwargs):
        super().__init__("plant", specs("plant"), **kwargs)
        p = self.params()
        self.mode = p["mode"]
        plant = build_plant(p)
        warm_up(plant=plant)  # compile or load the kernels before t = 0, not in the loop
        self.joint_names = arm_joint_names(plant.arm, p["joint_names"], "plant", "joint_names")
        dt_ns = int(round(p["dt"] * 1e9))
        self.run = PlantRun(plant, *initial_state(p), dt_ns)
        self.settings = RunSettings.from_params(p, dt_ns)
        self._create_entities(plant)
        self.graph = LoopGraphReader(self, self.pub_state, self.cmd_sub, self.pub_clock,
                                     (self.pub_state, self.pub_clock, self.pub_status,
                                      self.pub_true, self.pub_description))
        self.gate = StartGate(self.mode, time.monotonic())
        self.loop = LockstepStepper(self) if self.mode == "lockstep" else RealtimeTicker(self)
        self.dropped = 0            # invalid commands dropped
        self._last_drop_log = 0.0   # monotonic [s] of the last warning about one
        self._exit_at = None        # monotonic [s] at which exit_when_done ends the node
        self.command_publishers = 0   # publishers of the commands at the last look
        self.commander_episodes = 0   # times more than one was seen (one controller per plant)
        self._commanders_look = 0.0   # monotonic [s] of the last look
        self.create_timer(0.1, self.on_housekeeping)
        self.diagnostics = DiagnosticsPublisher(self, "plant", p, self.run.dt,
                                                self.mode == "realtime", self._diagnostics)
        self.get_logger().info(
            f"plant ready: mode {self.mode}, dt {self.run.dt * 1e3:g} ms, {plant.integrator} "
            f"x{plant.substeps}, torque limit {plant.torque_limit.tolist()} N m, "
            f"q0 {self.run.q.tolist()}, {plant.hardware.describe()}")

    def _create_entities(self, plant):
        """Publishers, the command subscription, services, and the messages they reuse."""
        self.pub_state = self.create_publisher(JointState, TOPICS["joint_states"], RELIABLE_1K)
        self.pub_status = self.create_publisher(Float64MultiArray, "~/status", 10)
        self.pub_true = (self.create_publisher(JointState, "~/true_state", RELIABLE_1K)
                         if self.run.real else None)
        self.pub_clock = (self.create_publisher(Clock, TOPICS["clock"], RELIABLE_1K)
                          if self.mode == "lockstep" else None)
        urdf = arm_urdf(plant.arm, self.joint_names)
        self.pub_description = None
        # latched, but a recorder must have it before the first joint state for the bag's /tf:
        # its readers are matched before a start like the loop's topics
        if urdf is not None:   # a bag and a ROS install show the arm (/tf, RViz, Foxglove)
            self.pub_description = self.create_publisher(String, TOPICS["robot_description"],
                                                         LATCHED)
            self.pub_description.publish(String(data=urdf))
        # taken serialized: on_command reads the efforts from the bytes (.serialized)
        self._read_command = Float64ArrayReader()
        self.cmd_sub = self.create_subscription(Float64MultiArray, TOPICS["commands"],
                                                self.on_command, RELIABLE_1K, raw=True)
        # lockstep: the collectors' acknowledgements (ridc_control.collectors)
        self.collected_sub = (self.create_subscription(TimeReference, TOPICS["collected"],
                                                       self.on_collected, 100)
                              if self.mode == "lockstep" else None)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.create_service(Trigger, "~/start", self.on_start)
        # the joint states are published from one preallocated buffer (.serialized)
        n = plant.n
        msg = JointState(name=self.joint_names, position=[0.0] * n, velocity=[0.0] * n,
                         effort=[0.0] * n)
        self._state = PackedMessage(msg, {f: (msg, f) for f in ("position", "velocity",
                                                                "effort")}, msg.header.stamp)
        self._state_v = tuple(self._state.views[f] for f in ("position", "velocity", "effort"))
        self._clock_msg = Clock()
        self._status = Float64MultiArray()
        n_fields = len(STATUS_FIELDS)
        self._status.layout.dim = [MultiArrayDimension(label=",".join(STATUS_FIELDS),
                                                       size=n_fields, stride=n_fields)]

    @property
    def plant(self):
        """The :class:`ridc_sim.plant.Plant` in use (a parameter change replaces it)."""
        return self.run.plant

    # --- parameters -----------------------------------------------------------------------
    def validate(self, candidate, names):
        return build_plant(candidate)  # raises ValueError with the reason

    def apply(self, built, names, candidate):
        self.run.plant = built
        self.settings = RunSettings.from_params(candidate, self.run.dt_ns)
        self.diagnostics.set_thresholds(candidate)
        self.get_logger().info(f"plant parameters changed: {', '.join(names)}")

    # --- run control ----------------------------------------------------------------------
    def begin(self):
        epoch = self.settings.epoch
        self.run.start(int(round((epoch if epoch > 0 else time.time()) * 1e9)))
        self.loop.begin()
        self.get_logger().info(f"run started ({self.mode}, duration {self.settings.duration:g} s)")

    def on_start(self, request, response):
        run = self.run
        if run.paused:
            self.get_logger().info(f"resumed at step {run.k}")
            self.loop.resume()
            self.publish_status()
            response.success, response.message = True, f"resumed at step {run.k}"
            return response
        if run.started and not run.done:
            response.success, response.message = True, "already running"
            return response
        refusal = self.gate.manual_refusal(self.pub_state.topic_name,
                                           self.pub_state.get_subscription_count(),
                                           self.settings.expect_subscribers)
        if refusal is None and self.mode == "lockstep":
            refusal = self.gate.commanders_refusal(self.graph.read())
            refusal = refusal and f"refused: waiting for {refusal}"
        if refusal:
            response.success, response.message = False, refusal
            return response
        self.begin()
        response.success, response.message = True, "started"
        return response

    def on_reset(self, request, response):
        run = self.run
        if run.started and not run.done and not self.settings.autostart:
            # a run started through ~/start (a launcher) waits for its end: a reset would leave
            # it waiting for ever
            response.success = False
            response.message = (f"refused: a run started by ~/start is in progress (step {run.k}); "
                                "reset once it is complete")
            self.get_logger().warning(f"reset {response.message}")
            return response
        run.reset(*initial_state(self.params()))
        self.loop.reset()
        response.success = True
        response.message = f"reset to q = {run.q.tolist()} rad"
        if not self.settings.autostart:
            response.message += "; call ~/start to run"
        return response

    def on_housekeeping(self):
        now = time.monotonic()
        run = self.run
        if not run.started and self.settings.autostart and not run.done:
            decision = self.gate.poll(now, self.settings, self.graph.read(),
                                      self.graph.unmatched_readers)
            if decision.start:
                self.begin()
            elif decision.report:
                self.get_logger().info(decision.report)
        self.loop.housekeeping(now)
        self._check_commanders(now)
        self.publish_status()

    def _check_commanders(self, now):
        """Once a second: how many publish the commands. More than one during a run is warned
        about and each such episode counted (in lockstep the gate holds the start instead)."""
        if now - self._commanders_look < 1.0:
            return
        self._commanders_look = now
        count = self.count_publishers(self.cmd_sub.topic_name)
        if count > 1 and self.command_publishers <= 1:
            self.commander_episodes += 1
        self.command_publishers = count
        if count > 1 and self.run.started and not self.run.done:
            self.get_logger().warning(f"{count} nodes publish {self.cmd_sub.topic_name}: only "
                                      "one controller may drive the plant",
                                      throttle_duration_sec=10.0)

    def _diagnostics(self):
        counters = {"steps": self.run.k, "dropped": self.dropped}
        hists = {}
        loop = getattr(self.loop, "deadline", None)   # realtime: the running DeadlineLoop
        if loop is not None:
            counters["overruns"] = loop.overruns
            hists = {"lateness": loop.late_hist, "execution_time": loop.tick_hist}
        values = {"command_publishers": self.command_publishers,
                  "multiple_commanders": self.commander_episodes,
                  "running": self.run.started and not self.run.done and not self.run.paused}
        return counters, hists, values

    def finish(self):
        """The run is complete: say so, and end the node later if ``exit_when_done``."""
        self.run.done = True
        self.publish_status()
        more = (f", more than one command publisher {self.commander_episodes} times"
                if self.commander_episodes else "")
        self.get_logger().info(f"run complete: {self.run.k} steps, {self.dropped} commands "
                               f"dropped{more}")
        if self.settings.exit_when_done:
            self._exit_at = time.monotonic() + self.settings.exit_linger

    def on_collected(self, msg):
        self.loop.on_collected(msg.source, stamp_ns(msg.time_ref))

    def exit_due(self) -> bool:
        """True (once said) when ``exit_when_done`` ends the node now: ``exit_linger`` after the
        run completed, and once its collectors have taken all of it."""
        if (self._exit_at is not None and time.monotonic() >= self._exit_at
                and self.loop.collected()):
            self.get_logger().info("exit_when_done: the run is complete, exiting")
            return True
        return False

    def spin(self):
        self.loop.spin()

    # --- messages -------------------------------------------------------------------------
    def publish_status(self):
        run = self.run
        t = (run.epoch_ns if self.mode == "realtime" and run.started else 0) + run.k * run.dt_ns
        self._status.data = array.array("d", (t * 1e-9, float(run.k), float(self.dropped),
                                              float(run.done), float(run.paused)))
        self.pub_status.publish(self._status)

    def publish_state(self, ns):
        """Publish the arm's state with the stamp ``ns`` [ns]."""
        run, (q, v, effort) = self.run, self._state_v
        effort[:] = run.tau_applied
        self._state.set_stamp(ns)
        if self.pub_true is not None:   # before joint_states: the controller answers those
            q[:], v[:] = run.q, run.v
            self._state.publish(self.pub_true)
        q[:], v[:] = run.q_meas, run.v_meas
        self._state.publish(self.pub_state)

    def publish_clock(self, ns):
        """Publish /clock = ``ns`` [ns] (lockstep; nothing in realtime)."""
        if self.pub_clock is not None:
            ns_to_stamp(ns, self._clock_msg.clock)
            self.pub_clock.publish(self._clock_msg)

    def _reject(self, reason):
        self.dropped += 1
        now = time.monotonic()
        if now - self._last_drop_log > 1.0:
            self._last_drop_log = now
            self.get_logger().warning(f"dropped command ({reason}); {self.dropped} dropped so "
                                      "far, keeping the previous command")

    def on_command(self, msg):
        """A command (serialized or not): n finite efforts, else dropped with a warning."""
        tau = self._read_command(msg)
        n = self.run.n
        if len(tau) != n:
            return self._reject(f"{len(tau)} efforts for {n} joints")
        values = tau.tolist()
        if not all(map(math.isfinite, values)):
            return self._reject(f"non-finite effort {values}")
        self.loop.on_command(tau)


def main(args=None):
    return run_node(PlantNode, args)


if __name__ == "__main__":
    sys.exit(main())
