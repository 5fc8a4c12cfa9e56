"""``recorder``: records topics into a rosbag2 (Jazzy) MCAP bag directory, like
``ros2 bag record -s mcap``, without rosbag2.

    ros2 run ridc_control recorder_node --ros-args -p bag:=runs/ffc --params-file recorder.yaml

    # recorder.yaml:  recorder: {ros__parameters: {metadata_json: '{"law": "ffc"}'}}

(``-p NAME:=VALUE`` parses VALUE as YAML, so a JSON object given with ``-p`` must be quoted
once more, as a YAML string; a parameter file avoids the shell quoting.)

Parameters (all read-only): ``bag`` (output directory; default ``rosbag2_<date>-<time>``),
``topics`` (default: the node suite's topics; a topic whose type is not known is subscribed
once it appears in the graph), ``metadata_json`` (JSON object str -> str, stored as the MCAP
metadata record ``ridc_control`` and as metadata.yaml ``custom_data``), ``qos_depth``
(subscription history depth), ``flush_period`` [s] (the longest time data stays in memory:
a killed recorder loses at most this much), ``poll_period`` [s], ``tf_rate`` [Hz] (see TF below).

TF: once ``robot_description`` (a URDF, latched) has been received, the recorder writes
``/tf_static`` (each fixed joint's child link in its parent link, once per URDF) and ``/tf``
(each movable joint's child link in its parent link, from each ``joint_states`` sample, stamped
with the sample's stamp; at most ``tf_rate`` per second of stamps, 0 = every sample) as
``tf2_msgs/msg/TFMessage`` (:class:`ridc_control.bag.tf.TfRecorder`).

A full disk ends the recorder with one line (``disk full writing bag X; data up to t = ... s
kept``) and exit status 1; the bag keeps every chunk written whole and is finished when the
space freed by dropping the cut-off chunk allows (else ``ridc-bag recover`` finishes it).

How it keeps up with several 1 kHz streams on a small machine: the subscriptions take raw
CDR bytes (no deserialization), have no QoS event handlers, and sit in a callback group the
executor never runs; a timer on the steady clock drains every subscription's queue each
``poll_period``, so the executor's per-callback overhead is paid per poll, not per message.
With ``use_sim_time`` the node clock follows the drained /clock stream (rclpy's own /clock
subscription, one executor wake-up per message, is removed). Subscriptions are reliable
(best effort where a publisher offers only that), volatile (transient local for the latched
``robot_description``, unless its publisher offers only volatile), keep-last ``qos_depth``.
Messages get ``log_time`` = their
receive time on the node's clock (with ``use_sim_time``: the latest /clock value received
before them) and ``publish_time`` = the publisher's source timestamp. SIGINT and SIGTERM
request a stop, as in every node of the suite (:mod:`.lifecycle`): the spin loop ends within
``poll_period`` and the shutdown hook drains what has arrived and finishes the bag (summary,
statistics, metadata.yaml). A SIGKILLed recorder leaves everything up to its last flush.
"""
from __future__ import annotations

import json
import struct
import sys
import time

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time

from ..bag import BagError, BagWriteError, BagWriter, MsgDefError, load_bag
from ..bag.tf import TfRecorder
from ..collectors import PACED_STREAMS, TakenStamps
from ..kinematics import KinematicsError
from ..params import default as schema_default
from ..params import spec as schema_spec
from ..topics import MSG_TYPES, RECORDED, TOPICS
from .base_node import descriptor, run_node
from .collected_pub import CollectedPublisher
from .diagnostics_pub import DiagnosticsPublisher
from .lifecycle import stop_requested
from .message_types import DrainedGroup, message_class
from .suite_metadata import SuiteMetadata
from ..errors import RidcError

__all__ = ["Recorder", "RecorderError", "RecorderFailure", "DEFAULT_TOPICS", "KNOWN_TYPES",
           "parse_metadata_json", "main"]

KNOWN_TYPES = dict(RECORDED)   # topic -> message type of what it records by default
DEFAULT_TOPICS = list(KNOWN_TYPES)
# published latched (transient local): subscribed so, to get what was published before
LATCHED_TOPICS = (TOPICS["robot_description"],)
_STAMP = struct.Struct("<iI").unpack_from   # builtin_interfaces/Time: int32 sec, uint32 nanosec
# SCHED_FIFO priority: below the controller and the plant (50) and the trajectory (45)
RT_PRIORITY = schema_default("recorder", "rt.priority")
_MAX_BATCH = 50_000   # messages per poll, so that one poll never starves the executor


class RecorderError(RidcError):
    """Bad recorder parameters or an unwritable bag."""


class RecorderFailure(RidcError, RuntimeError):
    """The bag cannot be written any more (a full disk); the message is the line to show."""


def _qos_dict(q: QoSProfile) -> dict:
    """An rclpy QoS profile in the form of ridc_control.bag.qos_profile."""
    def ns(d):
        return int(d.nanoseconds)
    return {"history": q.history.name.lower(), "depth": int(q.depth),
            "reliability": q.reliability.name.lower(), "durability": q.durability.name.lower(),
            "deadline": ns(q.deadline), "lifespan": ns(q.lifespan),
            "liveliness": q.liveliness.name.lower(),
            "liveliness_lease_duration": ns(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}


def parse_metadata_json(text: str) -> dict:
    """A JSON object -> {str: str}; non-string values are kept as their JSON text."""
    if not text.strip():
        return {}
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise RecorderError(
            f"parameter metadata_json is not valid JSON ({exc}): {text[:80]!r}") from exc
    if not isinstance(data, dict):
        raise RecorderError("parameter metadata_json must be a JSON object, got "
                            f"{type(data).__name__}")
    return {str(k): v if isinstance(v, str) else json.dumps(v) for k, v in data.items()}


class _Entry:
    __slots__ = ("topic", "type", "cls", "sub", "channel", "record", "last_seq", "gaps",
                 "publishers", "best_effort", "resubscribe", "warned_type", "latched", "paced")

    def __init__(self, topic, type_name, cls, record):
        self.topic, self.type, self.cls, self.record = topic, type_name, cls, record
        self.sub = None
        self.channel = None
        self.last_seq = None
        self.gaps = 0
        self.paced = None              # its stream of PACED_STREAMS, if it is one
        self.publishers = 0
        self.best_effort = False
        self.resubscribe = ""          # why the subscription must be made again, if it must
        self.warned_type = False
        self.latched = False


def _first_stamp_ns(data, otherwise):
    """The Time that opens a serialized message (a header's stamp, a Clock's clock) [ns], right
    after the CDR encapsulation; ``otherwise`` when ``data`` is not little-endian CDR."""
    if len(data) < 12 or data[1] != 1:
        return otherwise
    sec, nsec = _STAMP(data, 4)
    return sec * 1_000_000_000 + nsec


class Recorder(Node):
    """The recorder node; see the module doc. Call :meth:`close` before destroying it."""

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        self.exit_code = 0     # the process's exit status (base_node.run_node)
        self.writer = None
        try:
            self._setup()
        except (RecorderError, BagWriteError, MsgDefError) as exc:
            if self.writer is not None:
                self.writer.close()
            self.destroy_node()
            raise RecorderError(str(exc)) from exc

    def _declare(self, name):
        """Declare the schema's parameter ``name`` (read-only) and return its value."""
        s = schema_spec("recorder", name)
        return self.declare_parameter(name, s.default, descriptor(s)).value

    def _setup(self):
        bag = self._declare("bag")
        topics = self._declare("topics")
        meta_text = self._declare("metadata_json")
        self.qos_depth = self._declare("qos_depth")
        self.flush_period = self._declare("flush_period")
        self.poll_period = self._declare("poll_period")
        self.tf_rate = self._declare("tf_rate")
        self.rt_priority = self._declare("rt.priority")
        self.rt_cpu = self._declare("rt.cpu")
        # /clock as remapped for this node (a namespaced lockstep suite has its own clock)
        self._clock_topic = self.resolve_topic_name(TOPICS["clock"])
        # relative names are the suite's, in the recorder's namespace (``-r __ns:=/arm1``)
        try:
            topics = list(dict.fromkeys(self.resolve_topic_name(str(t)) for t in topics))
            known = {self.resolve_topic_name(t): ty for t, ty in KNOWN_TYPES.items()}
            self._latched = {self.resolve_topic_name(t) for t in LATCHED_TOPICS}
            self._js_topic = self.resolve_topic_name(TOPICS["joint_states"])
            self._paced = {self.resolve_topic_name(TOPICS[k]): k for k in PACED_STREAMS}
            self._description_topic = self.resolve_topic_name(TOPICS["robot_description"])
        except Exception as exc:  # rclpy's InvalidTopicNameException and the like
            raise RecorderError(f"invalid topic name in {list(topics)}: {exc}") from exc
        metadata = parse_metadata_json(meta_text)
        # no launcher said what runs (the nodes started by hand): ask the nodes themselves
        self._suite_meta = None if meta_text.strip() else SuiteMetadata(self, metadata)
        # the suite's namespace, so that the analysis finds its topics (ridc-analyze)
        if self.get_namespace() != "/":
            metadata.setdefault("namespace", self.get_namespace())
        if not bag:
            bag = time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.writer = BagWriter(bag, metadata=metadata)
        self._group = DrainedGroup()
        self._entries: dict[str, _Entry] = {}
        self._pending: list[str] = []
        self._sim_ns = None
        self._closed = False
        self.failure = None      # the line that says why the bag could not be finished
        self.report = None       # the closing line (close)
        self._tf = None          # TfRecorder, once a robot_description has been received
        self._tf_pending = []    # its joint states since the last flush: /tf is written per flush
        self._urdf = None
        self._last_flush = time.monotonic()
        self._started = time.monotonic()
        for t in topics:
            if t in known:
                self._add(t, known[t], record=True)
            else:
                self._pending.append(t)
        if self.sim_time:
            if self._clock_topic not in self._entries:
                # for log times only
                self._add(self._clock_topic, MSG_TYPES["clock"], record=False)
            # rclpy's TimeSource subscription wakes the executor for every /clock message, a
            # large cost at 1 kHz; the node clock follows the drained /clock stream instead.
            for sub in list(self.subscriptions):
                if sub.topic_name == self._clock_topic and sub.callback_group is not self._group:
                    self.destroy_subscription(sub)
        # a lockstep plant's pace (ridc_control.collectors): the last message of each paced
        # stream written since the last poll, its stamp read once per poll
        self._paced_last = {}
        self._taken = TakenStamps()
        self._collected = CollectedPublisher(self)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._poll_timer = self.create_timer(self.poll_period, self.poll, clock=steady)
        self._graph_timer = self.create_timer(1.0, self._check_graph, clock=steady)
        self.diagnostics = DiagnosticsPublisher(
            self, "bag", {"diagnostics.period": self._declare("diagnostics.period")}, None,
            False, self._diagnostics)
        self.get_logger().info(
            f"recording {len(topics)} topics to bag {self.writer.path} (file "
            f"{self.writer.mcap_path.name})"
            + (f"; waiting for the types of {', '.join(self._pending)}" if self._pending else "")
            + ("; log times in simulated time (/clock)" if self.sim_time else ""))

    def _on_set_parameters(self, params):
        for p in params:
            if p.name == "use_sim_time" and bool(p.value) != self.sim_time:
                return SetParametersResult(successful=False,
                                           reason="the recorder's use_sim_time can only be "
                                           "set at start")
        return SetParametersResult(successful=True)

    # -- subscriptions ----------------------------------------------------------------------

    def _qos_for(self, entry: _Entry) -> QoSProfile:
        # Reliable unless a publisher offers only best effort (a reliable request would not match).
        best_effort = entry.best_effort
        try:
            infos = self.get_publishers_info_by_topic(entry.topic)
        except Exception:
            infos = []
        if infos and any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
            best_effort = True
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.qos_depth,
                          reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                                       else ReliabilityPolicy.RELIABLE),
                          durability=(DurabilityPolicy.TRANSIENT_LOCAL if entry.latched
                                      else DurabilityPolicy.VOLATILE))

    def _add(self, topic, type_name, record):
        cls = message_class(type_name)
        entry = _Entry(topic, type_name, cls, record)
        entry.latched = topic in self._latched
        entry.paced = self._paced.get(topic) if record else None
        self._entries[topic] = entry
        self._subscribe(entry)

    def _subscribe(self, entry: _Entry):
        # No QoS event handlers: each one is a waitable the executor would rebuild into its wait
        # set on every wake-up, so each wake grows with the subscriptions
        # (bench/bench_recorder.py). Incompatible publishers are found by _check_graph instead.
        entry.sub = self.create_subscription(
            entry.cls, entry.topic, lambda _m: None, self._qos_for(entry),
                                             callback_group=self._group,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False), raw=True)
        entry.best_effort = entry.sub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT

    def _check_graph(self):
        """Once a second: subscribe topics whose type has appeared; re-subscribe best effort
        where a publisher offers only best effort (a reliable request would not match it)."""
        for entry in self._entries.values():
            try:
                infos = self.get_publishers_info_by_topic(entry.topic)
            except Exception:
                continue
            others = {i.topic_type for i in infos} - {entry.type}
            if others and not entry.warned_type:
                entry.warned_type = True
                self.get_logger().warn(f"{entry.topic} is published as "
                                       f"{', '.join(sorted(others))}, "
                                       f"not {entry.type}: those messages are not recorded")
            offered = [i.qos_profile for i in infos if i.topic_type == entry.type]
            if not entry.best_effort and any(q.reliability == ReliabilityPolicy.BEST_EFFORT
                                             for q in offered):
                entry.best_effort = True
                entry.resubscribe = ("offers best-effort QoS only: re-subscribing best effort "
                                     "(messages may be lost)")
            if entry.latched and any(q.durability == DurabilityPolicy.VOLATILE for q in offered):
                entry.latched = False   # a transient-local reader would not match it
                entry.resubscribe = "offers volatile durability only: re-subscribing volatile"
        if self._pending:
            self._discover()
        if self._suite_meta is not None and not self._suite_meta.done and not self._closed:
            found = self._suite_meta.poll()
            try:
                if found:
                    self.writer.update_metadata(found)
            except BagWriteError as exc:
                raise RecorderFailure(self._fail(exc)) from None

    def _discover(self):
        found = dict(self.get_topic_names_and_types())
        for t in list(self._pending):
            types = found.get(t)
            if not types:
                continue
            if len(types) > 1:
                self.get_logger().warn(f"topic {t} has several types {types}; recording {types[0]}")
            self._pending.remove(t)
            try:
                self._add(t, types[0], record=True)
                self.get_logger().info(f"found topic {t} ({types[0]}); recording it")
            except RecorderError as exc:
                self.get_logger().error(f"cannot record {t}: {exc}")

    def _register(self, entry: _Entry):
        infos = []
        try:
            infos = self.get_publishers_info_by_topic(entry.topic)
        except Exception:
            pass
        infos = [i for i in infos if i.topic_type == entry.type]
        entry.publishers = len(infos)
        qos = [_qos_dict(i.qos_profile) for i in infos]
        hashes = {str(i.topic_type_hash) for i in infos if str(getattr(i, "topic_type_hash",
                                                                       "")).startswith("RIHS01_")}
        entry.channel = self.writer.add_topic(entry.topic, entry.type, qos,
                                              hashes.pop() if len(hashes) == 1 else None)

    # -- the data path ----------------------------------------------------------------------

    def _drain_one(self, entry: _Entry, batch, limit=_MAX_BATCH):
        handle = entry.sub.handle
        take = handle.take_message
        cls = entry.cls
        append = batch.append
        n = 0
        with handle:
            while n < limit:
                r = take(cls, True)
                if r is None:
                    break
                info = r[1]
                append((info["received_timestamp"], n, entry, r[0], info["source_timestamp"],
                        info.get("publication_sequence_number")))
                n += 1
        return n

    def poll(self):
        """Take everything that has arrived, write it in receive order, flush when due. Raises
        RecorderFailure when the bag cannot be written (a full disk)."""
        if self._closed:
            return
        try:
            self._poll()
        except BagWriteError as exc:
            raise RecorderFailure(self._fail(exc)) from None

    def _poll(self):
        batch: list = []
        for entry in list(self._entries.values()):
            self._drain_one(entry, batch)
            if entry.resubscribe:
                self.get_logger().warn(f"a publisher of {entry.topic} {entry.resubscribe}")
                self.destroy_subscription(entry.sub)
                entry.resubscribe = ""
                self._subscribe(entry)
                self._drain_one(entry, batch)
        if batch:
            batch.sort(key=lambda m: (m[0], m[1]))
            sim = self._sim_ns
            self._write(batch)
            if self.sim_time and self._sim_ns is not None and self._sim_ns != sim:
                self.get_clock().set_ros_time_override(Time(nanoseconds=self._sim_ns,
                                                            clock_type=ClockType.ROS_TIME))
        self._acknowledge()
        now = time.monotonic()
        if now - self._last_flush >= self.flush_period:
            self._last_flush = now
            self._flush_tf()
            self.writer.flush()

    def _write(self, batch):
        write = self.writer.write
        sim = self.sim_time
        if sim and self._sim_ns is None:
            self._sim_ns = self.get_clock().now().nanoseconds
        for recv, _n, entry, data, src, seq in batch:
            if sim:
                if entry.topic == self._clock_topic:
                    self._sim_ns = _first_stamp_ns(data, self._sim_ns)
                log_time = self._sim_ns
            else:
                log_time = recv
            if not entry.record:
                continue
            if entry.channel is None:
                self._register(entry)
            if seq is not None:
                if entry.last_seq is not None and seq > entry.last_seq + 1:
                    entry.gaps += seq - entry.last_seq - 1
                entry.last_seq = seq
            write(entry.channel, data, log_time, src, seq or 0)
            if entry.paced is not None:
                self._paced_last[entry.paced] = data
            if entry.topic == self._js_topic:
                if self._tf is not None:
                    self._tf_pending.append((data, log_time, src))
            elif entry.topic == self._description_topic:
                self._on_description(data, log_time)

    def _acknowledge(self):
        """Say on plant/collected how far the run's steps are recorded (a lockstep plant runs no
        further ahead of its collectors than its window): the oldest of the last stamps of the
        paced streams (joint, desired and true states), read once per poll."""
        for stream, data in self._paced_last.items():
            ns = _first_stamp_ns(data, None)
            if ns is not None:
                self._taken.note(stream, ns)
        self._paced_last.clear()   # noted: a poll without new messages parses nothing
        self._collected.say(self._taken.taken())

    def _on_description(self, data, log_time):
        """A robot_description (std_msgs/String): /tf_static now, /tf from the joint states on."""
        n = struct.unpack_from("<I", data, 4)[0] if len(data) >= 8 else 0
        text = bytes(data[8:8 + max(n - 1, 0)]).decode("utf-8", "replace")
        if text == self._urdf:
            return
        self._flush_tf()
        self._urdf = text
        try:
            self._tf = TfRecorder(self.writer, text, rate=self.tf_rate)
        except KinematicsError as exc:
            self._tf = None
            self.get_logger().error(f"not writing /tf: {self._description_topic}: {exc}")
            return
        self._tf.write_static(log_time)
        tree = self._tf.tree
        self.get_logger().info(f"{self._description_topic}: URDF {tree.name!r}; writing /tf "
                               f"for joints {', '.join(tree.movable)} and /tf_static for the "
                               "fixed ones")

    def _flush_tf(self):
        """/tf of the joint states since the last flush (one call: cheaper per message)."""
        if self._tf is None or not self._tf_pending:
            return
        messages, self._tf_pending = self._tf_pending, []
        missing = list(self._tf.missing)
        self._tf.write_joint_states(messages)
        if self._tf.missing and self._tf.missing != missing:
            self.get_logger().warn(f"{self._js_topic} does not name the URDF's joints "
                                   f"{', '.join(self._tf.missing)}: no /tf for those samples")

    def close(self):
        """Drain what has arrived and finish the bag. Idempotent."""
        if self._closed:
            return
        try:
            if rclpy.ok(context=self.context):
                self.poll()
        except RecorderFailure:
            return
        except Exception as exc:  # the context went away under us: keep what was written
            print(f"[recorder] final drain failed: {exc}", file=sys.stderr, flush=True)
        self._closed = True
        for entry in self._entries.values():   # topics that got no message are listed too
            if entry.record and entry.channel is None:
                try:
                    self._register(entry)
                except Exception:
                    pass
        try:
            if self.writer.failed is not None:
                raise self.writer.failed
            self._flush_tf()
            self.writer.close()
        except BagWriteError as exc:
            self._fail(exc)
            return
        self.report = self._report()
        try:
            self.get_logger().info(self.report)
        except Exception:
            print(f"[recorder] {self.report}", file=sys.stderr, flush=True)

    def _diagnostics(self):
        """Messages written (``steps``) and publisher sequence gaps (``dropped``) so far."""
        counters = {"steps": sum(self.writer.counts.values()),
                    "dropped": sum(e.gaps for e in self._entries.values() if e.publishers == 1)}
        return counters, {}, {"fault": self.failure or ""}

    def _report(self) -> str:
        """The closing line: messages per topic, and per topic of one publisher the messages
        that publisher sent and the recorder never got (gaps in its sequence numbers: its
        history, or the recorder's ``qos_depth``, was overrun)."""
        counts = self.writer.counts
        wall = time.monotonic() - self._started
        lines = ", ".join(f"{t} {n}" for t, n in counts.items())
        gaps = {e.topic: e.gaps for e in self._entries.values() if e.gaps and e.publishers == 1}
        msg = (f"bag {self.writer.path} closed: {sum(counts.values())} messages in {wall:.1f} s "
               f"({lines})")
        if gaps:
            msg += ("; publisher sequence gaps (messages not received): "
                    + ", ".join(f"{t} {n}" for t, n in gaps.items()))
        return msg

    def _fail(self, exc: BagWriteError) -> str:
        """The bag cannot be written: stop recording; returns (and keeps as ``failure``) the
        line that says so and how far the bag's data reach."""
        self._closed = True
        if self.failure is None:
            kept = self._kept_until(exc)
            self.failure = f"{exc}; " + (f"data up to t = {kept:.3f} s kept" if kept is not None
                                         else "no joint states kept")
            if not getattr(exc, "complete", True):
                self.failure += (f" (free space, then `ridc-bag recover {self.writer.path}` "
                                 "finishes it)")
        return self.failure

    def _kept_until(self, exc) -> float | None:
        """Stamp [s] of the last joint state in the bag as written, else the last log time kept
        if that is simulated time, else None."""
        try:
            js = load_bag(self.writer.path, topics=[self._js_topic], warn=False)[self._js_topic]
            if js.count and "stamp" in js:
                return float(js["stamp"][-1])
        except (BagError, KeyError, OSError, MemoryError):
            pass
        ns = getattr(exc, "kept_until_ns", None)
        return ns * 1e-9 if ns is not None and self.sim_time else None

    def setup_realtime(self):
        """SCHED_FIFO at ``rt.priority`` for every thread (the DDS threads that queue the messages
        too); the recorder wakes every poll_period, so it never spins. Memory is not locked and
        the garbage collector stays on: the recorder's buffers grow and churn. One warning if
        refused."""
        from .realtime import RtSettings, configure
        res = configure(RtSettings(priority=self.rt_priority, cpu=self.rt_cpu, lock_memory=False,
                                   freeze_gc=False))
        if res.problems:
            self.get_logger().warning(res.warning())
        elif self.rt_priority > 0:
            self.get_logger().info(f"real-time: {res.summary()} (priority {self.rt_priority})")

    def spin(self):
        """Run the poll and graph timers until a stop is requested (or the context ends): the
        poll timer wakes the executor every ``poll_period``, where the stop flag is read."""
        self.setup_realtime()
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self)
        try:
            while self.context.ok() and not stop_requested():
                executor.spin_once(timeout_sec=self.poll_period)
        except RecorderFailure:
            pass   # self.failure says it, in the shutdown hook
        finally:
            executor.remove_node(self)
            executor.shutdown(timeout_sec=0)

    def shutdown_hook(self):
        """Finish the bag (base_node.run_node calls it after the spin ended); a bag that cannot
        be written or finished (a full disk) ends the recorder with one line and status 1."""
        try:
            self.close()
        except Exception as exc:
            print(f"[ERROR] [recorder]: closing the bag failed: {exc}", file=sys.stderr, flush=True)
            self.exit_code = 1
        if self.failure:
            print(f"[ERROR] [recorder]: {self.failure}", file=sys.stderr, flush=True)
            self.exit_code = 1


def main(args=None):
    """The node's entry point, the suite's (base_node.run_node): record until Ctrl-C, SIGTERM or an
    external shutdown, then finish the bag; bad parameters end it with one line, status 2."""
    return run_node(Recorder, args)


if __name__ == "__main__":
    sys.exit(main())
