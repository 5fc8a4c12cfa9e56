"""The scalable bound estimator: one fuzzy system per joint, each on that joint's (q_i, q'_i).

The paper's estimator (``fuzzy.BoundEstimator``) has one rule per combination of labels of all
2n inputs: M = labels^(2n) rules (625 for n = 2, 244 million for n = 6). Here joint i has its
own two-input system with labels^2 rules (25), its own weights Theta_i and its own bound

    rho_i(z_i) = Theta_i^T xi_i(z_i),     z_i = (q_i, q'_i)    (desired or measured, per law)
    Phi_f,i   = rho_i tanh(rho_i s_i / eps_f),   s = B^T P x
    dTheta_i/dt = -lambda Theta_i + L_i xi_i(z_i) |s_i|

so the cost is n * labels^2 rules. docs/scalable_bounds.md derives why the adaptive law and the
robustness argument of the paper still hold (per joint |s_i| replaces ||s||).

Storage: Theta is an (n, R) array, R = labels^2, row i the weights of joint i; rule index r of
joint i runs with q'_i fastest (r = a * labels + b for label a of q_i, b of q'_i).
"""
from __future__ import annotations

import math

import numpy as np

from .fuzzy import FuzzyBasis, FuzzyParameterError

__all__ = ["PerJointBoundEstimator", "BASIS_KINDS"]

BASIS_KINDS = ("product", "per_joint")


class PerJointBoundEstimator:
    """n two-input fuzzy bounds rho_i = Theta_i^T xi_i(q_i, q'_i) and their adaptive laws.

    Forward Euler over one control period dt, as the product estimator:
    Theta_i <- (1 - lambda dt) Theta_i + dt L_i xi_i(z_i) |s_i|.

    Parameters
    ----------
    basis : FuzzyBasis with 2n inputs ordered (q1, q1', q2, q2', ...); its labels, widths and
        input scales are used per input, its product rule grid is not.
    L : float or (n,) adaptation gain(s) > 0 (one per joint; every rule of a joint shares it).
    lam : leakage lambda >= 0 [1/s].
    dt : control period [s].
    """

    kind = "per_joint"

    def __init__(self, basis: FuzzyBasis, L, lam, dt):
        if basis.n_inputs % 2:
            raise FuzzyParameterError(f"the per-joint estimator needs (q_i, q'_i) pairs, got {basis.n_inputs} inputs")
        self.basis = basis
        self.n = n = basis.n_inputs // 2
        self.rules = basis.n_labels ** 2
        L = np.asarray(L, dtype=float)
        if L.ndim == 0:
            L = np.full(n, float(L))
        if L.shape != (n,) or not np.all(np.isfinite(L)) or np.any(L <= 0):
            raise FuzzyParameterError(f"L must be > 0, a scalar or {n} entries (one per joint), got shape {L.shape}")
        self.L = L
        self.lam = float(lam)
        self.dt = float(dt)
        self._decay = 1.0 - self.dt * self.lam
        self._gain = self.dt * L            # dt L_i, (n,)
        self.reset()

    @property
    def size(self) -> int:
        """Number of weights n * labels^2."""
        return self.n * self.rules

    def reset(self):
        """Theta = 0."""
        self._theta = np.zeros((self.n, self.rules))
        self._xi = None

    @property
    def theta(self):
        """Theta^, shape (n * R,) (a copy), joint 1's weights first."""
        return self._theta.ravel().copy()

    @theta.setter
    def theta(self, value):
        value = np.asarray(value, dtype=float)
        if value.shape != (self.size,) or not np.all(np.isfinite(value)):
            raise FuzzyParameterError(f"Theta must be {self.size} finite numbers")
        self._theta = value.reshape(self.n, self.rules).copy()

    def norm(self) -> float:
        """||Theta^||_2 over all joints."""
        t = self._theta.ravel()
        return math.sqrt(float(t @ t))

    def basis_functions(self, z):
        """xi_i(z_i) for every joint, shape (n, R); each row is >= 0 and sums to 1.

        ``z``: (2n,) inputs (q1, q1', q2, q2', ...)."""
        b = self.basis
        # log-memberships -(z - c)^2 / (2 sigma^2) of every input, (2n, labels); the clip keeps
        # (z - c)^2 finite for absurd inputs (|z| > 1e150), where inf - inf would give nan
        d = np.subtract.outer(np.asarray(z, dtype=float) * b._inv_scale_flat, b.centres)
        np.clip(d, -1e150, 1e150, out=d)
        np.multiply(d, d, out=d)
        np.multiply(d, b._neg_inv_two_var, out=d)
        # product inference per joint is a sum of logs; normalising each joint's 25 rules in the
        # log domain (subtract the maximum, exp, divide by the sum) is Eq (10) for (q_i, q'_i)
        # without underflow far outside the labels (the arm may start at q = 4 rad)
        lg = (d[0::2, :, None] + d[1::2, None, :]).reshape(self.n, self.rules)
        lg -= lg.max(axis=1)[:, None]
        np.exp(lg, out=lg)
        lg /= lg.sum(axis=1)[:, None]
        return lg

    def evaluate(self, z):
        """rho_i(z_i) = Theta_i^T xi_i(z_i), shape (n,); remembers xi for :meth:`update`."""
        xi = self.basis_functions(z)
        self._xi = xi
        return (self._theta * xi).sum(axis=1)

    def update(self, s):
        """Theta_i <- Theta_i + dt (-lambda Theta_i + L_i xi_i |s_i|), xi from the last evaluate().

        ``s``: B^T P x, shape (n,)."""
        theta = self._theta
        theta *= self._decay
        theta += (self._gain * np.abs(s))[:, None] * self._xi
