"""The node suite's topic names and message types, once (ROS-free): read by the nodes
(``nodes/base_node.TOPICS``), the recorder (what it records by default), the launcher and the
bag analysis (``ridc-analyze`` finds a run's topics with :func:`suite_topics`).

The names are ros2_control's, as seen from a node in the suite's namespace: relative, so that
``--ros-args -r __ns:=/arm1`` moves a whole suite and remaps work as usual; only ``/clock`` and
``/diagnostics`` (where ROS's diagnostic tools look) are global. The controller publishes
``~/internals`` and the plant ``~/status``, which are ``controller/internals`` and
``plant/status`` as long as the nodes keep their names; a plant whose sensor is not ideal also
publishes ``~/true_state`` (``plant/true_state``). In lockstep, the nodes that collect a run (the
recorder, a launcher) acknowledge on ``plant/collected`` the last joint state they have taken
(``TimeReference``: ``source`` the collector's name, ``time_ref`` the state's stamp), and the
plant runs no further ahead of them than its ``collect_window``.
"""
from __future__ import annotations

__all__ = ["TOPICS", "MSG_TYPES", "RECORDED", "suite_topics"]

TOPICS = {
    "joint_states": "joint_states",
    "commands": "effort_controller/commands",
    "desired": "desired_state",
    "internals": "controller/internals",
    "plant_status": "plant/status",
    "true_state": "plant/true_state",
    "collected": "plant/collected",
    "clock": "/clock",
    "robot_description": "robot_description",
    "diagnostics": "/diagnostics",
}

#: the message type of each topic of :data:`TOPICS`
MSG_TYPES = {
    "joint_states": "sensor_msgs/msg/JointState",
    "commands": "std_msgs/msg/Float64MultiArray",
    "desired": "trajectory_msgs/msg/JointTrajectory",
    "internals": "std_msgs/msg/Float64MultiArray",
    "plant_status": "std_msgs/msg/Float64MultiArray",
    "true_state": "sensor_msgs/msg/JointState",
    "collected": "sensor_msgs/msg/TimeReference",
    "clock": "rosgraph_msgs/msg/Clock",
    "robot_description": "std_msgs/msg/String",
    "diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}

#: what the recorder records by default: ``{topic name: message type}``, in this order (the
#: suite's streams and the URDF, then ROS's own parameter events and log)
RECORDED = {
    **{TOPICS[k]: MSG_TYPES[k] for k in ("joint_states", "desired", "commands", "internals",
                                         "plant_status", "true_state", "robot_description",
                                         "clock", "diagnostics")},
    "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
    "/rosout": "rcl_interfaces/msg/Log",
}


def suite_topics(namespace: str = "", keys=None) -> dict:
    """``{key: absolute topic name}`` of a suite run in ``namespace`` (e.g. ``/arm1``; "" = the
    root), for the ``keys`` of :data:`TOPICS` (default: all). ``/clock`` and ``/diagnostics``
    stay global."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    keys = TOPICS if keys is None else keys
    return {k: TOPICS[k] if TOPICS[k].startswith("/") else f"{ns}/{TOPICS[k]}" for k in keys}
