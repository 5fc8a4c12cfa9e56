"""The four control laws (ridc_control.laws) against their definitions in docs/paper.md."""
import math
import types

import numpy as np
import pytest
import scipy.linalg

from ridc_control.fuzzy import FuzzyBasis
from ridc_control.hinf import design_hinf, error_dynamics
from ridc_control.laws import LAWS, ControlLaw, LawParameterError, make_law
from ridc_control.trajectories import SineTrajectory
from ridc_sim.arm import TwoLinkArm, TwoLinkParams
from ridc_sim.friction import Friction
from ridc_sim.plant import Plant

TRUE = dict(m1=2.74, m2=2.01, r1=0.115, r2=0.130, g=9.81)
NOMINAL = dict(m1=1.9, m2=1.2, r1=0.08, r2=0.1, g=9.81)
KP, KV = np.array([100.0, 100.0]), np.array([20.0, 20.0])


@pytest.fixture(scope="module")
def nominal():
    return TwoLinkArm(TwoLinkParams(**NOMINAL))


@pytest.fixture(scope="module")
def design():
    return design_hinf(KP, KV, [1e5, 1e5, 100.0, 100.0], [0.002, 0.002], 1.0)


@pytest.fixture(scope="module")
def coupled_design():
    """A design whose Q couples the joints (every scenario's Q is diagonal per joint, where
    half of B^T P is zero): every entry of B^T P is non-zero, so a law that reads one of them
    from the wrong place, or drops it, departs from the definition."""
    Q = np.diag([1e5, 5e4, 100.0, 200.0])
    Q[0, 1] = Q[1, 0] = 2e4
    Q[2, 3] = Q[3, 2] = 40.0
    Q[0, 3] = Q[3, 0] = 500.0
    d = design_hinf(KP, KV, Q, [0.002, 0.002], 1.0)
    assert np.all(d.bt_p != 0)
    return d


@pytest.fixture(scope="module")
def basis():
    return FuzzyBasis(4, (-1.0, -0.5, 0.0, 0.5, 1.0), 0.2124)


def _law(name, model, design, basis, generic=False, L=1000.0, lam=0.5, eps_f=5.0, dt=1e-3,
         basis_kind="product"):
    law = ControlLaw(name, model, KP, KV, dt, design=design, basis=basis, lam=lam, L=L, eps_f=eps_f,
                     basis_kind=basis_kind)
    if generic:
        law._two_link = False  # force the generic numpy path
    return law


def _random_states(seed, count):
    rng = np.random.default_rng(seed)
    for k in range(count):
        spread = 5.0 if k % 3 == 0 else 1.0  # also far outside the fuzzy universe (q = 4 rad start)
        yield (rng.uniform(-spread, spread, 2), rng.uniform(-3, 3, 2), rng.uniform(-1, 1, 2),
               rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2))


# --- exact model: the error obeys e'' + Kv e' + Kp e = 0 -------------------------------------

def _idc_error_run(dt, duration=0.6):
    arm = TwoLinkArm(TwoLinkParams(**TRUE))
    law = ControlLaw("idc", arm, KP, KV, dt)  # nominal = true model
    plant = Plant(arm, Friction(0.0, 0.0), None, torque_limit=None, integrator="rk4", substeps=1)
    traj = SineTrajectory()
    A, _ = error_dynamics(KP, KV)
    qd0, vd0, _ = traj(0.0)
    q, v = qd0 - np.array([0.3, -0.2]), vd0 - np.array([-0.5, 1.0])
    x0 = np.concatenate([qd0 - q, vd0 - v])
    n = int(round(duration / dt))
    check_every = int(round(0.01 / dt))
    worst = 0.0
    for k in range(n + 1):
        t = k * dt
        qdes, vdes, ades = traj(t)
        if k % check_every == 0:
            x = np.concatenate([qdes - q, vdes - v])
            worst = max(worst, np.abs(x - scipy.linalg.expm(A * t) @ x0).max())
        if k == n:
            break
        tau = law.step(q, v, qdes, vdes, ades).tau
        q, v, _ = plant.step(q, v, tau, t, dt)
    return worst, np.abs(x0).max()


def test_idc_exact_model_gives_linear_error_dynamics():
    """With nominal = true, no friction/disturbance/limit, only the zero-order hold of tau over
    each period separates the error from expm(A t) x0: an O(dt) deviation (the held command lags
    the continuous one by dt/2 on average). So the deviation is a few dt |x0| and halves with dt."""
    err_fine, x0 = _idc_error_run(1e-4)
    err_coarse, _ = _idc_error_run(2e-4)
    assert err_fine < 10.0 * 1e-4 * x0
    assert 1.6 < err_coarse / err_fine < 2.4


# --- fast two-link path == generic numpy path ----------------------------------------------------

@pytest.mark.parametrize("name", LAWS)
@pytest.mark.parametrize("uniform_L, kind", [(True, "product"), (False, "product"),
                                             (True, "per_joint")])
def test_fast_path_equals_generic_path(name, nominal, design, basis, uniform_L, kind):
    L = 1000.0 if uniform_L else np.linspace(500.0, 1500.0, basis.size)
    fast = _law(name, nominal, design, basis, L=L, basis_kind=kind)
    generic = _law(name, nominal, design, basis, generic=True, L=L, basis_kind=kind)
    assert fast._two_link and not generic._two_link
    for q, v, qd_, vd, ad in _random_states(1, 40):
        a = fast.step(q, v, qd_, vd, ad)
        b = generic.step(q, v, qd_, vd, ad)
        scale = 1.0 + np.abs(a.tau).max()
        np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=1e-12 * scale)
        for field in ("e", "ed", "phi_h", "phi_f"):
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=1e-12, atol=1e-12)
        assert a.rho == pytest.approx(b.rho, rel=1e-12, abs=1e-12)
        assert a.theta_norm == pytest.approx(b.theta_norm, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(fast.theta, generic.theta, rtol=1e-12, atol=1e-12
                                   * (1 + np.abs(fast.theta).max(initial=0.0)))
    if name != "idc":
        assert fast.theta_norm() > 0


# --- the laws against their definitions ------------------------------------------------------

def _reference(name, model, design, basis, theta, q, v, qd_, vd, ad, eps_f, lam, L, dt):
    """tau and the next Theta from the docs/paper.md definitions, written out independently."""
    at_desired = name == "ffc"
    use_h = name in ("ffc", "fbc")
    use_f = name in ("afc", "ffc", "fbc")
    e, ed = qd_ - q, vd - v
    x = np.concatenate([e, ed])
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    s = B.T @ design.P @ x
    phi = np.zeros(2)
    if use_h:
        phi = phi + np.linalg.solve(design.R, s)
    theta_next = theta
    if use_f:
        zq, zv = (qd_, vd) if at_desired else (q, v)
        z = np.array([zq[0], zv[0], zq[1], zv[1]])
        xi = basis(z)
        rho = theta @ xi
        phi = phi + rho * np.tanh(rho * s / eps_f)
        theta_next = theta + dt * (-lam * theta + L * xi * np.linalg.norm(s))
    aq, av = (qd_, vd) if at_desired else (q, v)
    tau = model.inverse_dynamics(aq, av, ad + KV * ed + KP * e + phi)
    return tau, theta_next


@pytest.mark.parametrize("name", LAWS)
@pytest.mark.parametrize("generic", [False, True])
@pytest.mark.parametrize("coupled", [False, True])
def test_law_matches_definition(name, nominal, design, coupled_design, basis, generic, coupled):
    design = coupled_design if coupled else design
    law = _law(name, nominal, design, basis, generic=generic)
    theta = np.zeros(basis.size)
    for q, v, qd_, vd, ad in _random_states(2, 25):
        tau_ref, theta_next = _reference(name, nominal, design, basis, theta, q, v, qd_, vd, ad,
                                         eps_f=5.0, lam=0.5, L=1000.0, dt=1e-3)
        out = law.step(q, v, qd_, vd, ad)
        np.testing.assert_allclose(out.tau, tau_ref, rtol=1e-9, atol=1e-9)
        theta = theta_next
        if name != "idc":
            np.testing.assert_allclose(law.theta, theta, rtol=1e-9, atol=1e-12)


def test_ffc_model_at_desired_fbc_at_measured(nominal, design, basis):
    rng = np.random.default_rng(3)
    qd_, vd, ad = np.array([0.4, -0.3]), np.array([0.2, 0.5]), np.array([-0.1, 0.3])
    # 1) on the desired trajectory (q = q_d, q' = q'_d) both laws use the same model point: equal
    ffc, fbc = _law("ffc", nominal, design, basis), _law("fbc", nominal, design, basis)
    for _ in range(5):
        a, b = ffc.step(qd_, vd, qd_, vd, ad), fbc.step(qd_, vd, qd_, vd, ad)
        np.testing.assert_allclose(a.tau, b.tau, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(a.tau, nominal.inverse_dynamics(qd_, vd, ad), rtol=1e-12,
                                   atol=1e-12)
    # 2) off the trajectory, with Theta = 0 (so Phi_f = 0 and both have the same acceleration
    # command),
    # ffc is D(q_d) a + H(q_d, q'_d) and fbc is D(q) a + H(q, q')
    ffc, fbc = _law("ffc", nominal, design, basis), _law("fbc", nominal, design, basis)
    q, v = qd_ + rng.uniform(-0.5, 0.5, 2), vd + rng.uniform(-0.5, 0.5, 2)
    a, b = ffc.step(q, v, qd_, vd, ad), fbc.step(q, v, qd_, vd, ad)
    acc = ad + KV * (vd - v) + KP * (qd_ - q) + np.asarray(a.phi_h)
    np.testing.assert_allclose(a.phi_h, b.phi_h, rtol=1e-14)
    np.testing.assert_array_equal(a.phi_f, [0.0, 0.0])
    np.testing.assert_allclose(a.tau, nominal.inverse_dynamics(qd_, vd, acc), rtol=1e-12)
    np.testing.assert_allclose(b.tau, nominal.inverse_dynamics(q, v, acc), rtol=1e-12)
    assert np.abs(a.tau - b.tau).max() > 1e-3
    # 3) the fuzzy inputs follow the same choice: ffc's rho depends on (q_d, q'_d) only
    ffc2 = _law("ffc", nominal, design, basis)
    ffc2.step(q, v, qd_, vd, ad)
    r1 = ffc.step(q, v, qd_, vd, ad).rho
    r2 = ffc2.step(q + 0.3, v - 0.2, qd_, vd, ad).rho
    assert r1 == pytest.approx(r2, rel=1e-12)
    fbc2 = _law("fbc", nominal, design, basis)
    fbc2.step(q, v, qd_, vd, ad)
    assert fbc.step(q, v, qd_, vd,
                    ad).rho != pytest.approx(fbc2.step(q + 0.3, v - 0.2, qd_, vd, ad).rho, rel=1e-6)


def test_afc_has_no_hinf_term_idc_no_compensation(nominal, design, basis):
    afc, idc = _law("afc", nominal, design, basis), _law("idc", nominal, design, basis)
    for q, v, qd_, vd, ad in _random_states(4, 10):
        a, i = afc.step(q, v, qd_, vd, ad), idc.step(q, v, qd_, vd, ad)
        np.testing.assert_array_equal(a.phi_h, [0.0, 0.0])
        np.testing.assert_array_equal(i.phi_h, [0.0, 0.0])
        np.testing.assert_array_equal(i.phi_f, [0.0, 0.0])
        assert i.rho == 0.0
        acc = ad + KV * (vd - v) + KP * (qd_ - q)
        np.testing.assert_allclose(i.tau, nominal.inverse_dynamics(q, v, acc), rtol=1e-12,
                                   atol=1e-12)


@pytest.mark.parametrize("name", LAWS)
def test_theta_zero_for_idc_grows_otherwise_and_reset(name, nominal, design, basis):
    law = _law(name, nominal, design, basis)
    assert law.theta_norm() == 0.0
    norms = []
    for q, v, qd_, vd, ad in _random_states(5, 20):
        norms.append(law.step(q, v, qd_, vd, ad).theta_norm)
    if name == "idc":
        assert law.theta.size == 0 or not law.theta.any()
        assert all(n == 0.0 for n in norms)
    else:
        assert norms[0] > 0
        assert norms[-1] > norms[0]
        assert np.all(law.theta >= 0)  # L > 0, xi >= 0, ||s|| >= 0 and Theta(0) = 0
    law.reset()
    assert law.theta_norm() == 0.0
    assert not law.theta.any()
    assert law.steps == 0


# --- parameter validation ----------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    (dict(kp=[-100.0, 100.0]), "kp must be finite and > 0"),
    (dict(kv=[20.0, 0.0]), "kv must be finite and > 0"),
    (dict(kp=[100.0, 100.0, 100.0]), "kp must have 2 entries"),
    (dict(kv=np.ones((2, 2))), "kv must have 2 entries"),
    (dict(kp=[float("nan"), 100.0]), "kp must be finite"),
    (dict(dt=float("nan")), "dt must be a finite number > 0"),
    (dict(dt=0.0), "dt must be a finite number > 0"),
    (dict(lam=1000.0), r"lambda \* dt = 1 must be < 1.*lower lambda"),
    (dict(lam=2000.0), r"lambda \* dt = 2 must be < 1"),
    (dict(lam=-0.1), "lambda must be a finite number > 0"),
    (dict(eps_f=0.0), "eps_f must be a finite number > 0"),
    (dict(L=-1.0), "L must be > 0"),
    (dict(L=np.ones(7)), "L must be > 0"),
    (dict(name="pid"), "law must be one of"),
])
def test_bad_parameters_refused(nominal, design, basis, kwargs, match):
    args = dict(name="fbc", model=nominal, kp=KP, kv=KV, dt=1e-3, design=design, basis=basis,
                lam=0.5, L=1000.0, eps_f=5.0)
    args.update(kwargs)
    with pytest.raises(LawParameterError, match=match):
        ControlLaw(**args)


@pytest.mark.parametrize("name", ["afc", "ffc", "fbc"])
def test_missing_design_or_basis_refused(name, nominal, design, basis):
    with pytest.raises(LawParameterError, match="needs an H-infinity design"):
        ControlLaw(name, nominal, KP, KV, 1e-3, design=None, basis=basis)
    with pytest.raises(LawParameterError, match="needs a fuzzy basis"):
        ControlLaw(name, nominal, KP, KV, 1e-3, design=design, basis=None)
    with pytest.raises(LawParameterError, match="needs 4"):
        ControlLaw(name, nominal, KP, KV, 1e-3, design=design, basis=FuzzyBasis(3))


def test_idc_needs_neither_design_nor_basis(nominal):
    law = ControlLaw("idc", nominal, KP, KV, 1e-3)
    out = law.step(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(out.tau, nominal.gravity(np.zeros(2)), rtol=1e-14)


def test_make_law_passes_parameters(nominal, design, basis):
    law = make_law("ffc", nominal, {"kp": [50.0, 60.0], "kv": [10.0, 12.0]}, 2e-3, design=design,
                   basis=basis,
                   adaptation={"lam": 0.2, "L": 7.0, "eps_f": 0.3})
    np.testing.assert_array_equal(law.kp, [50.0, 60.0])
    np.testing.assert_array_equal(law.kv, [10.0, 12.0])
    assert (law.dt, law.lam, law.eps_f) == (2e-3, 0.2, 0.3)
    np.testing.assert_array_equal(law.estimator.L, np.full(basis.size, 7.0))
    assert math.isclose(law.estimator.dt, 2e-3)


def test_gains_may_be_one_number_for_every_joint(nominal):
    law = ControlLaw("idc", nominal, 100.0, 20.0, 1e-3)
    np.testing.assert_array_equal(law.kp, [100.0, 100.0])
    np.testing.assert_array_equal(law.kv, [20.0, 20.0])


def test_lambda_dt_just_below_one_is_accepted(nominal, design, basis):
    law = ControlLaw("fbc", nominal, KP, KV, 1e-3, design=design, basis=basis, lam=999.0)
    assert law.lam * law.dt < 1.0


def test_the_product_grid_is_refused_above_its_rule_limit(nominal, design):
    """18 labels on 4 inputs: 18^4 = 104976 rules > MAX_PRODUCT_RULES (per_joint is proposed);
    17 labels (83521 rules) are taken."""
    assert 17 ** 4 <= ControlLaw.MAX_PRODUCT_RULES < 18 ** 4
    big = FuzzyBasis(4, np.linspace(-1.0, 1.0, 18), 0.1)
    refusal = r"18\^4 = 104976 rules .*set fuzzy.basis: per_joint \(2 x 324 rules\)$"
    with pytest.raises(LawParameterError, match=refusal):
        ControlLaw("fbc", nominal, KP, KV, 1e-3, design=design, basis=big)
    ok = ControlLaw("fbc", nominal, KP, KV, 1e-3, design=design,
                    basis=FuzzyBasis(4, np.linspace(-1.0, 1.0, 17), 0.1))
    assert ok.estimator.basis.size == 17 ** 4


@pytest.mark.parametrize("name", LAWS)
def test_a_two_link_law_steps_the_compiled_kernel(name, nominal, design, basis):
    """ControlLaw.step of the two-link arm is law_kernels' step, bit for bit (the one the fused
    and batched loops and the nodes run), not the generic numpy path."""
    from ridc_control.law_kernels import LAW_OUT_SIZE, law_step_arrays
    law, twin = _law(name, nominal, design, basis), _law(name, nominal, design, basis)
    est_pack = twin.estimator._pack if twin.estimator is not None else np.zeros(1)
    est_state = twin.estimator._state if twin.estimator is not None else np.zeros(1)
    for q, v, qd_, vd, ad in _random_states(2, 30):
        got = law.step(q, v, qd_, vd, ad)
        out = np.empty(LAW_OUT_SIZE)
        law_step_arrays(twin._pack, est_pack, est_state, q, v, qd_, vd, ad, out)
        assert np.array_equal(got.tau, out[0:2]) and got.theta_norm == out[11], (got, out)


@pytest.mark.parametrize("n_inputs", [5, 8])
def test_a_three_joint_law_needs_six_fuzzy_inputs(n_inputs, design):
    """2n inputs for n joints (q and q' per joint): for three joints, 5 (2 + n) and 8 (2^n) are
    refused with the number it needs (the check comes before the model is used: a stand-in)."""
    three_joints = types.SimpleNamespace(n=3)
    with pytest.raises(LawParameterError, match=rf"has {n_inputs} inputs; law 'fbc' needs 6 "):
        ControlLaw("fbc", three_joints, 100.0, 20.0, 1e-3, design=design,
                   basis=FuzzyBasis(n_inputs))


def test_the_law_s_own_defaults_are_the_paper_s_design_constants():
    """ControlLaw and make_law without adaptation settings use the paper's lambda, L and eps_f
    (config/paper.yaml); given ones are taken as they are."""
    import yaml
    from conftest import ROOT
    paper = yaml.safe_load((ROOT / "config" / "paper.yaml").read_text())
    adaptation = paper["controller"]["ros__parameters"]["adaptation"]
    model = TwoLinkArm(TwoLinkParams(**NOMINAL))
    design = design_hinf([100.0, 100.0], [20.0, 20.0], np.diag([10.0] * 4), np.diag([0.05] * 2),
                         1.0)
    basis = FuzzyBasis()
    for law in (ControlLaw("ffc", model, [100.0, 100.0], [20.0, 20.0], 1e-3, design=design,
                           basis=basis),
                make_law("ffc", model, {"kp": [100.0, 100.0], "kv": [20.0, 20.0]}, 1e-3,
                         design=design, basis=basis)):
        assert law.lam == adaptation["lambda"]
        assert np.all(law.estimator.L == adaptation["l"])
        assert law.eps_f == adaptation["eps_f"]
    given = make_law("ffc", model, {"kp": [100.0, 100.0], "kv": [20.0, 20.0]}, 1e-3,
                     design=design, basis=basis, adaptation={"lam": 0.5, "L": 7.0, "eps_f": 2.0})
    assert (given.lam, given.eps_f) == (0.5, 2.0) and np.all(given.estimator.L == 7.0)
