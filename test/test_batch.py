"""The batched simulator (ridc_control.batch) against B single runs of today's simulator."""
import math

import numpy as np
import pytest

from ridc_control.batch import METRIC_FIELDS, run_single, simulate_batch
from ridc_control.laws import LAWS
from ridc_control.scenario import load_scenario
from ridc_sim.batch_plant import coulomb_step_batch, libm_tanh
from ridc_sim.friction import _coulomb_step_2

DURATION = 1.0  # s: past the steady-window start of the faster trajectories below


def _samples(integrator, count=3, seed=0):
    """Random arms around the study: true masses/lengths, friction, payload, start, trajectory,
    torque limit and gains all vary; sample 0 keeps the study's [sin t, cos t] (the paper form)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        plant = {"integrator": integrator, "substeps": 2 if integrator == "moreau" else 10,
                 "arm.m1": 2.74 * rng.uniform(0.8, 1.2), "arm.m2": 2.01 * rng.uniform(0.8, 1.2),
                 "arm.r1": 0.115 * rng.uniform(0.8, 1.2), "arm.r2": 0.130 * rng.uniform(0.8, 1.2),
                 "friction.coulomb": (4.0 * rng.uniform(0.25, 2.0, 2)).tolist(),
                 "friction.viscous": [0.5 * rng.uniform(0.25, 2.0)] * 2,
                 "disturbance.amplitude": (rng.uniform(0.0, 2.0, 2)).tolist(),
                 "initial.q": rng.uniform(-4.0, 4.0, 2).tolist(),
                 "initial.qd": rng.uniform(-1.0, 1.0, 2).tolist(),
                 "torque_limit": [float(rng.uniform(15.0, 30.0))] * 2}
        ctrl = {"kp": [float(rng.uniform(80.0, 120.0))] * 2}
        traj = {}
        if i > 0:
            traj = {"sine.omega": rng.uniform(7.5, 9.0, 2).tolist(), "sine.amplitude": rng.uniform(0.5, 1.2, 2).tolist()}
            plant["disturbance.phase"] = rng.uniform(0.0, 3.0, 2).tolist()
        out.append(load_scenario("study", {"plant": plant, "controller": ctrl, "trajectory": traj}))
    return out


def _rel(a, b):
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    return abs(a - b) / max(abs(b), 1e-300)


def _numpy_transcendentals_are_libm():
    """numpy's float64 sin/cos/exp/expm1 equal math's on this CPU (not where numpy dispatches to
    its own SIMD kernels, e.g. AVX-512): the single runs use math, the batch numpy."""
    x = np.random.default_rng(9).uniform(-30.0, 30.0, 4000)
    return all(np.array_equal(f(x), np.array([g(v) for v in x]))
               for f, g in ((np.sin, math.sin), (np.cos, math.cos), (np.exp, math.exp), (np.expm1, math.expm1)))


@pytest.mark.parametrize("integrator", ["moreau", "rk4"])
@pytest.mark.parametrize("law", LAWS)
def test_batch_equals_single_runs(law, integrator):
    if law == "ffc" and not _numpy_transcendentals_are_libm():
        pytest.skip("numpy's sin/cos/exp differ from libm's on this CPU by an ulp, and ffc's start is "
                    "chaotic (docs/robustness.md): 1e-9 needs the same last bit")
    samples = _samples(integrator)
    batch = simulate_batch(law, samples, DURATION)
    worst = (0.0, None)
    for i, (b, s) in enumerate(zip(batch, (run_single(law, p, DURATION) for p in samples))):
        assert b["diverged"] == s["diverged"], (i, b["diverged_reason"], s["diverged_reason"])
        assert not s["diverged"], s["diverged_reason"]
        for key in METRIC_FIELDS:
            r = _rel(b[key], s[key])
            if r > worst[0]:
                worst = (r, (i, key, b[key], s[key]))
    assert worst[0] <= 1e-9, f"largest relative difference {worst[0]:.3g} at (sample, metric, batch, single) {worst[1]}"
    # the steady window was reached by the fast trajectories, and the adaptive laws adapted
    assert all(math.isfinite(b["E_p_steady_1"]) for b in batch[1:])
    assert all((b["theta_final"] > 0) == (law != "idc") for b in batch)


def test_a_diverging_sample_is_reported_and_leaves_the_others_alone():
    samples = _samples("moreau", count=3, seed=4)
    samples[1]["plant"]["disturbance.amplitude"] = [1e9, 1e9]  # 1e9 N m: |q'| > 1e4 rad/s at once
    batch = simulate_batch("fbc", samples, 0.5)
    singles = [run_single("fbc", p, 0.5) for p in samples]
    assert [b["diverged"] for b in batch] == [s["diverged"] for s in singles] == [False, True, False]
    assert "plant diverged at t = 0.001000 s" in batch[1]["diverged_reason"]
    assert math.isnan(batch[1]["E_p_1"])
    for i in (0, 2):
        assert max(_rel(batch[i][k], singles[i][k]) for k in METRIC_FIELDS) <= 1e-9


def test_a_sample_does_not_depend_on_its_batch():
    samples = _samples("moreau", count=3, seed=7)
    whole = simulate_batch("ffc", samples, 0.6)
    alone = simulate_batch("ffc", [samples[2]], 0.6)
    swapped = simulate_batch("ffc", [samples[2], samples[0]], 0.6)
    def same(a, b):
        return a == b or (math.isnan(a) and math.isnan(b))
    for key in METRIC_FIELDS:
        assert same(whole[2][key], alone[0][key]) and same(whole[2][key], swapped[0][key]), key
        assert same(whole[0][key], swapped[1][key]), key


def test_libm_tanh_is_math_tanh_bit_for_bit():
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.normal(0, 1, 20000), rng.normal(0, 30, 5000), rng.normal(0, 1e-9, 2000),
                        [0.0, -0.0, 1.0, -1.0, 22.0, -22.0, 1e-300, np.inf, -np.inf, 2.0 ** -56]])
    ref = np.array([math.tanh(v) for v in x])
    got = libm_tanh(x)
    assert np.array_equal(got, ref)
    assert np.array_equal(np.signbit(got), np.signbit(ref))


@pytest.mark.parametrize("threshold", [10 ** 6, 0])  # the scalar fallback, then the vectorised one
def test_coulomb_step_batch_is_the_scalar_solver(threshold):
    rng = np.random.default_rng(2)
    n = 4000
    a11 = rng.uniform(0.01, 1.0, n)
    a22 = rng.uniform(0.01, 1.0, n)
    a12 = rng.uniform(-0.9, 0.9, n) * np.sqrt(a11 * a22)  # SPD
    b1, b2 = rng.normal(0, 1, n), rng.normal(0, 1, n)
    c1 = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0, 1.5, n))
    c2 = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0, 1.5, n))
    u1, u2, failed = coulomb_step_batch(a11, a12, a22, b1, b2, c1, c2, vector_threshold=threshold)
    assert not failed.any()
    ref = np.array([_coulomb_step_2(*map(float, args)) for args in zip(a11, a12, a22, b1, b2, c1, c2)])
    assert np.array_equal(u1, ref[:, 0]) and np.array_equal(u2, ref[:, 1])
    # every pattern occurs: both slide, one sticks, both stick
    stuck = (u1 == 0).astype(int) + (u2 == 0).astype(int)
    assert set(stuck.tolist()) == {0, 1, 2}
