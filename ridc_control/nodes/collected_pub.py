"""What a collector of a lockstep run says to the plant (:mod:`ridc_control.collectors`): the
stamp of the last joint state it has taken, on ``plant/collected`` (sensor_msgs/TimeReference,
``source`` the node's name), once per new stamp. The recorder and the launcher's node use it."""
from __future__ import annotations

from sensor_msgs.msg import TimeReference

from .base_node import TOPICS, ns_to_stamp

__all__ = ["CollectedPublisher"]


class CollectedPublisher:
    """The acknowledgements of ``node`` (an rclpy Node) on ``plant/collected``."""

    def __init__(self, node):
        self.pub = node.create_publisher(TimeReference, TOPICS["collected"], 10)
        self.msg = TimeReference(source=node.get_name())
        self.said = None   # the last stamp acknowledged [ns]

    def say(self, ns):
        """Acknowledge the joint state stamped ``ns`` [ns] (None, or the stamp said last: no
        message)."""
        if ns is None or ns == self.said:
            return
        self.said = ns
        ns_to_stamp(ns, self.msg.time_ref)
        self.pub.publish(self.msg)
