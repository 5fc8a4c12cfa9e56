"""What ``ros2 launch`` makes of each node's exit and what it reports (tools/launch_monitor.py),
without ROS: the monitor follows a stand-in for its node whose plant status is scripted. The
real launch is tested in test_ros2_tools.py."""
import threading

import numpy as np
import pytest

from ridc_control.launch_plan import plan_launch
from ridc_control.run_record import SampleLog
from ridc_control.runplan import ExperimentConfig
from ridc_control.tools.launch_monitor import (COMPLETE, LATER, SuiteFailure, SuiteMonitor,
                                               exit_status, progress_line)

STEPS = 50   # the stand-in plant's run: 50 steps of 1 ms


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))

    def error(self, text):
        self.lines.append(("error", text))

    def text(self):
        return "\n".join(t for _, t in self.lines)


class FakeNode:
    """The monitor's node: the plant's status advances 10 steps per spin up to ``steps`` (None:
    never done); the samples of a run that tracks its trajectory exactly."""

    def __init__(self, steps):
        self.steps, self.status, self.closed = steps, None, False
        self.states, self.desired, self.internals = SampleLog(), SampleLog(), SampleLog()
        self.true_states = SampleLog()   # an ideal sensor: no /plant/true_state
        self.internals_fields = None
        self.spun = threading.Event()
        self.waited = None   # (collector, stamp [ns]) the summary waited for

    def spin(self, seconds):
        step = (self.status or {}).get("step", 0) + 10
        if self.steps is not None:
            step = min(step, self.steps)
        for k in range(len(self.states), int(step) + 1):
            q = (np.sin(k * 1e-3), np.cos(k * 1e-3))
            self.states.append(k * 1_000_000, q, (0.0, 0.0), (1.0, -1.0))
            self.desired.append(k * 1_000_000, q, (0.0, 0.0))
        done = float(self.steps is not None and step >= self.steps)
        self.status = {"stamp": step * 1e-3, "step": float(step), "dropped_commands": 0.0,
                       "done": done, "paused": 0.0}
        self.spun.set()

    def wait_collected(self, collector, stamp_ns, timeout):
        self.waited = (collector, stamp_ns)
        return len(self.states) > 0 and self.states.stamps[-1] >= stamp_ns

    def drain(self):
        pass

    def close(self):
        self.closed = True


def _monitor(tmp_path, steps, record=False):
    cfg = ExperimentConfig(law="ffc", duration=STEPS * 1e-3, record=record,
                           bag=str(tmp_path / "bag"), log_dir=str(tmp_path / "log"))
    node = FakeNode(steps)
    log = Log()
    monitor = SuiteMonitor(plan_launch(cfg, 0), log, progress_period=0)
    monitor.start(node)
    node.spun.wait(10)
    return monitor, node, log


def test_the_plants_exit_after_the_run_ends_it_with_the_table(tmp_path):
    monitor, node, log = _monitor(tmp_path, STEPS)
    assert monitor.done.wait(10)
    assert monitor.process_exited("plant", "plant_node", 0, shutting_down=False) == COMPLETE
    text = log.text()
    assert "the run is complete (plant_node exited)" in text
    # without a bag the monitor collects: it took the run's last joint state before the table
    assert node.waited == ("ridc_launch", STEPS * 1_000_000)
    assert "law ffc  scenario study  mode lockstep" in text
    assert [t for _, t in log.lines if t.strip().startswith("E_p ")] == [
        "  E_p" + " " * 8 + "             0             0"]
    for node_name in ("trajectory", "controller"):   # then stopped by the launch: nothing to say
        assert monitor.process_exited(node_name, f"{node_name}_node", 0, True) is None
    assert node.closed


def test_a_plant_whose_last_status_comes_late_still_completes_the_run(tmp_path):
    monitor, node, log = _monitor(tmp_path, None)
    assert monitor.process_exited("plant", "plant_node", 0, shutting_down=False) == LATER
    node.steps = STEPS   # its "done" arrives now
    assert monitor.done.wait(10)
    assert monitor.recheck("plant", "plant_node", shutting_down=False) == COMPLETE
    assert "the run is complete (plant_node exited)" in log.text()
    monitor.close()


@pytest.mark.parametrize("node_name, code, shutting_down, said", [
    ("recorder", -9, False, "recorder_node exited with status -9 (SIGKILL) before the run was "
                            "complete; the run is void, stopping the other nodes"),
    ("trajectory", 1, True, "trajectory_node exited with status 1 while the suite was stopping"),
])
def test_a_failed_exit_is_a_failure_at_once(tmp_path, node_name, code, shutting_down, said):
    monitor, node, log = _monitor(tmp_path, None)
    with pytest.raises(SuiteFailure) as info:
        monitor.process_exited(node_name, f"{node_name}_node", code, shutting_down)
    assert str(info.value).startswith(said), str(info.value)
    # what fails after the first failure, while the suite stops, is said after it
    assert monitor.process_exited("plant", "plant_node", 1, shutting_down=True) is None
    assert log.lines[-1] == ("error", "plant_node exited with status 1 while the suite was "
                                      "stopping")
    monitor.close()
    assert node.closed


@pytest.mark.parametrize("node_name", ["controller", "plant"])
def test_a_clean_exit_before_the_run_is_complete_is_a_failure_unless_a_stop_follows(
        tmp_path, node_name):
    """Ctrl-C reaches a node as soon as the launch: its clean exit is judged a moment later,
    when the launch has handled its own SIGINT (then: no failure)."""
    monitor, _node, _log = _monitor(tmp_path, None)
    exe = f"{node_name}_node"
    assert monitor.process_exited(node_name, exe, 0, shutting_down=False) == LATER
    assert monitor.recheck(node_name, exe, shutting_down=True) is None
    with pytest.raises(SuiteFailure, match=f"^{exe} exited with status 0 before the run was "
                                           "complete; the run is void"):
        monitor.recheck(node_name, exe, shutting_down=False)
    monitor.close()


def test_ctrl_c_stops_quietly_and_says_so_once_every_node_is_gone(tmp_path):
    monitor, node, log = _monitor(tmp_path, None, record=True)
    monitor.on_shutdown(due_to_sigint=True)
    assert node.closed
    for name, exe in monitor.plan.suite():
        assert monitor.process_exited(name, exe, 0, shutting_down=True) is None
    assert log.lines[-1] == ("warning", "interrupted (SIGINT, Ctrl-C): all nodes stopped; the bag "
                                        f"{tmp_path / 'bag'} holds the run up to the stop")


def test_progress_and_exit_status_lines():
    assert progress_line(12.04, 20, 9.8) == ("t = 12.0 of 20 s simulated, 9.8 s wall "
                                             "(1.23x real time)")
    assert exit_status(-9) == "status -9 (SIGKILL)"
    assert exit_status(2) == "status 2"
