"""Reproduce the paper's numerical examples (Figs. 4-6) and tabulate the W study.

Fig. 4: the optimal step without impulsive force (``use_impulse=False``); Fig. 5: with it
(default W = 10); Fig. 6: the waist trajectory with W as a parameter. ``summary.csv`` /
``summary.md`` list W, J, J_L, J_H, the CoM height range, the impulses' norm and the zero
dynamics' step-map eigenvalue (sigma+/sigma-)^2 (``Plan.zero_dynamics_eigenvalue``: how fast
the gait forgets a disturbance; near 1 at large W, where the kick vanishes) for each W.
Small W has several local minima (measured): each W is solved from the default guess and
warm-started from its neighbours' optima, and the lowest converged cost is kept.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from .fileio import write_text_atomic
from .gait import GaitSpec
from .planner import Planner
from .plots import plot_plan, plot_waist_family

DEFAULT_WEIGHTS = (0.001, 0.01, 0.1, 1.0, 10.0, 100.0, 1000.0)


def best_plan(planner: Planner, spec: GaitSpec, warm_starts=()):
    """Lowest-cost converged plan over a cold start and the given warm starts."""
    candidates = [planner.plan(spec, use_last=False)]
    for warm in warm_starts:
        if warm is not None and warm.success:
            candidates.append(planner.plan(spec, warm_start=warm))
    converged = [p for p in candidates if p.success]
    return min(converged, key=lambda p: p.cost) if converged else candidates[0]


def w_study(planner: Planner, weights=DEFAULT_WEIGHTS, base: GaitSpec | None = None, progress=None):
    base = base or GaitSpec.for_robot(planner.model.params)
    plans = {}
    for w in weights:                                   # sweep up, warm from the smaller W
        prev = plans.get(_prev(weights, w))
        plans[w] = best_plan(planner, base.replace(impulse_weight=w), [prev])
    for w in reversed(weights):                         # sweep down, warm from the larger W
        nxt = plans.get(_next(weights, w))
        if nxt is not None and nxt.success:
            p = planner.plan(base.replace(impulse_weight=w), warm_start=nxt)
            if p.success and (not plans[w].success or p.cost < plans[w].cost):
                plans[w] = p
        if progress:
            p = plans[w]
            progress(f"W = {w:g}: {'ok' if p.success else 'FAILED'}, J = {p.cost:.5g}, "
                     f"CoM range {p.com_height_range_m * 100:.2f} cm")
    return [plans[w] for w in weights]


def _prev(weights, w):
    i = list(weights).index(w)
    return weights[i - 1] if i > 0 else None


def _next(weights, w):
    i = list(weights).index(w)
    return weights[i + 1] if i + 1 < len(weights) else None


def make_figures(out_dir, planner: Planner | None = None, weights=DEFAULT_WEIGHTS,
                 progress=None) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    planner = planner or Planner()
    gait = GaitSpec.for_robot(planner.model.params)        # the robot's gait (Table 1: the paper's)
    no_impulse = best_plan(planner, gait.replace(use_impulse=False))
    with_impulse = best_plan(planner, gait)
    files = {
        "fig4": plot_plan(no_impulse, out / "fig4_without_impulse.png"),
        "fig5": plot_plan(with_impulse, out / "fig5_with_impulse.png"),
    }
    plans = w_study(planner, weights, progress=progress)
    files["fig6"] = plot_waist_family([p for p in plans if p.success], out / "fig6_waist_vs_W.png")
    rows = [{"W": p.spec.impulse_weight, "success": p.success, "J": p.cost,
             "J_L": p.cost_continuous, "J_H": p.cost_impulse,
             "com_height_range_m": p.com_height_range_m,
             "impulse_norm_nms": math.sqrt(sum(float(x) ** 2 for x in p.impulse_torques)),
             "zero_dynamics_eigenvalue": p.zero_dynamics_eigenvalue() if p.success else math.nan,
             "iterations": p.iterations, "solve_time_s": p.solve_time_s} for p in plans]
    rows_extra = [("no impulse (Fig. 4)", no_impulse), ("W = 10 (Fig. 5)", with_impulse)]
    table = io.StringIO(newline="")
    writer = csv.DictWriter(table, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(out / "summary.csv", table.getvalue())
    lines = ["| W | converged | J | J_L | J_H | CoM height range (cm) | impulse norm (N m s) "
             "| (σ⁺/σ⁻)² |", "|---:|:---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['W']:g} | {'yes' if r['success'] else 'no'} | {r['J']:.4f} | "
                     f"{r['J_L']:.4f} | {r['J_H']:.4f} | {r['com_height_range_m'] * 100:.2f} | "
                     f"{r['impulse_norm_nms']:.4f} | {r['zero_dynamics_eigenvalue']:.3f} |")
    lines += ["", "| case | J | J_L | J_H | CoM height range (cm) | (σ⁺/σ⁻)² |",
              "|---|---:|---:|---:|---:|---:|"]
    for name, p in rows_extra:
        lines.append(f"| {name} | {p.cost:.4f} | {p.cost_continuous:.4f} | {p.cost_impulse:.4f} | "
                     f"{p.com_height_range_m * 100:.2f} | {p.zero_dynamics_eigenvalue():.3f} |")
    write_text_atomic(out / "summary.md", "\n".join(lines) + "\n")
    files["summary_md"], files["summary_csv"] = out / "summary.md", out / "summary.csv"
    return {"files": files, "rows": rows, "no_impulse": no_impulse, "with_impulse": with_impulse}
