"""The parameter schema of the node suite: every parameter of every node, once (ROS-free).

Each entry is a :class:`~ridc_control.paramspec.ParamSpec`: node, name, default (its type is
the parameter's type), unit, range or choices, per-joint length, read-only, the description the
node declares, and its roles:

* ``sweep``: ``vary`` (a sweep may draw it per sample), ``batch`` (one value for a whole batch:
  the batched simulator steps its samples with one period, integrator, basis and trajectory
  kind) or ``no`` (a node's own setting, or a URDF arm's, which no batched offline run reads);
* ``launcher``: set by ``ridc-experiment`` itself, so that the nodes agree on it; the value is
  the option that sets it ("" where none does): :func:`launcher_set`;
* ``tune``: a design gain a tuner may move, with the range it searches when a tuning spec
  gives none: :func:`tunable`;
* integer: an ``int`` default (``kind == "int"``); every other number is a double, and an
  integer given for it is taken as that double (:func:`coerce_declared`).

Who reads it: the nodes declare exactly these (``nodes/base_node.descriptor`` builds the ROS
descriptor); ``scenario.load_scenario`` starts each node's parameters from these defaults and
checks every name; ``scenario.validate_node_params`` (``ridc-sim``, ``ridc-experiment``) checks
values as the nodes do, without rclpy; sweeps and tuning read the roles; ``docs/parameters.md``
is generated from it (:mod:`ridc_control.params_doc`).

**The defaults are the study scenario.** A node started bare runs the study, and a scenario
file says where it differs (``paper.yaml``, ``ur5.yaml``; ``load_scenario`` overlays it on
these defaults). ``config/study.yaml`` stays the explicit, commented parameter file a user
copies and edits (``--params-file``), with the reason for each study value beside it. It is
not read for defaults; a test checks that every value in it equals the default here and that
it sets the same parameters as ``paper.yaml``, so that changing one without the other fails.
Generating it instead would drop those reasons or move prose about one scenario into the table.
"""
from __future__ import annotations

import copy
import math

from ridc_sim.hardware import MAX_SEED, VELOCITY_SOURCES
from ridc_sim.plant import INTEGRATORS

from .laws import LAWS
from .paramspec import ParamSpec, SearchRange
from .safety import FAULT_ACTIONS
from .topics import RECORDED
from .trajectories import TRAJECTORIES

__all__ = ["NODES", "SCENARIO_NODES", "SCHEMA", "RT_PRIORITY", "specs", "spec", "defaults",
           "default", "known_parameters", "launcher_set", "coerce_declared", "sweep_role",
           "tunable"]

NODES = ("plant", "controller", "trajectory", "recorder", "foxglove_bridge")
SCENARIO_NODES = ("plant", "controller", "trajectory")   # the nodes a scenario file configures

# SCHED_FIFO priority of each node's threads in realtime mode: the controller and the plant
# (50, ros2_control's controller_manager default) outrank the trajectory, the recorder and the
# launcher's monitor (30), so that the control loop keeps its deadlines under load
RT_PRIORITY = {"plant": 50, "controller": 50, "trajectory": 45, "recorder": 40}


def _maker(node, sweep="no"):
    """A ParamSpec factory for ``node`` whose specs have the sweep role ``sweep`` by default."""
    def p(name, default, description, unit="", **kw):
        kw.setdefault("sweep", sweep)
        return ParamSpec(name, default, description, node=node, unit=unit, **kw)
    return p


def _mode(node, what):
    """The read-only ``mode`` every suite node has; ``what`` says what lockstep means for it."""
    description = f"lockstep ({what}) or realtime (wall clock, fixed rate)"
    return _maker(node)("mode", "lockstep", description, read_only=True,
                        choices=("lockstep", "realtime"), launcher="--mode")


def _dt(node, description, low):
    """The control period, equal in every node (the launcher sets it from ``--rate``)."""
    return _maker(node, "batch")("dt", 1e-3, description, "s", read_only=True, low=low, high=1.0,
                                 launcher="--rate")


def _rt(node):
    """The ``rt.*`` parameters of a node (ros2_control's controller_manager: ``thread_priority``,
    ``cpu_affinity``, ``lock_memory``). Read at start; they take effect in realtime mode only."""
    p = _maker(node)
    return [
        p("rt.priority", RT_PRIORITY[node], "realtime mode: SCHED_FIFO priority of the node's "
          "threads (1-99; 0 = normal scheduling, none of the rt.* set-up)", read_only=True,
          low=0, high=99),
        p("rt.cpu", -1, "realtime mode: CPU to pin the node's threads to; -1 = no pinning",
          read_only=True, low=-1, high=1023),
        p("rt.lock_memory", True, "realtime mode: lock the process's memory (mlockall)",
          read_only=True),
        p("rt.freeze_gc", True, "realtime mode: gc.freeze() after start-up, automatic "
          "collection off; the loop collects between ticks", read_only=True),
        p("rt.all_threads", True, "realtime mode: SCHED_FIFO for every thread of the process "
          "(the middleware's too); false: the loop thread only", read_only=True),
        p("rt.spin_us", 100.0, "realtime mode, with rt.priority > 0: spin (not sleep) this long "
          "before each deadline [us]", "us", read_only=True, low=0.0, high=1e4),
    ]


def _arm(node, prefix, two_link, urdf_text, model, frame):
    """``<prefix>.m1..g``, the analytic two-link arm (``two_link`` = (what, m1, m2, r1, r2)),
    and ``<prefix>.urdf`` with its per-link perturbations: the plant's true arm or the
    controller's nominal model."""
    p = _maker(node, "vary")
    what, m1, m2, r1, r2 = two_link
    return [
        p(f"{prefix}.m1", m1, f"{what} mass of link 1 [kg]", "kg", low=1e-6, high=1e3),
        p(f"{prefix}.m2", m2, f"{what} mass of link 2 [kg]", "kg", low=1e-6, high=1e3),
        p(f"{prefix}.r1", r1, f"{what} length of link 1 [m]", "m", low=1e-6, high=100.0),
        p(f"{prefix}.r2", r2, f"{what} length of link 2 [m]", "m", low=1e-6, high=100.0),
        p(f"{prefix}.g", 9.81, ("nominal " if prefix == "nominal" else "") + "gravity [m/s^2]",
          "m/s^2", low=0.0, high=100.0),
        # the batched simulator runs the two-link arm only: a URDF arm is not swept
        p(f"{prefix}.urdf", "", urdf_text, read_only=True, sweep="no"),
        p(f"{prefix}.mass_scale", [1.0], f"URDF {model}: mass of link i times this (one per "
          "link, or one for all)", low=1e-6, high=1e6, fixed_length=False, sweep="no"),
        p(f"{prefix}.com_shift", [0.0, 0.0, 0.0], f"URDF {model}: centre of mass of link i moved "
          f"by (dx, dy, dz) [m]{frame} (3 per link, or 3 for all)", "m", low=-100.0, high=100.0,
          fixed_length=False, sweep="no"),
        p(f"{prefix}.inertia_scale", [1.0], f"URDF {model}: rotational inertia of link i about "
          "its centre of mass times this", low=1e-6, high=1e6, fixed_length=False, sweep="no"),
    ]


def _plant():
    p = _maker("plant", "vary")
    arm = _arm("plant", "arm", ("true", 2.74, 2.01, 0.115, 0.130),
               "URDF of the true arm (a shipped name such as ur5.urdf, or a path), through "
               "Pinocchio; empty = the analytic two-link arm of arm.m1..r2", "arm",
               " in the link frame")
    return [
        p("scenario", "study", "scenario the defaults came from (informational)", read_only=True,
          sweep="batch"),
        _mode("plant", "simulated time, one period per command, deterministic"),
        *arm,
        # the study's friction and payload: the paper's scaled down so that real actuators can
        # overcome them (README, "Scenarios"); paper.yaml has the paper's own
        p("friction.coulomb", [4.0, 4.0], "Coulomb friction per joint [N m]", "N m",
          low=0.0, high=1e4, per_joint=1),
        p("friction.viscous", [0.5, 0.5], "viscous friction per joint [N m s/rad]", "N m s/rad",
          low=0.0, high=1e4, per_joint=1),
        p("friction.sign", "tanh", "sign model of rk4/euler: tanh or sign",
          choices=("tanh", "sign"), sweep="batch"),
        p("friction.v_scale", 1e-3, "tanh velocity scale v_s [rad/s]", "rad/s",
          low=1e-9, high=10.0),
        p("disturbance.amplitude", [1.0, 1.0], "payload disturbance amplitudes: delta = "
          "[a1 sin t, a2 cos t] [N m]", "N m", low=-1e4, high=1e4, per_joint=1),
        p("disturbance.omega", 1.0, "payload disturbance angular frequency [rad/s]", "rad/s",
          low=0.0, high=1e4),
        p("disturbance.phase", [0.0, math.pi / 2], "payload disturbance phases: delta_i = a_i "
          "sin(omega t + phase_i) [rad] (one per joint)", "rad", low=-1e3, high=1e3, per_joint=1),
        # 20 N m: docs/design_study.md
        p("torque_limit", [20.0, 20.0], "actuator limit per joint [N m]; 0 = none", "N m",
          low=0.0, high=1e6, per_joint=1),
        p("initial.q", [4.0, 4.0], "initial joint positions [rad]", "rad",
          low=-1e3, high=1e3, per_joint=1),
        p("initial.qd", [0.0, 0.0], "initial joint velocities [rad/s]", "rad/s",
          low=-1e3, high=1e3, per_joint=1),
        p("integrator", "moreau", "rk4, euler or moreau (implicit stick-slip friction)",
          choices=INTEGRATORS, sweep="batch"),
        p("substeps", 2, "integrator substeps per plant period", low=1, high=100000,
          sweep="batch"),
        _dt("plant", "control period [s]: one command per period; the plant's own period is "
            "dt / steps_per_command", 1e-6),
        *_hardware(),
        *_plant_run(),
        *_rt("plant"),
        *_diagnostics("plant"),
    ]


def _hardware():
    """The plant's sensor and drives and its periods per command (:mod:`ridc_sim.hardware`;
    README, "The real loop"): what the controller receives and when its command acts. Every
    default is the ideal loop. Fixed at start: the delay lines are sized by them."""
    p = _maker("plant", "vary")
    return [
        p("steps_per_command", 1, "plant periods per control period: the plant integrates this "
          "many periods of dt / steps_per_command under each command, its sensor reading every "
          "one", low=1, high=10000, read_only=True, sweep="batch"),
        p("sensor.delay", 0, "measurement delay [control periods]: joint_states of step k "
          "carry the reading of step k - delay (the first reading before that)", low=0,
          high=10000, read_only=True),
        p("sensor.counts", 0, "encoder counts per revolution: measured positions are rounded to "
          "2 pi / counts; 0 = exact positions", low=0, high=2**40, read_only=True),
        p("sensor.velocity", "true", "measured velocity: true (the arm's q') or difference (the "
          "first-order low-pass of the backward difference of the measured positions)",
          choices=VELOCITY_SOURCES, read_only=True, sweep="batch"),
        p("sensor.velocity_cutoff", 200.0, "cutoff frequency f_c of the velocity filter [Hz]: "
          "w_j = a w_j-1 + (1 - a) (p_j - p_j-1) / T_p, a = exp(-2 pi f_c T_p), T_p the plant "
          "period", "Hz", low=1e-3, high=1e9, read_only=True),
        p("sensor.position_noise", 0.0, "standard deviation of the Gaussian noise on the "
          "measured positions [rad]", "rad", low=0.0, high=1e3, read_only=True),
        p("sensor.velocity_noise", 0.0, "standard deviation of the Gaussian noise on the "
          "measured velocities [rad/s]", "rad/s", low=0.0, high=1e4, read_only=True),
        p("sensor.seed", 0, "seed of the sensor noise: the same seed gives the same noise "
          "offline, batched and through the nodes", low=0, high=MAX_SEED, read_only=True),
        p("actuator.delay", 0, "actuation delay [control periods]: the command of step k is "
          "applied over step k + delay (zero torque before the first)", low=0, high=10000,
          read_only=True),
    ]


def _plant_run():
    """The plant's run control: the node's own settings, no part of an offline run."""
    p = _maker("plant")
    return [
        p("duration", 0.0, "run length [s]; 0 = until stopped", "s", low=0.0, high=1e7,
          launcher="--duration"),
        p("command_timeout", 5.0, "lockstep: seconds to wait for a command before failing; "
          "realtime: seconds without a command before zero torque", "s", low=1e-3, high=1e4),
        p("joint_names", ["joint1", "joint2"], "joint names published in joint_states "
          "(JointState.name)", read_only=True, per_joint=1),
        p("autostart", True, "start when the loop is connected: a controller (reading "
          "joint_states, publishing effort_controller/commands) and, in lockstep, a trajectory "
          "node (reading /clock, publishing the controller's desired_state); otherwise wait for "
          "~/start", launcher=""),
        p("expect_subscribers", 1, "matched joint_states readers needed before starting",
          low=0, high=100, launcher=""),
        p("exit_when_done", False, "end the node (exit status 0) exit_linger seconds after the "
          "run completes, so that a launch file ends with the run", read_only=True),
        p("exit_linger", 1.0, "seconds a finished plant keeps serving before exit_when_done ends "
          "it (the last messages reach their readers)", "s", low=0.0, high=60.0),
        p("start_settle", 1.0, "autostart: seconds the loop must stay connected before the run "
          "starts (time for the other readers, e.g. a recorder, to match their publishers)", "s",
          low=0.0, high=60.0),
        p("wait_report_period", 3.0, "seconds between the messages that say what a waiting plant "
          "waits for", "s", low=0.1, high=1e4),
        p("collectors", "", "lockstep: comma-separated names of the nodes that collect the run "
          "(a recorder, a launcher) and acknowledge on plant/collected the last step taken (its "
          "joint, desired and true states): the plant runs at most collect_window steps "
          "ahead of the slowest, so that none loses samples however starved of CPU; "
          "empty = none", launcher=""),
        p("collect_window", 500, "lockstep: steps the plant may run ahead of its slowest "
          "collector (below the writers' history of 1000 samples, which holds the steps not "
          "yet taken)", low=1, high=900),
        p("collect_timeout", 60.0, "lockstep: seconds a plant held by a collector waits for it "
          "before failing", "s", low=1e-3, high=1e4),
        p("republish_period", 0.5, "lockstep: republish the current state after this many "
          "seconds without a command (readers drop duplicates by stamp)", "s", low=1e-3, high=1e4),
        p("pause_at", [-1.0], "lockstep: simulated times [s] at which the run pauses before "
          "publishing that step, until ~/start is called (deterministic scheduled changes); "
          "negative = none", "s", low=-1.0, high=1e7, fixed_length=False, launcher=""),
        p("epoch", 0.0, "realtime: wall-clock time [s since 1970] of t = 0 (may lie up to a "
          "minute ahead: stepping starts then); 0 = when the run starts", "s",
          low=0.0, high=1e10, launcher=""),
    ]


def _controller():
    p = _maker("controller", "vary")
    nominal = _arm("controller", "nominal", ("nominal", 1.9, 1.2, 0.08, 0.1),
                   "URDF of the nominal model (a shipped name or a path), through Pinocchio; "
                   "empty = the analytic two-link model of nominal.m1..r2", "model", "")
    return [
        p("law", "ffc", "control law", choices=LAWS, sweep="batch", launcher="--law"),
        p("joints", ["joint1", "joint2"], "joint names, in the order of the commands and of the "
          "model's joints; joint_states and desired_state are mapped by name (ros2_control's "
          "joint_state_broadcaster does not promise an order)", read_only=True, per_joint=1,
          sweep="no"),
        _mode("controller", "one step per state sample"),
        _dt("controller", "control period [s]", 1e-5),
        *nominal,
        *_gains(),
        *_controller_node(),
        *_rt("controller"),
    ]


def _gains():
    """The design gains: what a tuner moves (search ranges for a spec that gives none: the
    fair comparison's, config/tuning/fair.yaml, in absolute terms). The study's values are the
    measured choice of docs/design_study.md."""
    p = _maker("controller", "vary")
    return [
        p("kp", [100.0, 100.0], "proportional gains K_p (diagonal) [1/s^2]", "1/s^2",
          low=1e-9, high=1e9, per_joint=1, tune=SearchRange(25.0, 400.0)),
        p("kv", [20.0, 20.0], "derivative gains K_v (diagonal) [1/s]", "1/s",
          low=1e-9, high=1e9, per_joint=1, tune=SearchRange(5.0, 60.0)),
        p("hinf.q", [100000.0, 100000.0, 100.0, 100.0], "diagonal of Q in Eq (28), for the error "
          "state [e; e']", low=1e-12, high=1e12, per_joint=2, tune=SearchRange(1.0, 1e7)),
        p("hinf.r", [0.0005, 0.0005], "diagonal of R in Eq (28); each entry must be < rho2",
          low=1e-12, high=1e12, per_joint=1, tune=SearchRange(5e-5, 5e-3)),
        p("hinf.rho2", 1.0, "H-infinity attenuation level rho^2", low=1e-12, high=1e12,
          tune=SearchRange(1e-3, 10.0)),
        p("fuzzy.basis", "product", "fuzzy bound estimator: product (the paper's full rule grid, "
          "labels^(2n) rules) or per_joint (one bound per joint on (q_i, q_i'), n * labels^2 "
          "rules)", choices=("product", "per_joint"), sweep="batch"),
        p("fuzzy.centres", [-1.0, -0.5, 0.0, 0.5, 1.0], "Gaussian label centres (scaled input "
          "units)", low=-1e6, high=1e6, sweep="batch"),
        p("fuzzy.sigma", 0.2124, "Gaussian label width sigma", low=1e-9, high=1e6, sweep="batch",
          tune=SearchRange(0.05, 1.0)),
        p("fuzzy.input_scale", [1.0, 1.0, 1.0, 1.0], "fuzzy inputs (q1, q1', q2, q2') are "
          "divided by these", low=1e-9, high=1e9, per_joint=2, sweep="batch",
          tune=SearchRange(0.25, 8.0)),
        p("adaptation.lambda", 1.0, "leakage lambda of Eq (26) [1/s]", "1/s",
          low=1e-12, high=1e6, tune=SearchRange(0.01, 50.0)),
        p("adaptation.l", 30000.0, "adaptation gain: L = l I", low=1e-12, high=1e12,
          tune=SearchRange(100.0, 1e6)),
        p("adaptation.eps_f", 1000.0, "tanh smoothing epsilon_f of Eq (25)", low=1e-12, high=1e12,
          tune=SearchRange(1.0, 1e5)),
        # issue 17 item 2: docs/paper.md, "Decisions beyond the paper"
        p("adaptation.theta_max", 0.0, "projection bound on ||Theta^|| [rad/s^2] (Theta^ has the "
          "units of rho): after each Euler step Theta^ is scaled back onto the ball when it "
          "left it; 0 = no projection (the study)", "rad/s^2", low=0.0, high=1e12),
        p("adaptation.anti_windup", False, "no update of Theta^ (leakage included) on a step "
          "whose torque, before the clamp, exceeds torque_limit or the URDF's effort limit on "
          "some joint; needs one of them"),
    ]


def _controller_node():
    """The controller node's own safety and output settings (no part of an offline run): the
    envelope of :mod:`ridc_control.safety`. The defaults leave every study, paper and ur5 run
    unchanged: no reference of theirs comes near the limits, and the clamp is off (the URDF's
    effort limits, which do clamp the ur5 commands, equal the ur5 plant's torque limits)."""
    p = _maker("controller")
    return [
        p("max_position", 1e3, "|q| above this [rad] is an invalid state (a fault), and a "
          "reference beyond it (or beyond the URDF's position limits) is refused", "rad",
          low=1e-3, high=1e9),
        p("max_velocity", 1e4, "|q'| above this [rad/s] is an invalid state (a fault), and a "
          "reference beyond it (or the URDF's velocity limit) is refused", "rad/s",
          low=1e-3, high=1e9),
        p("max_acceleration", 1e6, "a reference acceleration above this [rad/s^2] is refused",
          "rad/s^2", low=1e-3, high=1e12),
        p("state_timeout", 0.05, "realtime: a state or desired sample older than this [s] is "
          "stale: a fault", "s", low=1e-4, high=1e4),
        p("torque_limit", [0.0], "every command is clamped to this [N m] (one per joint, or one "
          "for all; 0 = none) and to the URDF's effort limits", "N m", low=0.0, high=1e6,
          fixed_length=False),
        p("fault_action", "gravity", "the command while in a fault or e-stop: gravity (nominal "
          "G(q) with damping), hold (G(q) and a PD to the position at the fault) or zero",
          choices=FAULT_ACTIONS),
        p("fault_damping", 1.0, "fault_action gravity: joint damping K_d [N m s/rad]",
          "N m s/rad", low=0.0, high=1e6),
        p("fault_hold_kp", 20.0, "fault_action hold: stiffness K_p [N m/rad]", "N m/rad",
          low=0.0, high=1e6),
        p("fault_hold_kd", 2.0, "fault_action hold: damping K_d [N m s/rad]", "N m s/rad",
          low=0.0, high=1e6),
        p("publish_internals", True, "publish /controller/internals every step"),
        p("diagnostics.saturation_warn", 0.5, "WARN when more than this fraction of the steps "
          "of a diagnostics period had their command clamped", low=0.0, high=1.0),
        *_diagnostics("controller"),
    ]


def _diagnostics(node, loop=True):
    """``diagnostics.*``: the /diagnostics period and the loop thresholds of the levels
    (:mod:`ridc_control.diagnostics`; the thresholds of a loop only where the node has one)."""
    p = _maker(node)
    out = [p("diagnostics.period", 1.0, "seconds between two /diagnostics messages (0 = none)",
             "s", low=0.0, high=3600.0, read_only=True)]
    if loop:
        out += [
            p("diagnostics.period_warn", 1.5, "realtime: WARN when the p99 loop period exceeds "
              "this many control periods", low=1.0, high=1e6),
            p("diagnostics.period_error", 3.0, "realtime: ERROR when the p99 loop period "
              "exceeds this many control periods", low=1.0, high=1e6),
            p("diagnostics.overrun_warn", 0.001, "realtime: WARN when more than this fraction "
              "of the steps of a diagnostics period overran", low=0.0, high=1.0),
            p("diagnostics.overrun_error", 0.05, "realtime: ERROR when more than this fraction "
              "of the steps of a diagnostics period overran", low=0.0, high=1.0),
        ]
    return out


def _trajectory():
    p = _maker("trajectory", "vary")
    return [
        p("trajectory", "sine", "desired trajectory", choices=TRAJECTORIES, sweep="batch"),
        _mode("trajectory", "one sample per /clock tick"),
        _dt("trajectory", "sample period [s]: the plant's step in lockstep, the publishing "
            "period in realtime", 1e-5),
        p("epoch", 0.0, "realtime: wall-clock time [s since 1970] of t = 0; 0 = node start", "s",
          low=0.0, high=1e10, sweep="no", launcher=""),
        p("joint_names", ["joint1", "joint2"], "joint names in the message", per_joint=1,
          sweep="no"),
        p("sine.amplitude", [1.0, 1.0], "sine amplitudes [rad]", "rad", low=-1e3, high=1e3,
          per_joint=1),
        p("sine.omega", [1.0, 1.0], "sine angular frequencies [rad/s]", "rad/s",
          low=1e-9, high=1e4, per_joint=1),
        p("sine.phase", [0.0, math.pi / 2], "sine phases [rad]", "rad", low=-1e3, high=1e3,
          per_joint=1),
        p("sine.offset", [0.0, 0.0], "sine offsets [rad]", "rad", low=-1e3, high=1e3,
          per_joint=1),
        p("circle.center", [0.12, 0.08], "circle centre (x, y) [m]", "m", low=-1e3, high=1e3),
        p("circle.radius", 0.05, "circle radius [m]", "m", low=1e-9, high=1e3),
        p("circle.omega", 1.0, "angular rate on the circle [rad/s]", "rad/s", low=1e-9, high=1e4),
        p("circle.link_lengths", [0.115, 0.130], "link lengths for the inverse kinematics [m]",
          "m", low=1e-9, high=1e3),
        p("circle.elbow", 1.0, "elbow branch: +1 or -1", low=-1.0, high=1.0),
        p("quintic.start", [0.0, 0.0], "start joint positions [rad]", "rad", low=-1e3, high=1e3,
          per_joint=1),
        p("quintic.goal", [1.0, -1.0], "goal joint positions [rad]", "rad", low=-1e3, high=1e3,
          per_joint=1),
        p("quintic.move_time", 5.0, "duration of the move [s]", "s", low=1e-6, high=1e6),
        *_rt("trajectory"),
        *_diagnostics("trajectory"),
    ]


def _recorder():
    """The recorder's parameters, all read-only (it is configured once, at start)."""
    def p(name, default, description, unit="", **kw):
        return _maker("recorder")(name, default, description, unit, read_only=True, **kw)
    return [
        p("bag", "", "output bag directory (created; must not exist or be empty); default "
          "rosbag2_<date>-<time> in the working directory"),
        p("topics", list(RECORDED), "topics to record; types of topics not in the node suite "
          "are discovered from the graph", fixed_length=False),
        p("metadata_json", "", "JSON object of str -> str stored in the bag (MCAP metadata "
          "record 'ridc_control')"),
        p("qos_depth", 10000, "history depth of the (reliable) subscriptions", low=1,
          high=1_000_000),
        p("flush_period", 0.5, "s, longest time recorded data stays in memory before it is "
          "written to the file", "s", low=0.01, high=1.0),
        p("poll_period", 0.02, "s, how often the subscriptions are drained", "s",
          low=0.001, high=0.1),
        p("tf_rate", 0.0, "Hz, /tf at most this often in the joint states' stamps (once "
          "robot_description is received); 0 = every joint-state sample", "Hz",
          low=0.0, high=1e4),
        p("rt.priority", RT_PRIORITY["recorder"], "SCHED_FIFO priority of the recorder's "
          "threads (1-99; 0 = normal scheduling): below the controller and the plant (50), "
          "above CPU-bound work, so that it keeps up under load", low=0, high=99),
        p("rt.cpu", -1, "CPU to pin the recorder's threads to; -1 = no pinning",
          low=-1, high=1023),
        *_diagnostics("recorder", loop=False),
    ]


def _foxglove_bridge():
    """The live view's parameters, all read-only (``foxglove_bridge_node``, optional)."""
    def p(name, default, description, unit="", **kw):
        return _maker("foxglove_bridge")(name, default, description, unit, read_only=True, **kw)
    bridged = [t for t in RECORDED if t not in ("/clock", "/parameter_events")]
    return [
        p("host", "127.0.0.1", "address the Foxglove WebSocket server binds to; 127.0.0.1: "
          "this machine only (the project's network rule; anything else exposes the suite)"),
        p("port", 8765, "TCP port of the WebSocket server; 0 = any free port (logged)",
          low=0, high=65535),
        p("topics", bridged, "topics to bridge (relative names are in the "
          "node's namespace); types of topics not in the node suite are discovered from the "
          "graph", fixed_length=False),
        p("rate", 50.0, "Hz, the suite's 1 kHz streams are forwarded at most this often (their "
          "newest sample), /tf with them; other topics message by message", "Hz",
          low=0.1, high=1e4),
    ]


#: ``{node: {name: ParamSpec}}``, each node's parameters in declaration order (the order
#: matters: a tie in :func:`~ridc_control.paramspec.joint_count_reason` goes to the first)
SCHEMA = {node: {s.name: s for s in make()} for node, make in
          (("plant", _plant), ("controller", _controller), ("trajectory", _trajectory),
           ("recorder", _recorder), ("foxglove_bridge", _foxglove_bridge))}


def _node(node) -> dict:
    try:
        return SCHEMA[node]
    except KeyError:
        raise ValueError(f"unknown node {node!r}; the nodes are {', '.join(NODES)}") from None


def specs(node) -> list:
    """The parameters ``node`` declares, in declaration order (a list of ParamSpec)."""
    return list(_node(node).values())


def spec(node, name) -> ParamSpec:
    """The ParamSpec of ``node``'s parameter ``name`` (KeyError if it has none)."""
    return _node(node)[name]


def default(node, name):
    """The default of one parameter (a copy: lists may be changed by the caller)."""
    return copy.deepcopy(spec(node, name).default)


def defaults(node) -> dict:
    """``{name: default}`` of every parameter of ``node`` (copies), in declaration order."""
    return {name: copy.deepcopy(s.default) for name, s in _node(node).items()}


def known_parameters(nodes=SCENARIO_NODES) -> dict:
    """``{node: set of parameter names}`` (by default of the nodes a scenario file configures),
    for :func:`ridc_control.scenario.load_scenario`'s name check."""
    return {node: set(_node(node)) for node in nodes}


def launcher_set(node) -> dict:
    """``{name: option}`` of the parameters of ``node`` that ``ridc-experiment`` sets itself,
    with the option that sets each ("" where none does: the launcher decides it alone)."""
    return {name: s.launcher for name, s in _node(node).items() if s.launcher is not None}


def coerce_declared(node, flat: dict) -> dict:
    """``flat`` (``{name: value}``) with each declared parameter's value as its declared type:
    an integer where a double is declared becomes that double (YAML reads ``100`` as an int);
    ints stay ints where an int is declared. Names ``node`` does not declare pass unchanged,
    and so does a value that cannot be coerced (the node's own check names it)."""
    known = _node(node)
    out = {}
    for name, value in flat.items():
        s = known.get(name)
        try:
            out[name] = value if s is None else s.coerce(value)
        except ValueError:
            out[name] = value
    return out


def sweep_role(key):
    """The sweep role of ``node.name`` (:data:`~ridc_control.paramspec.SWEEP_ROLES`), or None
    where no such parameter exists."""
    node, _, name = str(key).partition(".")
    s = SCHEMA.get(node, {}).get(name)
    return None if s is None else s.sweep


def tunable() -> dict:
    """``{node.name: SearchRange}`` of the design gains a tuner may move, in schema order."""
    return {s.key: s.tune for node in NODES for s in SCHEMA[node].values() if s.tune is not None}
