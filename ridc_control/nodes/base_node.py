"""What the suite's nodes share: parameters declared from the schema (:mod:`ridc_control.params`)
with ROS descriptors, validated in rclpy's on-set callback and applied in its post-set callback
(:class:`SuiteNode`), stamps in integer nanoseconds, QoS, and main() (:func:`run_node`).

The spin loops are :mod:`.loops`; how a node stops (signals, the launcher's death) is
:mod:`.lifecycle`.
"""
from __future__ import annotations

import difflib

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..paramspec import ParamSpec, joint_count_reason, plain
from ..topics import TOPICS
from .lifecycle import ignore_stop_signals, install_stop_handlers, watch_launcher
from .loops import HotLoop

__all__ = ["descriptor", "SuiteNode", "NodeFailure", "run_node", "stamp_ns", "ns_to_stamp",
           "ready_counts", "RELIABLE_1K", "LATCHED", "TOPICS"]

# Reliable and deep enough that a recorder or a slow reader loses nothing of a 1 kHz stream.
RELIABLE_1K = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

# The URDF, latched (transient local, depth 1) as robot_state_publisher publishes it: a late
# subscriber (RViz, robot_state_publisher's own readers) still gets it.
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


# parameters rclpy itself declares or reads: not ours to warn about
_ROS_OWN_PARAMETERS = ("use_sim_time", "start_type_description_service")


class NodeFailure(RuntimeError):
    """Raised inside a callback to end the node with a non-zero exit status and a reason."""


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of a schema parameter (:mod:`ridc_control.params`): description,
    read-only flag, range (a double's or an integer's) and the constraint in words."""
    d = ParameterDescriptor(name=spec.name, description=spec.description, read_only=spec.read_only)
    if spec.low is not None and isinstance(spec.default, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                     to_value=float(spec.high), step=0.0)]
    elif spec.low is not None and spec.kind == "int":
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(map(str, spec.choices))
    elif spec.low is not None:
        d.additional_constraints = f"each value in [{spec.low}, {spec.high}]"
    return d


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ready_counts(answer: str) -> dict:
    """A ``~/ready`` answer (``topic=count`` pairs separated by spaces, see
    ``SuiteNode._on_ready``) as ``{topic: matched readers}``; malformed items are skipped."""
    pairs = (item.partition("=") for item in answer.split())
    return {topic: int(count) for topic, _, count in pairs if count.isdigit()}


def ns_to_stamp(ns: int, msg_stamp):
    """Write integer nanoseconds into a builtin_interfaces/Time in place and return it."""
    msg_stamp.sec, msg_stamp.nanosec = divmod(int(ns), 1_000_000_000)
    return msg_stamp



def _set_key(parameters, specs) -> tuple:
    """What identifies one parameter change: the (name, value) pairs of the declared parameters
    in rclpy's parameter list, in its order (lists as tuples, so that it compares and hashes)."""
    key = []
    for p in parameters:
        if p.name in specs:
            value = plain(p.value)
            key.append((p.name, tuple(value) if isinstance(value, list) else value))
    return tuple(key)


class SuiteNode(Node):
    """A node whose parameters are declared from the schema (:class:`ParamSpec`) and whose
    changes pass rclpy's three parameter callbacks as demo_nodes_py's
    ``set_parameters_callback.py`` divides the work:

    * pre-set (:meth:`_coerce_set`) normalises: an int where a float is declared becomes it;
    * on-set (:meth:`_validate_set`) validates the candidate set, changing nothing: each value's
      type and bounds, the per-joint lists' lengths together, then ``validate(candidate, names)``,
      which builds what the new values imply (a law, a plant, a trajectory) and raises
      ValueError with the reason to refuse the whole set;
    * post-set (:meth:`_apply_set`), called by rclpy once the values are set, hands the object
      that on-set built for exactly this parameter list to ``apply(built, names, candidate)``.

    One callback sees what one rclpy call sets. SetParametersAtomically
    (``Node.set_parameters_atomically``) is validated as a whole: all of its parameters are
    accepted or none. A plain SetParameters (``ros2 param set``, ``Node.set_parameters``) is
    validated and set one parameter at a time, in its order, each against the values the
    earlier ones left: some of its parameters may be set while a later one is refused.
    """

    def __init__(self, name, specs, **kwargs):
        super().__init__(name, **kwargs)
        self._specs = {s.name: s for s in specs}
        # (set key, built object, names, candidate) of the change on-set validated last
        self._validated = None
        self.hot_subscriptions = []   # what spin() waits on (the lockstep input topics)
        self.exit_code = 0            # the process's exit status (run_node)
        self.rt_result = None         # what setup_realtime achieved (realtime.RtResult)
        self._take_overrides()
        for s in specs:
            self.declare_parameter(s.name, s.default, descriptor(s))
        self.add_pre_set_parameters_callback(self._coerce_set)
        self.add_on_set_parameters_callback(self._validate_set)
        self.add_post_set_parameters_callback(self._apply_set)
        from std_srvs.srv import Trigger
        self.create_service(Trigger, "~/ready", self._on_ready)

    def _take_overrides(self):
        """Check the start-up values (parameter files, ``-p``) as a runtime change is checked,
        before they are declared: an int where a float is meant is taken as that float, anything
        else out of type or bounds ends the node with ValueError naming the parameter."""
        from rclpy.parameter import Parameter
        overrides = self._parameter_overrides
        for name, p in list(overrides.items()):
            spec = self._specs.get(name)
            if spec is None:
                if name not in _ROS_OWN_PARAMETERS and not name.startswith("qos_overrides."):
                    close = difflib.get_close_matches(name, list(self._specs), n=1)
                    self.get_logger().warning(
                        f"ignored parameter {name!r}: /{self.get_name()} has no such parameter"
                        + (f" (did you mean {close[0]!r}?)" if close else ""))
                continue
            # ValueError: run_node says why and exits 2
            overrides[name] = Parameter(name, value=spec.validated(p.value))
        for name, spec in self._specs.items():  # defaults too (they come from a scenario file)
            if name not in overrides:
                spec.validated(spec.default)
        values = {name: spec.default for name, spec in self._specs.items()}
        values.update({name: plain(p.value) for name, p in overrides.items()
                       if name in self._specs})
        reason = joint_count_reason(self._specs, values)
        if reason:
            raise ValueError(reason)

    def _coerce_set(self, parameters):
        """Pre-set: an int where a float is declared becomes that float (``ros2 param set
        /controller kp '[100, 100]'``); other types reach rclpy's own check and its reason."""
        from rclpy.parameter import Parameter
        ints = (Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY)
        out = []
        for p in parameters:
            spec = self._specs.get(p.name)
            if spec is not None and p.type_ in ints and spec.kind in ("float", "float[]"):
                p = Parameter(p.name, value=spec.coerce(p.value))
            out.append(p)
        return out

    def _on_ready(self, request, response):
        """``~/ready``: the matched readers of each suite topic this node publishes, as
        ``topic=count`` pairs separated by spaces (DDS-level matches, unlike the graph's counts)."""
        suite = {self.resolve_topic_name(t) for t in TOPICS.values()}
        response.success = True
        response.message = " ".join(f"{p.topic_name}={p.get_subscription_count()}"
                                    for p in self.publishers if p.topic_name in suite)
        return response

    def params(self) -> dict:
        """Current values of the declared parameters, ``{name: python value}``."""
        return {n: plain(self.get_parameter(n).value) for n in self._specs}

    def _refuse(self, names, reason) -> SetParametersResult:
        self.get_logger().warning(f"rejected {', '.join(names)}: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    def _validate_set(self, parameters) -> SetParametersResult:
        """On-set: validate the candidate set (the current values with ``parameters`` in their
        place) and keep what ``validate`` built for the post-set callback; changes nothing."""
        self._validated = None
        candidate = self.params()
        names = []
        for p in parameters:
            spec = self._specs.get(p.name)
            if spec is None:
                continue  # use_sim_time and the like: rclpy's own handling
            value = plain(p.value)
            reason = spec.check(value)
            if reason:
                return self._refuse([p.name], reason)
            candidate[p.name] = value
            names.append(p.name)
        if not names:
            return SetParametersResult(successful=True)
        reason = joint_count_reason(self._specs, candidate)
        if reason:
            return self._refuse(names, reason)
        try:
            built = self.validate(candidate, names)
        except ValueError as exc:
            return self._refuse(names, str(exc))
        self._validated = (_set_key(parameters, self._specs), built, names, candidate)
        return SetParametersResult(successful=True)

    def _apply_set(self, parameters):
        """Post-set: the values are set; take into use what on-set built for this very list."""
        key = _set_key(parameters, self._specs)
        validated, self._validated = self._validated, None
        if not key:
            return
        if validated is None or validated[0] != key:   # cannot happen through rclpy's calls
            self.get_logger().error(f"{', '.join(n for n, _ in key)} set without being "
                                    "validated: not applied")
            return
        _key, built, names, candidate = validated
        self.apply(built, names, candidate)

    def validate(self, candidate: dict, names: list):
        """What the candidate values imply, built (a law, a plant, ...): ValueError with the
        reason to refuse them. ``candidate``: every parameter's value; ``names``: the changed."""
        return None

    def apply(self, built, names: list, candidate: dict):
        """Take ``built`` (what :meth:`validate` returned) into use; ``candidate`` holds every
        parameter's new value. Runs after rclpy has set them; must not raise."""

    def spin(self):
        HotLoop(self, self.hot_subscriptions).spin()

    def shutdown_hook(self):
        """Called once before the node is destroyed (flush, final status)."""

    def setup_realtime(self):
        """Apply this node's ``rt.*`` parameters to its process (call at the start of the
        realtime loop, after every entity exists, so that the middleware's threads are covered).
        Logs what was set, or one warning naming what was refused; never raises for a refusal.
        Returns ``(spin seconds for DeadlineLoop, after-tick callback or None)``."""
        from .realtime import RtSettings, collect_in_slack, configure
        p = self.params()
        settings = RtSettings.from_params(p)
        self.rt_result = res = configure(settings)
        if res.problems:
            self.get_logger().warning(res.warning())
        elif settings.priority > 0:
            self.get_logger().info(f"real-time: {res.summary()} (priority {settings.priority})")
        spin = p["rt.spin_us"] * 1e-6 if res.fifo else 0.0
        return spin, (collect_in_slack() if res.gc_frozen else None)

    def fail(self, reason: str):
        """Log ``reason`` as an error and end the node with exit status 1."""
        self.get_logger().error(reason)
        self.exit_code = 1
        raise NodeFailure(reason)


def _shut_down(node, code: int) -> int:
    """Run ``node``'s shutdown hook and destroy it; returns the exit status: ``code``, else the
    node's own (its hook may set it), else 1 if the hook failed."""
    try:
        node.shutdown_hook()
    except Exception as exc:  # never lose the exit status to a failing hook
        print(f"[ERROR] shutdown: {exc}", flush=True)
        code = code or 1
    code = code or node.exit_code
    node.destroy_node()
    return code


def run_node(factory, args=None):
    """Jazzy main() of every node of the suite: init, spin, shut down cleanly.

    The one shutdown policy (:mod:`.lifecycle`): SIGINT (Ctrl-C) and SIGTERM (the launcher's
    stop) request a stop, the node's spin loop ends at its next turn, then its
    ``shutdown_hook()`` runs (the recorder finishes its bag) and the node is destroyed; an
    external shutdown of the context ends the spin the same way. ``factory()`` returns the node:
    it has ``spin()``, ``shutdown_hook()`` and ``exit_code`` (the process's exit status; a node
    that fails sets it). Bad start-up parameters (ValueError) end it with one line, status 2.
    """
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    install_stop_handlers()
    watch_launcher()
    node = None
    code = 0
    try:
        node = factory()
        node.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except NodeFailure:
        code = 1
    except (ValueError, ParameterException) as exc:
        # bad start-up parameters (ParameterException: rclpy's own refusal): say why, no
        # traceback
        print(f"[ERROR] {exc}", flush=True)
        code = 2
    finally:
        if node is not None:
            code = _shut_down(node, code)
        rclpy.try_shutdown()
        ignore_stop_signals()   # the process only exits from here on
    return code
