"""Multi-process tests of the node suite: plant_node, controller_node, trajectory_node and the
ridc-experiment launcher, each as separate processes talking over DDS on a test-private domain
with localhost-only discovery.

Every process a test starts is stopped by a finalizer (SIGINT, then SIGKILL, by process group
and by a /proc scan of the test's domain), whether the test passes or fails.
"""
from __future__ import annotations

import json
import math
import os
import re
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from nodes_helpers import (BIN, NODE_EXES, CpuMeter, RosClient, descendants_of, finite,
                           kill_pids, node_processes, proc_info, write_params)

pytest.importorskip("rclpy")

DT = 1e-3


# --- fixtures -------------------------------------------------------------------------------

# node_env, procs, ros: conftest.py


def _no_leftovers(domain):
    left = node_processes(domain)
    if left:
        kill_pids(list(left))
    return left


# --- launcher runs (run_experiment) ------------------------------------------------------------

def _experiment(node_env, tmp_path, name, **kwargs):
    """run_experiment on the test's domain; checks that every node exited 0 and none is left."""
    from ridc_control.tools.experiment import ExperimentConfig, run_experiment
    domain = int(node_env["ROS_DOMAIN_ID"])
    cfg = ExperimentConfig(domain_id=domain, log_dir=str(tmp_path / name), quiet=True, **kwargs)
    try:
        summary = run_experiment(cfg)
    finally:
        left = _no_leftovers(domain)
    assert not left, f"run_experiment left processes behind: {left}"
    assert summary["domain_id"] == domain
    assert summary["exit_codes"] == {"plant": 0, "trajectory": 0,
                                     "controller": 0}, summary["exit_codes"]
    assert summary["dropped_commands"] == 0, f"{summary['dropped_commands']} commands dropped"
    return summary


def _max_abs(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, f"shapes differ: {a.shape} vs {b.shape}"
    return float(np.max(np.abs(a - b))) if a.size else 0.0


def _assert_same_arrays(a, b, what):
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), (
            f"{what}: {key} differs (max |diff| {_max_abs(a[key], b[key]):g})")


# --- 1. lockstep node run == offline simulation --------------------------------------------------

def test_lockstep_run_equals_offline_simulation(node_env, tmp_path):
    from ridc_control.tools.sim import run_one
    summary = _experiment(node_env, tmp_path, "ffc20", law="ffc", duration=20.0)
    _, offline = run_one("ffc", duration=20.0)
    a = summary["arrays"]
    n = int(round(20.0 / DT)) + 1
    assert summary["samples"] == len(offline.t) == n, (
        f"{summary['samples']} node samples, {len(offline.t)} offline, want {n}")
    assert np.array_equal(a["t"], offline.t), "sample times differ"
    assert np.array_equal(a["q_des"],
                          offline.q_des) and np.array_equal(a["qd_des"], offline.qd_des), \
        "desired samples differ"
    # bit for bit (the README's claim): the nodes step the same compiled arithmetic as the
    # offline loop, and ffc's saturated start is chaotic, so any difference would grow
    for key, ref in (("q", offline.q), ("qd", offline.qd)):
        assert np.array_equal(a[key], ref), \
            f"{key}: node run differs from the offline run (max |diff| {_max_abs(a[key], ref):g})"
    # node: effort of sample k+1 = torque applied after sample k; offline: tau[k] (last row NaN)
    assert a["tau"].shape == (n - 1, 2)
    assert np.array_equal(a["tau"], offline.tau[:-1]), \
        f"tau differs (max |diff| {_max_abs(a['tau'], offline.tau[:-1]):g} N m)"


def test_lockstep_run_is_repeatable(node_env, tmp_path):
    from ridc_control.tools.sim import run_one
    first = _experiment(node_env, tmp_path, "fbc_a", law="fbc", duration=3.0)
    second = _experiment(node_env, tmp_path, "fbc_b", law="fbc", duration=3.0)
    assert first["samples"] == second["samples"] == 3001
    _assert_same_arrays(first["arrays"], second["arrays"], "two identical fbc lockstep runs")
    for key in ("E_p", "E_v", "tau_rms", "tau_max"):
        assert first[key] == second[key], f"{key}: {first[key]} vs {second[key]}"
    _, offline = run_one("fbc", duration=3.0)
    q = first["arrays"]["q"]
    assert np.array_equal(q, offline.q), \
        f"fbc lockstep run differs from the offline loop (max |diff| {_max_abs(q, offline.q):g})"


def test_lockstep_run_with_the_adaptation_protections_equals_offline(node_env, tmp_path):
    """Issue 17 item 2 through the nodes: anti-windup with the controller's clamp at 15 N m
    (below the plant's 20: the clamp acts, offline as in the node's envelope) and a projection
    that acts, 1.5 s of ffc: the offline run, bit for bit."""
    from ridc_control.tools.sim import run_one
    ov = {"controller": {"adaptation.anti_windup": True, "torque_limit": [15.0],
                         "adaptation.theta_max": 2e3}}
    summary = _experiment(node_env, tmp_path, "protected", law="ffc", duration=1.5, overrides=ov)
    _, offline = run_one("ffc", duration=1.5, overrides=ov)
    a = summary["arrays"]
    assert np.array_equal(a["q"], offline.q) and np.array_equal(a["qd"], offline.qd)
    assert np.array_equal(a["tau"], offline.tau[:-1])
    assert offline.theta_norm.max() == pytest.approx(2e3)   # the projection acted
    assert np.abs(offline.tau[:-1]).max() == 15.0             # the controller's clamp acted
    _, plain = run_one("ffc", duration=1.5)
    assert not np.array_equal(plain.q, offline.q)


# --- 1b. the real loop (issue 19 item 1) through the nodes == offline ---------------------------

def _offline_real_loop(law, duration, plant):
    from ridc_control.tools.sim import run_one
    summary, offline = run_one(law, duration=duration, overrides={"plant": plant})
    assert offline is not None, summary
    return summary, offline


def test_lockstep_measurement_delay_equals_the_offline_delay_bit_for_bit(node_env, tmp_path):
    """A one-period measurement delay through the nodes in lockstep is the offline run with that
    delay, bit for bit: joint_states carry the delayed reading, /plant/true_state the arm."""
    plant = {"sensor.delay": 1}
    summary = _experiment(node_env, tmp_path, "delay1", law="ffc", duration=2.0,
                          overrides={"plant": plant})
    _, offline = _offline_real_loop("ffc", 2.0, plant)
    a = summary["arrays"]
    for key, want in (("t", offline.t), ("q", offline.q), ("qd", offline.qd),
                      ("q_meas", offline.q_meas), ("qd_meas", offline.qd_meas),
                      ("tau", offline.tau[:-1])):
        assert np.array_equal(a[key], want), f"{key}: max |diff| {_max_abs(a[key], want):g}"
    assert np.array_equal(a["q_meas"][1:], a["q"][:-1]), "joint_states are not one step late"


def test_lockstep_noisy_quantized_real_loop_equals_offline_and_its_bag_the_true_state(
        node_env, tmp_path):
    """Every model on (noise, encoder, filtered-difference velocity, both delays, two plant
    periods per command): the lockstep nodes run the offline loop bit for bit, and the bag's
    analysis (ridc-analyze, from /plant/true_state) gives the offline run's true E_p."""
    from ridc_control.tools.experiment import ExperimentConfig, run_experiment
    plant = {"sensor.delay": 1, "actuator.delay": 1, "sensor.counts": 8192,
             "sensor.velocity": "difference", "sensor.position_noise": 2e-4,
             "sensor.velocity_noise": 5e-3, "sensor.seed": 3, "steps_per_command": 2}
    over = {"plant": plant}
    summary = _experiment(node_env, tmp_path, "noisy", law="fbc", duration=2.0, overrides=over)
    offline_summary, offline = _offline_real_loop("fbc", 2.0, plant)
    a = summary["arrays"]
    for key, want in (("q", offline.q), ("q_meas", offline.q_meas), ("qd_meas", offline.qd_meas),
                      ("tau", offline.tau[:-1])):
        assert np.array_equal(a[key], want), f"{key}: max |diff| {_max_abs(a[key], want):g}"
    bag = tmp_path / "noisy_bag"
    domain = int(node_env["ROS_DOMAIN_ID"])
    try:
        rec = run_experiment(ExperimentConfig(law="fbc", duration=2.0, overrides=over,
                                              record=True, bag=str(bag), domain_id=domain,
                                              log_dir=str(tmp_path / "noisy_rec"), quiet=True))
    finally:
        assert not _no_leftovers(domain)
    assert rec["E_p"] == offline_summary["E_p"], (rec["E_p"], offline_summary["E_p"])
    assert rec["E_p"] != _measured_e_p(a), "the bag's E_p is the sensor's, not the arm's"


def _measured_e_p(a):
    """E_p of the measured positions (what an analysis of joint_states alone would give)."""
    return np.mean((a["q_des"] - a["q_meas"]) ** 2, axis=0).tolist()


# --- 2. parameters through the parameter services --------------------------------------------

PAUSES = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]


class LockstepSuite:
    """plant, trajectory and controller in lockstep, the plant pausing at PAUSES so that the
    test changes parameters between two known steps."""

    def __init__(self, procs, ros, tmp_path, law="idc", pauses=PAUSES, **plant):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from trajectory_msgs.msg import JointTrajectory
        self.ros = ros
        params = write_params(tmp_path / "params.yaml", {
            # readers of /joint_states: the controller and this test
            "plant": {"mode": "lockstep", "duration": 0.0, "autostart": False,
                      "expect_subscribers": 2,
                      "command_timeout": 60.0, "pause_at": [float(t) for t in pauses] or [-1.0],
                      **plant},
            "controller": {"mode": "lockstep", "law": law},
            "trajectory": {"mode": "lockstep"},
        })
        ros.subscribe("/controller/internals", Float64MultiArray)
        ros.subscribe("/plant/status", Float64MultiArray)
        ros.subscribe("/joint_states", JointState)
        ros.subscribe("/desired_state", JointTrajectory)
        self.nodes = {"plant": procs.node("plant_node", params),
                      "trajectory": procs.node("trajectory_node", params, sim_time=True),
                      "controller": procs.node("controller_node", params, sim_time=True)}
        ok = ros.spin_until(lambda: {"plant", "controller", "trajectory"} <= ros.node_names()
                            and ros.node.count_subscribers("/clock") >= 3
                            and ros.node.count_publishers("/desired_state") >= 1
                            and ros.node.count_publishers("/controller/internals") >= 1,
                            60.0, self.nodes.values())
        assert ok, "the three nodes did not come up:\n" + self.logs()
        # The plant's ~/start checks only its own readers. A command published before the
        # controller's writer has matched the plant's reader is lost (volatile), and the plant
        # then waits for it while the controller ignores the republished state of a step it has
        # answered (the stamp tells it apart; a resent command could not be): so, as the
        # launcher does, start once the loop's writers have matched their readers.
        need = {"controller": {"/effort_controller/commands": 1},
                "trajectory": {"/desired_state": 2}}   # the controller and this test
        ok = ros.spin_until(lambda: ros.writers_matched(need), 60.0, self.nodes.values())
        assert ok, "the loop's writers did not match their readers:\n" + self.logs()
        self.step = 0

    def logs(self):
        return "\n".join(f"--- {n}:\n{p.text()[-3000:]}" for n, p in self.nodes.items())

    def internals(self):
        """{stamp ns: record} of every /controller/internals sample received."""
        return {int(round(r["stamp"] * 1e9)): r for r in self.ros.records("/controller/internals")}

    def status(self):
        recs = self.ros.records("/plant/status")
        return recs[-1] if recs else {}

    def inputs(self, ns):
        """The controller's inputs of step ``ns``: (q, qd) from /joint_states and (q_d, qd_d, qdd_d)
        from /desired_state, as the arrays controller_node makes of them."""
        def stamp(m):
            return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        st = [m for m in self.ros.logs["/joint_states"] if stamp(m) == ns]
        de = [m for m in self.ros.logs["/desired_state"] if stamp(m) == ns]
        assert st and de, f"no /joint_states or /desired_state sample of stamp {ns} ns received"
        pt = de[-1].points[0]
        return (np.array(st[-1].position), np.array(st[-1].velocity),
                np.array(pt.positions), np.array(pt.velocities), np.array(pt.accelerations))

    def start(self, timeout=60.0):
        """Start or resume the plant (the first start is refused until its readers are matched)."""
        deadline = time.monotonic() + timeout
        while True:
            # sent again only while no earlier request took effect (the plant's status, which it
            # publishes every 0.1 s, unchanged): a resume sent twice could pass the next pause
            log = self.ros.logs.setdefault("/plant/status", [])

            def last():
                return tuple(log[-1].data) if log else None
            before = last()
            res = self.ros.trigger("/plant/start", may_resend=lambda: last() == before)
            if res.success:
                return
            assert time.monotonic() < deadline, f"/plant/start refused: {res.message}"
            self.ros.spin_for(0.1)

    def run_to(self, t_pause, timeout=60.0):
        """Start or resume the plant; wait until it is paused before the step of ``t_pause``
        and every internals sample up to the previous step has arrived."""
        target = int(round(t_pause / DT))
        deadline = time.monotonic() + timeout
        self.start(timeout)
        want = (target - 1) * 1_000_000

        def there():
            st = self.status()
            return st.get("paused") == 1.0 and st.get("step") == target and want in self.internals()
        ok = self.ros.spin_until(there, max(deadline - time.monotonic(), 1.0), self.nodes.values())
        assert ok, (f"the run did not pause at t = {t_pause} s (status {self.status()}, "
                    f"{len(self.internals())} internals samples)\n" + self.logs())
        self.step = target
        return self.internals()

    def assert_alive(self):
        dead = {n: p.popen.poll() for n, p in self.nodes.items() if p.popen.poll() is not None}
        assert not dead, f"nodes exited: {dead}\n" + self.logs()


def _vec(rec, prefix, n=2):
    return tuple(rec[f"{prefix}{i + 1}"] for i in range(n))


def _phi_h_of(params, rec):
    """Phi_h = R^-1 B^T P x for the errors of ``rec``, in the controller's own arithmetic."""
    from ridc_control.scenario import build_law
    law = build_law(params)
    (k11, k12, k13, k14), (k21, k22, k23, k24) = law._gain_rows
    e1, e2, ed1, ed2 = rec["e1"], rec["e2"], rec["ed1"], rec["ed2"]
    return (k11 * e1 + k12 * e2 + k13 * ed1 + k14 * ed2,
            k21 * e1 + k22 * e2 + k23 * ed1 + k24 * ed2)


INVALID = [
    # (parameter, value, a word the reason must contain)
    ("hinf.r", [2.0, 2.0], "rho"),                 # infeasible H-infinity design with rho2 = 1
    ("kp", [-1.0, 100.0], "kp"),                   # negative gain
    ("kv", [20.0, 2e9], "kv"),                     # out of the declared range
    ("adaptation.l", -5.0, "range"),               # scalar below its range
    ("adaptation.lambda", 2000.0, "lambda"),      # lambda * dt >= 1: unstable update
    ("kp", [float("nan"), 100.0], "finite"),       # NaN in an array
    ("hinf.rho2", float("nan"), "range"),          # NaN scalar
    ("kp", [100.0], "2 entries"),                  # wrong array length
    ("kp", "abc", "type"),                         # wrong type
    ("law", "pid", "law"),                         # unknown law name
    ("no_such_parameter", 1.0, "declared"),       # undeclared
    ("dt", 0.002, "read-only"),                    # read-only
]


def test_parameters_through_services(procs, ros, tmp_path):
    from ridc_control.scenario import load_scenario
    suite = LockstepSuite(procs, ros, tmp_path, law="idc")
    ctrl = load_scenario("study")["controller"]

    # idc: no H-infinity or fuzzy term at all
    rec = suite.run_to(0.1)
    idc = [rec[k] for k in sorted(rec) if k < 100_000_000]
    assert len(idc) == 100, f"expected the 100 internals samples of steps 0..99, got {len(idc)}"
    assert all(_vec(r, "phi_h") == (0.0, 0.0) and _vec(r, "phi_f") == (0.0, 0.0)
               and r["theta_norm"] == 0.0
               for r in idc), "idc must have phi_h = phi_f = 0 and theta = 0"

    # a valid change: law idc -> ffc, in force from the very next step (t = 0.100 s)
    (res,) = ros.set_parameters("controller", {"law": "ffc"})
    assert res.successful, f"law=ffc rejected: {res.reason}"
    assert ros.get_parameters("controller", ["law"]) == {"law": "ffc"}
    rec = suite.run_to(0.2)
    first = rec[100_000_000]
    assert _vec(first, "phi_h") != (0.0, 0.0), (
        f"phi_h still 0 at the first step after law=ffc: {first}")
    assert _vec(first, "phi_h") == _phi_h_of(dict(ctrl, law="ffc"), first), \
        "phi_h of the first ffc step is not R^-1 B^T P x of the study design"
    assert rec[199_000_000]["theta_norm"] > 0.0, "Theta^ does not adapt under ffc"

    # a valid gain change: the next step's phi_h comes from the re-solved design
    (res,) = ros.set_parameters("controller", {"kp": [150.0, 150.0]})
    assert res.successful, f"kp=[150, 150] rejected: {res.reason}"
    assert ros.get_parameters("controller", ["kp"]) == {"kp": [150.0, 150.0]}
    rec = suite.run_to(0.3)
    first = rec[200_000_000]
    new, old = _phi_h_of(dict(ctrl, law="ffc", kp=[150.0, 150.0]),
                         first), _phi_h_of(dict(ctrl, law="ffc"), first)
    assert new != old
    assert _vec(first, "phi_h") == new, (
        f"phi_h {_vec(first, 'phi_h')} is not that of kp = 150 ({new}; old design {old})")

    # invalid values: rejected with a reason, the old value stays, the node keeps stepping
    names = sorted({p for p, _, _ in INVALID if p != "no_such_parameter"})
    before = ros.get_parameters("controller", names)
    for name, value, word in INVALID:
        (res,) = ros.set_parameters("controller", {name: value})
        assert not res.successful, f"{name}={value!r} was accepted"
        assert word.lower() in res.reason.lower(), (
            f"{name}={value!r}: reason {res.reason!r} does not mention {word!r}")
    after = ros.get_parameters("controller", names)
    assert after == before, f"parameters changed by rejected sets: {before} -> {after}"
    assert "no_such_parameter" not in ros.get_parameters("controller", ["no_such_parameter"])
    rec = suite.run_to(0.4)
    seg = [rec[k] for k in sorted(rec) if 300_000_000 <= k < 400_000_000]
    assert len(seg) == 100, (
        f"the controller stopped stepping after the rejected sets ({len(seg)} of 100 steps)")
    assert all(finite(r.values()) for r in seg), "non-finite internals after the rejected sets"
    assert _vec(seg[0], "phi_h") == _phi_h_of(dict(ctrl, law="ffc", kp=[150.0, 150.0]), seg[0]), \
        "a rejected set changed the law in force"

    # ~/reset_adaptation: Theta^ = 0 before the next step, so rho = phi_f = 0 there
    theta_before = rec[399_000_000]["theta_norm"]
    res = ros.trigger("/controller/reset_adaptation")
    assert res.success, res.message
    rec = suite.run_to(0.5)
    first = rec[400_000_000]
    assert first["rho"] == 0.0 and _vec(first, "phi_f") == (0.0, 0.0), (
        f"Theta^ was not zero at the first step after the reset: rho {first['rho']}, "
        f"phi_f {_vec(first, 'phi_f')}")
    # the whole step is that of a law with Theta^ = 0 (theta_norm is reported after the update:
    # one Euler step from zero), bit for bit
    from ridc_control.scenario import build_law
    fresh = build_law(dict(ctrl, law="ffc", kp=[150.0, 150.0])).step(*suite.inputs(400_000_000))
    assert (first["theta_norm"], _vec(first, "tau")) == (fresh.theta_norm, tuple(fresh.tau)), \
        (f"first step after the reset: theta_norm {first['theta_norm']}, tau "
         f"{_vec(first, 'tau')}; a law with "
         f"Theta^ = 0 gives {fresh.theta_norm}, {tuple(fresh.tau)} (before the reset: theta_norm "
         f"{theta_before})")
    assert first["theta_norm"] < theta_before
    assert rec[499_000_000]["theta_norm"] > first["theta_norm"], (
        "Theta^ does not adapt again after the reset")
    suite.assert_alive()


def test_reset_adaptation_survives_a_following_parameter_change(procs, ros, tmp_path):
    """Regression (the bug fixed in commit 4078965): validate() carried Theta^ over from the
    law in force, not from a pending one, so change -> reset -> change before the next step
    brought the pre-reset Theta^ back."""
    suite = LockstepSuite(procs, ros, tmp_path, law="ffc", pauses=[0.2, 0.3])
    rec = suite.run_to(0.2)
    assert rec[199_000_000]["theta_norm"] > 1.0, "Theta^ did not adapt in the first 0.2 s"
    # while the plant is paused (no control step in between): change, reset, change again
    # same fuzzy basis: Theta^ carries over
    (res,) = ros.set_parameters("controller", {"kv": [21.0, 21.0]})
    assert res.successful, res.reason
    assert ros.trigger("/controller/reset_adaptation").success
    (res,) = ros.set_parameters("controller", {"kp": [110.0, 110.0]})
    assert res.successful, res.reason
    rec = suite.run_to(0.3)
    first = rec[200_000_000]
    assert first["rho"] == 0.0, ("Theta^ was reset after the kv change and before the kp "
                                 "change, yet the "
                                 f"first step after them has rho = {first['rho']}: the pre-reset "
                                 "Theta^ came back")
    assert ros.get_parameters("controller",
                              ["kv", "kp"]) == {"kv": [21.0, 21.0], "kp": [110.0, 110.0]}


# --- 3. a scheduled change through the launcher lands on exactly its step --------------------

class _Switched:
    """Offline stand-in for a law change at step ``k_switch``: ``before`` up to it, ``after``
    (freshly built, Theta^ = 0, as controller_node builds it in validate) from it on."""

    def __init__(self, before, after, k_switch):
        self.before, self.after, self.k_switch = before, after, k_switch
        self.name = f"{before.name}->{after.name}"
        self.k = 0

    def step(self, *args):
        law = self.before if self.k < self.k_switch else self.after
        self.k += 1
        return law.step(*args)


def test_scheduled_law_change_is_deterministic_and_exact(node_env, tmp_path):
    from ridc_control.tools.sim import run_one
    from ridc_control.tools.experiment import parse_schedule
    from ridc_control.scenario import (build_law, build_plant, build_trajectory, initial_state,
                                       load_scenario)
    from ridc_control.simulation import simulate
    sets = parse_schedule(["1.0:controller.law=ffc"])
    runs = [_experiment(node_env, tmp_path, f"sched{i}", law="idc", duration=2.0, sets=sets)
            for i in range(2)]
    _assert_same_arrays(runs[0]["arrays"], runs[1]["arrays"],
                        "two runs with the same scheduled change")
    a = runs[0]["arrays"]
    k = int(round(1.0 / DT))
    assert a["q"].shape == (2001, 2)

    # up to t = 1.0 s the run is idc, step for step; from the torque after t = 1.0 s on it is not
    _, idc = run_one("idc", duration=2.0)
    assert _max_abs(a["q"][:k + 1],
                    idc.q[:k + 1]) == 0.0, "the run is not the idc run up to t = 1.0 s"
    assert _max_abs(a["tau"][:k], idc.tau[:k]) == 0.0, "the torques before t = 1.0 s are not idc's"
    assert not np.array_equal(a["tau"][k], idc.tau[k]), (
        f"the torque applied after t = 1.0 s is still idc's ({a['tau'][k]}): "
        "the change did not land at 1.0 s")
    assert _max_abs(a["q"][k + 1:],
                    idc.q[k + 1:]) > 1e-6, "after t = 1.0 s the run still tracks like idc"

    # exactly: idc for steps 0..999, a fresh ffc law (Phi_h, Theta^ = 0) from step 1000 on
    p = load_scenario("study")
    pp, pc = p["plant"], p["controller"]
    switched = simulate(build_plant(pp),
                        _Switched(build_law(pc, name="idc"), build_law(pc, name="ffc"), k),
                        build_trajectory(p["trajectory"]), *initial_state(pp), 2.0, DT)
    dq = _max_abs(a["q"], switched.q)
    assert dq <= 1e-9, f"max |q| difference to an offline idc -> ffc switch at step {k}: {dq:g} rad"
    assert _max_abs(a["tau"], switched.tau[:-1]) <= 1e-9
    late = simulate(build_plant(pp),
                    _Switched(build_law(pc, name="idc"), build_law(pc, name="ffc"), k + 1),
                    build_trajectory(p["trajectory"]), *initial_state(pp), 2.0, DT)
    assert _max_abs(a["q"],
                    late.q) > 1e-9, "the check cannot tell a switch at step 1000 from one at 1001"


# --- 4. bad commands are dropped and counted ---------------------------------------------------

BAD_COMMANDS = [[float("nan"), 0.0], [1.0, -float("inf")], [1.0, 2.0, 3.0]]


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_bad_commands_are_dropped_and_counted(procs, ros, tmp_path, mode):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    params = write_params(tmp_path / "params.yaml", {"plant": {
        "mode": mode, "duration": 0.0, "autostart": True, "expect_subscribers": 1,
                                                               "command_timeout": 60.0}})
    states = ros.subscribe("/joint_states", JointState)
    ros.subscribe("/plant/status", Float64MultiArray)
    pub = ros.publisher("/effort_controller/commands", Float64MultiArray)
    plant = procs.node("plant_node", params)

    def status():
        recs = ros.records("/plant/status")
        return recs[-1] if recs else {}

    def send(values):
        pub.publish(Float64MultiArray(data=[float(v) for v in values]))

    if mode == "lockstep":  # the test is the controller, and there is no trajectory node: start it
        assert ros.spin_until(lambda: pub.get_subscription_count() >= 1, 60.0,
                              [plant]), plant.text()
        assert ros.spin_until(lambda: ros.trigger("/plant/start").success, 30.0,
                              [plant]), plant.text()

    assert ros.spin_until(lambda: states and pub.get_subscription_count() >= 1, 60.0, [plant]), \
        "the plant did not start publishing /joint_states:\n" + plant.text()
    if mode == "realtime":  # a valid command first: the plant must keep it through the bad ones
        send([1.5, -1.5])
        assert ros.spin_until(lambda: tuple(states[-1].effort) == (1.5, -1.5), 10.0, [plant]), \
            f"the valid command was not applied: effort {tuple(states[-1].effort)}"
    for i, bad in enumerate(BAD_COMMANDS, start=1):
        send(bad)
        ok = ros.spin_until(lambda: status().get("dropped_commands") == float(i), 10.0, [plant])
        assert ok, f"command {bad} was not counted as dropped (status {status()})"
    n_before = len(states)
    ros.spin_for(0.3)
    st = status()
    assert st["dropped_commands"] == 3.0, st
    assert plant.popen.poll() is None, "the plant exited after bad commands:\n" + plant.text()
    assert all(finite(list(m.position) + list(m.velocity) + list(m.effort)) for m in states), \
        "non-finite joint state after bad commands"
    if mode == "lockstep":
        # a dropped command does not advance the step: still step 0, only (republished) t = 0
        # samples
        assert st["step"] == 0.0, f"the plant advanced to step {st['step']} on dropped commands"
        assert {(m.header.stamp.sec, m.header.stamp.nanosec) for m in states} == {(0, 0)}
        send([0.5, -0.5])
        assert ros.spin_until(lambda: states[-1].header.stamp.nanosec == 1_000_000, 10.0,
                              [plant]), \
            "a valid command after the bad ones did not advance the plant to step 1"
        assert tuple(states[-1].effort) == (0.5, -0.5)
        assert ros.spin_until(lambda: status().get("step") == 1.0, 5.0)
        assert status()["dropped_commands"] == 3.0
    else:
        assert len(states) > n_before, "the realtime plant stopped publishing after bad commands"
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in states]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps), (
            "joint_states stamps not increasing")
        assert all(tuple(m.effort) == (1.5, -1.5) for m in states[-50:]), \
            "the plant did not keep the last valid command through the bad ones"
    assert "dropped command" in plant.text(), (
        "no warning about the dropped commands in the plant's log")


# --- 5. timeouts -----------------------------------------------------------------------------

def test_lockstep_plant_fails_naming_the_step_when_the_controller_dies(procs, ros, tmp_path):
    suite = LockstepSuite(procs, ros, tmp_path, law="ffc", pauses=(), command_timeout=1.0)
    plant, traj, ctrl = suite.nodes["plant"], suite.nodes["trajectory"], suite.nodes["controller"]
    status = suite.status
    suite.start()
    assert ros.spin_until(lambda: status().get("step", 0) >= 300, 60.0, suite.nodes.values()), \
        f"the loop did not run (status {status()}):\n" + suite.logs()
    os.killpg(ctrl.pid, signal.SIGKILL)
    assert ctrl.wait(10) == -signal.SIGKILL
    killed_at = status()["step"]
    code = None
    end = time.monotonic() + 30.0
    while code is None and time.monotonic() < end:
        ros.spin_for(0.1)
        code = plant.popen.poll()
    assert code is not None, (
        "the lockstep plant kept running 30 s after its controller died (command_timeout 1 s)")
    assert code == 1, f"plant exit status {code}, want 1:\n{plant.text()}"
    m = re.search(r"no valid command for step (\d+) \(t = ([0-9.]+) s\)", plant.text())
    assert m, "the plant's log does not name the step it waited for:\n" + plant.text()
    step = int(m.group(1))
    assert step >= killed_at > 0, (
        f"named step {step}, the run was at step {killed_at} when the controller died")
    assert abs(float(m.group(2)) - step * DT) < 1e-3
    assert status()["step"] == step, (
        f"last /plant/status step {status()['step']} != the step named {step}")
    assert traj.popen.poll() is None, "the trajectory node died with the controller"


def _last_state_step(ros):
    """The step of the latest /joint_states sample received (lockstep stamps are k ms)."""
    msgs = ros.logs.get("/joint_states") or []
    return max((round((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) / 1e6) for m in msgs),
               default=-1)


def test_lockstep_plant_holds_for_its_collector_and_fails_naming_it(procs, ros, tmp_path):
    """ridc_control.collectors through the node: the plant publishes no step more than
    collect_window steps after its collector's last acknowledgement (another node's counts for
    nothing), goes on when one comes, and ends naming the collector after collect_timeout."""
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import TimeReference
    suite = LockstepSuite(procs, ros, tmp_path, law="idc", pauses=(), collectors="ghost",
                          collect_window=50, collect_timeout=8.0)
    plant, status = suite.nodes["plant"], suite.status
    ack = ros.publisher("/plant/collected", TimeReference)
    assert ros.spin_until(lambda: ack.get_subscription_count() >= 1, 30.0, suite.nodes.values())

    def held_at(step):
        assert ros.spin_until(lambda: status().get("step") == step, 30.0, [plant]), (
            f"the plant did not reach step {step} (status {status()}):\n" + suite.logs())
        ros.spin_for(1.0)
        assert status()["step"] == step and _last_state_step(ros) == step - 1, (
            f"held at step {step}? status {status()}, last state {_last_state_step(ros)}")

    suite.start()
    held_at(50)   # nothing acknowledged: steps 0..49 published
    ack.publish(TimeReference(source="someone_else", time_ref=Time(sec=5)))
    ros.spin_for(0.5)
    assert status()["step"] == 50, "another node's acknowledgement moved the plant"
    ack.publish(TimeReference(source="ghost", time_ref=Time(nanosec=100_000_000)))
    held_at(151)   # ghost has step 100: steps up to 150 published
    code = None
    end = time.monotonic() + 40.0
    while code is None and time.monotonic() < end:
        ros.spin_for(0.1)
        code = plant.popen.poll()
    assert code == 1, f"plant exit status {code}, want 1 after collect_timeout:\n{plant.text()}"
    assert re.search(r"step 151 \(t = 0\.151 s\) held for 8 s by the collectors \(ghost at "
                     r"step 100; window 50 steps\)", plant.text()), plant.text()


@pytest.mark.parametrize("stalled", ["launcher", "recorder"])
def test_a_stalled_collector_loses_no_lockstep_sample(procs, tmp_path, stalled):
    """The run's collector (the launcher without a bag, else the recorder) stopped (SIGSTOP) for
    3 s mid-run, as a CPU-starved process is: the plant holds within its window instead of
    running on and overflowing its writers' history, and the run ends with every sample."""
    from sensor_msgs.msg import TimeReference
    from std_msgs.msg import Float64MultiArray
    out = tmp_path / "summary.json"
    cmd = [str(BIN / "ridc-experiment"), "--law", "ffc", "--duration", "10", "--json", str(out),
           "--domain-id", str(procs.domain), "--log-dir", str(tmp_path / "logs")]
    cmd += ["--no-record"] if stalled == "launcher" else ["--bag", str(tmp_path / "bag")]
    name = "ridc_experiment" if stalled == "launcher" else "recorder"
    launcher = procs.start("launcher", cmd, separate_stderr=True)
    watch = RosClient(procs.env, name="ridc_test_watch")
    try:
        watch.subscribe("/plant/status", Float64MultiArray)
        watch.subscribe("/plant/collected", TimeReference)
        # mid-run, and the test's reader matched with the collector's acknowledgements (its
        # discovery may come after the plant's under load)
        assert watch.spin_until(lambda: any(r.get("step", 0) >= 1000
                                            for r in watch.records("/plant/status"))
                                and any(m.source == name
                                        for m in watch.logs.get("/plant/collected", [])),
                                90.0, [launcher]), "the run did not reach step 1000"
        pids = ([launcher.pid] if stalled == "launcher"
                else descendants_of(launcher.pid, "recorder_node"))
        assert len(pids) == 1, pids
        os.kill(pids[0], signal.SIGSTOP)
        try:
            watch.spin_for(3.0)
            after = watch.records("/plant/status")[-1]["step"]
            watch.spin_for(0.5)   # the acknowledgements sent before the stop: all here by now
            acks = [m.time_ref for m in watch.logs["/plant/collected"] if m.source == name]
        finally:
            os.kill(pids[0], signal.SIGCONT)
    finally:
        watch.close()
    # a stopped collector acknowledges nothing more: the plant holds at most the window (500)
    # steps after its last acknowledgement (all of which have arrived here after 3 s)
    assert acks, f"no acknowledgement from {name} on /plant/collected"
    last = max(round((t.sec * 10**9 + t.nanosec) / 1e6) for t in acks)
    assert after <= last + 501 and after < 10000, (
        f"the plant ran on while its collector was stopped: step {after}, the {stalled}'s last "
        f"acknowledgement step {last}")
    assert launcher.wait(120) == 0, launcher.stderr()
    summary = json.loads(out.read_text())
    assert summary["samples"] == 10001 and summary["complete"], (
        f"{summary['samples']} of 10001 samples after the {stalled} was stopped for 3 s")


def test_realtime_plant_without_commands_applies_zero_torque(procs, ros, tmp_path):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    params = write_params(tmp_path / "params.yaml", {"plant": {
        "mode": "realtime", "duration": 0.0, "autostart": True, "expect_subscribers": 1,
        "command_timeout": 1.0}})
    states = ros.subscribe("/joint_states", JointState)
    pub = ros.publisher("/effort_controller/commands", Float64MultiArray)
    plant = procs.node("plant_node", params)
    assert ros.spin_until(lambda: states and pub.get_subscription_count() >= 1, 60.0,
                          [plant]), plant.text()
    n_sent = len(states)
    pub.publish(Float64MultiArray(data=[3.0, -3.0]))
    # applied for command_timeout: some state after it carries it, however late this test spins
    assert ros.spin_until(lambda: any(tuple(m.effort) == (3.0, -3.0) for m in states[n_sent:]),
                          10.0, [plant]), f"the command was not applied: {tuple(states[-1].effort)}"
    # no command from now on: after command_timeout the plant applies zero torque and warns
    assert ros.spin_until(lambda: tuple(states[-1].effort) == (0.0, 0.0), 15.0, [plant]), \
        f"effort {tuple(states[-1].effort)} 15 s after the last command (command_timeout 1 s)"
    n0, t0 = len(states), states[-1].header.stamp
    ros.spin_for(1.0)
    assert plant.popen.poll() is None, (
        "the realtime plant exited without commands:\n" + plant.text())
    late = states[n0:]
    assert len(late) >= 50, (
        f"only {len(late)} /joint_states samples in 1 s without commands (nominal 1000)")
    assert (late[-1].header.stamp.sec, late[-1].header.stamp.nanosec) > (t0.sec, t0.nanosec)
    assert all(tuple(m.effort) == (0.0, 0.0) for m in late), "non-zero torque without commands"
    assert all(finite(list(m.position) + list(m.velocity)) for m in states)
    assert "applying zero torque" in plant.text(), "no warning in the plant's log:\n" + plant.text()


# --- 6. launcher failure handling -----------------------------------------------------------

def _wait_for_step(procs, step, timeout=60.0):
    """Until /plant/status reports ``step`` (the run's progress, not a wall-clock guess)."""
    from std_msgs.msg import Float64MultiArray
    ros = RosClient(procs.env, name="ridc_test_progress")
    try:
        ros.subscribe("/plant/status", Float64MultiArray)
        assert ros.spin_until(lambda: any(r.get("step", 0) >= step
                                          for r in ros.records("/plant/status")), timeout), \
            f"the run did not reach step {step} within {timeout:g} s"
    finally:
        ros.close()


def _start_launcher(procs, tmp_path):
    log_dir = tmp_path / "launch"
    cmd = [str(BIN / "ridc-experiment"), "--law", "ffc", "--duration", "60", "--bag",
           str(tmp_path / "bag"),
           "--domain-id", str(procs.domain), "--log-dir", str(log_dir)]
    launcher = procs.start("launcher", cmd, separate_stderr=True)
    end = time.monotonic() + 60.0
    plant_log = log_dir / "plant.log"
    while time.monotonic() < end and launcher.popen.poll() is None:
        if plant_log.exists() and "run started" in plant_log.read_text(errors="replace"):
            break
        time.sleep(0.1)
    assert launcher.popen.poll() is None, (
        f"the launcher exited early ({launcher.popen.poll()}):\n{launcher.stderr()}")
    assert plant_log.exists() and "run started" in plant_log.read_text(), (
        "the run did not start within 60 s")
    _wait_for_step(procs, 1000)  # mid-run: 1 s of the run done, however loaded the machine
    nodes = {}
    started = NODE_EXES + ("recorder_node",)  # the CLI records by default; no --foxglove here
    for exe in started:
        pids = descendants_of(launcher.pid, exe)
        assert len(pids) == 1, f"{exe}: {len(pids)} processes under the launcher"
        nodes[exe] = pids[0]
    assert sorted(node_processes(procs.domain).values()) == sorted(started)
    return launcher, nodes


def test_launcher_fails_when_the_controller_is_killed(procs, tmp_path):
    launcher, nodes = _start_launcher(procs, tmp_path)
    os.kill(nodes["controller_node"], signal.SIGKILL)
    code = launcher.wait(60)
    assert code is not None, "the launcher kept running 60 s after its controller was killed"
    err = launcher.stderr()
    assert code != 0, f"launcher exit status {code} after the controller was killed:\n{err}"
    assert "controller" in err and "controller_node" in err, (
        f"the launcher's stderr does not name the controller:\n{err}")
    # under `ros2 run` (ros2 on PATH: an activated venv) the launcher's child is ros2 run, which
    # exits with the node's status modulo 256: -9 -> 247
    from ridc_control.runplan import resolve_executable
    status = "247" if resolve_executable("controller_node")[0] == "ros2" else "-9"
    assert f"exited with status {status}" in err, err
    left = node_processes(procs.domain)
    assert not left, f"processes of the run remain after the launcher exited: {left}"
    alive = {exe: pid for exe, pid in nodes.items() if proc_info(pid)
             and proc_info(pid)[2] not in "ZX"}
    assert not alive, f"nodes of the run still alive after the launcher exited: {alive}"


def test_launcher_stops_everything_on_sigint(procs, tmp_path):
    launcher, nodes = _start_launcher(procs, tmp_path)
    os.kill(launcher.pid, signal.SIGINT)
    code = launcher.wait(60)
    assert code is not None, "the launcher kept running 60 s after SIGINT"
    assert code == 130, f"launcher exit status {code} after SIGINT, want 130:\n{launcher.stderr()}"
    assert "interrupted" in launcher.stderr(), launcher.stderr()
    left = node_processes(procs.domain)
    assert not left, f"processes of the run remain after the launcher exited: {left}"
    alive = {exe: pid for exe, pid in nodes.items() if proc_info(pid)
             and proc_info(pid)[2] not in "ZX"}
    assert not alive, f"nodes of the run still alive after the launcher exited: {alive}"


def test_launcher_sigint_while_no_samples_arrive_exits_130(procs, tmp_path):
    """Regression (the bug fixed in commit 4078965): with rclpy's signal handlers in the
    launcher, SIGINT shut the monitor's context down and, when no samples were arriving, the next
    spin raised RCLError: traceback, exit 1, no 'interrupted'. Deterministic with the plant
    stopped."""
    launcher, nodes = _start_launcher(procs, tmp_path)
    plant = nodes["plant_node"]
    os.kill(plant, signal.SIGSTOP)      # the loop stalls: the launcher's monitor sees no samples
    try:
        time.sleep(0.3)
        os.kill(launcher.pid, signal.SIGINT)
        time.sleep(0.5)
    finally:
        os.kill(plant, signal.SIGCONT)
    code = launcher.wait(60)
    assert code is not None, "the launcher kept running 60 s after SIGINT"
    left = node_processes(procs.domain)
    assert not left, f"processes of the run remain after the launcher exited: {left}"
    err = launcher.stderr()
    assert code == 130 and "interrupted" in err, (
        f"launcher exit status {code} after SIGINT (want 130 and 'interrupted'); "
        f"stderr:\n{err[-1500:]}")


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGTERM, signal.SIGQUIT],
                         ids=lambda s: s.name)
def test_launcher_stop_signals_stop_the_suite_and_finish_the_bag(procs, tmp_path, sig):
    """HUP (the terminal closed), TERM (a service manager) and QUIT stop the run as Ctrl-C does, are
    reported by name with 128 + signum, and the bag is finished (rosbags opens it)."""
    from rosbags.highlevel import AnyReader
    launcher, nodes = _start_launcher(procs, tmp_path)
    os.kill(launcher.pid, sig)
    code = launcher.wait(60)
    assert code is not None, f"the launcher kept running 60 s after {sig.name}"
    err = launcher.stderr()
    assert code == 128 + sig, (
        f"launcher exit status {code} after {sig.name}, want {128 + sig}:\n{err}")
    assert f"interrupted ({sig.name})" in err, err
    assert not node_processes(procs.domain), "processes of the run remain after the launcher exited"
    with AnyReader([tmp_path / "bag"]) as reader:
        assert reader.message_count > 1000, reader.message_count


def test_nodes_end_by_themselves_when_the_launcher_is_killed(procs, tmp_path):
    """SIGKILL leaves the launcher no chance to stop anything: the nodes notice (parent death
    signal, or the launcher's pid gone) and stop as on SIGTERM; the recorder finishes its bag."""
    from ridc_control.bag import load_bag
    launcher, nodes = _start_launcher(procs, tmp_path)
    os.kill(launcher.pid, signal.SIGKILL)
    assert launcher.wait(10) == -signal.SIGKILL
    end = time.monotonic() + 15.0   # a few seconds at most; generous for a loaded machine
    while node_processes(procs.domain) and time.monotonic() < end:
        time.sleep(0.1)
    left = node_processes(procs.domain)
    assert not left, f"nodes still running 15 s after their launcher was SIGKILLed: {left}"
    bag = load_bag(tmp_path / "bag", warn=False)
    assert bag.complete, bag.problems


def test_scheduled_changes_of_one_node_apply_atomically(node_env, tmp_path):
    """hinf.r = [2, 2] is infeasible with rho2 = 1 and feasible with rho2 = 4: set one at a time,
    the first is refused; set together (SetParametersAtomically) both are accepted."""
    from ridc_control.tools.experiment import parse_schedule
    s = _experiment(node_env, tmp_path, "atomic", law="ffc", duration=1.0,
                    sets=parse_schedule(["0.5:controller.hinf.r=[2,2]",
                                         "0.5:controller.hinf.rho2=4"]))
    assert s["schedule"] == [{"t": 0.5, "node": "controller",
                              "values": {"hinf.r": [2, 2], "hinf.rho2": 4},
                              "successful": True, "reason": ""}], s["schedule"]


def test_parameter_services_take_ints_and_atomic_sets(procs, ros):
    """Through the parameter services: an int list where doubles are declared is taken
    (``ros2 param set /controller kp '[150, 150]'``); hinf.r = [2, 2] with rho2 = 4 is refused
    by SetParameters (one at a time: r first, with rho2 = 1) and accepted atomically."""
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.parameter import Parameter
    ctrl = procs.node("controller_node", None, "-p", "mode:=lockstep")
    assert ctrl.wait_for_output(r"controller ready", 60.0), ctrl.text()
    (res,) = ros.set_parameters("controller", {"kp": [150, 150]})
    assert res.successful, res.reason
    assert ros.get_parameters("controller", ["kp"])["kp"] == [150.0, 150.0]
    r, rho2 = ros.set_parameters("controller", {"hinf.r": [2.0, 2.0], "hinf.rho2": 4.0})
    assert not r.successful and "infeasible" in r.reason and rho2.successful
    assert ros.get_parameters("controller", ["hinf.r"])["hinf.r"] == [0.0005, 0.0005]
    ros.set_parameters("controller", {"hinf.rho2": 1.0})
    req = SetParametersAtomically.Request(parameters=[Parameter("hinf.r",
                                                                value=[2.0,
                                                                       2.0]).to_parameter_msg(),
                                                      Parameter("hinf.rho2",
                                                                value=4.0).to_parameter_msg()])
    res = ros.call(SetParametersAtomically, "/controller/set_parameters_atomically", req).result
    assert res.successful, res.reason
    assert ros.get_parameters("controller",
                              ["hinf.r", "hinf.rho2"]) == {"hinf.r": [2.0, 2.0], "hinf.rho2": 4.0}


def test_plant_refuses_a_reset_during_a_started_run(procs, ros, tmp_path):
    """A launcher waits for the run it started through ~/start to end: a reset would leave it
    waiting for ever, so the plant refuses it with the reason while such a run is going."""
    params = write_params(tmp_path / "params.yaml", {"plant": {
        "autostart": False, "expect_subscribers": 0, "command_timeout": 60.0, "duration": 0.0}})
    plant = procs.node("plant_node", params)
    assert plant.wait_for_output(r"plant ready", 60.0), plant.text()
    assert ros.trigger("/plant/start").success
    res = ros.trigger("/plant/reset")
    assert not res.success and "refused: a run started by ~/start is in progress" in res.message, (
        res.message)
    assert plant.popen.poll() is None, plant.text()


def test_plant_overflow_ends_with_the_divergence_message(procs, ros, tmp_path):
    """1e300 N m with no torque limit: the default moreau plant stops with 'plant diverged'
    (as rk4 does), not with a traceback."""
    from std_msgs.msg import Float64MultiArray
    plant = procs.node("plant_node", None, "-p", "mode:=realtime", "-p", "expect_subscribers:=0",
                       "-p", "torque_limit:=[0.0,0.0]")
    pub = ros.publisher("/effort_controller/commands", Float64MultiArray)
    assert ros.spin_until(lambda: pub.get_subscription_count() >= 1, 60.0, [plant]), plant.text()
    end = time.monotonic() + 30.0
    while plant.popen.poll() is None and time.monotonic() < end:
        pub.publish(Float64MultiArray(data=[1.0e300, -1.0e300]))
        ros.spin_for(0.05)
    code = plant.wait(10)
    text = plant.text()
    assert code == 1, f"plant exit status {code}:\n{text}"
    assert "plant diverged at t = " in text and "non-finite state" in text, text
    assert "Traceback" not in text, text


# --- 7. executables resolve as ros2 run resolves them --------------------------------------------

def test_executables_resolve_and_start_like_ros2_run(procs, monkeypatch):
    from ament_index_python.packages import get_package_prefix
    from ridc_control.tools.experiment import resolve_executable
    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    prefix = Path(get_package_prefix("ridc_control"))
    assert prefix.resolve() == Path(sys.prefix).resolve(), (
        f"ridc_control's prefix is {prefix}, not the venv")
    started = {}
    for exe in NODE_EXES:
        path = prefix / "lib" / "ridc_control" / exe
        assert path.is_file() and os.access(path, os.X_OK), f"{path} is missing or not executable"
        assert resolve_executable(exe, dict(os.environ, PATH="/usr/bin:/bin")) == [str(path)]
        # idle: the plant does not start a run (no loop, no messages); a SIGINT while messages are
        # being taken is the last test of this file
        extra = ["-p", "autostart:=false"] if exe == "plant_node" else []
        started[exe] = procs.start(exe, [str(path), "--ros-args", "-p", "mode:=lockstep"] + extra)
    for exe, p in started.items():
        m = p.wait_for_output(r"\b\w+ ready\b", 60.0)
        assert m, f"{exe} did not log 'ready' (exit {p.popen.poll()}):\n{p.text()}"
    for exe, p in started.items():
        os.killpg(p.pid, signal.SIGINT)
    for exe, p in started.items():
        code = p.wait(20)
        assert code == 0, f"{exe} exit status {code} after SIGINT, want 0:\n{p.text()}"


# --- 8. realtime smoke test ----------------------------------------------------------------------

def test_realtime_experiment_smoke(node_env, tmp_path):
    from ridc_control.tools.experiment import ExperimentConfig, run_experiment
    domain = int(node_env["ROS_DOMAIN_ID"])
    meter = CpuMeter(domain)
    cfg = ExperimentConfig(law="ffc", mode="realtime", duration=3.0, domain_id=domain,
                           log_dir=str(tmp_path / "rt"), quiet=True)
    try:
        s = run_experiment(cfg, progress=lambda t, total: meter.sample())
    finally:
        left = _no_leftovers(domain)
    assert not left, f"run_experiment left processes behind: {left}"
    assert s["exit_codes"] == {"plant": 0, "trajectory": 0, "controller": 0}, s["exit_codes"]
    for key in ("period_p50_us", "period_p99_us", "period_max_us", "latency_p50_us",
                "latency_p99_us"):
        v = s.get(key)
        assert v is not None and math.isfinite(v) and v > 0, f"{key} = {v!r}"
    assert s["period_p50_us"] <= s["period_p99_us"] <= s["period_max_us"]
    assert all(math.isfinite(x) for x in s["E_p"] + s["tau_max"]), s
    rate = s.get("rate_achieved_hz")
    assert rate is not None and math.isfinite(rate) and rate > 0, f"rate_achieved_hz = {rate!r}"
    # The 1 kHz targets are measured by `ridc-bench realtime`, not asserted here: how fast the
    # loop runs on a shared machine says more about the neighbours than about the loop. What
    # holds under any load: the controller steps on the plant's states, at most one per period
    # of the 1 kHz grid; it stepped from the start of the run to its end; and where it missed
    # periods it counted overruns.
    grid = int(round(3.0 / DT))
    cpu = f"CPU during the run: {meter.report()}"
    assert 2 <= s["control_steps"] <= grid + 1, f"{s['control_steps']} control steps; {cpu}"
    assert rate <= 1.01 / DT, f"rate_achieved_hz = {rate:.1f} above the grid's; {cpu}"
    span = (s["control_steps"] - 1) / rate
    assert span >= 2.5, f"the control steps span {span:.2f} s of the 3 s run; {cpu}"
    if s["control_steps"] < 0.99 * grid:
        assert s["overruns"] > 0, f"{grid - s['control_steps']} periods missed, no overrun counted"


def test_realtime_node_exits_0_on_sigint_while_taking_messages(procs, ros):
    """A node must stop within bounded time of SIGINT whatever arrives, with status 0.

    Two regressions: (1) commit 4078965: a SIGINT landing while HotLoop was inside rclpy's
    take_message raised KeyboardInterrupt inside pybind11's message conversion, which turned it
    into RuntimeError('Unable to convert call argument ...'): traceback, exit 1. (2) HotLoop kept
    taking while a publisher kept pace and never looked at the stop flag: the node did not stop
    until the publisher did (issue 9, item 11). A realtime controller_node is flooded with large
    /joint_states and /desired_state messages faster than it can take them (each takes
    milliseconds to convert, so the node is nearly always inside take_message) and SIGINTed three
    times while the flood goes on; it must exit 0 each time, within 20 s (well under one here;
    the old loop never stopped while the flood lasted)."""
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    pub_d = ros.publisher("/desired_state", JointTrajectory)
    pub_s = ros.publisher("/joint_states", JointState)
    # 20k joint names: converting one message to Python takes about a millisecond; at ~160 kB it
    # still goes through the shared-memory transport, which sends it in a fraction of that
    names = ["j"] * 20_000
    desired = JointTrajectory(joint_names=names, points=[JointTrajectoryPoint(
        positions=[0.0, 0.0], velocities=[0.0, 0.0], accelerations=[0.0, 0.0])])
    state = JointState(name=names, position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
    # published pre-serialized: sending is a copy, taking is a conversion of 100k strings, so the
    # flood outpaces the node (the old loop then never returned to look at its stop flag)
    from rclpy.serialization import serialize_message
    state, desired = serialize_message(state), serialize_message(desired)
    outcomes = []
    for attempt in range(3):
        ctrl = procs.node("controller_node", None, "-p", "mode:=realtime",
                          log_name=f"controller{attempt}.log")
        assert ctrl.wait_for_output(r"controller ready", 60.0), ctrl.text()
        assert ros.spin_until(lambda: pub_d.get_subscription_count() >= 1
                              and pub_s.get_subscription_count() >= 1,
                              30.0, [ctrl]), "no /desired_state or /joint_states reader"
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            pub_s.publish(state)
            pub_d.publish(desired)
        os.killpg(ctrl.pid, signal.SIGINT)
        end = time.monotonic() + 20.0
        while ctrl.popen.poll() is None and time.monotonic() < end:
            pub_s.publish(state)
            pub_d.publish(desired)
        code = ctrl.popen.poll()
        assert code is not None, "controller_node did not exit within 20 s of SIGINT while flooded"
        outcomes.append(code)
        assert code == 0, (
            f"controller_node exited {code} on SIGINT (try {attempt + 1}):\n{ctrl.text()[-2000:]}")
    assert outcomes == [0] * 3
