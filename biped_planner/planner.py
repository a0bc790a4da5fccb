"""``plan_gait(spec) -> Plan``: the upper-level planner's entry point.

Validates the request, takes (or builds once) the transcription for its structure, solves from
a warm start when one fits and from the default guess otherwise, checks the result itself
(constraint violation and first-order stationarity -- sqpmethod has been seen to report
success at iteration 0 or with violated constraints) and returns a :class:`Plan` with the
exact trajectory, costs and statistics. Failures come back as ``Plan(success=False,
message=...)``; invalid input raises :class:`GaitSpecError` naming the field.
"""
from __future__ import annotations

import math
import threading
import time

import numpy as np

from .fourier_nlp import P_FSCALE, FourierTranscription, SolveOutcome, is_converged
from .gait import GaitSpec, GaitSpecError, PlannerOptions
from .model.dynamics import BipedModel, default_model
from .plan import Multipliers, Plan, evaluator_for
from .trajectory import SwingPath

__all__ = ["plan_gait", "Planner", "GaitSpec", "GaitSpecError", "PlannerOptions", "Plan"]


class Planner:
    """Plans for one robot (``model``) and keeps its last plan for warm starts. The built
    transcriptions (one per problem structure and options, robot-independent) are shared by
    every Planner of the process: a Planner for another robot builds nothing new.

    What a solve depends on: the request only. The last plan seeds a re-request of the very
    same gait (its point, multipliers and objective scale: the optimum it came from); any
    other request starts from the default guess, so after any sequence of requests it gets
    the plan a fresh Planner gives (a warm start from another W landed on another local
    optimum: after W = 135 the default request found J 12.89, not 11.42, and kept it). An
    explicit ``warm_start`` is the caller's choice (``biped figures`` searches W that way),
    used for the same step geometry only. A failed or extreme request leaves nothing behind:
    the solvers are made anew for every solve (:meth:`FourierTranscription.new_solvers`).

    Threads: :meth:`build` may run in one thread (a new structure: graph and C compile, up to
    minutes) while :meth:`plan` runs in another for structures already built; each structure
    is built once (a lock per structure), and a plan never waits for another structure's build.
    """

    # process-wide: (structure, options) -> transcription, and one build lock per key
    _transcriptions: dict[tuple, FourierTranscription] = {}
    _build_locks: dict[tuple, threading.Lock] = {}
    _shared_lock = threading.Lock()

    def __init__(self, model: BipedModel | None = None, options: PlannerOptions | None = None,
                 progress=None):
        self.model = model or default_model()
        self.options = (options or PlannerOptions()).validated()
        self.progress = progress
        self._built: set[tuple] = set()
        self._lock = threading.Lock()             # guards _built, never held in a build
        self.last_plan: Plan | None = None

    def validate(self, spec: GaitSpec) -> GaitSpec:
        """``spec`` checked for this planner's robot (every field, and a swing path that
        exists for it); raises GaitSpecError naming the field. Returns the spec."""
        spec = spec.validated(self.model.params)
        self._swing(spec)
        return spec

    @staticmethod
    def _swing(spec: GaitSpec) -> SwingPath:
        try:
            return SwingPath.make(spec.stride_m, spec.period_s, spec.swing_height_m,
                                  spec.touchdown_speed_mps)
        except ValueError as exc:
            raise GaitSpecError(str(exc)) from None

    @staticmethod
    def structure(spec: GaitSpec) -> tuple:
        """The problem structure that serves ``spec`` (what one build is for): modes, impulse
        on/off, torso mode and solver, then the impulse model when not ideal and whether the
        zero dynamics are bounded; a collocation request needs its Fourier structure and the
        collocation NLP."""
        solver = "ipopt" if spec.method == "fourier-ipopt" else "sqpmethod"
        key = (spec.modes, spec.use_impulse, spec.torso, solver)
        if spec.impulse_model != "ideal":
            key += (spec.impulse_model,)
        if spec.max_zero_dynamics_eigenvalue > 0:
            key += ("zero_dynamics",)
        return ("collocation", spec.use_impulse, key) if spec.method == "collocation" else key

    def is_built(self, spec: GaitSpec) -> bool:
        """True when ``spec``'s structure is built: :meth:`plan` will not build anything."""
        with self._lock:
            return self.structure(spec) in self._built

    def build(self, spec: GaitSpec) -> float:
        """Build what ``spec``'s structure needs (the NLP, its compiled functions, the plan
        evaluator; for collocation also the collocation NLP), once. Returns the build time
        spent now (s, 0 when built before). Safe to call while another thread plans."""
        key = self.structure(spec)
        with self._lock:
            if key in self._built:
                return 0.0
        t0 = time.perf_counter()
        if spec.method == "collocation":
            from .collocation import DEFAULT_INTERVALS, transcription_for  # imports lazily

            self.build(spec.replace(method="fourier-sqp"))
            transcription_for(self.model, DEFAULT_INTERVALS, spec.use_impulse, self.options,
                              progress=self.progress)
        else:
            tr, _ = self.transcription(spec)
            evaluator_for(self.model, spec.modes, tr.n_cheb)
        with self._lock:
            self._built.add(key)
        return time.perf_counter() - t0

    def transcription(self, spec: GaitSpec) -> tuple[FourierTranscription, float]:
        """The NLP for the spec's structure (modes, impulse on/off, torso mode, solver), built on
        first use; returns it and the build time spent now (s, 0 when it was built before)."""
        structure = self.structure(spec.replace(method="fourier-sqp")
                                   if spec.method == "collocation" else spec)
        key = (structure, self.options)
        shared = Planner._transcriptions
        with Planner._shared_lock:
            if key in shared:
                return shared[key], 0.0
            key_lock = Planner._build_locks.setdefault(key, threading.Lock())
        with key_lock:                            # one build per structure
            with Planner._shared_lock:
                if key in shared:                 # built by another thread meanwhile
                    return shared[key], 0.0
            t0 = time.perf_counter()
            tr = FourierTranscription(spec.modes, spec.use_impulse, spec.torso, self.options,
                                      structure[3], progress=self.progress,
                                      impulse_model=spec.impulse_model,
                                      bounded_zero_dynamics="zero_dynamics" in structure)
            with Planner._shared_lock:
                shared[key] = tr
            return tr, time.perf_counter() - t0

    def plan(self, spec: GaitSpec, warm_start: Plan | None = None, use_last: bool = True) -> Plan:
        """Plan one periodic step for ``spec``: validated first (GaitSpecError names a bad
        field), then solved from ``warm_start`` when its step geometry is the same (or, with
        ``use_last``, from the last converged plan when it was for this very request), else
        from the default guess, with the multi-starts after a failure. Returns a Plan;
        ``success`` is our own check (feasible and stationary), not the solver's word. A
        start at which the step cannot even be evaluated (e.g. a period so short that the
        torso's Newton steps overflow) is a failed attempt."""
        spec = spec.validated(self.model.params)
        if spec.method == "collocation":
            from .collocation import plan_collocation  # the cross-check; imports lazily
            fourier = self.plan(spec.replace(method="fourier-sqp"), warm_start, use_last)
            return plan_collocation(spec, fourier, self.model, self.options)
        swing = self._swing(spec)
        build_time = self.build(spec)
        tr, _ = self.transcription(spec)
        if warm_start is None and use_last and _same_request(self.last_plan, spec):
            warm_start = self.last_plan
        starts = self._starts(tr, spec, warm_start)
        p = tr.parameters(spec, swing, 1.0, self.model)
        total_time, iterations, outcome, attempts = 0.0, 0, None, 0
        for x0, lam in starts:
            attempts += 1
            if lam is not None:                     # same problem: keep its objective scaling
                p[P_FSCALE] = lam.objective_scale
            else:
                ev0 = _evaluate(tr, x0, p)
                if ev0 is None:                     # not even evaluable here: next start
                    continue
                j0 = float(ev0["J_L"].item() + ev0["J_H"].item())
                p[P_FSCALE] = 1.0 / max(j0, 1e-6) if math.isfinite(j0) else 1.0
            outcome = tr.solve(x0, p, *((lam.lam_x, lam.lam_g) if lam else (None, None)))
            total_time += outcome.solve_time_s
            iterations += max(outcome.iterations, 0)
            if self._converged(outcome):
                break
        plan = None
        if outcome is not None:
            plan = self._make_plan(tr, spec, swing, p, outcome, total_time, build_time,
                                   iterations, attempts)
        if plan is None:
            plan = Plan(spec=spec, success=False, swing=swing, build_time_s=build_time,
                        solve_time_s=total_time, iterations=iterations, model=self.model,
                        message=(f"no converged plan after {attempts} start(s): the step "
                                 f"cannot be evaluated (the solver's point or every start "
                                 f"gives non-finite numbers)"))
        if plan.success:
            self.last_plan = plan
        return plan

    # ------------------------------------------------------------------ helpers
    def _starts(self, tr, spec, warm):
        """Candidate (x0, multipliers) in order: warm start if compatible, then the default
        guess, then perturbed guesses (multi-start)."""
        starts = []

        def geometry(g):
            return (g.stride_m, g.period_s, g.swing_height_m, g.touchdown_speed_mps,
                    g.modes, g.use_impulse, g.impulse_model, g.pulse_duration_s)

        # Measured: a warm start from another stride or period often makes the first QP
        # infeasible (the legs were at full reach), and Gauss-Newton SQP converges linearly in
        # any case, so a warm start is used only for the same step geometry (e.g. another W,
        # given explicitly). And for the same impulse model: the ideal request warm-started
        # from the pulse gait converged to another local optimum (J 12.89 against 11.42).
        if warm is not None and warm.success and geometry(warm.spec) == geometry(spec):
            lam = warm.multipliers if _same_request(warm, spec) else None
            starts.append((tr.pack(warm.alpha, warm.beta), lam))
        leg_m, opt = self.model.params.leg_length_m, self.options
        starts.append((tr.initial_guess(spec, opt.start_hip_height * leg_m), None))
        rng = np.random.default_rng(0)
        for i in range(opt.multi_start):
            height = opt.start_hip_height - opt.multi_start_hip_step * (i + 1)
            x = tr.initial_guess(spec, height * leg_m)
            starts.append((x + rng.normal(0.0, 0.005, x.size), None))
        return starts

    def _converged(self, out: SolveOutcome) -> bool:
        return is_converged(out, self.options)

    def _make_plan(self, tr, spec, swing, p, out, solve_time, build_time, iterations,
                   attempts) -> Plan | None:
        """The plan of a solver outcome (None when the step cannot be evaluated at its x)."""
        ev = _evaluate(tr, out.x, p)
        if ev is None:
            return None
        J_L, J_H = float(ev["J_L"].item()), float(ev["J_H"].item())
        force = ev["force"]
        ok = self._converged(out)
        ankle = float(np.max(np.abs(ev["tau"][0])))
        if not ok:
            if out.constraint_violation > self.options.constraint_tol:
                why = (f"constraint violation {out.constraint_violation:.3g} > "
                       f"{self.options.constraint_tol:g}")
                worst = _worst_constraint(tr, ev["g"], p)
                why += f" (worst: {worst})"
            else:
                why = (f"not stationary: KKT residual {out.stationarity:.3g} > "
                       f"{10 * self.options.tol:g}")
            message = (f"no converged plan after {attempts} start(s): {why}; "
                       f"solver said {out.solver_status}")
        else:
            message = (f"converged in {iterations} iterations ({out.solver_status}); "
                       f"J = {J_L + J_H:.6g}, max |ankle torque| at nodes {ankle:.2g} N m")
        plan = Plan(spec=spec, success=ok, message=message,
                    alpha=ev["alpha"].ravel(), beta=ev["beta"].ravel(), swing=swing,
                    torso_coeffs=ev["torso_coeffs"].ravel(), torso_nodes=tr.K + 1,
                    cost=J_L + J_H, cost_continuous=J_L, cost_impulse=J_H,
                    solve_time_s=solve_time, build_time_s=build_time, iterations=iterations,
                    constraint_violation=out.constraint_violation, stationarity=out.stationarity,
                    impulse_torques=ev["du"].ravel(), ground_impulse=ev["ground_impulse"].ravel(),
                    trailing_foot_velocity=ev["trailing_foot_velocity"].ravel(),
                    max_abs_ankle_torque=ankle, min_normal_force_n=float(np.min(force[1])),
                    max_friction_ratio=float(np.max(np.abs(force[0]) / np.maximum(force[1], 1e-9))),
                    solver_status=out.solver_status, model=self.model)
        com_z = plan.evaluate(plan.sample_times(1000.0))["com"][:, 1]
        plan.com_height_range_m = float(com_z.max() - com_z.min())
        plan.multipliers = Multipliers(out.lam_x, out.lam_g, float(p[P_FSCALE]))
        return plan


def _same_request(plan: Plan | None, spec: GaitSpec) -> bool:
    """True when ``plan`` is a converged plan of ``spec`` itself (request ids aside)."""
    return (plan is not None and plan.success
            and plan.spec.replace(request_id="") == spec.replace(request_id=""))


def _evaluate(tr: FourierTranscription, x, p) -> dict | None:
    """The pipeline at x, or None where it cannot be evaluated (CasADi raises: the torso
    BVP's linear solve gets non-finite numbers, e.g. at t_f = 1e-7 s from a perturbed start)."""
    try:
        return tr.evaluate(x, p)
    except RuntimeError:
        return None


def _worst_constraint(tr, g, p) -> str:
    g = np.asarray(g, float).ravel()
    lbg, ubg = tr.bounds(p)
    worst, name = 0.0, "none"
    for block, a, b in tr.constraint_blocks:
        v = float(np.max(np.concatenate([[0.0], lbg[a:b] - g[a:b], g[a:b] - ubg[a:b]])))
        if v > worst:
            worst, name = v, block
    return name


_DEFAULT_PLANNER: Planner | None = None


def plan_gait(request: GaitSpec | None = None, **changes) -> Plan:
    """Plan one periodic step (defaults: the paper's robot, S = 0.2 m, t_f = 0.6 s, W = 10).

    ``request`` is a :class:`GaitSpec`; keyword arguments override its fields.
    Raises :class:`GaitSpecError` for invalid input (the message names the field).
    """
    global _DEFAULT_PLANNER
    if _DEFAULT_PLANNER is None:
        _DEFAULT_PLANNER = Planner()
    spec = (request or GaitSpec()).replace(**changes) if changes else (request or GaitSpec())
    return _DEFAULT_PLANNER.plan(spec)
