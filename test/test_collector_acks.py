"""What a lockstep run's collectors acknowledge on plant/collected (ridc_control.collectors): a
step counts as taken when the joint state *and* the desired state of it have arrived. The
trajectory node is its own process; under load its sample of the run's last step can arrive well
after the plant's last state, and a collector that acknowledged the joint states alone let the
run end without it (CI: 10000 of 10001 samples). Both collectors, the recorder and the
launcher's node, in this process on a private domain, fed by hand."""
from __future__ import annotations

import time

import pytest

MS = 1_000_000   # one step of 1 ms [ns]


def _wait(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, what
        time.sleep(0.01)


class Feeder:
    """A node that publishes joint and desired states stamped as a lockstep plant's and
    trajectory node's, and logs the acknowledgements on plant/collected."""

    def __init__(self, rclpy, context=None):
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState, TimeReference
        from trajectory_msgs.msg import JointTrajectory

        from ridc_control.nodes.base_node import RELIABLE_1K
        self.rclpy = rclpy
        self.node = rclpy.create_node("ridc_test_feeder", context=context)
        self.js = self.node.create_publisher(JointState, "joint_states", RELIABLE_1K)
        self.des = self.node.create_publisher(JointTrajectory, "desired_state", RELIABLE_1K)
        self.acks = []
        self.node.create_subscription(TimeReference, "plant/collected", self.acks.append, 100)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def matched(self, ack_publishers=1):
        _wait(lambda: (self.js.get_subscription_count() >= 1
                       and self.des.get_subscription_count() >= 1
                       and self.node.count_publishers("plant/collected") >= ack_publishers),
              30, "the collector's subscriptions and acknowledgements did not match")

    def state(self, step):
        from sensor_msgs.msg import JointState

        from ridc_control.nodes.base_node import ns_to_stamp
        msg = JointState(name=["j1"], position=[0.1 * step], velocity=[0.0], effort=[1.0])
        ns_to_stamp(step * MS, msg.header.stamp)
        self.js.publish(msg)
        self._delivered(self.js)

    def desired(self, step):
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        from ridc_control.nodes.base_node import ns_to_stamp
        msg = JointTrajectory(joint_names=["j1"],
                              points=[JointTrajectoryPoint(positions=[0.1 * step],
                                                           velocities=[0.0])])
        ns_to_stamp(step * MS, msg.header.stamp)
        self.des.publish(msg)
        self._delivered(self.des)

    def _delivered(self, pub):
        assert pub.wait_for_all_acked(self.rclpy.duration.Duration(seconds=20))

    def acks_of(self, source, until, timeout=20.0):
        """The steps acknowledged by ``source``, once ``until(steps)`` holds (or after
        ``timeout`` s: a collector says each new step once, so what has arrived says when its
        latest word is here, however slow the delivery)."""
        def steps():
            return [round((m.time_ref.sec * 10**9 + m.time_ref.nanosec) / MS)
                    for m in self.acks if m.source == source]
        end = time.monotonic() + timeout
        while not until(steps()) and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        return steps()

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.fixture
def ros_logs_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))


def test_the_recorder_acknowledges_a_step_once_its_desired_state_is_written(
        ros_env, ros_logs_in_tmp, tmp_path):
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from ridc_control.nodes.recorder_node import Recorder
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        rec = Recorder(parameter_overrides=[
            Parameter("bag", value=str(tmp_path / "bag")),
            Parameter("topics", value=["joint_states", "desired_state"])])
        feed = Feeder(rclpy)
        try:
            feed.matched()
            for k in range(6):      # the plant's states of steps 0..5 ...
                feed.state(k)
            for k in range(5):      # ... and the trajectory node's samples of steps 0..4 only
                feed.desired(k)
            rec.poll()              # by hand: the recorder's poll timer is not spun here
            acks = feed.acks_of("recorder", lambda a: len(a) >= 1)
            assert acks == [4], f"acknowledged {acks}: step 5 lacks its desired state"
            feed.desired(5)
            feed.desired(6)         # the trajectory node is a step ahead
            rec.poll()
            acks = feed.acks_of("recorder", lambda a: len(a) >= 2)
            assert acks == [4, 5], f"acknowledged {acks} once step 5's desired state was written"
        finally:
            feed.close()
            rec.close()
            rec.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_the_launcher_waits_for_the_last_desired_state_and_acknowledges_it(ros_env,
                                                                            ros_logs_in_tmp):
    import rclpy

    from ridc_control.tools.launcher_node import LauncherNode
    launcher = LauncherNode("lockstep", collect=True, name="ridc_experiment")
    try:
        feed = Feeder(rclpy)
        try:
            feed.matched()
            for k in range(11):     # the run's last step is 10: its state has come ...
                feed.state(k)
            for k in range(10):     # ... and the trajectory node's sample of it has not
                feed.desired(k)
            assert not launcher.wait_collected("ridc_experiment", 10 * MS, timeout=2.0), (
                "the launcher called the run collected without the last desired state")
            assert launcher.taken.taken() == 9 * MS, launcher.taken.last
            feed.desired(10)
            assert launcher.wait_collected("ridc_experiment", 10 * MS, timeout=10.0)
            launcher.spin(0.02)     # its acknowledgement is said once per spin
            acks = feed.acks_of("ridc_experiment", lambda a: 10 in a)
            assert acks and acks[-1] == 10 and 9 in acks and max(acks[:-1]) <= 9, (
                f"acknowledged {acks}: step 10 before its desired state")
            assert len(launcher.desired) == 11 and len(launcher.states) == 11
        finally:
            feed.close()
    finally:
        launcher.close()
