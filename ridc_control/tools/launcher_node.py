"""The launcher's own ROS node (``/ridc_experiment`` in the suite's namespace): it follows the
plant's status, calls the nodes' services (``~/ready``, ``plant/start``, parameters) and, when
no recorder runs, collects the samples the metrics need. A lockstep plant is paced by its
collector (:mod:`ridc_control.collectors`): this node acknowledges the steps it has taken (the
joint, desired and true states of each) when it collects them, and reads the recorder's
acknowledgements when one does.

It is not a node the suite needs: ``ridc-experiment`` (:mod:`.launcher`) starts it next to the
suite's processes and closes it when the run ends.
"""
from __future__ import annotations

import sys
import time

from ..collectors import TakenStamps
from ..nodes.base_node import ready_counts, stamp_ns
from ..nodes.collected_pub import CollectedPublisher
from ..run_record import SampleLog
from ..runplan import LAUNCHER_NODE, ExperimentError
from .services import call_service

__all__ = ["LauncherNode", "LAUNCHER_RT_PRIORITY"]

LAUNCHER_RT_PRIORITY = 30   # realtime mode: SCHED_FIFO priority of the launcher's node


def _stamp_ns(msg) -> int:
    return stamp_ns(msg.header.stamp)


class LauncherNode:
    """The launcher's node. ``mode``: lockstep or realtime (realtime also takes
    /controller/internals, and, with ``realtime``, runs the process at
    :data:`LAUNCHER_RT_PRIORITY`); ``collect``: subscribe to /joint_states and /desired_state and
    keep every sample; ``namespace``: the suite's; ``name``: the node's (``ros2 launch``'s
    monitor is ``ridc_launch``, in a process that is not to run real-time).

    Collected, each a :class:`~ridc_control.run_record.SampleLog` (compact: a long run grows
    the launcher by its data only): ``states`` (stamp_ns; position, velocity, effort),
    ``true_states`` (the same, of /plant/true_state: a plant whose sensor is not ideal),
    ``desired`` (stamp_ns; positions, velocities), ``internals`` (the state's stamp; the rows of
    /controller/internals, fields ``internals_fields``); and ``status`` (the plant's last
    status, {field: value})."""

    def __init__(self, mode, collect, namespace="", name=LAUNCHER_NODE, realtime=True):
        import rclpy
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        self.rclpy = rclpy
        # the launcher's own SIGINT/SIGTERM handlers stop the run; rclpy's would shut the
        # context down under the node's feet
        rclpy.init(args=["--ros-args", "-r", f"__node:={name}"],
                   signal_handler_options=SignalHandlerOptions.NO)
        # in the suite's namespace: the suite's relative topic and service names resolve as theirs
        self.namespace = namespace or "/"
        self.node = Node(name, namespace=self.namespace)
        self.status = None
        self.status_fields = None
        self.states, self.desired, self.internals = SampleLog(), SampleLog(), SampleLog()
        self.true_states = SampleLog()
        self.internals_fields = None
        self.first_state_wall = self.last_state_wall = None
        self.taken = TakenStamps()  # the last stamp taken of each lockstep stream collected
        self.collected = {}         # {collector: the last stamp it acknowledged [ns]}
        self.acknowledger = None    # nodes.collected_pub.CollectedPublisher, when collecting
        self.loop = self._subscribe(mode, collect)
        self.rt = None
        if mode == "realtime" and realtime:
            # below the suite's loops (controller, plant 50; trajectory 45; recorder 40) and above
            # CPU-bound work, so that the samples are taken as they come under load
            from ..nodes.realtime import RtSettings, configure
            self.rt = configure(RtSettings(priority=LAUNCHER_RT_PRIORITY, lock_memory=False,
                                           freeze_gc=False))
            if self.rt.problems:
                print(f"ridc-experiment: warning: {self.rt.warning()}", file=sys.stderr)

    def _subscribe(self, mode, collect):
        """The subscriptions, taken from by one HotLoop."""
        from rclpy.qos import QoSProfile
        from sensor_msgs.msg import JointState, TimeReference
        from std_msgs.msg import Float64MultiArray
        from trajectory_msgs.msg import JointTrajectory

        from ..nodes.base_node import RELIABLE_1K
        from ..nodes.loops import HotLoop
        from ..topics import TOPICS
        # The samples are received by DDS's own threads into the reader's queue, and taken from it
        # by this (Python) thread: a queue of a minute at 1 kHz, so that a launcher starved of CPU
        # for a while (a loaded machine) loses none of the lockstep stream it collects.
        deep = QoSProfile(history=RELIABLE_1K.history, depth=60_000,
                          reliability=RELIABLE_1K.reliability, durability=RELIABLE_1K.durability)
        sub = self.node.create_subscription
        hot = [sub(Float64MultiArray, TOPICS["plant_status"], self._on_status, 10)]
        if collect:
            hot.append(sub(JointState, TOPICS["joint_states"], self._on_state, deep))
            hot.append(sub(JointState, TOPICS["true_state"], self._on_true_state, deep))
            hot.append(sub(JointTrajectory, TOPICS["desired"], self._on_desired, deep))
        if mode == "realtime":
            hot.append(sub(Float64MultiArray, TOPICS["internals"], self._on_internals, deep))
        else:   # the lockstep plant's pace (ridc_control.collectors): the launcher's own
            # acknowledgements when it collects, and those of the others (a recorder)
            hot.append(sub(TimeReference, TOPICS["collected"], self._on_collected, 100))
            if collect:
                self.acknowledger = CollectedPublisher(self.node)
        return HotLoop(self.node, hot)

    def _on_status(self, msg):
        if self.status_fields is None and msg.layout.dim:
            self.status_fields = msg.layout.dim[0].label.split(",")
        if self.status_fields:
            self.status = dict(zip(self.status_fields, msg.data))

    def _on_state(self, msg):
        now = time.monotonic()
        if self.first_state_wall is None:
            self.first_state_wall = now
        self.last_state_wall = now
        ns = _stamp_ns(msg)
        self.taken.note("joint_states", ns)
        self.states.append(ns, msg.position, msg.velocity, msg.effort)

    def _on_true_state(self, msg):
        ns = _stamp_ns(msg)
        self.taken.note("true_state", ns)
        self.true_states.append(ns, msg.position, msg.velocity, msg.effort)

    def _on_desired(self, msg):
        pt = msg.points[0]
        ns = _stamp_ns(msg)
        self.taken.note("desired", ns)
        self.desired.append(ns, pt.positions, pt.velocities)

    def _on_collected(self, msg):
        ns = stamp_ns(msg.time_ref)
        if ns > self.collected.get(msg.source, -1):
            self.collected[msg.source] = ns

    def wait_collected(self, collector, stamp_ns, timeout=60.0) -> bool:
        """Handle samples until ``collector`` (this launcher's name: its own samples) has taken
        the step stamped ``stamp_ns`` (a lockstep run's last) of every stream it keeps, at most
        ``timeout`` [s]; whether it has."""
        own = collector == self.node.get_name()
        end = time.monotonic() + timeout
        while True:
            taken = self.taken.taken() if own else self.collected.get(collector)
            if taken is not None and taken >= stamp_ns:
                return True
            if time.monotonic() > end:
                return False
            self.spin(0.02)

    def _on_internals(self, msg):
        if self.internals_fields is None and msg.layout.dim:
            self.internals_fields = msg.layout.dim[0].label.split(",")
        self.internals.append(0, msg.data)

    def spin(self, seconds):
        """Sleep ``seconds``, then handle what has arrived (one wake-up per call, not one per
        sample: the launcher must not take the suite's CPU in the hot second); returns the number
        of samples handled."""
        time.sleep(seconds)
        handled = self.loop.spin_once(0)
        if self.acknowledger is not None:   # how far this launcher has taken the run's steps
            self.acknowledger.say(self.taken.taken())
        return handled

    def spin_once(self, timeout):
        """Handle one of the node's events (a service answer, graph changes), waiting up to
        ``timeout`` [s]."""
        self.loop.executor.spin_once(timeout_sec=timeout)

    def drain(self, quiet_for=0.2, limit=10.0):
        """Handle samples still in flight until no /joint_states sample arrived for ``quiet_for``
        seconds (the plant stops publishing when the run is complete)."""
        end = time.monotonic() + limit
        last = time.monotonic()
        count = len(self.states)
        while time.monotonic() < end and time.monotonic() - last < quiet_for:
            self.spin(0.02)
            if len(self.states) != count:
                count = len(self.states)
                last = time.monotonic()

    def node_names(self):
        """Names of the nodes in the suite's namespace."""
        return {name for name, ns in self.node.get_node_names_and_namespaces()
                if ns == self.namespace}

    def call(self, srv_type, name, request, timeout=10.0, may_resend=None):
        """Call the service ``name`` and wait for its answer, sending the request again where
        the answer is lost (:func:`.services.call_service`; ``may_resend``: when a repeat is
        safe, default always). ExperimentError after ``timeout`` [s] without the service or
        its answer."""
        return call_service(self.node, self.spin_once, srv_type, name, request, timeout,
                            ExperimentError, may_resend=may_resend)

    def trigger(self, name, may_resend=None):
        """Call the ``std_srvs/Trigger`` service ``name``; returns its response."""
        from std_srvs.srv import Trigger
        return self.call(Trigger, name, Trigger.Request(), may_resend=may_resend)

    def start_plant(self):
        """``plant/start``: start the run, or resume a paused one; returns the response. Not
        idempotent (a resume sent twice could pass the next pause), so it is sent again only
        while the plant's status shows that no earlier request took effect: the same step,
        the same pause, not done."""
        def unchanged(st):
            return {k: st.get(k) for k in ("step", "paused", "done")}
        before = unchanged(self.status or {})
        return self.trigger("plant/start",
                            may_resend=lambda: unchanged(self.status or {}) == before)

    def get_parameters(self, node, names) -> dict:
        """``{name: value}`` of ``node``'s parameters ``names`` (None for one it lacks)."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        res = self.call(GetParameters, f"{node}/get_parameters",
                        GetParameters.Request(names=list(names)))
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}

    def set_parameters(self, node, values: dict):
        """Set parameters through ``/<node>/set_parameters_atomically``: the node validates
        them as one change, all accepted or none (``ros2 param set`` sets one at a time).

        Values are coerced to the type the node reports for the parameter. Returns
        ``(successful, reason)``.
        """
        from rcl_interfaces.srv import SetParametersAtomically
        from rclpy.parameter import Parameter
        current = self.get_parameters(node, list(values))
        req = SetParametersAtomically.Request()
        for name, value in values.items():
            old = current[name]
            if isinstance(old, float) and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            elif (old is not None and not isinstance(old, (str, bool, int, float))
                  and isinstance(value, list) and all(isinstance(x, float) for x in old)):
                value = [float(x) for x in value]
            req.parameters.append(Parameter(name, value=value).to_parameter_msg())
        res = self.call(SetParametersAtomically, f"{node}/set_parameters_atomically", req)
        return res.result.successful, res.result.reason

    def readers_matched(self, need) -> bool:
        """True when every node's publishers have the readers ``need`` ``{node: {topic: count}}``
        asks for, as each node reports them on its ``~/ready`` service."""
        for node, topics in need.items():
            counts = ready_counts(self.trigger(f"{node}/ready").message)
            if any(counts.get(topic, 0) < k for topic, k in topics.items()):
                return False
        return True

    def close(self):
        """Destroy the node, shut rclpy down, and give up the real-time settings."""
        self.node.destroy_node()
        self.rclpy.try_shutdown()
        if self.rt is not None:
            from ..nodes.realtime import restore
            restore(self.rt)
