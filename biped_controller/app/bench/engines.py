"""``biped bench engines``: the two plant engines (``exact``, ``mujoco``) walking the same plan,
side by side in one run.

The default gait is planned once (:func:`~biped_planner.planner.plan_gait`); each engine
(``make_plant(PlantConfig(engine=...))``, its default settings) walks ``steps`` steps of it from
the plan's start with :func:`~biped_controller.app.closed_loop.run_loop` (1 kHz control). The
walk is run twice per engine: plainly, for the wall time, and through :class:`_Sampled` (the
plant, sampled at the end of every control period), for the figures below; the two walks are
the same (the sampling only reads the plant), which the bench checks (step times equal).

Figures (a third column, ``plan``, gives the plan's own where it has one):

* step period (s), stride (m), speed (m/s): the *settled* steps, i.e. all but the first
  :data:`SETTLING_STEPS` (step k runs from strike k-1 to strike k, strike 0 being the start);
  period and stride are means over those steps (run_loop's ``step_times``, ``footholds_m``),
  speed their distance over their time.
* cost of transport (dimensionless), over the same settled steps, divided by m g d (m the
  chain's mass, d the distance of those steps). Three ways, what is counted said in each row:
  (1) the positive work of the four motors, each motor's counted alone (``biped analyze``'s
  and :meth:`~biped_planner.plan.Plan.cost_of_transport`'s definition: joint impulses left
  out); (2) the same plus the positive work of the joint impulses; (3) the absolute work
  (positive and negative) of motors and impulses. Motor work: the applied (saturated)
  torques, held over each control period, times the physical joint rates at the period's two
  ends (trapezoid; the period that ends at a heel strike uses the post-strike rates at its
  end). Impulse work at a heel strike: joint i's impulse du_i acting while its rate goes
  linearly from w_minus_i to w_plus_i (the rigid impact with du delivered in proportion to the
  ground impulse: the rates are linear in the impulse delivered), i.e. du_i times the integral
  of that line's positive part (or its absolute value), with w_minus, w_plus the event's chain
  rates before and after (the exact engine's are the impact map's, so its signed sum plus the
  ground impulse's work is the impact's kinetic energy change; MuJoCo's after-rates are those
  when the strike is reported, once the contact has settled, while du is applied over the first
  ``mujoco_impulse_steps`` timesteps: an estimate there). The plan's: its 1 kHz resampling
  (:func:`~biped_planner.plan.actuated_work_j`) and its strike (the impact map from its end
  state with its impulses).
* RMS tracking error per actuated chain joint (mrad; run_loop's, every control period of the
  walk, settling included).
* minimum stance normal force (N): ``contact_state(sensor_state())["ground_force_n"][1]`` at
  the end of every control period but those that end at a heel strike (the exact engine's
  force there is the one the old torques would give on the new stance leg, torques that never
  act after the strike); the plan's at its 1 kHz samples. With it, how many of those periods
  end with the stance foot out of contact (``contact_state``'s flag of the stance leg: MuJoCo
  has no contact while the foot does not touch the floor) and the stance foot's highest
  height (um) then.
* peak |torque| (N m): the largest applied chain torque (``u_applied``) of any period.
* the angular-momentum mismatch per strike (%): for each heel strike of the MuJoCo walk, the
  exact impact map (``model.impact_map``, single impact) from MuJoCo's own pre-impact state
  (at the new foot's first contact) with the joint impulses it applied gives (q+, qd+); the
  angular momentum about the new stance foot (``model.angular_momentum``, chain pinned there)
  of MuJoCo's post-strike state (when the strike is reported, contact settled) against that
  prediction: (L_mujoco - L_exact) / |L_exact|, mean and range over the strikes. The exact
  engine's is 0 by construction ("-"). MuJoCo's chain coordinates take the new foot at rest;
  the same ratio with its velocity at the report counted (the foot site's, MuJoCo's
  ``mj_objectVelocity``) follows, and that velocity's vertical part (mm/s, + up).
* wall time (s) of the plain walk and its real-time factor (sim time / wall time).

Then the date, the machine (CPU model, cores) and the versions. With ``plot``, a PNG of the
step period per step (both engines, the plan's dashed) and the momentum mismatch per strike.
"""
from __future__ import annotations

import datetime
import math
import os
import platform
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Steps skipped before the step period, stride, speed and cost of transport are taken.
SETTLING_STEPS = 3
#: The engines compared, in column order.
ENGINES = ("exact", "mujoco")
#: The label column's width.
_LABEL = 66


@dataclass
class EngineWalk:
    """One engine's walk of the plan and what :class:`_Sampled` measured over it (SI; work in
    J, cumulative at each strike; per-strike lists in strike order)."""

    engine: str
    result: object                      #: LoopResult of the sampled walk
    model: object                       #: the plant's model (the true robot: m, g)
    wall_time_s: float                  #: of the plain walk
    same_walk: bool                     #: the plain walk's step times equal the sampled one's
    min_normal_force_n: float
    peak_torque_nm: float
    off_ground: tuple                   #: (periods off the ground, periods, highest (m))
    work_at_strike_j: dict              #: kind -> [cumulative work at each strike]
    strikes: list = field(default_factory=list)    #: the heel-strike PlantEvents
    momentum_mismatch: list = field(default_factory=list)   #: per strike (fraction); MuJoCo
    #: the same with the new foot's velocity at the report counted (fraction); MuJoCo
    momentum_mismatch_moving_foot: list = field(default_factory=list)
    strike_foot_velocity_mps: list = field(default_factory=list)   #: (x, z) at each strike


def _linear_integrals(a, b) -> tuple[np.ndarray, np.ndarray]:
    """For p(s) = a + (b - a) s on s in [0, 1] (elementwise): (integral of max(p, 0), integral
    of |p|)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    hi, lo = np.maximum(a, b), np.minimum(a, b)
    span = np.where(hi > lo, hi - lo, 1.0)
    positive = np.where(lo >= 0, 0.5 * (a + b),
                        np.where(hi <= 0, 0.0, 0.5 * np.maximum(hi, 0.0) ** 2 / span))
    negative = np.where(hi <= 0, -0.5 * (a + b),
                        np.where(lo >= 0, 0.0, 0.5 * np.minimum(lo, 0.0) ** 2 / span))
    return positive, positive + negative


def impulse_work(du, qd_minus, qd_plus_relabelled) -> tuple[float, float, float]:
    """Work (J) of the joint impulses ``du`` (4, N m s, actuated chain joints in the labels
    before the strike) of a heel strike from chain rates ``qd_minus`` (5, before, old labels)
    to ``qd_plus_relabelled`` (5, after, new labels: the event's ``qd_plus``), each joint's
    rate going linearly from before to after: (signed, positive, absolute)."""
    from biped_planner.model.dynamics import RELABEL

    du = np.asarray(du, float).reshape(4)
    w0 = np.asarray(qd_minus, float).reshape(5)[1:]
    w1 = np.linalg.solve(RELABEL, np.asarray(qd_plus_relabelled, float).reshape(5))[1:]
    positive, absolute = _linear_integrals(du * w0, du * w1)
    return float(np.sum(du * 0.5 * (w0 + w1))), float(positive.sum()), float(absolute.sum())


class _Sampled:
    """A plant seen through by run_loop: after each ``advance`` (one control period) the figures
    run_loop does not keep: motor and impulse work, the stance normal force, the peak torque,
    the heel strikes. Everything else is the plant's own (attributes pass through)."""

    def __init__(self, plant):
        self._plant = plant

    def __getattr__(self, name):
        return getattr(self._plant, name)

    def reset(self, *args, **kwargs):
        from biped_controller.sim.sensors import physical_joint_state

        self._plant.reset(*args, **kwargs)
        self._rates = physical_joint_state(self._plant.sensor_state())[2]
        self.work_j = {"motor_positive": 0.0, "motor_absolute": 0.0, "impulse_positive": 0.0,
                       "impulse_absolute": 0.0}
        self.work_at_strike_j = {k: [] for k in self.work_j}
        self.min_normal_force_n = math.inf
        self.peak_torque_nm = 0.0
        self.strikes = []
        self.strike_foot_velocity_mps = []   # the new stance foot's (x, z) at each strike
        self.periods = 0                    # control periods sampled (not ending at a strike)
        self.off_ground = 0                 # of those, ending with the stance foot off the ground
        self.off_ground_max_height_m = 0.0

    def advance(self, u, du_switch, duration_s):
        from biped_controller.sim.sensors import contact_state, physical_joint_state

        p = self._plant
        t0 = p.t
        events = p.advance(u, du_switch, duration_s)
        s = p.sensor_state()
        _, _, rates, effort = physical_joint_state(s)       # the period's torques, physical
        dt = p.t - t0
        p0, p1 = effort * self._rates, effort * rates
        self.work_j["motor_positive"] += 0.5 * dt * float(np.sum(np.maximum(p0, 0.0)
                                                                 + np.maximum(p1, 0.0)))
        self.work_j["motor_absolute"] += 0.5 * dt * float(np.sum(np.abs(p0) + np.abs(p1)))
        self._rates = rates
        self.peak_torque_nm = max(self.peak_torque_nm, float(np.max(np.abs(p.u_applied))))
        strikes = [ev for ev in events if ev.kind == "heel_strike"]
        if not p.fallen and not strikes:
            contact = contact_state(s)
            self.min_normal_force_n = min(self.min_normal_force_n,
                                          float(contact["ground_force_n"][1]))
            self.periods += 1
            if not contact[s.stance_leg]:
                self.off_ground += 1
                self.off_ground_max_height_m = max(self.off_ground_max_height_m,
                                                   float(s.points[1, 0]))
        for ev in strikes:
            self.strike_foot_velocity_mps.append(stance_foot_velocity(p))
            _, pos, absolute = impulse_work(ev.joint_impulse_nms, ev.qd_minus, ev.qd_plus)
            self.work_j["impulse_positive"] += pos
            self.work_j["impulse_absolute"] += absolute
            self.strikes.append(ev)
            for k, v in self.work_j.items():
                self.work_at_strike_j[k].append(v)
        return events


def stance_foot_velocity(plant) -> np.ndarray:
    """World velocity (x, z; m/s) of the stance foot now: MuJoCo's foot site's (from the
    plant's ``mj``/``data``, after its advance's ``mj_forward``); zero for the exact engine (its
    stance foot is pinned)."""
    if not hasattr(plant, "data"):
        return np.zeros(2)
    import mujoco

    site = mujoco.mj_name2id(plant.mj, mujoco.mjtObj.mjOBJ_SITE, f"{plant.stance_leg}_foot")
    v = np.zeros(6)
    mujoco.mj_objectVelocity(plant.mj, plant.data, mujoco.mjtObj.mjOBJ_SITE, site, v, 0)
    return np.array([v[3], v[5]])                    # [angular (3), linear (3)], world frame


def momentum_mismatch(model, ev, foot_velocity_mps=(0.0, 0.0)) -> float:
    """(L_engine - L_exact) / |L_exact| of heel strike ``ev``: the angular momentum about the
    new stance foot of the event's post-strike state against the exact impact map's from its
    pre-impact state and joint impulses (module docstring). The post-strike state's chain
    coordinates take the new foot at rest; ``foot_velocity_mps`` (x, z) is its velocity then,
    added as the chain base's (about the point where the foot is now)."""
    q_plus, qd_plus, *_ = model.impact_map(ev.q_minus, ev.qd_minus, ev.joint_impulse_nms)

    def about_new_foot(q, qd, base=(0.0, 0.0)):
        qe = np.concatenate([[0.0, 0.0], np.asarray(q, float).ravel()])
        qde = np.concatenate([np.asarray(base, float), np.asarray(qd, float).ravel()])
        return float(model.angular_momentum(qe, qde, np.zeros(2)))

    exact = about_new_foot(q_plus, qd_plus)
    return (about_new_foot(ev.q_plus, ev.qd_plus, foot_velocity_mps) - exact) / abs(exact)


def walk_engine(plan, engine: str, steps: int) -> EngineWalk:
    """Walk ``steps`` steps of ``plan`` in ``engine`` (its default PlantConfig): a warm-up step,
    the plain walk (wall time), the sampled walk (figures)."""
    from biped_controller.app.closed_loop import run_loop
    from biped_controller.sim.config import PlantConfig
    from biped_controller.sim.engines import make_plant

    config = PlantConfig(engine=engine)
    run_loop(plan, 1, plant=make_plant(config))          # compile / load / warm first
    plain = run_loop(plan, steps, plant=make_plant(config))
    sampled = _Sampled(make_plant(config))
    result = run_loop(plan, steps, plant=sampled)
    walk = EngineWalk(engine=engine, result=result, model=sampled.model,
                      wall_time_s=plain.wall_time_s,
                      same_walk=plain.step_times == result.step_times,
                      min_normal_force_n=sampled.min_normal_force_n,
                      peak_torque_nm=sampled.peak_torque_nm,
                      off_ground=(sampled.off_ground, sampled.periods,
                                  sampled.off_ground_max_height_m),
                      work_at_strike_j=sampled.work_at_strike_j, strikes=sampled.strikes,
                      strike_foot_velocity_mps=sampled.strike_foot_velocity_mps)
    if engine != "exact":
        walk.momentum_mismatch = [momentum_mismatch(sampled.model, ev) for ev in sampled.strikes]
        walk.momentum_mismatch_moving_foot = [
            momentum_mismatch(sampled.model, ev, v)
            for ev, v in zip(sampled.strikes, sampled.strike_foot_velocity_mps, strict=True)]
    return walk


def _settled(walk: EngineWalk) -> dict:
    """Step period, stride, speed and the three costs of transport over the settled steps
    (NaN without one); ``steps`` the settled steps' count."""
    r = walk.result
    times = np.array([0.0, *r.step_times])
    x = np.array([0.0, *r.footholds_m])
    k = SETTLING_STEPS
    out = {"steps": max(0, len(times) - 1 - k)}
    nan = math.nan
    if out["steps"] == 0:
        return {**out, "period_s": nan, "stride_m": nan, "speed_mps": nan, "cot_motor": nan,
                "cot_positive": nan, "cot_absolute": nan}
    distance, duration = x[-1] - x[k], times[-1] - times[k]
    w = {name: v[-1] - (v[k - 1] if k >= 1 else 0.0) for name, v in walk.work_at_strike_j.items()}
    return {**out, "period_s": float(np.mean(np.diff(times)[k:])),
            "stride_m": float(np.mean(np.diff(x)[k:])), "speed_mps": distance / duration,
            "distance_m": distance, "work_j": w}


def _plan_figures(plan) -> dict:
    """The plan's own figures (module docstring): period, stride, speed, the three costs of
    transport, peak |torque|, minimum normal force."""
    from biped_planner.plan import actuated_work_j

    model = plan.evaluator().model
    t = plan.sample_times(1000.0)
    ev = plan.evaluate(t)
    positive, net = actuated_work_j(t, ev["tau"], ev["qd"])
    absolute = 2.0 * positive - net                      # |p| = 2 max(p, 0) - p, trapezoid too
    end = plan.evaluate([plan.period_s])
    q_minus, qd_minus = end["q"][0], end["qd"][0]
    du = np.asarray(plan.impulse_torques, float)
    _, qd_plus, *_ = model.impact_map(q_minus, qd_minus, du)
    _, imp_pos, imp_abs = impulse_work(du, qd_minus, np.asarray(qd_plus, float).ravel())
    mgd = model.total_mass * model.gravity * plan.spec.stride_m
    normal = [float(np.asarray(model.ground_reaction(q, qd, qdd)).ravel()[1])
              for q, qd, qdd in zip(ev["q"], ev["qd"], ev["qdd"], strict=True)]
    return {"period_s": plan.period_s, "stride_m": plan.spec.stride_m,
            "speed_mps": plan.spec.stride_m / plan.period_s,
            "cot_motor": positive / mgd, "cot_positive": (positive + imp_pos) / mgd,
            "cot_absolute": (absolute + imp_abs) / mgd,
            "peak_torque_nm": float(np.max(np.abs(ev["tau"][:, 1:]))),
            "min_normal_force_n": min(normal)}


def _walk_figures(walk: EngineWalk, model) -> dict:
    """Every figure of one engine's walk (the table's column)."""
    s = _settled(walk)
    fig = {"period_s": s["period_s"], "stride_m": s["stride_m"], "speed_mps": s["speed_mps"],
           "settled_steps": s["steps"]}
    if s["steps"]:
        mgd = model.total_mass * model.gravity * s["distance_m"]
        w = s["work_j"]
        fig.update(cot_motor=w["motor_positive"] / mgd,
                   cot_positive=(w["motor_positive"] + w["impulse_positive"]) / mgd,
                   cot_absolute=(w["motor_absolute"] + w["impulse_absolute"]) / mgd)
    else:
        fig.update(cot_motor=math.nan, cot_positive=math.nan, cot_absolute=math.nan)
    r = walk.result
    fig.update(rms_error_rad=np.asarray(r.rms_error_rad, float),
               min_normal_force_n=walk.min_normal_force_n, peak_torque_nm=walk.peak_torque_nm,
               off_ground=walk.off_ground,
               wall_time_s=walk.wall_time_s,
               real_time_factor=r.sim_time_s / walk.wall_time_s if walk.wall_time_s else math.nan,
               steps=r.steps, fell=r.fell, fall_reason=r.fall_reason,
               momentum_mismatch=np.asarray(walk.momentum_mismatch, float),
               momentum_mismatch_moving_foot=np.asarray(walk.momentum_mismatch_moving_foot,
                                                        float),
               strike_foot_velocity_mps=np.asarray(walk.strike_foot_velocity_mps,
                                                   float).reshape(-1, 2),
               same_walk=walk.same_walk)
    return fig


def machine_line(today: datetime.date | None = None) -> str:
    """``date, CPU model (N cores), Python, MuJoCo, CasADi``: where a figure was measured."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    versions = [f"Python {platform.python_version()}"]
    for name in ("mujoco", "casadi"):
        try:
            versions.append(f"{name} {__import__(name).__version__}")
        except ImportError:
            versions.append(f"{name} not installed")
    return (f"{(today or datetime.date.today()).isoformat()}, {cpu} ({os.cpu_count()} cores), "
            + ", ".join(versions))


def _spread(values, fmt: str) -> str:
    """``mean [min, max]`` of ``values`` ('n/a' if none)."""
    values = np.asarray(values, float)
    if not values.size:
        return "n/a"
    return (f"{format(values.mean(), fmt)} [{format(values.min(), fmt)}, "
            f"{format(values.max(), fmt)}]")


def _f(value, fmt: str) -> str:
    return "n/a" if value is None or not math.isfinite(value) else format(value, fmt)


def bench_engines(steps: int = 20, out=print, plot=None) -> dict:
    """Walk ``steps`` (>= SETTLING_STEPS + 1) steps of the default gait in each engine and print
    the table (module docstring) with ``out``; with ``plot`` (a .png path), draw the figure
    there. Returns {"plan": figures, "exact": figures, "mujoco": figures, "walks": {engine:
    EngineWalk}}."""
    from biped_planner import checks
    from biped_planner.fileio import check_output_file
    from biped_planner.model.joints import ACTUATED_JOINTS
    from biped_planner.planner import plan_gait

    steps = checks.integer("steps", steps, ge=SETTLING_STEPS + 1)
    if plot is not None:
        plot = check_output_file("plot", plot)              # before the work
        if plot.suffix.lower() != ".png":
            raise checks.FieldError(f"plot: must be a .png file, got {str(plot)!r}")
    plan = plan_gait()
    if not plan.success:
        raise RuntimeError(f"the default gait did not plan: {plan.message}")
    walks = {engine: walk_engine(plan, engine, steps) for engine in ENGINES}
    figures = {"plan": _plan_figures(plan)}
    for engine, walk in walks.items():
        figures[engine] = _walk_figures(walk, walk.model)
    _print_table(figures, steps, out, ACTUATED_JOINTS)
    if plot is not None:
        draw_plot(plot, plan, walks)
        out(f"figure: {plot}")
    return {**figures, "walks": walks}


_COLUMNS = (16, 28, 10)                 # exact, mujoco, plan


def _print_table(figures: dict, steps: int, out, joint_names) -> None:
    plan, cols = figures["plan"], [figures[e] for e in ENGINES]
    k = SETTLING_STEPS
    out(f"Engines side by side: the default gait (plan_gait()), {steps} steps from the plan's "
        f"start in each engine (its default PlantConfig), 1 kHz control, one run each")
    out(machine_line())
    for text in textwrap.wrap(
            f"Settled steps: all but the first {k}. Cost of transport: work over the settled "
            "steps / (m g distance of those steps); motor work: the applied torques held over "
            "each period x the physical joint rates at the period's ends (trapezoid); impulse "
            "work: du_i x the joint rate going linearly from before to after the strike "
            "(MuJoCo: the rates when the strike is reported, an estimate). L: angular momentum "
            "about the new stance foot after each strike, MuJoCo's against the exact impact "
            "map's from MuJoCo's pre-impact state.", width=_LABEL + sum(_COLUMNS)):
        out(text)

    def line(label, values):
        out(f"{label:<{_LABEL}}" + "".join(f"{v:>{w}}" for v, w in zip(values, _COLUMNS,
                                                                       strict=True)))

    def row(label, key, fmt, plan_value=True, scale=1.0):
        p = _f(plan[key] * scale, fmt) if plan_value and key in plan else "-"
        line(label, [_f(c[key] * scale, fmt) for c in cols] + [p])

    line("", [*ENGINES, "plan"])
    line("steps walked", [f"{c['steps']}" + (f" (fell: {c['fall_reason']})" if c["fell"] else "")
                          for c in cols] + ["-"])
    settled = f"step {steps}" if steps == k + 1 else f"steps {k + 1}-{steps}"
    row(f"step period (s), mean of {settled}", "period_s", ".4f")
    row(f"stride (m), mean of {settled}", "stride_m", ".4f")
    row(f"speed (m/s), {settled}", "speed_mps", ".4f")
    row("cost of transport: motors' positive work (biped analyze's)", "cot_motor", ".4f")
    row("cost of transport: + joint impulses' positive work", "cot_positive", ".4f")
    row("cost of transport: |work| of motors and joint impulses", "cot_absolute", ".4f")
    for i, name in enumerate(joint_names):
        line(f"RMS tracking error, {name} (mrad)",
             [_f(1e3 * c["rms_error_rad"][i], ".4f") for c in cols] + ["-"])
    row("minimum stance normal force (N), periods not ending at a strike",
        "min_normal_force_n", ".2f")
    line("  of those periods, ending with the stance foot off the floor",
         [f"{c['off_ground'][0]} of {c['off_ground'][1]}" for c in cols] + ["-"])
    line("  the stance foot's highest then (um)",
         [f"{1e6 * c['off_ground'][2]:.1f}" if c["off_ground"][0] else "-" for c in cols]
         + ["-"])
    row("peak |torque| (N m)", "peak_torque_nm", ".2f")
    line("L about the new foot, (mujoco - map) / |map| (%): mean [min, max]",
         ["-", _spread(100 * cols[1]["momentum_mismatch"], "+.3f"), "-"])
    line("  the same, with the new foot's velocity at the report counted",
         ["-", _spread(100 * cols[1]["momentum_mismatch_moving_foot"], "+.3f"), "-"])
    line("new stance foot's vertical velocity at the report (mm/s)",
         ["-", _spread(1e3 * cols[1]["strike_foot_velocity_mps"][:, 1], "+.1f"), "-"])
    row("wall time of the walk (s)", "wall_time_s", ".2f", plan_value=False)
    row("real-time factor (sim time / wall time)", "real_time_factor", ".1f", plan_value=False)
    for engine, c in zip(ENGINES, cols, strict=True):
        if not c["same_walk"]:
            out(f"note: {engine}: the plain walk's step times differ from the sampled walk's")


def draw_plot(path, plan, walks: dict) -> Path:
    """Two panels: each step's duration (s) per engine and the plan's period (dashed); the
    MuJoCo strikes' angular-momentum mismatch (%) against the exact impact map."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(8.0, 6.0))
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, sharex=True)
    colors = {"exact": "tab:blue", "mujoco": "tab:orange"}
    for engine, walk in walks.items():
        durations = np.diff([0.0, *walk.result.step_times])
        top.plot(np.arange(1, len(durations) + 1), durations, "o-", ms=3,
                 color=colors.get(engine), label=engine)
    top.axhline(plan.period_s, color="0.4", ls="--", lw=0.8, label="plan")
    top.axvspan(0.5, SETTLING_STEPS + 0.5, color="0.9", zorder=0, label="settling (skipped)")
    top.set_ylabel("step duration (s)")
    top.legend(fontsize=8)
    top.set_title("The default gait in both engines")
    mm = 100 * np.asarray(walks["mujoco"].momentum_mismatch, float)
    moving = 100 * np.asarray(walks["mujoco"].momentum_mismatch_moving_foot, float)
    bottom.plot(np.arange(1, len(mm) + 1), mm, "o-", ms=3, color=colors["mujoco"],
                label="mujoco (chain state: new foot at rest)")
    bottom.plot(np.arange(1, len(moving) + 1), moving, "s--", ms=3, color=colors["mujoco"],
                alpha=0.6, label="mujoco, the new foot's velocity counted")
    bottom.axhline(0.0, color=colors["exact"], lw=0.8, label="exact (0 by construction)")
    bottom.set_xlabel("step (heel strike k)")
    bottom.set_ylabel("(L_mujoco - L_map) / |L_map| (%)")
    bottom.set_title("Angular momentum about the new stance foot after each strike", fontsize=10)
    bottom.legend(fontsize=8)
    bottom.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path
