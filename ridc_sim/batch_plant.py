"""B two-link plants stepped together: the scalar fast path of :class:`ridc_sim.plant.Plant`
written over arrays of shape (B,), one entry per sample (its own arm, friction, payload, limit).

Every line below is the corresponding line of ``Plant._step_two_link`` (and
``friction._coulomb_step_2``) with floats replaced by (B,) arrays and the same order of
operations, so a sample gives the single plant's result up to the last bit of the transcendental
functions (numpy's tanh may differ from ``math.tanh`` by one ulp). The stick/slip pattern of the
Moreau step is resolved per sample: the friction-free pattern for all samples at once, the few
samples it does not fit through the scalar solver itself (or a vectorised pass when many).
"""
from __future__ import annotations

import numpy as np

from .friction import _coulomb_step_2
from .plant import Plant

__all__ = ["BatchPlant", "ArmCoefficients", "arm_terms", "coulomb_step_batch", "libm_tanh"]


def libm_tanh(x):
    """tanh of an array, bit for bit ``math.tanh`` (fdlibm's s_tanh.c through expm1, which numpy
    and libm share); numpy's own tanh differs from libm's by one ulp for a quarter of inputs."""
    ax = np.abs(x)
    with np.errstate(over="ignore", invalid="ignore"):  # the branch np.where drops may overflow
        t = np.expm1(np.where(ax >= 1.0, 2.0 * ax, -2.0 * ax))
        z = np.where(ax >= 1.0, 1.0 - 2.0 / (t + 2.0), -t / (t + 2.0))
    z = np.where(ax >= 22.0, 1.0, z)
    return np.where(ax < 2.0 ** -55, x * (1.0 + x), np.copysign(z, x))


class ArmCoefficients:
    """The constants of :class:`ridc_sim.arm.TwoLinkArm` for B arms, each a (B,) array."""

    def __init__(self, arms):
        self.a = np.array([arm._a for arm in arms], dtype=float)
        self.b = np.array([arm._b for arm in arms], dtype=float)
        self.d = np.array([arm._d for arm in arms], dtype=float)
        self.g1 = np.array([arm._g1 for arm in arms], dtype=float)
        self.g2 = np.array([arm._g2 for arm in arms], dtype=float)
        self.two_b = 2.0 * self.b

    def take(self, idx):
        """The coefficients of the samples ``idx`` (for compaction)."""
        out = ArmCoefficients.__new__(ArmCoefficients)
        for k in ("a", "b", "d", "g1", "g2", "two_b"):
            setattr(out, k, getattr(self, k)[idx])
        return out


def arm_terms(c: ArmCoefficients, q1, q2, v1, v2):
    """``TwoLinkArm.scalar_terms`` over arrays: (D11, D12, D22, H1, H2), each (B,)."""
    s2, c2 = np.sin(q2), np.cos(q2)
    c12 = np.cos(q1 + q2)
    h = c.b * s2
    d12 = c.d + c.b * c2
    g2 = c.g2 * c12
    # (-h) * (2 v1 v2 + v2^2): the scalar code's "-h * (...)"
    return (c.a + c.two_b * c2, d12, c.d,
            -h * (2.0 * v1 * v2 + v2 * v2) + c.g1 * np.cos(q1) + g2,
            h * v1 * v1 + g2)


def coulomb_step_batch(a11, a12, a22, b1, b2, c1, c2, vector_threshold=32):
    """:func:`ridc_sim.friction._coulomb_step_2` for (B,) arrays; returns (u1, u2, failed).

    ``failed`` (B,) bool marks samples with no consistent stick/slip pattern (A not positive
    definite); their u is 0.
    """
    det = a11 * a22 - a12 * a12
    f1 = (a22 * b1 - a12 * b2) / det
    f2 = (a11 * b2 - a12 * b1) / det
    s1 = np.where(f1 >= 0, 1.0, -1.0)
    s2 = np.where(f2 >= 0, 1.0, -1.0)
    free1, free2 = c1 == 0.0, c2 == 0.0
    s1 = np.where(free1, 0.0, s1)
    s2 = np.where(free2, 0.0, s2)
    r1, r2 = b1 - c1 * s1, b2 - c2 * s2
    u1 = (a22 * r1 - a12 * r2) / det
    u2 = (a11 * r2 - a12 * r1) / det
    ok = (free1 | (u1 * s1 > 0.0)) & (free2 | (u2 * s2 > 0.0))
    failed = np.zeros(u1.shape, dtype=bool)
    if ok.all():
        return u1, u2, failed
    rest = np.flatnonzero(~ok)
    if len(rest) > vector_threshold:
        args = [x[rest] for x in (a11, a12, a22, b1, b2, c1, c2, det, s1, s2)]
        u1[rest], u2[rest], failed[rest] = _remaining_patterns(*args)
        return u1, u2, failed
    # The first pattern is the answer while both joints keep sliding; the others (reversal,
    # sticking) concern a few samples per step: the scalar solver is exact and cheaper there.
    for i in rest.tolist():
        try:
            u1[i], u2[i] = _coulomb_step_2(float(a11[i]), float(a12[i]), float(a22[i]), float(b1[i]),
                                           float(b2[i]), float(c1[i]), float(c2[i]))
        except ArithmeticError:
            u1[i] = u2[i] = 0.0
            failed[i] = True
    return u1, u2, failed


def _remaining_patterns(a11, a12, a22, b1, b2, c1, c2, det, s1a, s2a):
    """The patterns _coulomb_step_2 tries after the first, in its order, for (k,) arrays."""
    free1, free2 = c1 == 0.0, c2 == 0.0
    # with c = 0 the scalar solver tries s = 0 only; -0.0 gives the same arithmetic (b - c s = b)
    s1b, s2b = -s1a, -s2a
    u1 = np.zeros_like(b1)
    u2 = np.zeros_like(b1)
    done = np.zeros(b1.shape, dtype=bool)

    def take(ok, x1, x2):
        new = ok & ~done
        u1[new] = x1[new]
        u2[new] = x2[new]
        done[new] = True

    for sa, sb in ((s1a, s2b), (s1b, s2a), (s1b, s2b)):
        r1, r2 = b1 - c1 * sa, b2 - c2 * sb
        x1 = (a22 * r1 - a12 * r2) / det
        x2 = (a11 * r2 - a12 * r1) / det
        take((free1 | (x1 * sa > 0.0)) & (free2 | (x2 * sb > 0.0)), x1, x2)
    zero = np.zeros_like(b1)
    for sb in (s2a, s2b):       # joint 1 sticks, joint 2 slides (or is frictionless)
        x2 = (b2 - c2 * sb) / a22
        take(~free1 & (free2 | (x2 * sb > 0.0)) & (np.abs(b1 - a12 * x2) <= c1), zero, x2)
    for sa in (s1a, s1b):       # joint 2 sticks, joint 1 slides (or is frictionless)
        x1 = (b1 - c1 * sa) / a11
        take(~free2 & (free1 | (x1 * sa > 0.0)) & (np.abs(b2 - a12 * x1) <= c2), x1, zero)
    take((np.abs(b1) <= c1) & (np.abs(b2) <= c2), zero, zero)
    return u1, u2, ~done


class BatchPlant:
    """B plants of one integrator and substep count.

    Parameters
    ----------
    plants : sequence of :class:`ridc_sim.plant.Plant` (two-link arm, payload disturbance or
        none), all with the same ``integrator`` (``moreau`` or ``rk4``), ``substeps`` and, for
        rk4, friction sign model.
    """

    def __init__(self, plants):
        plants = list(plants)
        if not plants:
            raise ValueError("a batch needs at least one plant")
        p0 = plants[0]
        for p in plants:
            if not isinstance(p, Plant) or not p._fast:
                raise ValueError("the batched plant needs two-link arms with a payload disturbance (or none)")
            if (p.integrator, p.substeps) != (p0.integrator, p0.substeps):
                raise ValueError(f"every plant of a batch needs the same integrator and substeps; got "
                                 f"{p0.integrator} x{p0.substeps} and {p.integrator} x{p.substeps}")
            if p.integrator == "rk4" and p.friction.sign != p0.friction.sign:
                raise ValueError("every rk4 plant of a batch needs the same friction sign model")
        if p0.integrator not in ("moreau", "rk4"):
            raise ValueError(f"the batched plant integrates with moreau or rk4, not {p0.integrator!r}")
        self.size = len(plants)
        self.integrator = p0.integrator
        self.substeps = p0.substeps
        self.sign = p0.friction.sign
        self.arm = ArmCoefficients([p.arm for p in plants])

        def col(f):
            return np.array([f(p) for p in plants], dtype=float)
        self.fc1, self.fc2 = col(lambda p: p.friction.coulomb[0]), col(lambda p: p.friction.coulomb[1])
        self.fv1, self.fv2 = col(lambda p: p.friction.viscous[0]), col(lambda p: p.friction.viscous[1])
        self.v_scale = col(lambda p: p.friction.v_scale)
        self.lim1, self.lim2 = col(lambda p: p._lim2[0]), col(lambda p: p._lim2[1])
        self.velocity_limit = col(lambda p: p.velocity_limit)
        dist = [p.disturbance for p in plants]
        self.da1 = col(lambda p: p.disturbance.amplitude[0] if p.disturbance is not None else 0.0)
        self.da2 = col(lambda p: p.disturbance.amplitude[1] if p.disturbance is not None else 0.0)
        self.w = col(lambda p: p.disturbance.omega if p.disturbance is not None else 1.0)
        self.ph1 = col(lambda p: p.disturbance.phase[0] if p.disturbance is not None else 0.0)
        self.ph2 = col(lambda p: p.disturbance.phase[1] if p.disturbance is not None else 0.0)
        # [a1 sin wt, a2 cos wt] exactly as the scalar plant writes it, or a sin(wt + phase)
        self.cos_form = np.array([d is None or d._cos_form for d in dist])
        self.all_cos_form = bool(self.cos_form.all())

    def _ext(self, tau1, tau2, tt):
        wt = self.w * tt
        if self.all_cos_form:
            return tau1 + self.da1 * np.sin(wt), tau2 + self.da2 * np.cos(wt)
        e1 = np.where(self.cos_form, self.da1 * np.sin(wt), self.da1 * np.sin(wt + self.ph1))
        e2 = np.where(self.cos_form, self.da2 * np.cos(wt), self.da2 * np.sin(wt + self.ph2))
        return tau1 + e1, tau2 + e2

    def saturate(self, tau1, tau2):
        """Commanded torques clipped to the actuator limits, as ``Plant.step`` does."""
        return np.minimum(np.maximum(tau1, -self.lim1), self.lim1), np.minimum(np.maximum(tau2, -self.lim2), self.lim2)

    def step(self, q1, q2, v1, v2, tau1, tau2, t, dt):
        """One control period with the (already saturated) torques held.

        Returns (q1, q2, v1, v2, failed): new (B,) states and a (B,) bool of samples whose
        friction step found no solution.
        """
        arm = self.arm
        n_sub = self.substeps
        h = dt / n_sub
        failed = np.zeros(self.size, dtype=bool)
        if self.integrator == "moreau":
            c1, c2 = h * self.fc1, h * self.fc2
            for i in range(n_sub):
                d11, d12, d22, h1, h2 = arm_terms(arm, q1, q2, v1, v2)
                e1, e2 = self._ext(tau1, tau2, t + i * h)
                b1 = d11 * v1 + d12 * v2 + h * (e1 - h1)
                b2 = d12 * v1 + d22 * v2 + h * (e2 - h2)
                v1, v2, bad = coulomb_step_batch(d11 + h * self.fv1, d12, d22 + h * self.fv2, b1, b2, c1, c2)
                failed |= bad
                q1 = q1 + h * v1
                q2 = q2 + h * v2
            return q1, q2, v1, v2, failed

        fc1, fc2, fv1, fv2 = self.fc1, self.fc2, self.fv1, self.fv2
        if self.sign == "tanh":
            vs = self.v_scale

            def sg(x):
                return libm_tanh(x / vs)
        else:
            sg = np.sign

        def acc(qa, qb, va, vb, tt):
            d11, d12, d22, h1, h2 = arm_terms(arm, qa, qb, va, vb)
            e1, e2 = self._ext(tau1, tau2, tt)
            r1 = e1 - h1 - fc1 * sg(va) - fv1 * va
            r2 = e2 - h2 - fc2 * sg(vb) - fv2 * vb
            det = d11 * d22 - d12 * d12
            return (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det

        hh = 0.5 * h
        h6 = h / 6.0
        for i in range(n_sub):
            ti = t + i * h
            k1a, k1b = acc(q1, q2, v1, v2, ti)
            w2a, w2b = v1 + hh * k1a, v2 + hh * k1b
            k2a, k2b = acc(q1 + hh * v1, q2 + hh * v2, w2a, w2b, ti + hh)
            w3a, w3b = v1 + hh * k2a, v2 + hh * k2b
            k3a, k3b = acc(q1 + hh * w2a, q2 + hh * w2b, w3a, w3b, ti + hh)
            w4a, w4b = v1 + h * k3a, v2 + h * k3b
            k4a, k4b = acc(q1 + h * w3a, q2 + h * w3b, w4a, w4b, ti + h)
            q1 = q1 + h6 * (v1 + 2.0 * w2a + 2.0 * w3a + w4a)
            q2 = q2 + h6 * (v2 + 2.0 * w2b + 2.0 * w3b + w4b)
            v1 = v1 + h6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
            v2 = v2 + h6 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)
        return q1, q2, v1, v2, failed
