"""rosbag2-compatible MCAP bags without rclpy: writing (:class:`BagWriter`), reading into numpy
(:func:`load_bag`), repair of a killed
recorder's file (:func:`recover_bag`), and the message definitions both need (:mod:`.msgdefs`)."""
from .msgdefs import MsgDefError, full_text, type_hash
from .reader import Bag, BagError, BagWarning, Topic, load_bag
from .recover import RecoveryReport, recover_bag
from .writer import BagWriteError, BagWriter, qos_profile, qos_yaml

__all__ = ["BagWriter", "BagWriteError", "qos_profile", "qos_yaml", "load_bag", "Bag", "Topic",
           "BagError", "BagWarning", "MsgDefError", "full_text", "type_hash",
           "recover_bag", "RecoveryReport"]
