"""The lower-level controller's law (pure: no rclpy).

Two laws, selected by ``ControllerConfig.mode``:

* ``"phase-ct"`` (default) -- phase-indexed computed torque (input-output linearisation on
  the nominal model, hybrid-zero-dynamics style). Outputs y = q_a - h(s(q)) with q_a the four
  actuated joints and h the plan re-expressed in the measured phase s (:mod:`.reference`);
  u = (J_y M^-1 B)^-1 (v + J_y M^-1 h_bias - Jdot_y qd),  v = -Kp y - Kd ydot (per joint).
  On the planned orbit with the nominal model this u *is* the plan's feed-forward torque.
  The joint impulses for the coming switch are recomputed from the state so that the impact
  keeps the outputs' rates at zero (:func:`invariant_impulse_function`); on the planned orbit
  they are the plan's impulses.
  At every step start the output's offset from the (new) reference is blended out over the
  first part of the step (a cubic in s matching the offset and its rate), so that neither a
  new plan nor a perturbed impact makes the reference jump.
  A plan with ``impulse_model: pulse``: no joint impulses go to the impact (it is passive);
  the impulses that would have kept the outputs' rates at zero (the invariant ones, computed
  up to the strike) are delivered after it as a constant torque pulse du / D for the plan's
  D = pulse_duration_s, on the same motors, added to the law's torques and clipped with them
  at the limit; during the pulse the law's rate feedback is off (the pulse is the rate
  correction: with it on, both would act) and the blend starts with the rate offset the pulse
  removes already gone. So at the pulse's end the outputs' rates are those of the reference,
  as far as the limit allows; the position lag the pulse leaves (about D ydot / 2) is the
  position feedback's.
* ``"time-pd"`` -- the baseline the notes say falls: the plan's feed-forward torque at the
  time since touch-down plus a joint PD on the plan's angles at that time.

Units: Kp in 1/s^2 and Kd in 1/s for phase-ct (they shape ydd = v); N m/rad and N m s/rad for
time-pd.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from biped_controller.control.config import ControllerConfig
from biped_controller.control.reference import PhaseReference, reference_expression
from biped_planner.compiled import BufferedFunction
from biped_planner.model.dynamics import (
    ACTUATED_RELABEL,
    B_ACT,
    N_ROBOT,
    BipedModel,
    generic_functions,
)
from biped_planner.plan import Plan


@functools.lru_cache(maxsize=4)
def phase_law_function(n_coeffs: int) -> ca.Function:
    """u, y, ydot, s, sdot, h from the state and the reference's coefficients (one CasADi call).

    Inputs: q (5), qd (5), C, C_s, C_ss (4 x n_coeffs), com range (2: c_x at s = 0, 1),
    kp (4), kd (4), blend (10: offset d0 (4), its s-rate d1 (4), s0, s_b), robot (the nominal
    model's robot_vector).
    """
    q, qd = ca.SX.sym("q", 5), ca.SX.sym("qd", 5)
    robot = ca.SX.sym("robot", N_ROBOT)
    fns = generic_functions()
    C = [ca.SX.sym(n, 4, n_coeffs) for n in ("c", "c_s", "c_ss")]
    crange, kp, kd = ca.SX.sym("com_range", 2), ca.SX.sym("kp", 4), ca.SX.sym("kd", 4)
    blend = ca.SX.sym("blend", 10)
    d0, d1, s0, sb = blend[0:4], blend[4:8], blend[8], blend[9]
    s = (fns["com"](q, robot)[0] - crange[0]) / (crange[1] - crange[0])
    ss = ca.SX.sym("s")
    h_s, _, _ = reference_expression(ss, *C)
    # cubic Hermite offset: value d0, slope d1 at s0; zero value and slope at s_b
    w = ca.fmin(ca.fmax((ss - s0) / (sb - s0), 0.0), 1.0)
    L = sb - s0
    H0 = 2 * w ** 3 - 3 * w ** 2 + 1
    H1 = (w ** 3 - 2 * w ** 2 + w) * L
    h_total = h_s + d0 * H0 + d1 * H1
    y_s = ca.Function("y_of_s", [ss, *C, blend], [h_total])
    Y = q[1:5] - y_s(s, *C, blend)                      # outputs as functions of q
    J = ca.jacobian(Y, q)
    ydot = ca.mtimes(J, qd)
    Jdot_qd = ca.mtimes(ca.jacobian(ydot, q), qd)
    M = fns["mass_matrix"](q, robot)
    hb = fns["bias"](q, qd, robot)
    A = ca.mtimes(J, ca.solve(M, ca.DM(B_ACT)))
    v = -kp * Y - kd * ydot
    u = ca.solve(A, v + ca.mtimes(J, ca.solve(M, hb)) - Jdot_qd)
    sdot = ca.mtimes(ca.jacobian(s, q), qd)
    return ca.Function("phase_ct_law", [q, qd, *C, crange, kp, kd, blend, robot],
                       [u, Y, ydot, s, sdot, y_s(s, *C, blend)],
                       ["q", "qd", "c", "c_s", "c_ss", "com_range", "kp", "kd", "blend", "robot"],
                       ["u", "y", "ydot", "s", "sdot", "h"])


@functools.lru_cache(maxsize=4)
def invariant_impulse_function(n_coeffs: int) -> ca.Function:
    """Joint impulses that make the coming heel strike keep the outputs' rates at zero.

    If the strike happened at state (q, qd): q+ = R q, qd+ = A qd + B du (the model's impact
    map, linear in qd and du). The impulses solving J_y(q+) qd+ = 0 (4 equations, 4 unknowns)
    make the post-impact velocity tangent to the zero dynamics: the impact keeps the
    hybrid zero dynamics invariant for any speed along it, not only on the planned orbit (where
    they equal the plan's impulses). Inputs: q, qd (5), the reference coefficients (as the
    law), com range, robot (the nominal model's robot_vector). Output: du (4).
    """
    q, qd = ca.SX.sym("q", 5), ca.SX.sym("qd", 5)
    robot = ca.SX.sym("robot", N_ROBOT)
    fns = generic_functions()
    du = ca.SX.sym("du", 4)
    C = [ca.SX.sym(n, 4, n_coeffs) for n in ("c", "c_s", "c_ss")]
    crange = ca.SX.sym("com_range", 2)
    q_plus, qd_plus = fns["impact_map"](q, qd, du, robot)[0:2]
    A = ca.jacobian(qd_plus, du)                                   # qd+ is affine in du
    b = ca.substitute(qd_plus, du, ca.SX.zeros(4))
    qq = ca.SX.sym("qq", 5)
    s = (fns["com"](qq, robot)[0] - crange[0]) / (crange[1] - crange[0])
    h, _, _ = reference_expression(s, *C)
    Jy = ca.substitute(ca.jacobian(qq[1:5] - h, qq), qq, q_plus)
    du_star = -ca.solve(ca.mtimes(Jy, A), ca.mtimes(Jy, b))
    return ca.Function("invariant_impulse", [q, qd, *C, crange, robot], [du_star],
                       ["q", "qd", "c", "c_s", "c_ss", "com_range", "robot"], ["du"])


PACK_OUT = {"u": slice(0, 4), "y": slice(4, 8), "ydot": slice(8, 12), "s": 12, "sdot": 13,
            "h": slice(14, 18), "du": slice(18, 22)}


@functools.lru_cache(maxsize=4)
def control_step_function(n_coeffs: int) -> ca.Function:
    """The law and the switch impulses as one single-input, single-output function (packed
    vectors, so that a compiled version runs on fixed buffers in a few microseconds), for
    every robot.

    Input x = [q (5), qd (5), C, C_s, C_ss (4 n_coeffs each, column-major), com range (2),
    kp (4), kd (4), blend (10), robot (N_ROBOT)]; output as PACK_OUT.
    """
    n = 4 * n_coeffs
    x = ca.SX.sym("x", 10 + 3 * n + 20 + N_ROBOT)
    q, qd = x[0:5], x[5:10]
    C = [ca.reshape(x[10 + i * n: 10 + (i + 1) * n], 4, n_coeffs) for i in range(3)]
    o = 10 + 3 * n
    crange, kp, kd, blend = x[o:o + 2], x[o + 2:o + 6], x[o + 6:o + 10], x[o + 10:o + 20]
    robot = x[o + 20:]
    u, y, ydot, s, sdot, h = phase_law_function(n_coeffs)(q, qd, *C, crange, kp, kd, blend,
                                                         robot)
    du = invariant_impulse_function(n_coeffs)(q, qd, *C, crange, robot)
    return ca.Function("control_step", [x], [ca.vertcat(u, y, ydot, s, sdot, h, du)])


@functools.lru_cache(maxsize=4)
def compiled_control_step(n_coeffs: int) -> ca.Function:
    """The compiled control step (cached on disk; one for every robot), or the CasADi
    virtual machine without a compiler."""
    from biped_planner.compiled import compile_functions

    fn = control_step_function(n_coeffs)
    try:
        compiled = compile_functions({fn.name(): fn})
    except Exception:  # noqa: BLE001 - a broken compiler leaves the virtual machine
        compiled = None
    return compiled[fn.name()] if compiled else fn


@dataclass
class ControlOutput:
    """One control step's result (chain labels, N m, N m s, rad)."""
    u: np.ndarray                 # actuated torques (4), clipped at the effort limit
    du_switch: np.ndarray         # joint impulses for the coming heel strike (4; 0: a pulse)
    reference: np.ndarray         # desired actuated angles (4)
    error: np.ndarray             # actual - desired (4)
    error_rate: np.ndarray
    phase: float
    mode: str
    demand: np.ndarray = None     # the torques before the clip (4; with a pulse, included)


@dataclass
class WalkingController:
    """Tracks a plan; a new plan is taken at the next step boundary (with blending)."""

    model: BipedModel
    plan: Plan
    #: None: the defaults carried to the model's robot (ControllerConfig.for_robot).
    config: ControllerConfig | None = None

    def __post_init__(self):
        config = self.config or ControllerConfig.for_robot(self.model.params)
        self.config = config.validated()
        self.reference = PhaseReference(self.plan, self.config.reference_degree)
        self._pending: Plan | None = None
        self._pending_config: ControllerConfig | None = None
        self._blend = np.zeros(10)
        self._blend[9] = self.config.blend_phase
        self.step_start_time = 0.0
        self.step_index = 0
        self._du_next = np.zeros(4)      # a pulse plan's impulses for the coming strike (kept)
        self._pulse_s = 0.0              # ... and the pulse's duration
        self._pulse = np.zeros(4)        # the pulse's torques (new labels) ...
        self._pulse_end = -np.inf        # ... until this sim time
        n = self.config.reference_degree + 1
        self._step = BufferedFunction(compiled_control_step(n) if self.config.compile
                                      else control_step_function(n))
        self._n4 = 4 * n
        o = 10 + 3 * self._n4
        self._x_com, self._x_gain, self._x_blend = (slice(o, o + 2), slice(o + 2, o + 10),
                                                    slice(o + 10, o + 20))
        self._step.x[self._x_gain] = np.concatenate([self.config.kp, self.config.kd])
        self._step.x[o + 20:] = self.model.robot       # the controller's (nominal) model
        self._load_reference()

    # ------------------------------------------------------------------ plan handling
    def set_plan(self, plan: Plan) -> None:
        """Queue a plan; it is taken at the next step boundary."""
        PhaseReference(plan, self.config.reference_degree)      # validate now (raises)
        self._pending = plan

    #: What :meth:`set_config` may change (the rest shapes the compiled step or the reference).
    LIVE_FIELDS = ("kp", "kd", "pd_kp", "pd_kd", "blend_phase", "plan_change_blend_phase",
                   "safe_damping", "switch_impulse", "max_switch_impulse_nms")

    def set_config(self, config: ControllerConfig) -> None:
        """Queue new settings (gains, blending, impulses: :attr:`LIVE_FIELDS`); they are taken
        at the next step boundary, like a plan. Raises FieldError for a bad one, ValueError if
        a field outside LIVE_FIELDS differs."""
        config = config.validated()
        fixed = [f for f in ("mode", "reference_degree", "compile")
                 if getattr(config, f) != getattr(self.config, f)]
        if fixed:
            raise ValueError(f"{fixed[0]}: cannot change while running")
        self._pending_config = config

    @property
    def pending(self) -> bool:
        """True while a plan waits for the next step boundary."""
        return self._pending is not None

    def start_step(self, t: float, q, qd, step_index: int) -> bool:
        """Call at each touch-down (and at start): takes pending settings and a pending plan,
        sets the blend so that the reference starts where the robot is. Returns True if a new
        plan was taken."""
        taken = False
        if self._pending_config is not None:
            self.config, self._pending_config = self._pending_config, None
        if self._pending is not None:
            self.plan, self._pending = self._pending, None
            self.reference = PhaseReference(self.plan, self.config.reference_degree)
            self._load_reference()
            taken = True
        self.step_start_time, self.step_index = t, step_index
        pulse = step_index > 0 and bool(np.any(self._du_next))
        if pulse:                 # the strike was passive: its impulses go out as a pulse now
            self._pulse = ACTUATED_RELABEL @ self._du_next / self._pulse_s
            self._pulse_end = t + self._pulse_s
            self._du_next = np.zeros(4)
        else:
            self._pulse, self._pulse_end = np.zeros(4), -np.inf
        self._gains(rate_feedback=not pulse)
        self._blend[:] = 0.0
        blend_to = self.config.plan_change_blend_phase if taken else self.config.blend_phase
        self._blend[9] = blend_to
        if self.config.mode == "phase-ct":
            out = self._evaluate(q, qd)
            y, ydot, s, sdot = (out[PACK_OUT["y"]], out[PACK_OUT["ydot"]], out[PACK_OUT["s"]],
                                out[PACK_OUT["sdot"]])
            s0 = float(min(s, blend_to - 1e-3))
            self._blend[0:4] = y
            # with a pulse, the rate offset is the pulse's to remove (the blend starts without)
            self._blend[4:8] = ydot / sdot if abs(sdot) > 1e-6 and not pulse else 0.0
            self._blend[8] = s0
            self._blend[9] = blend_to
        return taken

    def _gains(self, rate_feedback: bool = True):
        """The law's gains into its buffer (the rate gain zero while a pulse acts)."""
        kd = np.asarray(self.config.kd, float) * (1.0 if rate_feedback else 0.0)
        self._step.x[self._x_gain] = np.concatenate([self.config.kp, kd])

    @property
    def pulsing(self) -> bool:
        """True while a pulse (impulse_model pulse) is being delivered."""
        return bool(np.any(self._pulse))

    def _com_range(self):
        return np.array([self.reference.com_x0, self.reference.com_x1])

    def _load_reference(self):
        ref, n4, x = self.reference, self._n4, self._step.x
        for i, c in enumerate((ref.coeffs, ref.coeffs_s, ref.coeffs_ss)):
            x[10 + i * n4: 10 + (i + 1) * n4] = c.reshape(-1, order="F")
        x[self._x_com] = self._com_range()

    def _evaluate(self, q, qd) -> np.ndarray:
        x = self._step.x
        x[0:5], x[5:10] = q, qd
        x[self._x_blend] = self._blend
        return self._step.call()[:, 0]

    # ------------------------------------------------------------------ the law
    def compute(self, t: float, q, qd) -> ControlOutput:
        """The torques (saturated at the effort limit) and the switch impulses for the state (q,
        qd) at sim time t (s), with the reference, the output error and its rate, and the phase."""
        ref = self.reference
        limit = self.model.effort_limit
        out = None
        if self.pulsing and t >= self._pulse_end - 1e-12:          # the pulse is over
            self._pulse, self._pulse_end = np.zeros(4), -np.inf
            self._gains()
        if self.config.mode == "phase-ct":
            out = self._evaluate(q, qd)
            u, y, ydot, h = (out[PACK_OUT[k]].copy() for k in ("u", "y", "ydot", "h"))
            phase = float(out[PACK_OUT["s"]])
        else:
            tau_s = float(np.clip(t - self.step_start_time, 0.0, ref.period_s))
            ev = self.plan.evaluate([tau_s])
            qa_d, qad_d = ev["q"][0, 1:5], ev["qd"][0, 1:5]
            u_ff = ev["tau"][0, 1:5]
            q, qd = np.asarray(q, float), np.asarray(qd, float)
            y, ydot = q[1:5] - qa_d, qd[1:5] - qad_d
            u = u_ff - np.array(self.config.pd_kp) * y - np.array(self.config.pd_kd) * ydot
            h = qa_d
            phase = tau_s / ref.period_s
        mode = self.config.switch_impulse
        if mode == "invariant" and out is not None:
            du = np.clip(out[PACK_OUT["du"]], -self.config.max_switch_impulse_nms,
                         self.config.max_switch_impulse_nms)
        elif mode == "none":
            du = np.zeros(4)
        else:
            du = ref.impulse_torques
        du = np.array(du, float)
        if self.plan.spec.impulse_model == "pulse":
            # delivered after the strike, as a pulse (start_step); the impact is passive
            self._du_next, self._pulse_s = du, self.plan.spec.pulse_duration_s
            du = np.zeros(4)
        else:
            self._du_next = np.zeros(4)
        demand = u + self._pulse
        return ControlOutput(u=np.clip(demand, -limit, limit), du_switch=du, reference=h,
                             error=y, error_rate=ydot, phase=phase, mode=self.config.mode,
                             demand=demand)

    def safe_output(self, qd) -> np.ndarray:
        """Damping only (safe mode)."""
        return -self.config.safe_damping * np.asarray(qd, float)[1:5]
