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
from .plan import Multipliers, Plan
from .trajectory import SwingPath

__all__ = ["plan_gait", "Planner", "GaitSpec", "GaitSpecError", "PlannerOptions", "Plan"]


class Planner:
    """Keeps built transcriptions (one per problem structure) and the last plan for warm starts.

    Thread-safe for sequential use from one worker; builds are serialised by a lock.
    """

    def __init__(self, model: BipedModel | None = None, options: PlannerOptions | None = None,
                 progress=None):
        self.model = model or default_model()
        self.options = (options or PlannerOptions()).validated()
        self.progress = progress
        self._transcriptions: dict[tuple, FourierTranscription] = {}
        self._lock = threading.Lock()
        self.last_plan: Plan | None = None

    def transcription(self, spec: GaitSpec) -> tuple[FourierTranscription, float]:
        """The NLP for the spec's structure (modes, impulse on/off, torso mode, solver), built on
        first use; returns it and the build time spent now (s, 0 when it was built before)."""
        solver = "sqpmethod" if spec.method == "fourier-sqp" else "ipopt"
        key = (spec.modes, spec.use_impulse, spec.torso, solver)
        with self._lock:
            if key not in self._transcriptions:
                t0 = time.perf_counter()
                self._transcriptions[key] = FourierTranscription(
                    self.model, spec.modes, spec.use_impulse, spec.torso, self.options, solver,
                    progress=self.progress)
                return self._transcriptions[key], time.perf_counter() - t0
            return self._transcriptions[key], 0.0

    def plan(self, spec: GaitSpec, warm_start: Plan | None = None, use_last: bool = True) -> Plan:
        """Plan one periodic step for ``spec``: validated first (GaitSpecError names a bad
        field), then solved from ``warm_start`` (or the last converged plan, with ``use_last``)
        when its step geometry is the same, else from the default guess, with the multi-starts
        after a failure. Returns a Plan; ``success`` is our own check (feasible and stationary),
        not the solver's word."""
        spec = spec.validated(self.model.params.leg_length_m)
        if spec.method == "collocation":
            from .collocation import plan_collocation  # the cross-check; imports lazily
            fourier = self.plan(spec.replace(method="fourier-sqp"), warm_start, use_last)
            return plan_collocation(spec, fourier, self.model, self.options)
        try:
            swing = SwingPath.make(spec.stride_m, spec.period_s, spec.swing_height_m,
                                   spec.touchdown_speed_mps)
        except ValueError as exc:
            raise GaitSpecError(str(exc)) from None
        tr, build_time = self.transcription(spec)
        if warm_start is None and use_last:
            warm_start = self.last_plan
        starts = self._starts(tr, spec, warm_start)
        p = tr.parameters(spec, swing, 1.0)
        total_time, iterations, outcome, attempts = 0.0, 0, None, 0
        for x0, lam in starts:
            attempts += 1
            if lam is not None:                     # same problem: keep its objective scaling
                p[P_FSCALE] = lam.objective_scale
            else:
                ev0 = tr.evaluate(x0, p)
                j0 = float(ev0["J_L"].item() + ev0["J_H"].item())
                p[P_FSCALE] = 1.0 / max(j0, 1e-6) if math.isfinite(j0) else 1.0
            outcome = tr.solve(x0, p, *((lam.lam_x, lam.lam_g) if lam else (None, None)))
            total_time += outcome.solve_time_s
            iterations += max(outcome.iterations, 0)
            if self._converged(outcome):
                break
        plan = self._make_plan(tr, spec, swing, p, outcome, total_time, build_time, iterations,
                               attempts)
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
                    g.modes, g.use_impulse)

        # Measured: a warm start from another stride or period often makes the first QP
        # infeasible (the legs were at full reach), and Gauss-Newton SQP converges linearly in
        # any case, so warm starts are used only for the same step geometry (e.g. another W).
        if warm is not None and warm.success and geometry(warm.spec) == geometry(spec):
            same = warm.spec.replace(request_id="") == spec.replace(request_id="")
            lam = warm.multipliers if same else None
            starts.append((tr.pack(warm.alpha, warm.beta), lam))
        starts.append((tr.initial_guess(spec), None))
        rng = np.random.default_rng(0)
        for i in range(self.options.multi_start):
            x = tr.initial_guess(spec, hip_height_m=0.36 - 0.02 * (i + 1))
            starts.append((x + rng.normal(0.0, 0.005, x.size), None))
        return starts

    def _converged(self, out: SolveOutcome) -> bool:
        return is_converged(out, self.options)

    def _make_plan(self, tr, spec, swing, p, out, solve_time, build_time, iterations,
                   attempts) -> Plan:
        ev = tr.evaluate(out.x, p)
        J_L, J_H = float(ev["J_L"].item()), float(ev["J_H"].item())
        force = ev["force"]
        ok = self._converged(out)
        ankle = float(np.max(np.abs(ev["tau"][0])))
        if not ok:
            if out.constraint_violation > self.options.constraint_tol:
                why = (f"constraint violation {out.constraint_violation:.3g} > "
                       f"{self.options.constraint_tol:g}")
                worst = _worst_constraint(tr, ev["g"])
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


def _worst_constraint(tr, g) -> str:
    g = np.asarray(g, float).ravel()
    worst, name = 0.0, "none"
    for block, a, b in tr.constraint_blocks:
        v = float(np.max(np.concatenate([[0.0], tr.lbg[a:b] - g[a:b], g[a:b] - tr.ubg[a:b]])))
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
