"""Trajectory parameterisations of one step (pure numpy; the formulas also accept CasADi SX).

* :class:`WaistBasis` -- the paper's Fourier series of the waist (Eqs. 21-23). Positions are
  periodic with the stride shift by construction; the odd ``sin((2n-1) pi t / t_f)`` terms are
  zero at both ends but have derivatives of opposite sign there: they carry the velocity jump
  of the kicking impulse at leg switching.
* :class:`SwingPath` -- the swing-foot path z_c(t, S, t_f) (Eqs. 15-18) from the previous
  foothold (-S) to the next (+S).
* :class:`Chebyshev` -- Chebyshev series on [0, t_f] (the torso BVP solution) and the
  Chebyshev-Lobatto node scheme with Clenshaw-Curtis quadrature weights.

Times t are in seconds from the start of the step (touch-down of the current stance foot);
positions are metres relative to the stance foot, x forward, z up.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev as npcheb

from . import checks


# ----------------------------------------------------------------------------- waist
class WaistBasis:
    """Basis of Eqs. 21-22 with N modes: coefficient k multiplies ``basis_k(t)``.

    Index 0 is the constant; for n = 1..N, index 3n-2 is sin((2n-1) pi t/t_f), 3n-1 is
    cos(2n pi t/t_f) and 3n is sin(2n pi t/t_f).
    x_b(t) = S t / t_f + sum_k alpha_k basis_k(t),  z_b(t) = sum_k beta_k basis_k(t).
    """

    def __init__(self, modes: int, period_s: float):
        self.modes = int(modes)
        self.period_s = float(period_s)
        self.size = 3 * self.modes + 1

    def impulse_indices(self) -> list[int]:
        """Indices of the odd sine terms (the velocity jump at switching)."""
        return [3 * n - 2 for n in range(1, self.modes + 1)]

    def terms(self, t, derivative: int = 0, lib=np):
        """List of basis functions (or their d-th time derivatives) at t (array or SX)."""
        tf = self.period_s
        out = [(1.0 if derivative == 0 else 0.0) + 0.0 * t]
        for n in range(1, self.modes + 1):
            for kind, w in (("sin", (2 * n - 1) * math.pi / tf), ("cos", 2 * n * math.pi / tf),
                            ("sin", 2 * n * math.pi / tf)):
                out.append(_trig_derivative(kind, w, t, derivative, lib))
        return out

    def matrix(self, t, derivative: int = 0) -> np.ndarray:
        """len(t) x size matrix of the basis (or its derivative) at the times t."""
        t = np.atleast_1d(np.asarray(t, float))
        cols = self.terms(t, derivative)
        return np.column_stack([np.broadcast_to(c, t.shape) for c in cols])


def _trig_derivative(kind, w, t, d, lib):
    # d-th derivative of sin(w t) / cos(w t)
    phase = {"sin": 0, "cos": 1}[kind] + d          # sin -> cos -> -sin -> -cos ...
    f = (lib.sin, lib.cos, lambda x: -lib.sin(x), lambda x: -lib.cos(x))[phase % 4]
    return (w ** d) * f(w * t)


# ----------------------------------------------------------------------------- swing foot
@dataclass(frozen=True)
class SwingPath:
    """Swing-foot path from the previous foothold (-S, 0) to the next (+S, 0) in one step.

    With s = t / t_f:
      x_c(s) = -S + 2S (10 s^3 - 15 s^4 + 6 s^5)          (lift-off and touch-down at rest in x)
      z_c(s) = 16 a s^2 (1-s)^2 + k s^2 (1-s)             (lift-off at rest, z''(0) > 0)
    with k = v_td t_f so that the foot lands moving down at v_td (a transversal crossing of the
    ground, not a graze), and a chosen so that the apex of z_c is ``height_m``.
    """

    stride_m: float
    period_s: float
    height_m: float
    touchdown_speed_mps: float
    bump_m: float = float("nan")   # a, set by make()

    PARAM_NAMES = ("stride_m", "period_s", "swing_height_m", "touchdown_speed_mps", "bump_m")

    @classmethod
    def make(cls, stride_m, period_s, height_m, touchdown_speed_mps) -> "SwingPath":
        """The path for a stride, period, apex height and touch-down speed (ValueError naming the
        field that makes it impossible)."""
        k = touchdown_speed_mps * period_s
        checks.number("swing_height_m", height_m, gt=0)
        checks.number("touchdown_speed_mps", touchdown_speed_mps, ge=0)
        if k * 4.0 / 27.0 >= 0.95 * height_m:
            raise ValueError(f"touchdown_speed_mps: {touchdown_speed_mps} m/s is too fast for a "
                             f"{height_m} m swing height in {period_s} s (need < "
                             f"{0.95 * height_m * 27 / 4 / period_s:.3g} m/s)")
        lo, hi = 0.0, height_m
        for _ in range(100):                 # apex is increasing in a: bisection
            mid = 0.5 * (lo + hi)
            if _apex(mid, k) < height_m:
                lo = mid
            else:
                hi = mid
        return cls(float(stride_m), float(period_s), float(height_m), float(touchdown_speed_mps),
                   0.5 * (lo + hi))

    @classmethod
    def from_params(cls, values) -> "SwingPath":
        """The path from :meth:`params` (PARAM_NAMES order)."""
        return cls(*[float(v) for v in values])

    def params(self) -> list[float]:
        """The path's numbers in PARAM_NAMES order (the NLP's and the GaitPlan's)."""
        return [self.stride_m, self.period_s, self.height_m, self.touchdown_speed_mps, self.bump_m]

    def evaluate(self, t):
        """(position, velocity, acceleration) as ((x, z), (x, z), (x, z)) at t (s)."""
        return swing_foot_state(np.asarray(t, float) / self.period_s, self.stride_m, self.period_s,
                                self.bump_m, self.touchdown_speed_mps * self.period_s)


def swing_foot_state(s, stride, period, bump, k):
    """Swing-foot position, velocity, acceleration at normalised time s = t / t_f.

    The formulas of :class:`SwingPath`; every argument may be a number, an array or a CasADi
    expression (the planner's NLP uses them with symbolic stride, period and shape).
    """
    S, tf, a = stride, period, bump
    x = -S + 2 * S * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
    xd = 2 * S * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / tf
    xdd = 2 * S * (60 * s - 180 * s ** 2 + 120 * s ** 3) / tf ** 2
    z = 16 * a * (s ** 2 - 2 * s ** 3 + s ** 4) + k * (s ** 2 - s ** 3)
    zd = (16 * a * (2 * s - 6 * s ** 2 + 4 * s ** 3) + k * (2 * s - 3 * s ** 2)) / tf
    zdd = (16 * a * (2 - 12 * s + 12 * s ** 2) + k * (2 - 6 * s)) / tf ** 2
    return (x, z), (xd, zd), (xdd, zdd)


def _apex(a, k):
    s = np.linspace(0.0, 1.0, 2001)
    z = 16 * a * s ** 2 * (1 - s) ** 2 + k * s ** 2 * (1 - s)
    i = int(np.argmax(z))
    # refine with the cubic's stationary point near the grid maximum
    roots = (np.roots([64 * a, -(96 * a + 3 * k), 32 * a + 2 * k, 0.0]) if a > 0
             else np.array([2.0 / 3.0]))
    cands = [s[i]] + [r.real for r in np.atleast_1d(roots)
                      if abs(r.imag) < 1e-12 and 0 < r.real < 1]
    return max(16 * a * c ** 2 * (1 - c) ** 2 + k * c ** 2 * (1 - c) for c in cands)


# ----------------------------------------------------------------------------- Chebyshev
def chebyshev_terms(y, n_coeffs: int) -> tuple[list, list, list]:
    """([T_j(y)], [T_j'(y)], [T_j''(y)]) for j < n_coeffs: the Chebyshev polynomials and their
    first two derivatives in y, by the three-term recurrences T_{k+1} = 2y T_k - T_{k-1},
    T'_{k+1} = 2T_k + 2y T'_k - T'_{k-1}, T''_{k+1} = 4T'_k + 2y T''_k - T''_{k-1}. y may be a
    number, an array or a CasADi expression (the planner's NLP and the plan evaluator use it
    with symbolic times)."""
    one, zero = 1 + 0 * y, 0 * y
    T, T1, T2 = [one, y], [zero, one], [zero, zero]
    for k in range(1, n_coeffs - 1):
        T.append(2 * y * T[k] - T[k - 1])
        T1.append(2 * T[k] + 2 * y * T1[k] - T1[k - 1])
        T2.append(4 * T1[k] + 2 * y * T2[k] - T2[k - 1])
    return T[:n_coeffs], T1[:n_coeffs], T2[:n_coeffs]


class Chebyshev:
    """Chebyshev series on [0, period]: f(t) = sum_j c_j T_j(2 t / period - 1)."""

    def __init__(self, period_s: float):
        self.period_s = float(period_s)

    def lobatto_nodes(self, n_intervals: int) -> np.ndarray:
        """The n+1 Chebyshev-Lobatto points on [0, period], ascending (both ends included)."""
        k = np.arange(n_intervals + 1)
        return 0.5 * self.period_s * (1.0 - np.cos(np.pi * k / n_intervals))

    def clenshaw_curtis_weights(self, n_intervals: int) -> np.ndarray:
        """Quadrature weights on the Lobatto points: sum w_k f(t_k) ~ integral over [0, period]."""
        n = n_intervals
        theta = np.pi * np.arange(n + 1) / n
        w = np.zeros(n + 1)
        v = np.ones(n - 1)
        if n % 2 == 0:
            w[0] = w[n] = 1.0 / (n ** 2 - 1)
            for k in range(1, n // 2):
                v -= 2.0 * np.cos(2 * k * theta[1:-1]) / (4 * k ** 2 - 1)
            v -= np.cos(n * theta[1:-1]) / (n ** 2 - 1)
        else:
            w[0] = w[n] = 1.0 / n ** 2
            for k in range(1, (n - 1) // 2 + 1):
                v -= 2.0 * np.cos(2 * k * theta[1:-1]) / (4 * k ** 2 - 1)
        w[1:-1] = 2.0 * v / n
        return w * 0.5 * self.period_s

    def matrix(self, t, n_coeffs: int, derivative: int = 0) -> np.ndarray:
        """len(t) x n_coeffs matrix: row i gives the d-th time derivative at t_i of each T_j."""
        t = np.atleast_1d(np.asarray(t, float))
        s = 2.0 * t / self.period_s - 1.0
        scale = (2.0 / self.period_s) ** derivative
        out = np.empty((t.size, n_coeffs))
        for j in range(n_coeffs):
            c = np.zeros(n_coeffs)
            c[j] = 1.0
            if derivative:
                c = npcheb.chebder(c, derivative)
            out[:, j] = npcheb.chebval(s, c) * scale
        return out

    def evaluate(self, coeffs, t, derivative: int = 0):
        """The series with ``coeffs`` (or its d-th time derivative) at times t (s)."""
        coeffs = np.asarray(coeffs, float)
        s = 2.0 * np.asarray(t, float) / self.period_s - 1.0
        c = npcheb.chebder(coeffs, derivative) if derivative else coeffs
        return npcheb.chebval(s, c) * (2.0 / self.period_s) ** derivative
