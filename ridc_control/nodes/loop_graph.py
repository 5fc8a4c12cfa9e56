"""The plant's look at the ROS graph for its start gate (:mod:`.start_gate`): who reads and
writes the loop's topics, and whether every reader the graph shows is matched at the DDS
level, by the plant's own publishers and by its peers' (asked through their ``~/ready``).
"""
from __future__ import annotations

from rclpy.node import NodeNameNonExistentError
from std_srvs.srv import Trigger

from ..topics import TOPICS
from .base_node import ready_counts
from .start_gate import LoopGraph, readers_phrase

__all__ = ["LoopGraphReader"]

# the peers' topics whose readers must be matched before a start (what a recorder records)
_PEER_TOPICS = ("desired", "commands", "internals")


def _nodes(infos) -> frozenset:
    return frozenset(_each(infos))


def _each(infos) -> tuple:
    """``(namespace, name)`` of each endpoint, sorted; a name twice where two nodes share it."""
    return tuple(sorted((i.node_namespace, i.node_name) for i in infos))


class _ReadyQuestion:
    """One peer's ``~/ready`` service: its client, the question pending, the last answer."""

    __slots__ = ("client", "future", "answer")

    def __init__(self, client):
        self.client = client
        self.future = None
        self.answer = None


class LoopGraphReader:
    """Reads the :class:`LoopGraph` of ``node`` (the plant) with its state publisher
    ``state_pub``, command subscription ``cmd_sub``, and ``clock_pub`` (None in realtime);
    ``own``: every publisher of the plant whose readers must be matched before a start."""

    def __init__(self, node, state_pub, cmd_sub, clock_pub, own):
        self.node = node
        self.state_pub, self.cmd_sub, self.clock_pub = state_pub, cmd_sub, clock_pub
        self.own = [p for p in own if p is not None]
        self.desired_topic = node.resolve_topic_name(TOPICS["desired"])
        self._questions = {}   # ~/ready service name -> _ReadyQuestion

    def read(self) -> LoopGraph:
        """One look at the graph around the plant."""
        n = self.node
        state, cmd, desired = self.state_pub.topic_name, self.cmd_sub.topic_name, self.desired_topic
        commanders = n.get_publishers_info_by_topic(cmd)
        clock = {}
        if self.clock_pub is not None:
            clock = dict(clock_topic=self.clock_pub.topic_name,
                         clock_readers=_nodes(n.get_subscriptions_info_by_topic(
                             self.clock_pub.topic_name)),
                         clock_readers_matched=self.clock_pub.get_subscription_count())
        return LoopGraph(
            state_topic=state, command_topic=cmd, desired_topic=desired,
            state_readers=_nodes(n.get_subscriptions_info_by_topic(state)),
            state_readers_matched=self.state_pub.get_subscription_count(),
            commanders=_nodes(commanders), command_publishers=_each(commanders),
            commanders_matched=self.cmd_sub.get_publisher_count(),
            desired_publishers=_nodes(n.get_publishers_info_by_topic(desired)),
            desired_readers=_nodes(n.get_subscriptions_info_by_topic(desired)), **clock)

    def unmatched_readers(self) -> list:
        """Readers the graph shows that a suite publisher has not matched yet, as phrases.

        A recorder started last must get the first samples of every topic, not only of the
        plant's: each suite node answers ``~/ready`` with its publishers' DDS-level matches,
        asked here without blocking (the answer comes on a later look)."""
        n = self.node
        out = []
        for pub in self.own:
            want = len(n.get_subscriptions_info_by_topic(pub.topic_name))
            have = pub.get_subscription_count()
            if have < want:
                out.append(readers_phrase(pub.topic_name, have, want))
        topics = {n.resolve_topic_name(TOPICS[k]) for k in _PEER_TOPICS}
        peers = set()
        for t in topics:
            peers |= _nodes(n.get_publishers_info_by_topic(t))
        for ns, name in sorted(peers):
            if not ns.startswith("/"):
                # an endpoint discovered before its node ("_NODE_NAMESPACE_UNKNOWN_"): nothing
                # to ask yet
                continue
            owner = f"{ns.rstrip('/')}/{name}"
            service = f"{owner}/ready"
            try:
                if service not in dict(n.get_service_names_and_types_by_node(name, ns)):
                    continue   # not a suite node (no ~/ready): nothing to ask
            except NodeNameNonExistentError:   # the node left the graph meanwhile
                continue
            answer = self._ask_ready(service)
            if answer is None:
                out.append(f"an answer from {service}")
                continue
            out += self._unmatched_in(answer, topics, owner)
        return out

    def _unmatched_in(self, answer: str, topics: set, owner: str) -> list:
        """The phrases for the topics of a ``~/ready`` answer (``topic=count ...``) whose
        readers are not all matched."""
        out = []
        for topic, count in ready_counts(answer).items():
            if topic in topics:
                want = len(self.node.get_subscriptions_info_by_topic(topic))
                if count < want:
                    out.append(readers_phrase(topic, count, want, owner))
        return out

    def _ask_ready(self, service):
        """The latest answer of ``service`` (std_srvs/Trigger), None until one came; asks again
        whenever no question is pending (the answer is read on a later call)."""
        q = self._questions.get(service)
        if q is None:
            q = self._questions[service] = _ReadyQuestion(self.node.create_client(Trigger, service))
        if q.future is not None and q.future.done():
            result = q.future.result()
            if result is not None:
                q.answer = result.message
            q.future = None
        if q.future is None and q.client.service_is_ready():
            q.future = q.client.call_async(Trigger.Request())
        return q.answer
