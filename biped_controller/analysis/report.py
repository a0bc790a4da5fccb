"""The report of a run: the report dict (the content of report.json), its markdown and a summary.

:func:`build_report` lays out the results of :mod:`.metrics` as the report's entries;
:func:`clean` makes them JSON-ready; :func:`markdown_lines` writes ``report.md``;
:func:`summary_lines` gives a few lines for a terminal.

Conventions of the report: times are header stamps (sim time, s); angles in rad (the markdown
shows degrees); units in the key names (``_s``, ``_m``, ``_j``, ``_nms``, ``_rad``). A
non-finite number is ``null``; an entry the data does not allow is absent (or ``null`` where
the key is always there, e.g. ``"tracking": null`` without walker states). ``notes`` says
what the data lacks and what was skipped because of it, ``problems`` what could not be read
or evaluated.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .metrics import Costs, Efforts, Energy, Fall, Plans, Steps, TorqueDemand, Tracking
from .read import T_WALKER, TOPICS, BagData
from .robot import AnalysisRobot
from .run import RunData


@dataclass(frozen=True, eq=False)
class RunMetrics:
    """The results of :mod:`.metrics` for one run (what :func:`build_report` lays out)."""

    time_range_s: tuple | None    #: (first, last) stamp (s); None: no series
    steps: Steps
    fall: Fall
    plans: Plans
    tracking: Tracking | None
    efforts: Efforts
    energy: Energy | None
    costs: Costs
    torque_demand: TorqueDemand | None = None   #: None: no walker states


def build_report(bag_path, bag: BagData, run: RunData, out_dir, results: RunMetrics, figures: list,
                 skipped_figures: dict, *, plans_evaluated: bool,
                 robot: AnalysisRobot | None = None) -> dict:
    """The report dict (JSON-ready, :func:`clean`): the bag's topics, the robot, what is
    missing, the notes and problems, the figures, then the entries of each result.

    ``plans_evaluated``: whether the plans could be re-evaluated (``biped_msgs`` importable).
    ``robot``: the robot analysed with (:mod:`.robot`; its warnings and notes open the notes;
    None: ``"robot": null``)."""
    missing = [t for t in TOPICS if not bag.decoded.get(t)]
    notes = [*robot.warnings, *robot.notes] if robot is not None else []
    notes += [f"{t}: {'not decodable' if bag.counts.get(t) else 'not in the bag'}"
              for t in missing]
    if not plans_evaluated:
        notes.append("biped_msgs is not importable: the plan is not re-evaluated "
                     "(its costs are read from the message)")
    for result in (results.steps, results.fall, results.plans, results.efforts, results.costs,
                   results.torque_demand):
        if result is not None:
            notes.extend(result.notes)
    rep: dict = {"bag": str(bag_path), "files": bag.files, "out_dir": str(out_dir),
                 "topics": {t: bag.counts.get(t, 0) for t in sorted(set(bag.counts) | set(TOPICS))},
                 "types": dict(sorted(bag.types.items())),
                 "robot": robot.entry() if robot is not None else None,
                 "missing_topics": missing,
                 "problems": [*bag.problems, *run.problems, *results.plans.problems],
                 "notes": notes, "figures": list(figures), "skipped_figures": dict(skipped_figures)}
    if results.time_range_s is not None:
        t0, t1 = results.time_range_s
        rep["time_range_s"] = [t0, t1]
        rep["duration_s"] = t1 - t0
    rep.update(_steps_entries(results.steps))
    rep.update(_fall_entries(results.fall))
    rep["plans"] = [_plan_entry(p) for p in results.plans.plans]
    rep["tracking"] = asdict(results.tracking) if results.tracking is not None else None
    rep["energy"] = _given(asdict(results.energy)) if results.energy is not None else None
    rep["costs"] = _costs_entry(results.costs)
    rep["torque_demand"] = (_torque_entry(results.torque_demand)
                            if results.torque_demand is not None else None)
    return clean(rep)


def _torque_entry(demand: TorqueDemand) -> dict:
    """The torque demand's entry: per step, its numbers (null: not recorded)."""
    out = {k: v for k, v in asdict(demand).items() if k != "notes"}
    return out


def _given(entries: dict) -> dict:
    """The entries whose value is not None (None marks an entry the data does not allow)."""
    return {k: v for k, v in entries.items() if v is not None}


def _steps_entries(steps: Steps) -> dict:
    out = {"steps": steps.count, "step_source": steps.source,
           "step_events": [{k: v for k, v in asdict(e).items() if k != "stamp_ns"}
                           for e in steps.strikes]}
    if steps.source is None:
        return out
    out.update(_given({"first_step_index": steps.first_step_index,
                       "final_step_index": steps.final_step_index,
                       "mean_step_duration_s": steps.mean_step_duration_s,
                       "mean_stride_m": steps.mean_stride_m, "distance_m": steps.distance_m,
                       "mean_speed_mps": steps.mean_speed_mps}))
    return out


def _fall_entries(fall: Fall) -> dict:
    out = {"fell": fall.fell, "fall": asdict(fall.event) if fall.event is not None else None}
    if fall.controller_modes is not None:
        out["controller_modes"] = list(fall.controller_modes)
    return out


def _plan_entry(plan) -> dict:
    out = {k: v for k, v in asdict(plan).items() if k != "evaluated"}
    if plan.evaluated is not None:
        out.update(asdict(plan.evaluated))
    return out


def _costs_entry(costs: Costs) -> dict | None:
    out: dict = {}
    if costs.effort is not None:
        out.update(_given(asdict(costs.effort)))
    if costs.impulse is not None:
        out.update(_given({k: v for k, v in asdict(costs.impulse).items() if k != "notes"}))
    if costs.J_per_step is not None:
        out["J_per_step"] = costs.J_per_step
        out["plan_J"] = costs.plan_J
    return out or None


def clean(x):
    """JSON-ready: numpy scalars to Python, non-finite floats to None."""
    if isinstance(x, dict):
        return {str(k): clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return clean(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x


def _f(x, fmt=".4g", unit=""):
    """A number of the report for text: "n/a" for None (a non-finite or absent value)."""
    return "n/a" if x is None else f"{x:{fmt}}{unit}"


def _deg(x_rad):
    return None if x_rad is None else math.degrees(x_rad)


def summary_lines(rep: dict) -> list[str]:
    """A few lines for a terminal (the CLI), from the report dict ``rep``: the numbers, then
    every problem (a damaged bag: the numbers are of its readable part), one line each."""
    if rep.get("fell"):
        fall = f", FELL at t = {_f(rep['fall']['time_s'], '.3f')} s: {rep['fall']['reason']}"
    else:
        fall = ", no fall" if rep.get("fell") is False else ", falls unknown"
    lines = [line for line in [_robot_line(rep.get("robot"))] if line]
    lines.append(f"steps {rep.get('steps', 0)}" + fall)
    tr = rep.get("tracking") or {}
    if tr.get("rms_error_rad"):
        lines.append("RMS tracking error (deg): " + ", ".join(
            f"{k} {_f(_deg(v), '.3g')}" for k, v in tr["rms_error_rad"].items()))
    c = rep.get("costs") or {}
    if "J_L_per_step_mean" in c:
        lines.append(f"J_L per step {_f(c.get('J_L_per_step_mean'))} "
                     f"(plan {_f(c.get('plan_J_L'))})")
    if "J_H_per_switch_mean" in c:
        lines.append(f"J_H per switch {_f(c.get('J_H_per_switch_mean'))} "
                     f"(plan {_f(c.get('plan_J_H'))})")
    td = rep.get("torque_demand") or {}
    if td:
        lines.append(_torque_line(td))
    e = rep.get("energy") or {}
    if e:
        lines.append(f"positive work per step {_f(e.get('mean_positive_work_per_step_j'))} J, "
                     f"COT {_f(e.get('cost_of_transport'))} "
                     f"(plan {_f(e.get('plan_cost_of_transport'))})")
    lines.append(f"figures: {len(rep.get('figures', []))} written, "
                 f"{len(rep.get('skipped_figures', {}))} skipped")
    for t in rep.get("missing_topics", []):
        lines.append(f"missing: {t}")
    problems = rep.get("problems", [])
    if problems:
        lines.append(f"{len(problems)} problem(s): the numbers above are of what could be read "
                     "and evaluated (of a damaged bag: its readable part)")
        lines += [f"problem: {p}" for p in problems]
    return lines


def _torque_line(td: dict) -> str:
    """``torque demand: peak 6.62 N m (step 3) of the 40 N m limit, 0 saturated periods``."""
    limit = f"the {td['effort_limit_nm']:g} N m limit"
    if not td["recorded"]:
        peak = max((s["peak_output_nm"] for s in td["steps"]
                    if s["peak_output_nm"] is not None), default=None)
        return (f"torque demand: not recorded (a bag from before the field); peak output "
                f"{_f(peak, '.3g')} N m of {limit}")
    worst = max((s for s in td["steps"] if s["peak_demand_nm"] is not None),
                key=lambda s: s["peak_demand_nm"])
    return (f"torque demand: peak {_f(td['max_peak_demand_nm'], '.3g')} N m (step "
            f"{worst['step_index']}) of {limit}, {td['total_saturated_periods']} saturated "
            f"control period(s)")


def _robot_line(robot: dict | None) -> str:
    """``robot: rabbit (13e1b2e593ca4eed, 40 kg) from /robot_description`` ("" for None)."""
    if not robot:
        return ""
    name = f"{robot['name']} ({robot['robot_id']}, " if robot["name"] else \
        (f"{robot['robot_id']} (" if robot["robot_id"] else "(")
    return f"robot: {name}{robot['total_mass_kg']:g} kg) from {robot['source']}"


def markdown_lines(rep: dict) -> list[str]:
    """The lines of report.md for the report dict ``rep``."""
    md = ["# Run analysis", "", f"Bag: `{rep['bag']}`", ""]
    if rep.get("robot"):
        md += [_robot_line(rep["robot"]).replace("robot: ", "Robot: ", 1) + ".", ""]
    if rep["problems"]:
        md += ([f"**{len(rep['problems'])} problem(s):** the analysis is of what could be read "
                "and evaluated (of a damaged bag: its readable part)."]
               + [f"- {p}" for p in rep["problems"]] + [""])
    tr = rep.get("time_range_s")
    if tr:
        md.append(f"Sim time {tr[0]:.3f} – {tr[1]:.3f} s ({rep['duration_s']:.3f} s).")
        md.append("")
    md += ["## Topics", "", "| topic | messages | type |", "|---|---:|---|"]
    for t, n in rep["topics"].items():
        md.append(f"| `{t}` | {n} | {rep['types'].get(t, '')} |")
    md.append("")
    if rep["missing_topics"]:
        md.append("**Missing:** " + ", ".join(f"`{t}`" for t in rep["missing_topics"]) + ".")
        md.append("")
    md += _markdown_steps(rep)
    md += _markdown_torque(rep)
    md += _markdown_tracking(rep)
    md += _markdown_energy(rep)
    md += _markdown_costs(rep)
    if rep.get("plans"):
        md += ["## Plans in the bag", "",
               "| request | success | S (m) | t_f (s) | W | J | J_L | J_H | (σ⁺/σ⁻)² ¹ |",
               "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
        for p in rep["plans"]:
            md.append(f"| {p['request_id'] or '(none)'} | {p['success']} | "
                      f"{_f(p['stride_m'], 'g')} | {_f(p['period_s'], 'g')} | "
                      f"{_f(p['impulse_weight'], 'g')} | {_f(p['cost'])} | "
                      f"{_f(p['cost_continuous'])} | {_f(p['cost_impulse'])} | "
                      f"{_f(p.get('zero_dynamics_eigenvalue'), '.3f')} |")
        md += ["", "¹ The step-map eigenvalue of the plan's zero dynamics: how fast the walk "
                   "forgets a disturbance (near 1: slowly; docs/planner.md)."]
        md.append("")
    md += ["## Figures", ""]
    for f in rep["figures"]:
        md.append(f"- [{Path(f).name}]({Path(f).name})")
    for name, why in rep["skipped_figures"].items():
        md.append(f"- {name}: **skipped**, {why}")
    md.append("")
    if rep["notes"] or rep["problems"]:
        md += (["## Notes", ""] + [f"- {n}" for n in rep["notes"]]
               + [f"- problem: {p}" for p in rep["problems"]])
    return md


def _markdown_steps(rep: dict) -> list[str]:
    md = ["## Steps and falls", ""]
    md.append(f"Steps walked: **{rep.get('steps', 0)}** (from `{rep.get('step_source')}`); "
              f"mean duration {_f(rep.get('mean_step_duration_s'), '.4f', ' s')}, "
              f"mean stride {_f(rep.get('mean_stride_m'), '.4f', ' m')}, "
              f"distance {_f(rep.get('distance_m'), '.4f', ' m')}, "
              f"mean speed {_f(rep.get('mean_speed_mps'), '.4f', ' m/s')}.")
    md.append("")
    if rep.get("fell"):
        f = rep["fall"]
        md.append(f"**FALL** at t = {_f(f['time_s'], '.3f')} s in step {f['step_index']}: "
                  f"{f['reason']} (from `{f['source']}`).")
    elif rep.get("fell") is False:
        md.append("No fall.")
    else:
        md.append("Falls: unknown (no contact or walker state).")
    md.append("")
    if rep.get("step_events"):
        md += ["| step | time (s) | duration (s) | stance foot x (m) | stride (m) |",
               "|---:|---:|---:|---:|---:|"]
        for e in rep["step_events"]:
            md.append(f"| {e['step_index']} | {_f(e['time_s'], '.4f')} | "
                      f"{_f(e['duration_s'], '.4f')} | {_f(e['stance_foot_x_m'], '.4f')} | "
                      f"{_f(e['stride_m'], '.4f')} |")
        md.append("")
    return md


def _markdown_torque(rep: dict) -> list[str]:
    md = ["## Torque demand per step", ""]
    td = rep.get("torque_demand")
    if not td:
        return md + [f"Skipped: no `{T_WALKER}`.", ""]
    md += [f"From `{T_WALKER}` by its step index: the controller's torques before the "
           f"effort-limit clip (`demanded_effort`), its control periods whose demand exceeded "
           f"the limit (`saturated_periods`), the periods of the bag over the limit counted "
           f"from the demand, and the torques sent (`output.effort`, after the clip). Effort "
           f"limit {td['effort_limit_nm']:g} N m.", ""]
    if not td["recorded"]:
        md += ["The demand is **not recorded** (a bag from before `demanded_effort` existed).",
               ""]
    md += ["| step | whole | walker states | peak demand (N m) | saturated periods | "
           "periods over the limit | peak output (N m) |",
           "|---:|---|---:|---:|---:|---:|---:|"]
    for s in td["steps"]:
        def given(x, fmt):
            return "not recorded" if x is None else f"{x:{fmt}}"

        md.append(f"| {s['step_index']} | {'yes' if s['complete'] else 'no'} | {s['samples']} | "
                  f"{given(s['peak_demand_nm'], '.4g')} | {given(s['saturated_periods'], 'd')} | "
                  f"{given(s['periods_over_limit'], 'd')} | {_f(s['peak_output_nm'], '.4g')} |")
    md.append("")
    return md


def _markdown_tracking(rep: dict) -> list[str]:
    md = ["## Tracking", ""]
    t = rep.get("tracking")
    if t and t.get("rms_error_rad"):
        md += [f"From `{t['source']}` ({t['samples']} samples in walking mode).", "",
               "| joint | RMS error (deg) | max abs error (deg) |", "|---|---:|---:|"]
        for j in t["joints"]:
            rms, worst = t["rms_error_rad"][j], t["max_abs_error_rad"][j]
            md.append(f"| {j} | {_f(_deg(rms), '.4g')} | {_f(_deg(worst), '.4g')} |")
    else:
        md.append(f"Skipped: no `{T_WALKER}`.")
    md.append("")
    return md


def _markdown_energy(rep: dict) -> list[str]:
    md = ["## Energy and cost of transport", ""]
    e = rep.get("energy")
    if e:
        per_step = ", ".join(_f(x, ".4g") for x in e["positive_work_per_step_j"])
        md += [f"Efforts: {e['source']}.", "",
               f"Positive work per complete step: "
               f"{_f(e['mean_positive_work_per_step_j'], '.4g', ' J')} "
               f"(plan {_f(e.get('plan_positive_work_per_step_j'), '.4g', ' J')}); per step: "
               f"{per_step} J.", "",
               f"Cost of transport: **{_f(e['cost_of_transport'], '.4g')}** "
               f"(plan {_f(e.get('plan_cost_of_transport'), '.4g')}), m = {e['mass_kg']:g} kg, "
               f"distance {_f(e['distance_m'], '.4g', ' m')}; {e['cot_definition']}."]
    else:
        md.append("Skipped (no efforts with joint rates).")
    md.append("")
    return md


def _markdown_costs(rep: dict) -> list[str]:
    md = ["## Costs: the run against the plan", ""]
    c = rep.get("costs")
    if not c:
        return md + ["Skipped.", ""]
    md += ["| | run | plan |", "|---|---:|---:|"]
    if "J_L_per_step_mean" in c:
        md.append(f"| J_L per step (N² m² s) | {_f(c['J_L_per_step_mean'])} | "
                  f"{_f(c.get('plan_J_L'))} |")
    if "J_H_per_switch_mean" in c:
        md.append(f"| J_H per switch | {_f(c['J_H_per_switch_mean'])} | {_f(c.get('plan_J_H'))} |")
    if "J_per_step" in c:
        md.append(f"| J per step | {_f(c['J_per_step'])} | {_f(c.get('plan_J'))} |")
    md.append("")
    if "J_L_definition" in c:
        md.append(f"J_L = {c['J_L_definition']}; efforts: {c['effort_source']}; over "
                  f"{c['complete_steps']} complete step(s): "
                  + ", ".join(_f(x) for x in c["J_L_per_step"])
                  + f"; whole bag {_f(c['J_L_total'])}.")
    if "J_H_definition" in c:
        md.append(f"J_H = {c['J_H_definition']}; W = {_f(c.get('impulse_weight'), 'g')}; "
                  "per switch: " + ", ".join(_f(x) for x in c["J_H_per_switch"])
                  + "; sum du² per switch: "
                  + ", ".join(_f(x) for x in c["sum_du_squared_per_switch"]) + " (N m s)².")
    if "impulse_work_per_switch_j" in c:
        md.append("Work of the switch impulses (estimate, not in the COT): "
                  + ", ".join(_f(x) for x in c["impulse_work_per_switch_j"])
                  + f" J ({c['impulse_work_note']}).")
    md.append("")
    return md
