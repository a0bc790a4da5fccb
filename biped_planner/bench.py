"""``biped bench planner``: solve times of the three methods on the default gait, measured.

Cold: from the default initial guess (the Fourier methods) or from the Fourier plan (the
collocation, as specified: it is the cross-check warm-started from the Fourier optimum).
Warm: a re-solve of the same request from the previous solution. Build and compile times are
excluded (reported once). Medians over ``repeats`` runs on this machine.
"""
from __future__ import annotations

import statistics
import time

from .gait import GaitSpec, PlannerOptions
from .planner import Planner


def _median(values):
    return statistics.median(values) if values else float("nan")


def bench_planner(repeats: int = 5, spec: GaitSpec | None = None, out=print) -> dict:
    spec = spec or GaitSpec()
    planner = Planner(options=PlannerOptions(), progress=lambda m: out(f"  ({m})"))
    results = {}
    for method in ("fourier-sqp", "fourier-ipopt"):
        s = spec.replace(method=method)
        t0 = time.perf_counter()
        first = planner.plan(s, use_last=False)
        build = first.build_time_s
        cold = [planner.plan(s, use_last=False) for _ in range(repeats)]
        warm = []
        prev = cold[-1]
        for _ in range(repeats):
            prev = planner.plan(s, warm_start=prev)
            warm.append(prev)
        results[method] = _summary(cold, warm, build, time.perf_counter() - t0)
    from .collocation import plan_collocation

    fourier = planner.plan(spec, use_last=False)
    t0 = time.perf_counter()
    col_first = plan_collocation(spec.replace(method="collocation"), fourier, planner.model, planner.options)
    cold = [plan_collocation(spec.replace(method="collocation"), fourier, planner.model, planner.options)
            for _ in range(repeats)]
    warm = [plan_collocation(spec.replace(method="collocation"), fourier, planner.model, planner.options,
                             warm_start=cold[-1]) for _ in range(repeats)]
    results["collocation"] = _summary(cold, warm, col_first.build_time_s, time.perf_counter() - t0)

    out(f"Planner benchmark: default gait (S = {spec.stride_m} m, t_f = {spec.period_s} s, W = "
        f"{spec.impulse_weight}, N = {spec.modes}, torso {spec.torso}); medians of {repeats} runs")
    out(f"{'method':<15}{'cold ms':>10}{'iters':>7}{'warm ms':>10}{'iters':>7}{'J':>12}{'build s':>9}  ok")
    for method, r in results.items():
        out(f"{method:<15}{r['cold_ms']:>10.1f}{r['cold_iters']:>7.0f}{r['warm_ms']:>10.1f}"
            f"{r['warm_iters']:>7.0f}{r['cost']:>12.6f}{r['build_s']:>9.2f}  {r['success']}")
    sqp, col = results["fourier-sqp"], results["collocation"]
    ratio_cold = col["cold_ms"] / sqp["cold_ms"]
    gap = (sqp["cost"] - col["cost"]) / col["cost"]
    out(f"collocation / fourier-sqp solve time: cold {ratio_cold:.1f}x, warm "
        f"{col['warm_ms'] / sqp['warm_ms']:.1f}x; fourier-ipopt / fourier-sqp cold "
        f"{results['fourier-ipopt']['cold_ms'] / sqp['cold_ms']:.1f}x")
    out(f"cost gap: J_fourier = {sqp['cost']:.6f}, J_collocation = {col['cost']:.6f} "
        f"(Fourier {100 * gap:+.2f} % above the collocation bound)")
    results["ratio_collocation_over_sqp_cold"] = ratio_cold
    results["cost_gap_fraction"] = gap
    return results


def _summary(cold, warm, build, wall):
    return {"cold_ms": 1e3 * _median([p.solve_time_s for p in cold]),
            "cold_iters": _median([p.iterations for p in cold]),
            "warm_ms": 1e3 * _median([p.solve_time_s for p in warm]),
            "warm_iters": _median([p.iterations for p in warm]),
            "cost": cold[-1].cost, "build_s": build, "wall_s": wall,
            "success": all(p.success for p in cold + warm)}
