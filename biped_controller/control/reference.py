"""The plan re-expressed as a function of a measured phase: h_d(s).

Phase variable (walking-control notes): the horizontal position of the centre of mass
relative to the stance foot, normalised over the planned step,

    s(q) = (c_x(q) - c_x(0)) / (c_x(t_f) - c_x(0)),       s = 0 at touch-down, 1 at the next.

It is strictly increasing along the plan (checked: :class:`PhaseReference` raises otherwise),
so the plan's actuated joint angles are functions of s. They are built from the plan itself:
the exact evaluator is sampled at the times t_j where s(t_j) is a Chebyshev-Lobatto point
(t_j found by Newton on the exact s(t)), and the Chebyshev interpolant of degree ``degree``
through those samples is the reference (spectrally accurate: tested against the plan to
1e-7 rad). Beyond [0, 1] it continues by its second-order Taylor expansion at the ends (smooth,
no polynomial blow-up), so a step that runs long or short still has a reference.
"""
from __future__ import annotations

import functools

import casadi as ca
import numpy as np
from numpy.polynomial import chebyshev as npcheb

from biped_planner.plan import Plan


class PhaseReference:
    """Chebyshev coefficients of h_d(s), h_d'(s), h_d''(s) for the four actuated joints."""

    def __init__(self, plan: Plan, degree: int = 64):
        if not plan.success:
            raise ValueError(f"plan: cannot track a failed plan ({plan.message})")
        self.plan = plan
        self.degree = degree
        tf = plan.period_s
        dense_t = np.linspace(0.0, tf, 2001)
        ev = plan.evaluate(dense_t)
        cx = ev["com"][:, 0]
        self.com_x0, self.com_x1 = float(cx[0]), float(cx[-1])
        span = self.com_x1 - self.com_x0
        s_dense = (cx - self.com_x0) / span
        if span <= 0 or np.any(np.diff(s_dense) <= 0):
            raise ValueError("plan: the CoM does not move monotonically forward; no phase variable")
        nodes = 0.5 * (1.0 - np.cos(np.pi * np.arange(degree + 1) / degree))  # Lobatto in [0, 1]
        t = np.interp(nodes, s_dense, dense_t)                                # initial guess
        for _ in range(8):                                                    # Newton on s(t) = s_j
            e = plan.evaluate(t)
            s_t = (e["com"][:, 0] - self.com_x0) / span
            vcom = _com_velocity(plan, e)
            t = np.clip(t - (s_t - nodes) / (vcom / span), 0.0, tf)
        t[0], t[-1] = 0.0, tf
        e = plan.evaluate(t)
        s_check = (e["com"][:, 0] - self.com_x0) / span
        if np.max(np.abs(s_check - nodes)) > 1e-9:
            raise ValueError("plan: could not invert the phase s(t) to 1e-9")
        u = 2.0 * nodes - 1.0

        def fit(values):
            return npcheb.chebfit(u, values, degree)

        self.coeffs = np.vstack([fit(e["q"][:, j]) for j in range(1, 5)])     # 4 x (degree+1), in u
        # derivatives in s: d/ds = 2 d/du
        self.coeffs_s = np.vstack([2.0 * _pad(npcheb.chebder(c), degree) for c in self.coeffs])
        self.coeffs_ss = np.vstack([4.0 * _pad(npcheb.chebder(c, 2), degree) for c in self.coeffs])
        self.impulse_torques = np.asarray(plan.impulse_torques, float)
        self.period_s = tf

    def evaluate(self, s):
        """h_d, h_d', h_d'' (each 4 x len(s)) with the Taylor continuation outside [0, 1]."""
        s = np.atleast_1d(np.asarray(s, float))
        f = _reference_function(self.degree + 1)
        out = [f(si, self.coeffs, self.coeffs_s, self.coeffs_ss) for si in s]
        return tuple(np.hstack([np.asarray(o[k], float) for o in out]) for k in range(3))


def reference_expression(s, coeffs, coeffs_s, coeffs_ss):
    """h_d(s), h_d'(s), h_d''(s) as CasADi expressions (the one definition of the reference,
    used by the control law and by :meth:`PhaseReference.evaluate`).

    coeffs*: (n x P) Chebyshev coefficients in u = 2 s - 1 of h, dh/ds, d2h/ds2. Outside
    [0, 1] the reference is the second-order Taylor expansion at the nearer end.
    """
    sc = ca.fmin(ca.fmax(s, 0.0), 1.0)
    d = s - sc
    u = 2.0 * sc - 1.0
    n_coeffs = coeffs.shape[1]
    T = [1.0, u]
    for _ in range(2, n_coeffs):
        T.append(2.0 * u * T[-1] - T[-2])
    basis = ca.vertcat(*T[:n_coeffs])
    h, h1, h2 = (ca.mtimes(c, basis) for c in (coeffs, coeffs_s, coeffs_ss))
    return h + h1 * d + 0.5 * h2 * d ** 2, h1 + h2 * d, h2


@functools.lru_cache(maxsize=8)
def _reference_function(n_coeffs: int) -> ca.Function:
    s = ca.SX.sym("s")
    C = [ca.SX.sym(name, 4, n_coeffs) for name in ("c", "c_s", "c_ss")]
    return ca.Function("phase_reference", [s, *C], list(reference_expression(s, *C)))


def _pad(c, degree):
    out = np.zeros(degree + 1)
    out[: len(c)] = c
    return out


def _com_velocity(plan, ev):
    model = plan.evaluator().model
    return np.array([float(np.asarray(model.com_velocity(q, qd))[0, 0])
                     for q, qd in zip(ev["q"], ev["qd"], strict=True)])
