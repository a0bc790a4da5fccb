"""The paper's transcription: Fourier waist -> IK -> torso BVP -> inverse dynamics -> J.

Decision variables are the Fourier coefficients alpha, beta of the waist (Eqs. 21-23; with
``use_impulse=False`` the odd sine terms are dropped). For given coefficients, every quantity
of the step is a function of them (the paper's Fig. 3):

1. waist z_b(t) and swing foot z_c(t) at the Chebyshev-Lobatto nodes t_k, k = 0..K;
2. legs by inverse kinematics (Eqs. 24-25);
3. torso pitch theta(t) = sum_j c_j T_j(2t/t_f - 1) (degree K+2) from the unactuated-ankle
   equation (row 1 of the inverse dynamics) collocated at all K+1 nodes, with the paper's
   boundary conditions: Eq. 28 (theta(0) = theta(t_f), the torso is not relabelled) and
   Eq. 14 (momentum conservation at the impact: the passive-ankle row of the impulse-momentum
   equations, ``BipedModel.switch_impulses``). ``torso="linear"``: the residual linearised
   about the upright torso (theta = theta' = theta'' = 0, the paper's Eq. 27), one linear solve.
   ``torso="exact"``: Newton (CasADi rootfinder) from the linear solution; derivatives by the
   implicit function theorem;
4. joint torques u_2..u_5 at the nodes (Eqs. 29-32), the impulsive torques and the ground
   impulse at the switch (Eqs. 33-36), and J = J_L + J_H (Eqs. 37-39) with J_L by
   Clenshaw-Curtis quadrature on the nodes.

J is a sum of squares r(x)^T r(x); the solvers get the Gauss-Newton Hessian 2 J_r^T J_r.
Stride, period, W, the swing path and the robot (its :func:`~.model.dynamics.robot_vector`,
coil-loss weights and limits) are NLP parameters, and so are the constraint bounds that
depend on them (:meth:`FourierTranscription.bounds`): one built solver serves every request
and every robot with the same (modes, impulse on/off, torso mode, node count, options).
"""
from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .compiled import cached_groups, manifest_key
from .constraints import stack_constraints
from .gait import GaitSpec, PlannerOptions
from .model.dynamics import (
    ACTUATED_RELABEL,
    N_ROBOT,
    R_GRAVITY,
    R_LENGTH,
    R_MASS,
    REL_FROM_ABS,
    BipedModel,
    generic_functions,
)
from .model.ik import leg_ik_function
from .model.params import impulse_scale, leg_span2
from .trajectory import Chebyshev, SwingPath, WaistBasis, chebyshev_terms, swing_foot_state

# NLP parameter vector layout: the request's numbers, the objective scale, then the robot
P_STRIDE, P_PERIOD, P_W, P_BUMP, P_TDK, P_FSCALE = range(6)
P_ROBOT = slice(6, 6 + N_ROBOT)                      # model.dynamics.robot_vector
P_R_OVER_KT2 = slice(6 + N_ROBOT, 10 + N_ROBOT)      # coil-loss weights of the 4 actuated joints
P_EFFORT, P_VELOCITY = 10 + N_ROBOT, 11 + N_ROBOT    # joint limits (N m, rad/s)
P_KNEE = slice(12 + N_ROBOT, 14 + N_ROBOT)          # the physical knee's limits (rad, flexion)
N_PARAMS = 14 + N_ROBOT
#: impulse_model "pulse" only: one more parameter, the pulse's duration (s)
P_PULSE = N_PARAMS
# A bounded zero dynamics (GaitSpec.max_zero_dynamics_eigenvalue > 0) only: one more
# parameter, the bound, after the pulse's when there is one (FourierTranscription.p_zero_dyn).
#: impulse_model "pulse": the pulse window [0, pulse_duration_s] is checked at this many
#: evenly spaced times (both ends included): every 0.25 ms for 5 ms, 0.4 ms for 8 ms.
PULSE_SAMPLES = 21
#: ... against the effort limit less this fraction, so that the plan's 1 kHz resampling
#: (between the samples) keeps to the limit itself.
PULSE_LIMIT_MARGIN = 1e-3


def robot_parameters(model: BipedModel) -> np.ndarray:
    """The robot's slots of the NLP parameter vector (P_ROBOT .. P_KNEE), in order."""
    return np.concatenate([model.robot, model.r_over_kt2,
                           [model.effort_limit, model.velocity_limit],
                           model.params.knee_limits_rad])


def node_dynamics_function() -> ca.Function:
    """Per-node map: leg pitches (+rates, accels), torso (theta, theta', theta'') and the
    robot vector -> (tau (5), ground force (2), q (5), qd (5), qdd (5))."""
    phi_l, phid_l, phidd_l = ca.SX.sym("phi", 4), ca.SX.sym("phid", 4), ca.SX.sym("phidd", 4)
    th, robot = ca.SX.sym("torso", 3), ca.SX.sym("robot", N_ROBOT)
    fns = generic_functions()
    q, qd, qdd = _full_state(phi_l, phid_l, phidd_l, th)
    tau = fns["inverse_dynamics"](q, qd, qdd, robot)
    force = fns["ground_reaction"](q, qd, qdd, robot)
    return ca.Function("node_dynamics", [phi_l, phid_l, phidd_l, th, robot],
                       [tau, force, q, qd, qdd],
                       ["phi", "phid", "phidd", "torso", "robot"],
                       ["tau", "force", "q", "qd", "qdd"])


def _full_state(phi_l, phid_l, phidd_l, th):
    """Relative joint angles, rates, accelerations from leg pitches and torso (SX)."""
    R = ca.DM(REL_FROM_ABS)

    def full(legs, t):
        return ca.vertcat(legs[0], legs[1], t, legs[2], legs[3])

    return (ca.mtimes(R, full(phi_l, th[0])), ca.mtimes(R, full(phid_l, th[1])),
            ca.mtimes(R, full(phidd_l, th[2])))


def ankle_partials_function() -> ca.Function:
    """Per node: ankle torque (row 1 of the inverse dynamics) and its partials with respect
    to the torso's (theta, theta', theta''); last input the robot vector."""
    phi_l, phid_l, phidd_l = ca.SX.sym("phi", 4), ca.SX.sym("phid", 4), ca.SX.sym("phidd", 4)
    th, robot = ca.SX.sym("torso", 3), ca.SX.sym("robot", N_ROBOT)
    q, qd, qdd = _full_state(phi_l, phid_l, phidd_l, th)
    tau1 = generic_functions()["inverse_dynamics"](q, qd, qdd, robot)[0]
    return ca.Function("ankle_partials", [phi_l, phid_l, phidd_l, th, robot],
                       [tau1, ca.jacobian(tau1, th).T])


def switch_residual_function() -> ca.Function:
    """Eq. 14 as a residual: the passive-ankle row of the impulse-momentum equations at the
    switch, from the legs at t_f (12: pitches, rates) and at 0 and the torso ends
    (theta(t_f), theta'(t_f), theta(0), theta'(0)); with its gradient in the torso ends.
    Last input the robot vector."""
    legs_f, legs_0, ends = ca.SX.sym("legs_f", 8), ca.SX.sym("legs_0", 8), ca.SX.sym("ends", 4)
    robot = ca.SX.sym("robot", N_ROBOT)
    zero4 = ca.SX.zeros(4)
    q_f, qd_f, _ = _full_state(legs_f[0:4], legs_f[4:8], zero4, ca.vertcat(ends[0], ends[1], 0))
    _, qd_0, _ = _full_state(legs_0[0:4], legs_0[4:8], zero4, ca.vertcat(ends[2], ends[3], 0))
    res = generic_functions()["switch_impulses"](q_f, qd_f, qd_0, robot)[2]
    return ca.Function("switch_residual", [legs_f, legs_0, ends, robot],
                       [res, ca.jacobian(res, ends)])


@dataclass
class SolveOutcome:
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    iterations: int
    solver_status: str
    solve_time_s: float
    stationarity: float
    constraint_violation: float


class FourierTranscription:
    """The NLP of one problem structure, for every robot; call :meth:`solve` with the
    parameters of a request and a robot (:meth:`parameters`)."""

    def __init__(self, modes: int, use_impulse: bool, torso: str,
                 options: PlannerOptions, solver: str = "sqpmethod", progress=None,
                 impulse_model: str = "ideal", bounded_zero_dynamics: bool = False):
        t0 = time.perf_counter()
        self.options = options
        self.modes, self.use_impulse = modes, use_impulse
        self.impulse_model = impulse_model
        self.pulse = impulse_model == "pulse"
        self.bounded_zero_dynamics = bounded_zero_dynamics
        self.p_zero_dyn = N_PARAMS + (1 if self.pulse else 0)
        self.n_params = self.p_zero_dyn + (1 if bounded_zero_dynamics else 0)
        self.torso, self.solver_name = torso, solver
        self.K = options.nodes
        self.n_cheb = self.K + 3
        unit_basis = WaistBasis(modes, 1.0)
        self.basis_size = unit_basis.size
        free = [i for i in range(unit_basis.size)
                if use_impulse or i not in unit_basis.impulse_indices()]
        self.free_indices = free
        self.nx = 2 * len(free)
        self._build_graph(unit_basis)
        self._build_solver(progress)
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ graph
    def _build_graph(self, unit_basis: WaistBasis):
        K, P, opt = self.K, self.n_cheb, self.options
        cheb = Chebyshev(1.0)
        tau_nodes = cheb.lobatto_nodes(K)                  # normalised times s_k in [0, 1]
        self.unit_nodes = tau_nodes
        cc_unit = cheb.clenshaw_curtis_weights(K)          # weights on [0, 1]
        x = ca.MX.sym("x", self.nx)
        p = ca.MX.sym("p", self.n_params)
        S, tf, W = p[P_STRIDE], p[P_PERIOD], p[P_W]
        sel = np.zeros((self.basis_size, len(self.free_indices)))
        for j, i in enumerate(self.free_indices):
            sel[i, j] = 1.0
        self.selection = sel
        alpha = ca.mtimes(ca.DM(sel), x[: len(self.free_indices)])
        beta = ca.mtimes(ca.DM(sel), x[len(self.free_indices):])
        robot = p[P_ROBOT]

        def row(u, v):
            return ca.horzcat(u, v).T               # (2 x n)

        def legs_at(s, B):
            """The waist (Eqs. 1-6: x = S s + B alpha, z = B beta, with B = the basis and its
            first two s-derivatives at the normalised times s, a column of n), the swing foot
            (SwingPath's formulas, with symbolic stride, period and shape) and the legs'
            inverse kinematics there. Returns (hip x, hip z), (foot x, foot z) (columns) and
            the IK's (phi, phid, phidd, reach) (rows: one column per time)."""
            hip_x = S * s + ca.mtimes(B[0], alpha)
            hip_xd = S / tf + ca.mtimes(B[1], alpha) / tf
            hip_xdd = ca.mtimes(B[2], alpha) / tf ** 2
            hip_z = ca.mtimes(B[0], beta)
            hip_zd = ca.mtimes(B[1], beta) / tf
            hip_zdd = ca.mtimes(B[2], beta) / tf ** 2
            (fx, fz), (fxd, fzd), (fxdd, fzdd) = swing_foot_state(s, S, tf, p[P_BUMP],
                                                                  p[P_TDK])
            ik = leg_ik_function().map(s.shape[0])
            legs = ik(row(hip_x, hip_z), row(hip_xd, hip_zd), row(hip_xdd, hip_zdd),
                      row(fx, fz), row(fxd, fzd), row(fxdd, fzdd), robot[R_LENGTH])
            return (hip_x, hip_z), (fx, fz), legs

        def torso_rows(T, c):
            """theta, theta', theta'' (3 x n) of the torso series c, with T its time-derivative
            matrices at the n times."""
            return ca.vertcat(ca.mtimes(T[0], c).T, ca.mtimes(T[1], c).T, ca.mtimes(T[2], c).T)

        (hip_x, hip_z), (fx, fz), (phi, phid, phidd, reach) = legs_at(
            ca.DM(tau_nodes), [ca.DM(unit_basis.matrix(tau_nodes, d)) for d in (0, 1, 2)])
        dyn = node_dynamics_function().map(K + 1)
        D = [ca.DM(cheb.matrix(tau_nodes, P, d)) for d in (0, 1, 2)]   # unit-time matrices
        bc_row = ca.DM(cheb.matrix([0.0], P, 0) - cheb.matrix([1.0], P, 0))

        # ---- torso BVP: R(c) = [ankle torque at all nodes; Eq. 28; Eq. 14] = 0 by Newton.
        # The Jacobian is assembled from per-node partials (the residual at node k depends on c
        # only through theta, theta', theta'' there), so a Newton step costs one pass over the
        # nodes and one (K+3)^2 solve. The first step from c = 0 is the linearisation about the
        # upright torso (the paper's Eq. 27): that is the "linear" mode.
        ankle = ankle_partials_function().map(K + 1)
        switch = switch_residual_function()
        Dt = [D[0], D[1] / tf, D[2] / tf ** 2]                 # time-derivative matrices
        ends = ca.vertcat(Dt[0][K, :], Dt[1][K, :], Dt[0][0, :], Dt[1][0, :])
        legs_end = [ca.vertcat(phi[:, i], phid[:, i]) for i in (K, 0)]

        def residual_and_jacobian(cc):
            th = torso_rows(Dt, cc)
            tau1, dtau1 = ankle(phi, phid, phidd, th, robot)   # (1 x K+1), (3 x K+1)
            jac_nodes = sum(ca.repmat(dtau1[i, :].T, 1, P) * Dt[i] for i in range(3))
            th_ends = ca.mtimes(ends, cc)
            mom, dmom = switch(legs_end[0], legs_end[1], th_ends, robot)
            R = ca.vertcat(tau1.T, ca.mtimes(bc_row, cc), mom)
            J = ca.vertcat(jac_nodes, bc_row, ca.mtimes(dmom, ends))
            return R, J

        R0, J0 = residual_and_jacobian(ca.DM.zeros(P))
        c_lin = -ca.solve(J0, R0, "qr")

        def newton(c0, implicit: bool):
            """Newton from c0. implicit=True: the iterations are hidden from differentiation and
            one last step is differentiated with J held: its derivative is the implicit-function
            derivative -J^-1 dR/dx (cheap first derivatives). implicit=False: derivatives of
            every order through all the steps (for the exact Hessian)."""
            cc = ca.stop_diff(c0, 1) if implicit else c0
            for _ in range(opt.newton_steps):
                R, J = residual_and_jacobian(cc)
                cc = cc - ca.solve(J, R, "qr")
            if implicit:
                cc = ca.stop_diff(cc, 1)
            R, J = residual_and_jacobian(cc)
            return cc - ca.solve(ca.stop_diff(J, 1) if implicit else J, R, "qr")

        def newton_plain(c0, steps):
            cc = c0
            for _ in range(steps):
                R, J = residual_and_jacobian(cc)
                cc = cc - ca.solve(J, R, "qr")
            return cc

        c_sol = newton(c_lin, True) if self.torso == "exact" else c_lin
        leg = robot[R_LENGTH][0] + robot[R_LENGTH][1]
        # The knee's flexion kappa fixes the leg's span: span^2 = a^2 + b^2 + 2ab cos(kappa)
        # (a, b: shank and thigh), decreasing in kappa; so the knee limits are bounds on the
        # span, tightening the reach bounds (with the default limits [0, pi] they do not).
        knee_span2 = [leg_span2(robot[R_LENGTH][0], robot[R_LENGTH][1], p[P_KNEE][k], ca.cos)
                      for k in (1, 0)]                       # at the upper, the lower limit
        span2_lb = ca.fmax((opt.reach_min * leg) ** 2, knee_span2[0])
        span2_ub = ca.fmin((opt.reach_max * leg) ** 2, knee_span2[1])
        span2 = ca.vertcat((hip_x ** 2 + hip_z ** 2).T, ((hip_x - fx) ** 2 + (hip_z - fz) ** 2).T)
        w_q = ca.DM(np.sqrt(cc_unit)) * ca.sqrt(tf)                # sqrt of quadrature weights
        w_j = ca.sqrt(p[P_R_OVER_KT2])
        mg = ca.sum1(robot[R_MASS]) * robot[R_GRAVITY]
        impulse_ns = impulse_scale(ca.sum1(robot[R_MASS]), robot[R_GRAVITY], leg)
        mu, eff, vel = opt.mu, p[P_EFFORT], p[P_VELOCITY]
        inf = np.inf

        def pulse_window(c_torso, du):
            """impulse_model pulse: the switch impulses du (old labels) as a torque pulse
            du_new / D over [0, D] of the step (new labels: the same motors), D the pulse
            duration. At PULSE_SAMPLES times of the window: the continuous torques u(t) of the
            plan (the same pipeline as at the nodes: waist, IK, torso series, inverse
            dynamics), the constraint |u(t) + du_new / D| <= effort limit per joint, and the
            pulse's coil losses: the window's true integral of (u + du_new/D)^2 minus the
            integral of u^2 that J_L's quadrature already counts, = D ((c + m)^2 - m^2) per
            joint with c = du_new / D and m the window's mean of u (trapezoid). Returns (the
            -D m^2 part, the residuals sqrt(w D) (c + m) of the rest, the constraint, the
            demanded torques at the samples (4 x PULSE_SAMPLES))."""
            D = p[P_PULSE]
            n_w = PULSE_SAMPLES
            s_w = (D / tf) * ca.DM(np.linspace(0.0, 1.0, n_w))
            _, _, (phi_w, phid_w, phidd_w, _) = legs_at(
                s_w, [ca.horzcat(*unit_basis.terms(s_w, d, lib=ca)) for d in (0, 1, 2)])
            T = [ca.horzcat(*m) for m in chebyshev_terms(2 * s_w - 1, P)]  # d/ds: 2^d T^(d)
            th_w = torso_rows([T[0], 2 * T[1] / tf, 4 * T[2] / tf ** 2], c_torso)
            tau_w = node_dynamics_function().map(n_w)(phi_w, phid_w, phidd_w, th_w, robot)[0]
            u_w = tau_w[1:5, :]
            c = ca.mtimes(ca.DM(ACTUATED_RELABEL), du) / D
            demand = u_w + ca.repmat(c, 1, n_w)
            trap = np.full(n_w, 1.0 / (n_w - 1))
            trap[[0, -1]] *= 0.5
            m = ca.mtimes(u_w, ca.DM(trap))                   # the window's mean of u (4)
            w_coil = p[P_R_OVER_KT2]
            r_P = ca.sqrt(w_coil * D) * (c + m)
            limit = eff * (1 - PULSE_LIMIT_MARGIN)
            cons = [("pulse_torque", ca.vec(demand), -limit, limit)]
            return -D * ca.dot(w_coil, m ** 2), r_P, cons, demand

        def zero_dynamics_bound(q, qd):
            """(sigma+)^2 - bound (sigma-)^2 <= 0: the step-map eigenvalue of the hybrid zero
            dynamics, (sigma+/sigma-)^2 with sigma the angular momentum about the stance foot
            at the step's start and end (Plan.zero_dynamics_eigenvalue), at most the bound."""
            am = generic_functions()["stance_angular_momentum"]
            sigma = [am(q[:, k], qd[:, k], robot) for k in (0, K)]
            return ("zero_dynamics", sigma[0] ** 2 - p[self.p_zero_dyn] * sigma[1] ** 2,
                    -inf, 0.0)

        def downstream(c_torso):
            """Torques, costs and constraints for a torso solution (Eqs. 29-39)."""
            th_sol = torso_rows(Dt, c_torso)
            tau, force, q, qd, qdd = dyn(phi, phid, phidd, th_sol, robot)
            lam, du, mom_res, v_trailing = generic_functions()["switch_impulses"](
                q[:, K], qd[:, K], qd[:, 0], robot)
            # cost: J = J_L + J_H as a sum of squares
            r_L = ca.vec(ca.mtimes(ca.diag(w_j), tau[1:5, :]) * ca.repmat(w_q.T, 4, 1))
            r_H = ca.sqrt(W) * du
            J_L = ca.sumsqr(r_L)
            r_all, pulse_cons, pulse_torque = ca.vertcat(r_L, r_H), [], ca.MX(4, 0)
            if self.pulse:              # (the ideal graph stays as it was: its cached solvers)
                J_L_extra, r_P, pulse_cons, pulse_torque = pulse_window(c_torso, du)
                J_L = J_L + ca.sumsqr(r_P) + J_L_extra
                r_all = ca.vertcat(r_L, r_P, r_H)
            # constraints (name, expr, lb, ub), at every node unless stated
            cons = [
                # leg spans as squared distances (quadratic in x)
                ("reach_stance", span2[0, :].T, span2_lb, span2_ub),
                ("reach_swing", span2[1, :].T, span2_lb, span2_ub),
                ("hip_height", hip_z, opt.hip_height_min * leg, opt.hip_height_max * leg),
                ("torque", ca.vec(tau[1:5, :]), -eff, eff),
                ("joint_speed", ca.vec(qd), -vel, vel),
                ("normal_force", force[1, :].T - opt.normal_force_margin * mg, 0.0, inf),
                ("friction_fwd", force[0, :].T - mu * force[1, :].T, -inf, 0.0),
                ("friction_back", -force[0, :].T - mu * force[1, :].T, -inf, 0.0),
                ("torso_pitch", th_sol[0, :].T, -opt.torso_pitch_max_rad, opt.torso_pitch_max_rad),
                ("impulse_normal", lam[1] - opt.min_ground_impulse * impulse_ns, 0.0, inf),
                ("impulse_friction_fwd", lam[0] - mu * lam[1], -inf, 0.0),
                ("impulse_friction_back", -lam[0] - mu * lam[1], -inf, 0.0),
            ] + pulse_cons
            if self.bounded_zero_dynamics:
                cons.append(zero_dynamics_bound(q, qd))
            return dict(tau=tau, force=force, q=q, qd=qd, qdd=qdd, lam=lam, du=du, mom_res=mom_res,
                        v_trailing=v_trailing, J_L=J_L, J_H=ca.sumsqr(r_H), r=r_all, cons=cons,
                        pulse_torque=pulse_torque)

        main = downstream(c_sol)
        tau, force, q, qd, qdd = (main[k] for k in ("tau", "force", "q", "qd", "qdd"))
        lam, du, mom_res, v_trailing = (main[k] for k in ("lam", "du", "mom_res", "v_trailing"))
        J_L, J_H, r = main["J_L"], main["J_H"], main["r"]
        g, lbg, ubg, self.constraint_blocks = stack_constraints(main["cons"])
        # bounds that depend on the robot (leg length, limits) are functions of p
        self.bounds_fn = ca.Function("bounds", [p], [lbg, ubg], ["p"], ["lbg", "ubg"])
        self.n_constraints = g.numel()
        # The Hessian of the Lagrangian is taken from the same pipeline with the torso of
        # ``opt.hessian_newton_steps`` differentiable Newton steps from the linear solution
        # (0: the linearised torso's curvature; a model of the curvature only -- the gradients
        # the SQP converges on are exact).
        second = (downstream(newton_plain(c_lin, opt.hessian_newton_steps))
                  if self.torso == "exact" else main)
        self.f_exact = p[P_FSCALE] * (second["J_L"] + second["J_H"])
        self.g_exact = ca.vertcat(*[e for _, e, _, _ in second["cons"]])
        fscale = p[P_FSCALE]
        self.x_sym, self.p_sym = x, p
        self.f_expr, self.g_expr = fscale * (J_L + J_H), g
        reach_rows = [i for name, a0, b0 in self.constraint_blocks if name.startswith("reach")
                      for i in range(a0, b0)]
        # the same expressions as those rows (not sliced out of g: a slice would drag the
        # whole constraint graph into the Hessian)
        self.reach_rows, self.reach_expr = reach_rows, ca.vertcat(span2[0, :].T, span2[1, :].T)
        self.r_expr = r
        self.eval_fn = ca.Function(
            "fourier_pipeline", [x, p],
            [J_L, J_H, g, alpha, beta, c_sol, tau, force, q, qd, qdd, lam, du, mom_res,
             v_trailing, reach, hip_z, c_lin, main["pulse_torque"]],
            ["x", "p"],
            ["J_L", "J_H", "g", "alpha", "beta", "torso_coeffs", "tau", "force", "q", "qd", "qdd",
             "ground_impulse", "du", "momentum_residual", "trailing_foot_velocity", "reach",
             "hip_z", "torso_coeffs_linear", "pulse_torque"])

    # ------------------------------------------------------------------ solver
    def _build_solver(self, progress=None):
        x, p, opt = self.x_sym, self.p_sym, self.options
        if self.solver_name == "sqpmethod":
            oracles = ("nlp_fg", "nlp_jac_fg", "nlp_grad")
            hessian_kinds = ("gauss-newton", "exact")

            def make(nlp, cache, exact, max_iter):
                return ca.nlpsol("fourier_sqp", "sqpmethod", nlp, dict(
                    print_time=False, qpsol=opt.qpsol, qpsol_options=_qpsol_options(opt.qpsol),
                    cache=cache, max_iter=max_iter, tol_pr=opt.constraint_tol * 0.1, tol_du=opt.tol,
                    print_header=opt.verbose, print_iteration=opt.verbose, print_status=opt.verbose,
                    elastic_mode=opt.elastic_mode, error_on_fail=False,
                    convexify_strategy="eigen-clip" if exact else "none"))
        else:
            oracles = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_grad")
            hessian_kinds = ("gauss-newton",)
            ipopt = {"print_level": 5 if opt.verbose else 0, "tol": opt.tol,
                     "constr_viol_tol": opt.constraint_tol * 0.1, "max_iter": opt.max_iter * 10,
                     "sb": "yes", "mu_strategy": "adaptive"}

            def make(nlp, cache, exact, max_iter):
                return ca.nlpsol("fourier_ipopt", "ipopt", nlp, dict(
                    print_time=False, cache=cache, ipopt=ipopt, error_on_fail=False))

        def symbolic() -> dict[str, dict[str, ca.Function]]:
            """The oracles (group "oracles") and the Hessians (one group per kind), made from
            the expressions: the symbolic work a manifest hit skips."""
            hessians = self._hessians(hessian_kinds, triu=self.solver_name != "sqpmethod")
            nlp = {"x": x, "p": p, "f": self.f_expr, "g": self.g_expr}
            probe = _quiet(lambda: make(nlp, {"nlp_hess_l": hessians["gauss-newton"]}, False,
                                        opt.max_iter))
            return {"oracles": {name: probe.get_function(name) for name in oracles},
                    **{f"hessian {k}": {"nlp_hess_l": h} for k, h in hessians.items()}}

        groups = None
        if opt.codegen:
            structure = (self.modes, self.use_impulse, self.torso)
            if self.pulse:                              # (ideal keeps its cached solvers)
                structure += ("pulse", PULSE_SAMPLES, PULSE_LIMIT_MARGIN)
            if self.bounded_zero_dynamics:
                structure += ("zero_dynamics",)
            key = manifest_key("fourier", self.solver_name, repr(structure), repr(opt))
            groups = cached_groups(key, symbolic, progress=progress)
        self.compiled = groups is not None
        if groups is None:
            groups = symbolic()
        shared = groups["oracles"]
        hessians = {k: groups[f"hessian {k}"]["nlp_hess_l"] for k in hessian_kinds}
        # The solvers are made anew for every solve (see new_solvers), from this NLP function
        # (not the expressions: no symbolic work after the build) and these oracles.
        self._nlp_fn = ca.Function("nlp", [x, p], [self.f_expr, self.g_expr], ["x", "p"],
                                   ["f", "g"])
        self._make = make
        self._oracles = {kind: dict(shared, nlp_hess_l=h) for kind, h in hessians.items()}
        self._mode = opt.hessian if self.solver_name == "sqpmethod" else "gauss-newton"
        self.new_solvers()                       # made once here: a bad option fails the build
        # f, grad f, g, jac g in one call, for our own first-order check after a solve
        self.jac_fg_fn = shared["nlp_jac_fg"] if "nlp_jac_fg" in shared else ca.Function(
            "fourier_jac_fg", [x, p],
            [self.f_expr, ca.gradient(self.f_expr, x), self.g_expr, ca.jacobian(self.g_expr, x)])

    def _hessians(self, kinds, triu: bool) -> dict[str, ca.Function]:
        """The Hessian oracles ``nlp_hess_l`` of each kind (upper triangle for IPOPT)."""
        x, p = self.x_sym, self.p_sym
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", self.g_expr.numel())

        def hess_fn(H):
            return ca.Function(
                "nlp_hess_l", [x, p, lam_f, lam_g], [ca.triu(H) if triu else H],
                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x" if triu else "hess_gamma_x_x"])

        out = {}
        if "gauss-newton" in kinds:
            # Gauss-Newton for J, plus the exact curvature of the (quadratic) leg-span
            # constraints, which are the ones active at the optimum; the curvature of the other
            # constraints is neglected as in Gauss-Newton. Robust, but linearly convergent (J's
            # residuals are not small at the optimum).
            Jr = ca.jacobian(self.r_expr, x)
            out["gauss-newton"] = hess_fn(
                lam_f * p[P_FSCALE] * 2 * ca.mtimes(Jr.T, Jr)
                + ca.hessian(ca.dot(lam_g[self.reach_rows], self.reach_expr), x)[0])
        if "exact" in kinds:
            # The Lagrangian's Hessian with the torso's curvature modelled (see _build_graph),
            # eigen-clipped in the QP: fast near the optimum, seen to diverge from far away.
            out["exact"] = hess_fn(
                ca.hessian(lam_f * self.f_exact + ca.dot(lam_g, self.g_exact), x)[0])
        return out

    def new_solvers(self) -> tuple[list, object]:
        """Fresh solver instances: ``(stages, fallback)``, stages ``[(solver, hessian kind)]``.

        Made for every :meth:`solve` (~1 ms with the compiled oracles): a CasADi solver keeps
        state from one call to the next in its memory (qpOASES hot-starts each QP from the
        previous call's working set), so one solver reused across requests made a request's
        result depend on the requests before it (a failed, extreme request left a working set
        that made the next valid request fail). With new instances a solve depends only on its
        own start, parameters and multipliers.
        """
        opt, make, nlp, oracles = self.options, self._make, self._nlp_fn, self._oracles

        def build():
            if self._mode == "hybrid":
                # Gauss-Newton iterations first (robust from far), then the modelled Hessian
                stages = [(make(nlp, oracles["gauss-newton"], False, opt.gauss_newton_iterations),
                           "gauss-newton"),
                          (make(nlp, oracles["exact"], True, opt.max_iter), "exact")]
                return stages, make(nlp, oracles["gauss-newton"], False, opt.max_iter)
            return [(make(nlp, oracles[self._mode], self._mode == "exact", opt.max_iter),
                     self._mode)], None

        return _quiet(build)

    # ------------------------------------------------------------------ numbers
    def parameters(self, spec: GaitSpec, swing: SwingPath, fscale: float,
                   model: BipedModel) -> np.ndarray:
        """The NLP parameter vector of a request for ``model``'s robot."""
        p = np.zeros(self.n_params)
        p[P_STRIDE], p[P_PERIOD], p[P_W] = spec.stride_m, spec.period_s, spec.impulse_weight
        p[P_BUMP], p[P_TDK] = swing.bump_m, swing.touchdown_speed_mps * swing.period_s
        p[P_FSCALE] = fscale
        p[P_ROBOT.start:N_PARAMS] = robot_parameters(model)
        if self.pulse:
            p[P_PULSE] = spec.pulse_duration_s
        if self.bounded_zero_dynamics:
            p[self.p_zero_dyn] = spec.max_zero_dynamics_eigenvalue
        return p

    def bounds(self, p) -> tuple[np.ndarray, np.ndarray]:
        """(lbg, ubg): the constraint bounds for the parameters p (they depend on the robot)."""
        lbg, ubg = self.bounds_fn(p)
        return np.asarray(lbg, float).ravel(), np.asarray(ubg, float).ravel()

    def initial_guess(self, spec: GaitSpec, hip_height_m: float) -> np.ndarray:
        """The default start: the hip midway between the feet at the switch, at a constant
        ``hip_height_m`` (the planner takes ``start_hip_height`` leg lengths)."""
        alpha = np.zeros(self.basis_size)
        beta = np.zeros(self.basis_size)
        alpha[0] = -0.5 * spec.stride_m      # hip midway between the feet at the switch
        beta[0] = hip_height_m
        return self.pack(alpha, beta)

    def pack(self, alpha, beta) -> np.ndarray:
        idx = self.free_indices
        return np.concatenate([np.asarray(alpha, float)[idx], np.asarray(beta, float)[idx]])

    def evaluate(self, x, p) -> dict:
        out = self.eval_fn(x=x, p=p)
        return {k: np.asarray(v, float) for k, v in out.items()}

    def violation(self, g, p, bounds=None) -> float:
        """The largest constraint violation of g for the parameters p (0 when feasible);
        ``bounds``: :meth:`bounds` of p, when the caller has them."""
        g = np.asarray(g, float).ravel()
        lbg, ubg = bounds if bounds is not None else self.bounds(p)
        return float(np.max(np.concatenate([[0.0], lbg - g, g - ubg])))

    def solve(self, x0, p, lam_x0=None, lam_g0=None) -> SolveOutcome:
        """Solve from x0 (and multipliers, if given). With the hybrid Hessian: Gauss-Newton
        iterations, then the modelled exact Hessian from there; if that stage fails, the
        Gauss-Newton solver continues from the first stage's point."""
        stages, fallback = self.new_solvers()
        total_time, total_iter = 0.0, 0
        out, start = None, (x0, lam_x0, lam_g0)
        for i, (solver, _kind) in enumerate(stages):
            out = self._run(solver, p, *start)
            total_time += out.solve_time_s
            total_iter += max(out.iterations, 0)
            if self.converged(out):
                break
            if i + 1 < len(stages):
                first = out
                start = (out.x, out.lam_x, out.lam_g)
        if fallback is not None and not self.converged(out):
            out = self._run(fallback, p, first.x, first.lam_x, first.lam_g)
            total_time += out.solve_time_s
            total_iter += max(out.iterations, 0)
        out.solve_time_s, out.iterations = total_time, total_iter
        return out

    def converged(self, out: SolveOutcome) -> bool:
        return is_converged(out, self.options)

    def _run(self, solver, p, x0, lam_x0=None, lam_g0=None) -> SolveOutcome:
        lbg, ubg = self.bounds(p)
        args = {"x0": x0, "p": p, "lbg": lbg, "ubg": ubg}
        if lam_x0 is not None and lam_g0 is not None:
            args["lam_x0"], args["lam_g0"] = lam_x0, lam_g0
        t0 = time.perf_counter()
        try:
            sol = solver(**args) if self.options.verbose else _quiet(lambda: solver(**args))
        except RuntimeError as exc:                 # a solver that throws is a failed attempt
            return SolveOutcome(np.asarray(x0, float), np.zeros(self.nx),
                                np.zeros(self.n_constraints), 0,
                                f"exception: {str(exc).splitlines()[-1][:200]}",
                                time.perf_counter() - t0, math.inf, math.inf)
        elapsed = time.perf_counter() - t0
        try:
            stats = solver.stats()
        except Exception:  # noqa: BLE001 - sqpmethod's stats() has been seen to throw
            stats = {}
        x = np.asarray(sol["x"], float).ravel()
        lam_x = np.asarray(sol["lam_x"], float).ravel()
        lam_g = np.asarray(sol["lam_g"], float).ravel()
        g = np.asarray(sol["g"], float).ravel()
        # our own first-order check (sqpmethod can stop at iteration 0 and report success)
        try:
            _, grad, _, jac = self.jac_fg_fn(x, p)
            grad, jac = np.asarray(grad, float).ravel(), np.asarray(jac, float)
            stationarity = float(np.max(np.abs(grad + jac.T @ lam_g + lam_x)))
        except RuntimeError:                        # not evaluable at x (the VM's linear solve)
            stationarity = math.inf
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(g))):
            stationarity = math.inf
        return SolveOutcome(x=x, lam_x=lam_x, lam_g=lam_g,
                            iterations=int(stats.get("iter_count", -1)),
                            solver_status=str(stats.get("return_status", "unknown")),
                            solve_time_s=elapsed, stationarity=stationarity,
                            constraint_violation=(self.violation(g, p, (lbg, ubg))
                                                  if np.all(np.isfinite(g))
                                                  else math.inf))


def is_converged(out: SolveOutcome, options: PlannerOptions) -> bool:
    """Our acceptance test: feasible and first-order stationary (never the solver's word)."""
    return (math.isfinite(out.stationarity) and out.constraint_violation <= options.constraint_tol
            and out.stationarity <= 10 * options.tol)


def _qpsol_options(name: str) -> dict:
    if name == "qpoases":
        return {"printLevel": "none", "error_on_fail": False}
    return ({"error_on_fail": False, "verbose": False} if name != "daqp"
            else {"error_on_fail": False})


class _MutedThreads:
    """``sys.stdout`` while :func:`_quiet` runs somewhere: what the muted threads write is
    dropped, every other thread's output passes through to the stream it replaced."""

    def __init__(self, target):
        self.target = target

    def write(self, text):
        if threading.get_ident() in _MUTED:
            return len(text)
        return self.target.write(text)

    def __getattr__(self, name):
        return getattr(self.target, name)


_MUTED: set[int] = set()
_MUTED_LOCK = threading.Lock()


def _quiet(make):
    """Run ``make()`` with what CasADi prints from this thread dropped (qpOASES prints a
    banner for every new solver and its errors on every failed QP; CasADi sends them to
    ``sys.stdout``). Other threads' output is untouched (e.g. the demo's line per step)."""
    if sys.stdout is None:                       # no stdout at all: nothing to mute
        return make()
    me = threading.get_ident()
    with _MUTED_LOCK:
        if not isinstance(sys.stdout, _MutedThreads):
            sys.stdout = _MutedThreads(sys.stdout)
        _MUTED.add(me)
    try:
        return make()
    finally:
        with _MUTED_LOCK:
            _MUTED.discard(me)
            if not _MUTED and isinstance(sys.stdout, _MutedThreads):
                sys.stdout = sys.stdout.target
