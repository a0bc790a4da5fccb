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
Stride, period, W and the swing path are NLP parameters, so one built solver serves every
request with the same (modes, impulse on/off, torso mode, node count).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .compiled import compile_functions
from .gait import GaitSpec, PlannerOptions
from .model.dynamics import ABS_FROM_REL, REL_FROM_ABS, BipedModel
from .model.ik import leg_ik_function
from .trajectory import Chebyshev, SwingPath, WaistBasis, swing_foot_state

# NLP parameter vector layout
P_STRIDE, P_PERIOD, P_W, P_BUMP, P_TDK, P_FSCALE = range(6)
N_PARAMS = 6


def node_dynamics_function(model: BipedModel) -> ca.Function:
    """Per-node map: leg pitches (+rates, accels) and torso (theta, theta', theta'') ->
    (tau (5), ground force (2), q (5), qd (5), qdd (5))."""
    phi_l, phid_l, phidd_l = ca.SX.sym("phi", 4), ca.SX.sym("phid", 4), ca.SX.sym("phidd", 4)
    th = ca.SX.sym("torso", 3)
    q, qd, qdd = _full_state(phi_l, phid_l, phidd_l, th)
    tau = model.inverse_dynamics(q, qd, qdd)
    force = model.ground_reaction(q, qd, qdd)
    return ca.Function("node_dynamics", [phi_l, phid_l, phidd_l, th], [tau, force, q, qd, qdd],
                       ["phi", "phid", "phidd", "torso"], ["tau", "force", "q", "qd", "qdd"])


def _full_state(phi_l, phid_l, phidd_l, th):
    """Relative joint angles, rates, accelerations from leg pitches and torso (SX)."""
    R = ca.DM(REL_FROM_ABS)
    full = lambda legs, t: ca.vertcat(legs[0], legs[1], t, legs[2], legs[3])
    return (ca.mtimes(R, full(phi_l, th[0])), ca.mtimes(R, full(phid_l, th[1])),
            ca.mtimes(R, full(phidd_l, th[2])))


def ankle_partials_function(model: BipedModel) -> ca.Function:
    """Per node: ankle torque (row 1 of the inverse dynamics) and its partials with respect
    to the torso's (theta, theta', theta'')."""
    phi_l, phid_l, phidd_l = ca.SX.sym("phi", 4), ca.SX.sym("phid", 4), ca.SX.sym("phidd", 4)
    th = ca.SX.sym("torso", 3)
    q, qd, qdd = _full_state(phi_l, phid_l, phidd_l, th)
    tau1 = model.inverse_dynamics(q, qd, qdd)[0]
    return ca.Function("ankle_partials", [phi_l, phid_l, phidd_l, th], [tau1, ca.jacobian(tau1, th).T])


def switch_residual_function(model: BipedModel) -> ca.Function:
    """Eq. 14 as a residual: the passive-ankle row of the impulse-momentum equations at the
    switch, from the legs at t_f (12: pitches, rates) and at 0 and the torso ends
    (theta(t_f), theta'(t_f), theta(0), theta'(0)); with its gradient in the torso ends."""
    legs_f, legs_0, ends = ca.SX.sym("legs_f", 8), ca.SX.sym("legs_0", 8), ca.SX.sym("ends", 4)
    zero4 = ca.SX.zeros(4)
    q_f, qd_f, _ = _full_state(legs_f[0:4], legs_f[4:8], zero4, ca.vertcat(ends[0], ends[1], 0))
    _, qd_0, _ = _full_state(legs_0[0:4], legs_0[4:8], zero4, ca.vertcat(ends[2], ends[3], 0))
    res = model.switch_impulses(q_f, qd_f, qd_0)[2]
    return ca.Function("switch_residual", [legs_f, legs_0, ends], [res, ca.jacobian(res, ends)])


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
    """The NLP of one problem structure; call :meth:`solve` with a spec's numbers."""

    def __init__(self, model: BipedModel, modes: int, use_impulse: bool, torso: str,
                 options: PlannerOptions, solver: str = "sqpmethod", progress=None):
        t0 = time.perf_counter()
        self.model, self.options = model, options
        self.modes, self.use_impulse, self.torso, self.solver_name = modes, use_impulse, torso, solver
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
        K, P, model, opt = self.K, self.n_cheb, self.model, self.options
        cheb = Chebyshev(1.0)
        tau_nodes = cheb.lobatto_nodes(K)                  # normalised times s_k in [0, 1]
        self.unit_nodes = tau_nodes
        cc_unit = cheb.clenshaw_curtis_weights(K)          # weights on [0, 1]
        x = ca.MX.sym("x", self.nx)
        p = ca.MX.sym("p", N_PARAMS)
        S, tf, W = p[P_STRIDE], p[P_PERIOD], p[P_W]
        sel = np.zeros((self.basis_size, len(self.free_indices)))
        for j, i in enumerate(self.free_indices):
            sel[i, j] = 1.0
        self.selection = sel
        alpha = ca.mtimes(ca.DM(sel), x[: len(self.free_indices)])
        beta = ca.mtimes(ca.DM(sel), x[len(self.free_indices):])
        B0, B1, B2 = (ca.DM(unit_basis.matrix(tau_nodes, d)) for d in (0, 1, 2))
        s = ca.DM(tau_nodes)
        hip_x = S * s + ca.mtimes(B0, alpha)
        hip_xd = S / tf + ca.mtimes(B1, alpha) / tf
        hip_xdd = ca.mtimes(B2, alpha) / tf ** 2
        hip_z = ca.mtimes(B0, beta)
        hip_zd = ca.mtimes(B1, beta) / tf
        hip_zdd = ca.mtimes(B2, beta) / tf ** 2
        # swing foot (SwingPath's formulas, with symbolic stride, period and shape)
        (fx, fz), (fxd, fzd), (fxdd, fzdd) = swing_foot_state(s, S, tf, p[P_BUMP], p[P_TDK])
        row = lambda u, v: ca.horzcat(u, v).T               # (2 x K+1)
        ik = leg_ik_function(model.lengths).map(K + 1)
        phi, phid, phidd, reach = ik(row(hip_x, hip_z), row(hip_xd, hip_zd), row(hip_xdd, hip_zdd),
                                     row(fx, fz), row(fxd, fzd), row(fxdd, fzdd))
        dyn = node_dynamics_function(model).map(K + 1)
        D = [ca.DM(cheb.matrix(tau_nodes, P, d)) for d in (0, 1, 2)]   # unit-time matrices
        bc_row = ca.DM(cheb.matrix([0.0], P, 0) - cheb.matrix([1.0], P, 0))

        # ---- torso BVP: R(c) = [ankle torque at all nodes; Eq. 28; Eq. 14] = 0 by Newton.
        # The Jacobian is assembled from per-node partials (the residual at node k depends on c
        # only through theta, theta', theta'' there), so a Newton step costs one pass over the
        # nodes and one (K+3)^2 solve. The first step from c = 0 is the linearisation about the
        # upright torso (the paper's Eq. 27): that is the "linear" mode.
        ankle = ankle_partials_function(model).map(K + 1)
        switch = switch_residual_function(model)
        Dt = [D[0], D[1] / tf, D[2] / tf ** 2]                 # time-derivative matrices
        ends = ca.vertcat(Dt[0][K, :], Dt[1][K, :], Dt[0][0, :], Dt[1][0, :])
        legs_end = [ca.vertcat(phi[:, i], phid[:, i]) for i in (K, 0)]

        def residual_and_jacobian(cc):
            th = ca.vertcat(ca.mtimes(Dt[0], cc).T, ca.mtimes(Dt[1], cc).T, ca.mtimes(Dt[2], cc).T)
            tau1, dtau1 = ankle(phi, phid, phidd, th)          # (1 x K+1), (3 x K+1)
            jac_nodes = sum(ca.repmat(dtau1[i, :].T, 1, P) * Dt[i] for i in range(3))
            th_ends = ca.mtimes(ends, cc)
            mom, dmom = switch(legs_end[0], legs_end[1], th_ends)
            R = ca.vertcat(tau1.T, ca.mtimes(bc_row, cc), mom)
            J = ca.vertcat(jac_nodes, bc_row, ca.mtimes(dmom, ends))
            return R, J

        R0, J0 = residual_and_jacobian(ca.DM.zeros(P))
        c_lin = -ca.solve(J0, R0, "qr")
        if self.torso == "exact":
            c_it = ca.stop_diff(c_lin, 1)
            for _ in range(opt.newton_steps):
                R, J = residual_and_jacobian(c_it)
                c_it = c_it - ca.solve(J, R, "qr")
            c_it = ca.stop_diff(c_it, 1)
            # one more Newton step, differentiated: its derivative is the implicit-function
            # derivative -J^-1 dR/dx at the converged point
            R, J = residual_and_jacobian(c_it)
            c_sol = c_it - ca.solve(ca.stop_diff(J, 1), R, "qr")
        else:
            c_sol = c_lin
        th_sol = ca.vertcat(ca.mtimes(Dt[0], c_sol).T, ca.mtimes(Dt[1], c_sol).T,
                            ca.mtimes(Dt[2], c_sol).T)
        tau, force, q, qd, qdd = dyn(phi, phid, phidd, th_sol)
        lam, du, mom_res, v_trailing = model.switch_impulses(q[:, K], qd[:, K], qd[:, 0])

        # ---- cost: J = J_L + J_H as a sum of squares
        w_q = ca.DM(np.sqrt(cc_unit)) * ca.sqrt(tf)                # sqrt of quadrature weights
        w_j = ca.DM(np.sqrt(model.r_over_kt2))
        r_L = ca.vec(ca.mtimes(ca.diag(w_j), tau[1:5, :]) * ca.repmat(w_q.T, 4, 1))
        r_H = ca.sqrt(W) * du
        J_L, J_H = ca.sumsqr(r_L), ca.sumsqr(r_H)
        r = ca.vertcat(r_L, r_H)

        # ---- constraints (expr, lb, ub), at every node unless stated
        leg = float(model.lengths[0] + model.lengths[1])
        span2 = ca.vertcat((hip_x ** 2 + hip_z ** 2).T, ((hip_x - fx) ** 2 + (hip_z - fz) ** 2).T)
        mg = model.total_mass * model.gravity
        mu, eff, vel = opt.mu, model.effort_limit, model.velocity_limit
        inf = np.inf
        cons = [
            # leg spans as squared distances: quadratic in x, so their exact Hessian is cheap
            ("reach_stance", span2[0, :].T, (opt.reach_min * leg) ** 2, (opt.reach_max * leg) ** 2),
            ("reach_swing", span2[1, :].T, (opt.reach_min * leg) ** 2, (opt.reach_max * leg) ** 2),
            ("hip_height", hip_z, opt.hip_height_min_m, opt.hip_height_max_m),
            ("torque", ca.vec(tau[1:5, :]), -eff, eff),
            ("joint_speed", ca.vec(qd), -vel, vel),
            ("normal_force", force[1, :].T - opt.normal_force_margin * mg, 0.0, inf),
            ("friction_fwd", force[0, :].T - mu * force[1, :].T, -inf, 0.0),
            ("friction_back", -force[0, :].T - mu * force[1, :].T, -inf, 0.0),
            ("torso_pitch", th_sol[0, :].T, -opt.torso_pitch_max_rad, opt.torso_pitch_max_rad),
            ("impulse_normal", lam[1] - opt.min_ground_impulse_ns, 0.0, inf),
            ("impulse_friction_fwd", lam[0] - mu * lam[1], -inf, 0.0),
            ("impulse_friction_back", -lam[0] - mu * lam[1], -inf, 0.0),
        ]
        g_parts, lbg, ubg, self.constraint_blocks = [], [], [], []
        offset = 0
        for name, expr, lo, hi in cons:
            n = expr.numel()
            g_parts.append(expr)
            lbg += [lo] * n
            ubg += [hi] * n
            self.constraint_blocks.append((name, offset, offset + n))
            offset += n
        g = ca.vertcat(*g_parts)
        self.lbg, self.ubg = np.array(lbg, float), np.array(ubg, float)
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
             v_trailing, reach, hip_z, c_lin],
            ["x", "p"],
            ["J_L", "J_H", "g", "alpha", "beta", "torso_coeffs", "tau", "force", "q", "qd", "qdd",
             "ground_impulse", "du", "momentum_residual", "trailing_foot_velocity", "reach",
             "hip_z", "torso_coeffs_linear"])

    # ------------------------------------------------------------------ solver
    def _build_solver(self, progress=None):
        x, p = self.x_sym, self.p_sym
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", self.g_expr.numel())
        Jr = ca.jacobian(self.r_expr, x)
        # Gauss-Newton for J, plus the exact curvature of the (quadratic) leg-span constraints,
        # which are the ones active at the optimum; the curvature of the other constraints is
        # neglected as in Gauss-Newton.
        H = (lam_f * p[P_FSCALE] * 2 * ca.mtimes(Jr.T, Jr)
             + ca.hessian(ca.dot(lam_g[self.reach_rows], self.reach_expr), x)[0])
        nlp = {"x": x, "p": p, "f": self.f_expr, "g": self.g_expr}
        opt = self.options
        if self.solver_name == "sqpmethod":
            hess = ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [H],
                               ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
            oracles = ("nlp_fg", "nlp_jac_fg", "nlp_hess_l", "nlp_grad")
            make = lambda cache: ca.nlpsol("fourier_sqp", "sqpmethod", nlp, dict(
                print_time=False, qpsol=opt.qpsol, qpsol_options=_qpsol_options(opt.qpsol),
                cache=cache, max_iter=opt.max_iter, tol_pr=opt.constraint_tol * 0.1, tol_du=opt.tol,
                print_header=opt.verbose, print_iteration=opt.verbose, print_status=opt.verbose,
                elastic_mode=opt.elastic_mode, error_on_fail=False))
        else:
            hess = ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [ca.triu(H)],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
            oracles = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l", "nlp_grad")
            ipopt = {"print_level": 5 if opt.verbose else 0, "tol": opt.tol,
                     "constr_viol_tol": opt.constraint_tol * 0.1, "max_iter": opt.max_iter * 10,
                     "sb": "yes", "mu_strategy": "adaptive"}
            make = lambda cache: ca.nlpsol("fourier_ipopt", "ipopt", nlp, dict(
                print_time=False, cache=cache, ipopt=ipopt, error_on_fail=False))
        solver = _quiet(lambda: make({"nlp_hess_l": hess}))
        self.compiled = False
        if opt.codegen:
            functions = {name: solver.get_function(name) for name in oracles}
            compiled = compile_functions(functions, progress=progress)
            if compiled is not None:
                solver = _quiet(lambda: make(compiled))
                self.compiled = True
        self.solver = solver
        # f, grad f, g, jac g in one call, for our own first-order check after a solve
        fg = ca.Function("fourier_jac_fg", [x, p],
                         [self.f_expr, ca.gradient(self.f_expr, x), self.g_expr, ca.jacobian(self.g_expr, x)])
        self.jac_fg_fn = solver.get_function("nlp_jac_fg") if self.solver_name == "sqpmethod" else fg

    # ------------------------------------------------------------------ numbers
    def parameters(self, spec: GaitSpec, swing: SwingPath, fscale: float) -> np.ndarray:
        p = np.zeros(N_PARAMS)
        p[P_STRIDE], p[P_PERIOD], p[P_W] = spec.stride_m, spec.period_s, spec.impulse_weight
        p[P_BUMP], p[P_TDK] = swing.bump_m, swing.touchdown_speed_mps * swing.period_s
        p[P_FSCALE] = fscale
        return p

    def initial_guess(self, spec: GaitSpec, hip_height_m: float = 0.36) -> np.ndarray:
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

    def violation(self, g) -> float:
        g = np.asarray(g, float).ravel()
        return float(np.max(np.concatenate([[0.0], self.lbg - g, g - self.ubg])))

    def solve(self, x0, p, lam_x0=None, lam_g0=None) -> SolveOutcome:
        args = {"x0": x0, "p": p, "lbg": self.lbg, "ubg": self.ubg}
        if lam_x0 is not None and lam_g0 is not None:
            args["lam_x0"], args["lam_g0"] = lam_x0, lam_g0
        t0 = time.perf_counter()
        sol = self.solver(**args)
        elapsed = time.perf_counter() - t0
        try:
            stats = self.solver.stats()
        except Exception:  # noqa: BLE001 - sqpmethod's stats() has been seen to throw
            stats = {}
        x = np.asarray(sol["x"], float).ravel()
        lam_x = np.asarray(sol["lam_x"], float).ravel()
        lam_g = np.asarray(sol["lam_g"], float).ravel()
        g = np.asarray(sol["g"], float).ravel()
        # our own first-order check (sqpmethod can stop at iteration 0 and report success)
        _, grad, _, jac = self.jac_fg_fn(x, p)
        grad, jac = np.asarray(grad, float).ravel(), np.asarray(jac, float)
        stationarity = float(np.max(np.abs(grad + jac.T @ lam_g + lam_x)))
        return SolveOutcome(x=x, lam_x=lam_x, lam_g=lam_g,
                            iterations=int(stats.get("iter_count", -1)),
                            solver_status=str(stats.get("return_status", "unknown")),
                            solve_time_s=elapsed, stationarity=stationarity,
                            constraint_violation=self.violation(g))


def _qpsol_options(name: str) -> dict:
    if name == "qpoases":
        return {"printLevel": "none", "error_on_fail": False}
    return {"error_on_fail": False, "verbose": False} if name != "daqp" else {"error_on_fail": False}


def _quiet(make):
    """Run ``make()`` with the C-level stdout silenced (qpOASES prints a banner)."""
    import os
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            return make()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
