"""``biped bench impulses``: the switch impulses an ideal model asks for against those real
motors can deliver, side by side in one run (issue 15).

Six gaits of the default request (S = 0.2 m, t_f = 0.6 s, W = 10), in column order
(:data:`GAITS`), each planned from the default guess (:func:`plan_cold`: not warm-started from
the plan before, so no figure depends on the order, and ``plan_gait``'s own last plan is left
alone):

* ``ideal``: the paper's zero-time joint impulses du at the leg switch (``GaitSpec()``);
* ``no impulse``: the paper's Fig. 4 (``use_impulse=False``: the waist without its odd sine
  terms; the swing foot lands moving, so a small impact remains: docs/paper-reproduction.md);
* ``pulse 5 ms``, ``pulse 8 ms`` (the default pulse), ``pulse 10 ms``: the impulses delivered as
  a constant torque pulse du / D over the step's first D seconds, within the effort limit
  (``impulse_model="pulse"``, ``pulse_duration_s=D``);
* ``pulse bounded``: the 8 ms pulse with the zero dynamics' step-map eigenvalue bounded,
  (sigma+/sigma-)^2 <= :data:`ROBUST_BOUND` (``max_zero_dynamics_eigenvalue``).

Per gait, the plan's figures: J = J_L + J_H (``plan.cost``), J_L (``cost_continuous``,
sum_i w_i int u_i^2 dt with w_i = R/K_T^2: with a pulse it includes the pulse's coil losses),
J_H (``cost_impulse``, W sum du_i^2: the impulse term, W included), W, max |du| (N m s, the
four actuated chain joints), the CoM height range (cm), the plan's peak demanded torque at
1 kHz (``plan.peak_demand_nm()``, N m: for ideal impulses the continuous torques only, the
impulses being no torques), for the ideal impulses the torque that would deliver them over
:data:`IDEAL_AS_PULSE_S` (max |du| / 2 ms), and the pulse lag bound
(``plan.pulse_lag_bound_rad()``, mrad), the CoM's vertical velocity at touchdown and the
zero dynamics' step-map eigenvalue (sigma+/sigma-)^2 (``plan.zero_dynamics_eigenvalue()``:
how fast the walk forgets a disturbance). For a pulse, its coil losses inside J_L measured on the
window (:func:`pulse_coil_losses`) with their ``w |du|^2 / D`` part and, for an unbounded pulse
when every w_i is the same w, the ideal plan at the weight W' = W + w / D that part and J_H put
on sum du^2 together (its J and max |du|): the pulse's coil losses act on the impulses as a
larger W.

Then each gait walks ``steps`` steps from the plan's start in each engine
(:func:`~biped_controller.app.closed_loop.run_loop` with ``PlantConfig(engine=...)``, 1 kHz
control): steps walked (and the fall's reason), the largest of run_loop's per-step peak demand
(the control law's torques before the clip, the pulse included: ideal impulses are not part of
it), its control periods beyond the effort limit, the plant's substeps at the limit (summed
over the steps; MuJoCo's ideal impulses act as an unlimited 2-timestep pulse, which counts),
the mean step period of the settled steps (all but the first
:data:`~biped_controller.app.bench.engines.SETTLING_STEPS`), the last step's period (a drift
shows between the two) and the walk's wall time; and the steps walked of
min(``steps``, :data:`MISMATCH_STEPS`) with every link's mass and inertia x1.1 and x0.9
(:data:`MISMATCHES`), the controller's model unchanged.

Then J of each gait over the no-impulse J. With ``plot``, a PNG: per engine (a row), the peak
demanded torque per step of each gait against the effort limit, with the torque the ideal
impulses would need over 2 ms (left), and each step's duration (right).
"""
from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biped_controller.app.bench.engines import ENGINES, SETTLING_STEPS, machine_line

#: The bound on the zero dynamics' eigenvalue of the "pulse bounded" gait. Measured 2026-12-24
#: (the 8 ms pulse, 20 steps, x1.1, x0.9 and five seeded per-link draws of mass and inertia):
#: 0.6 walks all of them in both engines, 0.7 falls at x1.1 (step 6 exact, 9 MuJoCo), 0.8 at
#: x1.1 (step 3), 0.9 at x1.1, x0.9 and three of the draws (test_zero_dynamics).
ROBUST_BOUND = 0.6
#: The gaits compared, in column order: (column name, GaitSpec changes from the default).
GAITS = (("ideal", {}),
         ("no impulse", {"use_impulse": False}),
         ("pulse 5 ms", {"impulse_model": "pulse", "pulse_duration_s": 0.005}),
         ("pulse 8 ms", {"impulse_model": "pulse"}),
         ("pulse 10 ms", {"impulse_model": "pulse", "pulse_duration_s": 0.010}),
         ("pulse bounded", {"impulse_model": "pulse",
                            "max_zero_dynamics_eigenvalue": ROBUST_BOUND}))
#: The duration (s) over which the ideal impulses' torque is shown: max |du| / this.
IDEAL_AS_PULSE_S = 0.002
#: Points on [0, D] on which a pulse's coil losses are measured (trapezoid).
LOSS_SAMPLES = 2001
#: The default steps per walk.
DEFAULT_STEPS = 100
#: The model errors walked (every link's mass and inertia times the factor), and how many steps
#: (at most) each walk takes: test_closed_loop's robustness walks.
MISMATCHES = (1.1, 0.9)
MISMATCH_STEPS = 20
#: plan_cold's Planner (made on first use).
_PLANNER = None
_LABEL = 58
_COLUMN = 15


@dataclass
class GaitRow:
    """One gait: its plan, the plan's figures and its walks (SI units, as named)."""

    name: str
    plan: object                                    #: the Plan
    figures: dict = field(default_factory=dict)     #: the plan's (module docstring)
    walks: dict = field(default_factory=dict)       #: engine -> LoopResult, nominal
    #: (engine, factor) -> LoopResult: every link's mass and inertia x factor (MISMATCHES)
    mismatched: dict = field(default_factory=dict)


def pulse_coil_losses(plan, samples: int = LOSS_SAMPLES) -> tuple[float, float]:
    """impulse_model pulse: the coil losses the pulse adds over its window (J_L's units,
    N^2 m^2 s): (sum_i w_i int_0^D (u_i + c_i)^2 - u_i^2 dt, its part sum_i w_i c_i^2 D =
    sum_i w_i du_i^2 / D), u the plan's continuous torques, c the pulse torques
    (``plan.pulse_torque_nm()``), w_i = R/K_T^2; the rest, 2 sum_i w_i c_i int u_i dt, is < 0
    when the pulse opposes the window's torques. (0, 0) for ideal impulses."""
    if plan.spec.impulse_model != "pulse":
        return 0.0, 0.0
    from biped_planner.model.dynamics import default_model

    w = np.asarray((plan.model or default_model()).r_over_kt2, float)
    D = plan.spec.pulse_duration_s
    t = np.linspace(0.0, D, samples)
    u = plan.evaluate(t)["tau"][:, 1:5]
    c = plan.pulse_torque_nm()
    total = float(np.trapezoid(((u + c) ** 2 - u ** 2) @ w, t))
    return total, float(D * (c ** 2) @ w)


def _plan_figures(plan) -> dict:
    du = np.asarray(plan.impulse_torques, float)
    max_du = float(np.max(np.abs(du))) if du.size else 0.0
    ideal = plan.spec.impulse_model == "ideal" and plan.spec.use_impulse
    losses, quadratic = pulse_coil_losses(plan)
    return {"J": plan.cost, "J_L": plan.cost_continuous, "J_H": plan.cost_impulse,
            "W": plan.spec.impulse_weight, "max_du_nms": max_du,
            "com_range_m": plan.com_height_range_m, "peak_demand_nm": plan.peak_demand_nm(),
            "ideal_as_pulse_nm": max_du / IDEAL_AS_PULSE_S if ideal else math.nan,
            "lag_bound_rad": plan.pulse_lag_bound_rad(),
            "touchdown_com_vz_mps": float(plan.touchdown_com_velocity_mps()[1]),
            "zero_dynamics_eigenvalue": plan.zero_dynamics_eigenvalue(),
            "pulse_losses": losses if plan.spec.impulse_model == "pulse" else math.nan,
            "pulse_losses_quadratic": quadratic if plan.spec.impulse_model == "pulse"
            else math.nan}


def _equivalent_weight(plan) -> float | None:
    """W + w / D when every R/K_T^2 of the plan's robot is the same w (an unbounded pulse:
    the ideal plan at W' has no bound either); else None."""
    from biped_planner.model.dynamics import default_model

    if plan.spec.impulse_model != "pulse" or plan.spec.max_zero_dynamics_eigenvalue > 0:
        return None
    w = np.asarray((plan.model or default_model()).r_over_kt2, float)
    if not np.allclose(w, w[0]):
        return None
    return plan.spec.impulse_weight + float(w[0]) / plan.spec.pulse_duration_s


def plan_cold(spec):
    """``spec`` planned from the default guess, by a Planner of this module's own (the built
    solvers are shared by every Planner of the process), so that
    :func:`~biped_planner.planner.plan_gait`'s last plan is left as it was. Measured:
    warm-started from a pulse plan (or the ideal one at W = 135), the default request
    converges to another local optimum (J 12.89 against 11.42): the figures come from the
    default guess, whatever was planned before."""
    from biped_planner.planner import Planner

    global _PLANNER
    if _PLANNER is None:
        _PLANNER = Planner()
    return _PLANNER.plan(spec, use_last=False)


def settled_period_s(result) -> float:
    """Mean duration (s) of the steps after the first SETTLING_STEPS (nan if none)."""
    durations = np.diff([0.0, *result.step_times])[SETTLING_STEPS:]
    return float(durations.mean()) if durations.size else math.nan


def bench_impulses(steps: int = DEFAULT_STEPS, out=print, plot=None, progress=None) -> dict:
    """Plan the gaits (GAITS), walk each ``steps`` steps in each engine and print the table
    (module docstring) with ``out``; with ``plot`` (a .png path), draw the figure there;
    ``progress`` (a callable, or None) gets a line as each plan and walk starts (the run takes
    about 1.5 min on 2 cores). Returns {"gaits": [GaitRow], "steps": steps}."""
    from biped_controller.app.closed_loop import run_loop
    from biped_controller.sim.config import PlantConfig
    from biped_planner import checks
    from biped_planner.fileio import check_output_file
    from biped_planner.gait import GaitSpec

    steps = checks.integer("steps", steps, ge=1)
    if plot is not None:
        plot = check_output_file("plot", plot)              # before the work
        if plot.suffix.lower() != ".png":
            raise checks.FieldError(f"plot: must be a .png file, got {str(plot)!r}")
    say = progress or (lambda line: None)
    rows = []
    for name, changes in GAITS:
        say(f"planning {name}")
        plan = plan_cold(GaitSpec(**changes))
        if not plan.success:
            raise RuntimeError(f"the {name} gait did not plan: {plan.message}")
        row = GaitRow(name, plan, _plan_figures(plan))
        weight = _equivalent_weight(plan)
        row.figures["W_equivalent"] = weight if weight is not None else math.nan
        if weight is not None:
            ideal = plan_cold(GaitSpec(impulse_weight=weight))
            row.figures["ideal_at_W_equivalent"] = ideal if ideal.success else None
        rows.append(row)
    for k, row in enumerate(rows, 1):
        say(f"walking {row.name} ({k} of {len(rows)}): {steps} steps and the model errors "
            f"in {', '.join(ENGINES)}")
        for engine in ENGINES:
            row.walks[engine] = run_loop(row.plan, steps, PlantConfig(engine=engine))
            for f in MISMATCHES:
                row.mismatched[engine, f] = run_loop(
                    row.plan, min(steps, MISMATCH_STEPS),
                    PlantConfig(engine=engine, mass_factors=(f,) * 5, inertia_factors=(f,) * 5))
    _print_table(rows, steps, out)
    if plot is not None:
        draw_plot(plot, rows, steps)
        out(f"figure: {plot}")
    return {"gaits": rows, "steps": steps}


def _f(value, fmt: str, scale: float = 1.0) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return format(value * scale, fmt)


def _print_table(rows: list, steps: int, out) -> None:
    from biped_planner.model.dynamics import default_model

    limit = (rows[0].plan.model or default_model()).effort_limit
    width = _LABEL + _COLUMN * len(rows)
    out("Impulses real motors can deliver: the default gait (S = 0.2 m, t_f = 0.6 s, W = 10) "
        f"planned six ways, each walked {steps} steps in both engines (1 kHz control)")
    out(machine_line())
    out(f"command: biped bench impulses --steps {steps}")
    for text in textwrap.wrap(
            "J = J_L + J_H; J_L = sum w int u^2 dt (w = R/K_T^2), with a pulse including the "
            "pulse's coil losses; J_H = W sum du^2 (du in N m s). Peak demand: the torques asked "
            f"of the motors (effort limit {limit:g} N m); for ideal impulses the continuous "
            "torques only, ideal impulses being no torques. Walks: run_loop from the plan's "
            "start, PlantConfig(engine=...) at its defaults.", width=width):
        out(text)

    def line(label, values):
        out(f"{label:<{_LABEL}}" + "".join(f"{v:>{_COLUMN}}" for v in values))

    def plan_row(label, key, fmt, scale=1.0):
        line(label, [_f(r.figures[key], fmt, scale) for r in rows])

    line("", [r.name for r in rows])
    plan_row("J = J_L + J_H", "J", ".4f")
    plan_row("J_L (pulse: its coil losses included)", "J_L", ".4f")
    plan_row("J_H = W sum du^2", "J_H", ".5f")
    plan_row("W", "W", "g")
    plan_row("max |du| (N m s)", "max_du_nms", ".4f")
    plan_row("CoM height range (cm)", "com_range_m", ".2f", 100.0)
    plan_row("plan: peak demanded torque at 1 kHz (N m) [1]", "peak_demand_nm", ".2f")
    plan_row(f"  ideal: max |du| / {1e3 * IDEAL_AS_PULSE_S:g} ms (N m)", "ideal_as_pulse_nm", ".1f")
    plan_row("plan: pulse lag bound (mrad)", "lag_bound_rad", ".2f", 1e3)
    plan_row("plan: CoM vertical velocity at touchdown (m/s)", "touchdown_com_vz_mps", ".3f")
    plan_row("plan: zero dynamics' eigenvalue (sigma+/sigma-)^2 [4]",
             "zero_dynamics_eigenvalue", ".3f")
    plan_row("pulse: its coil losses in J_L [2]", "pulse_losses", ".4f")
    plan_row("  of them w |du|^2 / D", "pulse_losses_quadratic", ".4f")
    plan_row("  as a weight on J_H: W' = W + w / D (1/s)", "W_equivalent", ".0f")
    ideal_w = [r.figures.get("ideal_at_W_equivalent") for r in rows]
    line("  ideal plan at W': J", [_f(p.cost, ".4f") if p else "-" for p in ideal_w])
    line("  ideal plan at W': max |du| (N m s)",
         [_f(float(np.max(np.abs(p.impulse_torques))), ".4f") if p else "-" for p in ideal_w])
    settled = f"step {steps}" if steps == SETTLING_STEPS + 1 else (
        f"steps {SETTLING_STEPS + 1}-{steps}")
    for engine in ENGINES:
        walks = [r.walks[engine] for r in rows]
        line(f"{engine}: steps walked of {steps}",
             [f"{w.steps}" + (" fell" if w.fell else "") for w in walks])
        line(f"{engine}: max per-step peak demand (N m)",
             [_f(max(w.peak_demand_nm, default=math.nan), ".2f") for w in walks])
        line(f"{engine}: control periods beyond the limit",
             [f"{sum(w.saturated_periods)}" for w in walks])
        line(f"{engine}: plant substeps at the limit [3]",
             [f"{sum(w.saturated_substeps)}" for w in walks])
        line(f"{engine}: step period (s), mean of {settled}",
             [_f(settled_period_s(w), ".4f") for w in walks])
        line(f"{engine}: step period (s), step {steps} (the last)",
             [_f(np.diff([0.0, *w.step_times])[-1] if w.step_times else math.nan, ".4f")
              for w in walks])
        line(f"{engine}: wall time of the walk (s)", [f"{w.wall_time_s:.1f}" for w in walks])
        for f in MISMATCHES:
            line(f"{engine}: masses, inertias x{f:g}: steps walked of "
                 f"{min(steps, MISMATCH_STEPS)}",
                 [f"{w.steps}" + (" fell" if w.fell else "")
                  for w in (r.mismatched[engine, f] for r in rows)])
    for engine in ENGINES:
        for r in rows:
            walks = [(engine, r.walks[engine])] + [
                (f"{engine}, x{f:g}", r.mismatched[engine, f]) for f in MISMATCHES]
            for where, w in walks:
                if w.fell:
                    out(f"fell: {r.name}, {where}, at step {w.steps}: {w.fall_reason}")
    none = next(r for r in rows if r.name == "no impulse").figures["J"]
    ideal_j = next(r for r in rows if r.name == "ideal").figures["J"]
    out("pulse J vs no-impulse J (J / J of no impulse): "
        + ", ".join(f"{r.name} {r.figures['J'] / none:.3f}" for r in rows
                    if r.plan.spec.impulse_model == "pulse")
        + f" (ideal {ideal_j / none:.3f})")
    for text in textwrap.wrap(
            "[1] The ideal impulses act in zero time and are no torques: the ideal column's "
            f"peak is its continuous torques'; the row below gives the torque a "
            f"{1e3 * IDEAL_AS_PULSE_S:g} ms pulse would need to deliver its largest impulse.",
            width=width):
        out(text)
    for text in textwrap.wrap(
            "[2] sum_i w_i int_0^D ((u_i + du_i/D)^2 - u_i^2) dt on the plan's torques; the "
            "rest, beyond w |du|^2 / D, is 2 w du . mean(u): negative when the pulse opposes "
            "the window's torques. W' is the weight on sum du^2 of the quadratic part and J_H "
            "together.", width=width):
        out(text)
    for text in textwrap.wrap(
            "[3] Summed over the steps. MuJoCo applies ideal impulses as an unlimited "
            "2-timestep pulse, which counts; the no-impulse gait's small impact (its swing "
            "foot lands moving) asks for small du on the swing joints, applied the same way.",
            width=width):
        out(text)
    for text in textwrap.wrap(
            "[4] sigma: the angular momentum about the stance foot, at the step's start over "
            "its end; the strike keeps it about the new foot (the joint impulses are "
            "internal), so it is set by the CoM's velocity at touchdown. A gait that lands "
            "with the CoM level loses little in the strike and forgets a disturbance slowly: "
            "near 1, a model error drifts the step period.", width=width):
        out(text)


def draw_plot(path, rows: list, steps: int) -> Path:
    """Per engine (a row of panels): each gait's peak demanded torque (N m) per step, the effort
    limit and the torque the ideal impulses would need over IDEAL_AS_PULSE_S (left); each
    step's duration (s) and the planned period (right)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    from biped_planner.model.dynamics import default_model

    limit = (rows[0].plan.model or default_model()).effort_limit
    fig = Figure(figsize=(12.0, 7.0))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(ENGINES), 2, sharex=True, sharey="col")
    colors = dict(zip([r.name for r in rows],
                      ("tab:blue", "tab:gray", "tab:green", "tab:orange", "tab:red",
                       "tab:purple"),
                      strict=True))
    ideal = next(r for r in rows if r.name == "ideal")
    for (torque, period), engine in zip(axes, ENGINES, strict=True):
        for r in rows:
            walk = r.walks[engine]
            k = np.arange(1, len(walk.peak_demand_nm) + 1)
            torque.plot(k, walk.peak_demand_nm, "-", lw=1.2, color=colors[r.name],
                        label=r.name + (" (continuous torques)" if r is ideal else ""))
            durations = np.diff([0.0, *walk.step_times])
            period.plot(np.arange(1, len(durations) + 1), durations, "-", lw=1.2,
                        color=colors[r.name], label=r.name)
        torque.axhline(limit, color="k", ls="--", lw=1.0, label=f"effort limit {limit:g} N m")
        torque.axhline(ideal.figures["ideal_as_pulse_nm"], color=colors["ideal"], ls=":",
                       lw=1.2, label=f"ideal: max |du| / {1e3 * IDEAL_AS_PULSE_S:g} ms")
        torque.set_yscale("log")
        torque.set_ylabel("peak demanded torque (N m)")
        torque.set_title(f"{engine}: peak demanded torque per step (before the clip)",
                         fontsize=10)
        period.axhline(ideal.plan.period_s, color="k", ls="--", lw=0.8, label="planned period")
        period.set_ylabel("step duration (s)")
        period.set_title(f"{engine}: step duration", fontsize=10)
        for ax in (torque, period):
            ax.grid(True, which="both", lw=0.3, alpha=0.5)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[0][0].legend(fontsize=7, ncol=2, loc="center right")
    axes[0][1].legend(fontsize=7, ncol=2, loc="lower left")
    for ax in axes[-1]:
        ax.set_xlabel("step")
    fig.suptitle(f"Ideal impulses, none and torque pulses: {steps} steps per walk",
                 fontsize=11)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path
