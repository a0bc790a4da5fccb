"""A planned step, and its exact evaluation at any time.

:class:`Plan` holds what defines the step (Fourier coefficients, swing-foot parameters, the
torso's Chebyshev coefficients), the costs and the solver statistics. :class:`PlanEvaluator`
turns those numbers into joint angles, rates, accelerations, torques and the ground force
at any t in [0, t_f] -- exactly, by the same formulas the planner optimised (no interpolation
of a sampling): waist basis, swing path, leg IK, torso series, then the model's inverse
dynamics. One evaluator (a CasADi function of t and the plan's numbers) serves every plan
with the same number of modes and torso coefficients.
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass, field
from typing import NamedTuple

import casadi as ca
import numpy as np

from .gait import GaitSpec
from .model.dynamics import ACTUATED_RELABEL, B_ACT, REL_FROM_ABS, BipedModel, default_model
from .model.ik import leg_angles
from .model.joints import ACTUATED_JOINTS, CHAIN_JOINTS
from .model.urdf import shipped_urdf_path
from .trajectory import SwingPath, WaistBasis, chebyshev_terms, swing_foot_state

#: Above this zero-dynamics eigenvalue a plan is marginally stable (docs/planner.md, "A stability
#: margin"). Measured 2026-12-24 (20 steps, every link's mass and inertia x1.1 and x0.9): ideal
#: gaits at 0.52, 0.60, 0.66 walk both, at 0.74 falls at x1.1; the pulse gait bounded to 0.6
#: walks both, to 0.7 falls at x1.1; unbounded (0.967) falls at both.
MARGINAL_ZERO_DYNAMICS = 0.65
TORSO_SCHEME = "chebyshev-rectangular"
TORSO_SCHEME_DOC = ("absolute torso pitch theta(t) = sum_j c_j T_j(2 t / t_f - 1), degree K+2; "
                    "the ankle equation collocated at the K+1 Chebyshev-Lobatto nodes, with Eq. 28 "
                    "and Eq. 14")


class PlanEvaluator:
    """Exact state of a plan at given times (vectorised over times)."""

    def __init__(self, model: BipedModel, modes: int, n_torso_coeffs: int):
        self.model = model
        s = ca.SX.sym("s")                                   # normalised time t / t_f
        nb = 3 * modes + 1
        alpha, beta = ca.SX.sym("alpha", nb), ca.SX.sym("beta", nb)
        swing = ca.SX.sym("swing", len(SwingPath.PARAM_NAMES))
        coeffs = ca.SX.sym("torso", n_torso_coeffs)
        slot = SwingPath.PARAM_NAMES.index
        S, tf, a = swing[slot("stride_m")], swing[slot("period_s")], swing[slot("bump_m")]
        k = swing[slot("touchdown_speed_mps")] * tf
        terms = WaistBasis(modes, 1.0).terms(s, 0, lib=ca)
        hip = ca.vertcat(S * s + ca.dot(alpha, ca.vertcat(*terms)),
                         ca.dot(beta, ca.vertcat(*terms)))
        (fx, fz), _, _ = swing_foot_state(s, S, 1.0, a, k)      # positions in s; derivatives by AD
        foot = ca.vertcat(fx, fz)
        legs, _ = leg_angles(hip, foot, model.lengths)
        T, _, _ = chebyshev_terms(2 * s - 1, n_torso_coeffs)   # derivatives in s: by AD
        theta = ca.dot(coeffs, ca.vertcat(*T))
        phi = ca.vertcat(legs[0], legs[1], theta, legs[2], legs[3])
        q = ca.mtimes(ca.DM(REL_FROM_ABS), phi)
        q_s = ca.jacobian(q, s)
        q_ss = ca.jacobian(q_s, s)
        qd, qdd = q_s / tf, q_ss / tf ** 2
        tau = model.inverse_dynamics(q, qd, qdd)
        force = model.ground_reaction(q, qd, qdd)
        com = model.com(q)
        t = ca.SX.sym("t")
        inputs = [alpha, beta, swing, coeffs]
        expr = [ca.substitute(e, s, t / tf) for e in (q, qd, qdd, tau, force, com, hip, foot)]
        self.function = ca.Function("plan_state", [t] + inputs, expr,
                                    ["t", "alpha", "beta", "swing", "torso"],
                                    ["q", "qd", "qdd", "tau", "force", "com", "hip", "swing_foot"])
        self._maps = {}

    def evaluate(self, plan: "Plan", times) -> dict[str, np.ndarray]:
        """Arrays [len(times), dim] of q, qd, qdd, tau, force, com, hip, swing_foot."""
        times = np.atleast_1d(np.asarray(times, float))
        n = times.size
        if n not in self._maps:
            self._maps[n] = self.function.map(n)
        out = self._maps[n](times.reshape(1, -1), plan.alpha, plan.beta, plan.swing.params(),
                            plan.torso_coeffs)
        names = self.function.name_out()
        return {name: np.asarray(v, float).T for name, v in zip(names, out, strict=True)}


class Multipliers(NamedTuple):
    """The solver's multipliers at a solution, for a warm start of the same problem: bounds
    (``lam_x``), constraints (``lam_g``) and the objective scale they belong to."""

    lam_x: np.ndarray
    lam_g: np.ndarray
    objective_scale: float


@functools.lru_cache(maxsize=16)
def evaluator_for(model: BipedModel, modes: int, n_torso_coeffs: int) -> PlanEvaluator:
    """The evaluator of plans with this model, modes and torso size (built once, cached)."""
    return PlanEvaluator(model, modes, n_torso_coeffs)


@dataclass
class Plan:
    """One planned periodic step. Angles in rad, torques in N m, impulses in N m s / N s."""

    spec: GaitSpec
    success: bool
    message: str
    alpha: np.ndarray = field(default_factory=lambda: np.zeros(0))
    beta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    swing: SwingPath | None = None
    torso_coeffs: np.ndarray = field(default_factory=lambda: np.zeros(0))
    torso_nodes: int = 0
    torso_scheme: str = TORSO_SCHEME
    cost: float = math.nan
    cost_continuous: float = math.nan
    cost_impulse: float = math.nan
    solve_time_s: float = 0.0
    build_time_s: float = 0.0
    iterations: int = 0
    constraint_violation: float = math.nan
    stationarity: float = math.nan
    impulse_torques: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ground_impulse: np.ndarray = field(default_factory=lambda: np.zeros(0))
    trailing_foot_velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))
    max_abs_ankle_torque: float = math.nan          # at the BVP nodes
    min_normal_force_n: float = math.nan
    max_friction_ratio: float = math.nan
    com_height_range_m: float = math.nan
    solver_status: str = ""
    model: BipedModel | None = field(default=None, repr=False, compare=False)
    #: the solver's multipliers (None: not solved here, e.g. a plan read from a message)
    multipliers: Multipliers | None = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ evaluation
    @property
    def period_s(self) -> float:
        """The step period t_f (s)."""
        return self.spec.period_s

    def evaluator(self) -> PlanEvaluator:
        """The exact evaluator of this plan's structure (its model, modes and torso
        coefficients)."""
        return evaluator_for(self.model or default_model(), self.spec.modes, len(self.torso_coeffs))

    def evaluate(self, times) -> dict[str, np.ndarray]:
        """Exact state at the given times (s, in [0, period_s])."""
        if not self.success and len(self.torso_coeffs) == 0:
            raise ValueError("plan: a failed plan without coefficients cannot be evaluated")
        return self.evaluator().evaluate(self, times)

    def sample_times(self, rate_hz: float = 1000.0) -> np.ndarray:
        """Times (s) covering [0, t_f] at about ``rate_hz``, both ends included."""
        n = max(2, int(round(self.period_s * rate_hz)) + 1)
        return np.linspace(0.0, self.period_s, n)

    def ankle_torque_resampled(self, rate_hz: float = 1000.0) -> float:
        """Max |passive-ankle torque| of the plan resampled at rate_hz (N m)."""
        return float(np.max(np.abs(self.evaluate(self.sample_times(rate_hz))["tau"][:, 0])))

    # ------------------------------------------------------------------ impulses as pulses
    def pulse_torque_nm(self) -> np.ndarray:
        """impulse_model pulse: the constant torques (4, actuated chain joints of the step, N m)
        that deliver the switch impulses over [0, pulse_duration_s] of the step,
        ACTUATED_RELABEL du / pulse_duration_s (the impulses are in the labels before the
        switch, the pulse acts after it, on the same motors). Zeros for ideal impulses."""
        if self.spec.impulse_model != "pulse" or len(self.impulse_torques) != 4:
            return np.zeros(4)
        du = np.asarray(self.impulse_torques, float)
        return ACTUATED_RELABEL @ du / self.spec.pulse_duration_s

    def demanded_torques(self, times) -> np.ndarray:
        """The actuated joints' torques the plan asks of the motors at ``times`` (N x 4, N m):
        the continuous torques, plus the pulse inside [0, pulse_duration_s] (impulse_model
        pulse; ideal impulses act in zero time and are not torques)."""
        times = np.atleast_1d(np.asarray(times, float))
        u = self.evaluate(times)["tau"][:, 1:5]
        if self.spec.impulse_model == "pulse":
            inside = times <= self.spec.pulse_duration_s + 1e-12
            u[inside] += self.pulse_torque_nm()
        return u

    def peak_demand_nm(self, rate_hz: float = 1000.0) -> float:
        """max |demanded torque| over the step's ``rate_hz`` resampling, the pulse window's
        own 1 kHz samples included (N m)."""
        t = self.sample_times(rate_hz)
        if self.spec.impulse_model == "pulse":
            t = np.union1d(t, np.arange(0.0, self.spec.pulse_duration_s + 1e-12, 1.0 / rate_hz))
        return float(np.max(np.abs(self.demanded_torques(t))))

    def pulse_lag_bound_rad(self) -> float:
        """impulse_model pulse: how far (rad, the largest chain joint) the pulse leaves the
        joints behind the plan's instantaneous velocity jump at its end: a constant pulse that
        changes the rates by dqd over D lags by D dqd / 2 (dqd = M(q0)^-1 B u_p D, the pinned
        chain's response at the step's start; the continuous dynamics' change over D is of
        higher order). 0 for ideal impulses. The planner bounds, does not integrate, the pulse:
        docs/planner.md."""
        if self.spec.impulse_model != "pulse":
            return 0.0
        model = self.model or default_model()
        q0 = self.evaluate([0.0])["q"][0]
        D = self.spec.pulse_duration_s
        dqd = np.linalg.solve(np.asarray(model.mass_matrix(q0), float),
                              B_ACT @ self.pulse_torque_nm() * D)
        return float(0.5 * D * np.max(np.abs(dqd)))

    def cost_of_transport(self, rate_hz: float = 1000.0) -> float:
        """The step's mechanical cost of transport: the positive work of the actuated joints
        over the step (:func:`actuated_work_j` on the ``rate_hz`` resampling) over m g S
        (dimensionless; the switch impulses' work is not included)."""
        t = self.sample_times(rate_hz)
        ev = self.evaluate(t)
        model = self.model or default_model()
        positive, _ = actuated_work_j(t, ev["tau"], ev["qd"])
        return positive / (model.total_mass * model.gravity * self.spec.stride_m)

    def zero_dynamics_eigenvalue(self) -> float:
        """(sigma+ / sigma-)^2, sigma the angular momentum about the stance foot (about +y):
        sigma+ at the step's start, sigma- at its end, just before the strike. The eigenvalue
        of the step-to-step map of the step's hybrid zero dynamics (Westervelt, Grizzle &
        Koditschek 2003): with the outputs held on the plan, the passive ankle's rotation is
        conservative within the step and the strike scales sigma by sigma+/sigma- (the
        joint impulses are internal: sigma+ is sigma- taken about the new stance foot, set by
        the CoM's velocity at touchdown). Below 1 the gait is stable; near 1 a model error
        drifts the step period for many steps (docs/paper-reproduction.md, the impulses)."""
        model = self.model or default_model()
        ev = self.evaluate([0.0, self.period_s])
        sigma = [float(model.stance_angular_momentum(q, qd))
                 for q, qd in zip(ev["q"], ev["qd"], strict=True)]
        return (sigma[0] / sigma[1]) ** 2

    def stability_note(self) -> str:
        """One line when the plan's zero dynamics are marginally stable (eigenvalue above
        MARGINAL_ZERO_DYNAMICS), naming the remedy; "" otherwise (or for a failed plan)."""
        if not self.success:
            return ""
        eig = self.zero_dynamics_eigenvalue()
        if eig <= MARGINAL_ZERO_DYNAMICS:
            return ""
        return (f"zero dynamics' eigenvalue {eig:.3f} > {MARGINAL_ZERO_DYNAMICS:g}: the walk "
                f"forgets a disturbance slowly, and a 10 % model error can make it fall; "
                f"max_zero_dynamics_eigenvalue bounds it (docs/planner.md)")

    def touchdown_com_velocity_mps(self) -> np.ndarray:
        """The CoM's velocity (x, z; m/s) at the step's end, just before the strike."""
        model = self.model or default_model()
        ev = self.evaluate([self.period_s])
        return np.asarray(model.com_velocity(ev["q"][0], ev["qd"][0]), float).ravel()

    # ------------------------------------------------------------------ export
    def trajectory(self, rate_hz: float = 1000.0) -> dict:
        """Dense sampling: samples as [time][joint] in CHAIN_JOINTS order (URDF conventions)."""
        t = self.sample_times(rate_hz)
        ev = self.evaluate(t)
        return {"time_s": t.tolist(), "joint_names": list(CHAIN_JOINTS),
                "positions": ev["q"].tolist(), "velocities": ev["qd"].tolist(),
                "accelerations": ev["qdd"].tolist(), "efforts": ev["tau"].tolist()}

    def to_dict(self, rate_hz: float = 1000.0) -> dict:
        """The plan as the JSON of ``biped plan --json`` (its trajectory sampled at ``rate_hz``)."""
        d = {
            "success": self.success, "message": self.message,
            "cost": self.cost, "cost_continuous": self.cost_continuous,
            "cost_impulse": self.cost_impulse,
            "solve_time_s": self.solve_time_s, "build_time_s": self.build_time_s,
            "iterations": self.iterations, "constraint_violation": self.constraint_violation,
            "stationarity": self.stationarity, "solver_status": self.solver_status,
            "stride_m": self.spec.stride_m, "period_s": self.spec.period_s,
            "impulse_weight": self.spec.impulse_weight, "request": self.spec.to_dict(),
            "coefficients": {"alpha": _list(self.alpha), "beta": _list(self.beta)},
            "swing": {"names": list(SwingPath.PARAM_NAMES),
                      "values": self.swing.params() if self.swing else []},
            "torso": {"scheme": self.torso_scheme, "doc": TORSO_SCHEME_DOC,
                      "nodes": self.torso_nodes, "coeffs": _list(self.torso_coeffs)},
            "impulse_torques": _list(self.impulse_torques),
            "impulse_joint_names": list(ACTUATED_JOINTS),
            "ground_impulse": _list(self.ground_impulse),
            "trailing_foot_velocity": _list(self.trailing_foot_velocity),
            "max_abs_ankle_torque": self.max_abs_ankle_torque,
            "min_normal_force_n": self.min_normal_force_n,
            "max_friction_ratio": self.max_friction_ratio,
            "com_height_range_m": self.com_height_range_m,
            "urdf": str(shipped_urdf_path()),
            "impulse_model": self.spec.impulse_model,
        }
        if self.spec.impulse_model == "pulse":
            d["pulse"] = {"duration_s": self.spec.pulse_duration_s,
                          "torque_nm": _list(self.pulse_torque_nm()),
                          "lag_bound_rad": self.pulse_lag_bound_rad()}
        if len(self.torso_coeffs):
            d["trajectory"] = self.trajectory(rate_hz)
            d["max_abs_ankle_torque_1khz"] = self.ankle_torque_resampled(1000.0)
            d["peak_demand_nm_1khz"] = self.peak_demand_nm(1000.0)
            d["zero_dynamics_eigenvalue"] = self.zero_dynamics_eigenvalue()
            d["touchdown_com_velocity_mps"] = _list(self.touchdown_com_velocity_mps())
        return d

    def to_json(self, rate_hz: float = 1000.0) -> str:
        """The plan as JSON text (NaN and inf written as null)."""
        return json.dumps(_clean(self.to_dict(rate_hz)), indent=1)

    @classmethod
    def from_dict(cls, d: dict, model: BipedModel | None = None) -> "Plan":
        """The plan a :meth:`to_dict` dict describes (evaluates like the original)."""
        spec = GaitSpec(**d["request"])
        return cls(spec=spec, success=d["success"], message=d["message"],
                   alpha=np.array(d["coefficients"]["alpha"]),
                   beta=np.array(d["coefficients"]["beta"]),
                   swing=(SwingPath.from_params(d["swing"]["values"]) if d["swing"]["values"]
                          else None),
                   torso_coeffs=np.array(d["torso"]["coeffs"]), torso_nodes=d["torso"]["nodes"],
                   torso_scheme=d["torso"]["scheme"],
                   cost=_num(d["cost"]), cost_continuous=_num(d["cost_continuous"]),
                   cost_impulse=_num(d["cost_impulse"]), solve_time_s=d["solve_time_s"],
                   build_time_s=d["build_time_s"], iterations=d["iterations"],
                   constraint_violation=_num(d["constraint_violation"]),
                   stationarity=_num(d.get("stationarity")),
                   impulse_torques=np.array(d["impulse_torques"]),
                   ground_impulse=np.array(d["ground_impulse"]),
                   trailing_foot_velocity=np.array(d.get("trailing_foot_velocity", [])),
                   max_abs_ankle_torque=_num(d["max_abs_ankle_torque"]),
                   min_normal_force_n=_num(d["min_normal_force_n"]),
                   max_friction_ratio=_num(d.get("max_friction_ratio")),
                   com_height_range_m=_num(d["com_height_range_m"]),
                   solver_status=d.get("solver_status", ""), model=model)


def actuated_work_j(t, tau, qd) -> tuple[float, float]:
    """(positive, net) work (J) of the four actuated chain joints over samples at times ``t``
    (s) of the chain efforts ``tau`` and rates ``qd`` (N x 5, CHAIN_JOINTS order; the passive
    ankle's column is left out): the trapezoid of sum_i max(tau_i qd_i, 0) (each joint's
    positive work counted alone: a motor does not recover another's) and of sum_i tau_i qd_i."""
    t = np.asarray(t, float)
    power = np.asarray(tau, float)[:, 1:] * np.asarray(qd, float)[:, 1:]
    dt = np.diff(t)

    def integral(y):
        return float(np.sum(dt[:, None] * 0.5 * (y[1:] + y[:-1])))

    return integral(np.maximum(power, 0.0)), integral(power)


def _list(a) -> list:
    return [float(x) for x in np.asarray(a, float).ravel()]


def _num(x) -> float:
    return math.nan if x is None else float(x)


def _clean(obj):
    """JSON has no NaN/inf: write them as null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


__all__ = ["Plan", "PlanEvaluator", "Multipliers", "evaluator_for", "TORSO_SCHEME", "asdict"]
