"""The numbers of a run: free functions of the run data (and the model), each returning its result.

No function depends on another having been called: what one needs of another's result is a
parameter (``energy(run, efforts, steps, plans, model)``). The results are frozen
dataclasses; :mod:`.report` lays them out as the report's entries. What the data lacks (a
missing topic, no strikes, a plan message that cannot be evaluated) is handled where it
happens and said in the result's ``notes`` (``problems`` for a plan that cannot be evaluated).

Conventions: times are header stamps (sim time; ``*_ns`` int ns, ``*_s`` s). A step
*interval* runs from one heel strike to the next: interval 0 starts at the first sample of the
step source, interval i (i >= 1) at strike i-1; interval i is a *complete step* when it ends
at strike i and starts at a strike (or at step 0, the bag's start). Joints: efforts and rates
are of the four actuated chain joints (ACTUATED_JOINTS) unless named physical. Units: J, N m,
N m s, m, s; J_L in N^2 m^2 s (r_i = R/K_T^2 of the model), J_H in (N m s)^2 times W.

What comes from where:

* steps, step times, strides: ``/biped/contact`` (a step is a change of ``step_index``; its
  time is the first state stamped after the heel strike, its stride the change of
  ``stance_foot_x_m``); without it, ``/biped/walker_state`` or ``/biped/command`` step indices.
* falls: the first ``fallen`` of ``/biped/contact`` (else of ``/biped/walker_state``).
* tracking error: ``/biped/walker_state`` ``error.positions`` in walking mode.
* energy, cost of transport and J_L: the efforts of ``/biped/command`` (held over each control
  period, as the plant does) times the measured joint rates of ``/joint_states``; without
  those, ``/biped/walker_state`` output effort times its feedback velocities. The result names
  the source. Positive work: ``sum_i integral max(tau_i qd_i, 0) dt`` over the actuated
  joints; COT = work / (m g distance). J_L = ``integral sum_i r_i u_i^2 dt``.
* J_H: ``W sum_i du_i^2`` at each heel strike, du = the ``switch_impulse`` of the last command
  before the strike (the one in force), W = the ``impulse_weight`` of the plan in use.
* the plan's numbers: the ``/biped/gait_plan`` messages (``cost_continuous``,
  ``cost_impulse``; the plan rebuilt with ``plan_from_msg`` for its positive work and COT).
* torque demand per step: ``/biped/walker_state`` grouped by its ``step_index`` (the
  controller's steps): the peak |``demanded_effort``| (the law's torques before the clip), the
  step's ``saturated_periods`` (the controller's count of periods beyond the effort limit, the
  largest of the step's messages: the count runs through the step), the peak |``output.
  effort``| (after the clip); a bag recorded before ``demanded_effort`` existed has the output
  alone (the demand "not recorded").
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from biped_planner.model.joints import (
    ACTUATED_JOINTS,
    ACTUATED_PHYSICAL,
    CHAIN_JOINTS,
    LEGS,
    PHYSICAL_JOINTS,
    actuated_to_chain,
)
from biped_planner.plan import actuated_work_j
from biped_planner.trajectory import WaistBasis

from .read import T_COMMAND, T_CONTACT, T_JOINTS, T_PLAN, T_WALKER
from .run import RunData, WalkerSeries, at_or_before, stamp_ns

#: Columns of the actuated joints in chain arrays (CHAIN_JOINTS order).
_ACTUATED_COLUMNS = [CHAIN_JOINTS.index(j) for j in ACTUATED_JOINTS]
#: Columns of the actuated joints in physical arrays (PHYSICAL_JOINTS order).
_ACTUATED_PHYSICAL_COLUMNS = [PHYSICAL_JOINTS.index(j) for j in ACTUATED_PHYSICAL]
#: Sampling rate of a plan re-evaluated for its work and COT (Hz).
PLAN_RESAMPLE_HZ = 2000.0
#: Share of the commands that must have a joint state of the same stamp to use their efforts.
_MATCHED_STAMPS_MIN = 0.9


# ============================================================================ results
@dataclass(frozen=True)
class Strike:
    """A step change (a heel strike) of the step source."""

    step_index: int               #: the step index after the strike
    time_s: float                 #: stamp of the first state after the strike (s)
    stance_leg: str | None        #: the new stance leg (None: the source has none, commands)
    #: time since the previous strike (s); NaN: the step started before the bag
    duration_s: float
    stance_foot_x_m: float        #: world x of the new stance foot (m); NaN: not from contact
    stride_m: float               #: change of the stance foot x (m); NaN: not known
    stamp_ns: int                 #: the same time in ns


@dataclass(frozen=True, eq=False)
class Steps:
    """The steps of the run (:func:`steps`)."""

    source: str | None            #: topic of the step indices; None: no step information
    strikes: tuple                #: the Strike of each step change, in time order
    first_step_index: int | None  #: step index of the first sample (None: no source)
    final_step_index: int | None  #: step index of the last sample
    #: (len(strikes) + 1,) int64 start stamp of each step interval (the first sample, then the
    #: strikes); None: no source
    interval_start_ns: np.ndarray | None
    first_interval_complete: bool  #: the bag starts at step 0, so interval 0 is a whole step
    mean_step_duration_s: float | None   #: mean of the finite durations; None: no source
    mean_stride_m: float | None   #: mean of the finite strides; None: no source
    distance_m: float | None      #: stance foot x, last - first (m); None: not from contact states
    #: sum of the strides / time from the start of the first step to the last strike; None:
    #: no strike with a finite duration; NaN: no finite stride, or the first step started
    #: before the bag
    mean_speed_mps: float | None
    notes: tuple = ()

    @property
    def count(self) -> int:
        """Steps walked (change of the step index over the bag; 0 without a source)."""
        if self.first_step_index is None:
            return 0
        return self.final_step_index - self.first_step_index


@dataclass(frozen=True)
class FallEvent:
    """The first sample that says the robot fell."""

    time_s: float
    step_index: int
    reason: str
    source: str                   #: topic it comes from


@dataclass(frozen=True)
class Fall:
    """Falls and controller modes (:func:`fall`)."""

    fell: bool | None             #: None: unknown (no contact or walker states)
    event: FallEvent | None       #: the first fall; None: no fall (or unknown)
    controller_modes: tuple | None   #: the walker-state modes seen, sorted; None: no walker state
    notes: tuple = ()


@dataclass(frozen=True)
class PlanNumbers:
    """A plan's numbers re-evaluated from its coefficients (per step)."""

    positive_work_per_step_j: float
    net_work_per_step_j: float
    cost_of_transport: float
    cost_continuous_resampled: float   #: J_L of the plan resampled at PLAN_RESAMPLE_HZ
    #: (sigma+/sigma-)^2, the step-map eigenvalue of its zero dynamics (Plan's)
    zero_dynamics_eigenvalue: float = math.nan


@dataclass(frozen=True)
class PlanInfo:
    """One ``/biped/gait_plan`` message."""

    request_id: str
    success: bool
    message: str
    stamp_s: float                #: header stamp (s)
    stride_m: float
    period_s: float
    impulse_weight: float         #: W of J_H
    cost: float                   #: J = J_L + J_H of the plan
    cost_continuous: float        #: J_L of the plan
    cost_impulse: float           #: J_H of the plan
    impulse_torques: tuple        #: the plan's switch impulses, actuated chain joints (N m s)
    evaluated: PlanNumbers | None   #: None: not re-evaluated (failed plan, or not evaluable)


@dataclass(frozen=True)
class Plans:
    """The plans of the bag (:func:`plans`)."""

    plans: tuple                  #: PlanInfo of every plan message, in log-time order
    notes: tuple = ()
    problems: tuple = ()          #: plans that could not be evaluated

    @property
    def used(self) -> tuple:
        """The successful plans (the ones a walk can use), in order."""
        return tuple(p for p in self.plans if p.success)


@dataclass(frozen=True)
class Tracking:
    """Tracking error of the actuated chain joints in walking mode (:func:`tracking`)."""

    joints: tuple                 #: ACTUATED_JOINTS
    samples: int                  #: walker states in walking mode with a finite error
    source: str
    rms_error_rad: dict | None    #: joint -> RMS error (rad); None: no sample
    max_abs_error_rad: dict | None   #: joint -> max |error| (rad); None: no sample


@dataclass(frozen=True, eq=False)
class Efforts:
    """Efforts and measured rates of the actuated chain joints, M samples (:func:`efforts`).

    Sample k holds over [stamp k, stamp k+1) (a command holds until the next one)."""

    source: str | None            #: where they come from; None: no efforts with rates
    stamp_ns: np.ndarray          #: (M,) int64
    effort_nm: np.ndarray         #: (M, 4) ACTUATED_JOINTS (N m)
    rate_rad_s: np.ndarray        #: (M, 4) ACTUATED_JOINTS (rad/s)
    notes: tuple = ()


@dataclass(frozen=True)
class Energy:
    """Mechanical work and cost of transport over the complete steps (:func:`energy`)."""

    source: str                   #: the efforts' source
    mass_kg: float
    positive_work_per_step_j: list   #: per complete step
    net_work_per_step_j: list     #: per complete step
    mean_positive_work_per_step_j: float
    total_positive_work_j: float  #: over the whole bag
    total_net_work_j: float       #: over the whole bag
    distance_m: float             #: sum of the strides of the complete steps
    cost_of_transport: float
    cot_definition: str
    plan_positive_work_per_step_j: float | None = None   #: None: no evaluated plan
    plan_cost_of_transport: float | None = None          #: None: no evaluated plan


@dataclass(frozen=True)
class EffortCosts:
    """J_L of the run against the plan (from the efforts)."""

    effort_source: str
    J_L_definition: str
    J_L_total: float              #: over the whole bag
    J_L_per_step: list            #: per complete step
    plan_J_L_per_step: list       #: J_L of the plan in use at the start of each complete step
    J_L_per_step_mean: float
    plan_J_L: float
    complete_steps: int
    J_L_ratio: float | None = None   #: run / plan; None: not defined


@dataclass(frozen=True)
class ImpulseCosts:
    """J_H of the run against the plan (from the switch impulses of the commands)."""

    J_H_definition: str
    impulse_weight: float         #: W of the plan in use at the first strike
    sum_du_squared_per_switch: list   #: (N m s)^2, per strike with a command before it
    J_H_per_switch: list
    J_H_per_switch_mean: float
    plan_J_H_per_switch: list
    plan_J_H: float
    #: du of each strike in ACTUATED_JOINTS of the stance leg before it (N m s)
    switch_impulses_chain_nms: list
    max_abs_impulse_minus_plan_nms: float | None = None   #: None: no plan impulses to compare
    J_H_ratio: float | None = None
    impulse_work_per_switch_j: list | None = None   #: None: no joint states at the strikes
    impulse_work_note: str | None = None
    notes: tuple = ()             #: what could not be computed (not a report entry)


@dataclass(frozen=True)
class Costs:
    """The costs J_L, J_H and J of the run against the plan (:func:`costs`)."""

    effort: EffortCosts | None    #: None: no efforts with rates
    impulse: ImpulseCosts | None  #: None: no commands, or no strike
    J_per_step: float | None      #: J_L per step + J_H per switch; None: one of them missing
    plan_J: float | None
    notes: tuple = ()


@dataclass(frozen=True)
class StepDemand:
    """The torques of one step of the walker states (one ``step_index``)."""

    step_index: int               #: the controller's step (step k: strike k to strike k + 1)
    samples: int                  #: walker states of the step
    #: the step ended at a strike in the bag (a later step follows) and started at one (or
    #: is step 0): a whole step
    complete: bool
    #: max over the step of |demanded_effort| (N m, before the clip); NaN: not recorded
    peak_demand_nm: float
    #: the controller's control periods of the step with a demand beyond the effort limit
    #: (the largest count of the step's messages); None: not recorded
    saturated_periods: int | None
    #: periods of the step in the bag whose max |demanded_effort| exceeds the effort limit
    #: (counted here from the demand, the limit of the analysis' model); None: not recorded
    periods_over_limit: int | None
    peak_output_nm: float         #: max over the step of |output.effort| (N m, after the clip)


@dataclass(frozen=True)
class TorqueDemand:
    """The controller's demanded torques per step against the effort limit
    (:func:`torque_demand`)."""

    source: str
    effort_limit_nm: float        #: the model's effort limit (N m)
    recorded: bool                #: some walker state carries ``demanded_effort``
    steps: tuple                  #: StepDemand of each step, in order
    max_peak_demand_nm: float | None      #: over the steps; None: not recorded
    total_saturated_periods: int | None   #: over the steps; None: not recorded
    notes: tuple = ()


# ============================================================================ metrics
def time_range(run: RunData) -> tuple[float, float] | None:
    """(first, last) stamp over the joint, contact, command and walker series (s)."""
    ts = [s.time_s for s in (run.joints, run.contact, run.command, run.walker)
          if s is not None and len(s.time_s)]
    if not ts:
        return None
    return min(float(t[0]) for t in ts), max(float(t[-1]) for t in ts)


def steps(run: RunData) -> Steps:
    """Steps, strikes, durations and strides, from the first step source available."""
    sources = ((T_CONTACT, run.contact), (T_WALKER, run.walker), (T_COMMAND, run.command))
    source, s = next(((name, s) for name, s in sources if s is not None), (None, None))
    if s is None:
        return Steps(source=None, strikes=(), first_step_index=None, final_step_index=None,
                     interval_start_ns=None, first_interval_complete=False,
                     mean_step_duration_s=None, mean_stride_m=None, distance_m=None,
                     mean_speed_mps=None,
                     notes=(f"no step information (no {T_CONTACT}, {T_WALKER} or {T_COMMAND})",))
    notes = []
    step = s.step_index
    foot_x_m = s.stance_foot_x_m if source == T_CONTACT else None
    legs = None if source == T_COMMAND else s.stance_leg      # commands have no stance leg
    x_prev = float(foot_x_m[0]) if foot_x_m is not None else math.nan
    t_prev, complete_prev = float(s.time_s[0]), int(step[0]) == 0
    if not complete_prev:
        notes.append(f"the bag starts in step {int(step[0])}: its first step interval is partial")
    strikes = []
    for k in np.flatnonzero(np.diff(step) != 0) + 1:
        x = float(foot_x_m[k]) if foot_x_m is not None else math.nan
        strikes.append(Strike(step_index=int(step[k]), time_s=float(s.time_s[k]),
                              stance_leg=legs[k] if legs is not None else None,
                              duration_s=float(s.time_s[k]) - t_prev if complete_prev else math.nan,
                              stance_foot_x_m=x, stride_m=x - x_prev, stamp_ns=int(s.stamp_ns[k])))
        x_prev, t_prev, complete_prev = x, float(s.time_s[k]), True
    dur = [e.duration_s for e in strikes if math.isfinite(e.duration_s)]
    strides = [e.stride_m for e in strikes if math.isfinite(e.stride_m)]
    speed = None
    if strikes and dur:
        span = strikes[-1].time_s - (strikes[0].time_s - strikes[0].duration_s)
        speed = float(np.nansum(strides) / span) if span > 0 and strides else math.nan
    return Steps(
        source=source, strikes=tuple(strikes),
        first_step_index=int(step[0]), final_step_index=int(step[-1]),
        interval_start_ns=np.concatenate([[s.stamp_ns[0]],
                                          [e.stamp_ns for e in strikes]]).astype(np.int64),
        first_interval_complete=int(step[0]) == 0,
        mean_step_duration_s=float(np.mean(dur)) if dur else math.nan,
        mean_stride_m=float(np.mean(strides)) if strides else math.nan,
        distance_m=float(foot_x_m[-1] - foot_x_m[0]) if foot_x_m is not None else None,
        mean_speed_mps=speed, notes=tuple(notes))


def fall(run: RunData) -> Fall:
    """The first fall (from the contact states, else the walker states) and the controller
    modes seen."""
    notes = []
    fell, event = False, None
    if run.contact is not None:
        c = run.contact
        idx = np.flatnonzero(c.fallen)
        if len(idx):
            k = int(idx[0])
            fell = True
            event = FallEvent(time_s=float(c.time_s[k]), step_index=int(c.step_index[k]),
                              reason=c.fall_reason[k] or "(no reason given)", source=T_CONTACT)
    elif run.walker is not None:
        w = run.walker
        idx = np.flatnonzero(w.fallen)
        if len(idx):
            k = int(idx[0])
            reason = next((r for r in w.reason[k:] if r), "") or "(no reason given)"
            fell = True
            event = FallEvent(time_s=float(w.time_s[k]), step_index=int(w.step_index[k]),
                              reason=reason.removeprefix("robot fell: "), source=T_WALKER)
    else:
        fell = None
        notes.append(f"falls: unknown (no {T_CONTACT} or {T_WALKER})")
    modes = None
    if run.walker is not None:
        w = run.walker
        modes = tuple(sorted(set(w.mode)))
        if "safe" in modes:
            k = w.mode.index("safe")
            notes.append(f"the controller went to safe mode at t = {w.time_s[k]:.3f} s: "
                         f"{w.reason[k]}")
    return Fall(fell=fell, event=event, controller_modes=modes, notes=tuple(notes))


def plan_reader():
    """``biped_planner.ros.messages.plan_from_msg``, or None when the generated ``biped_msgs``
    Python package is not importable (that module imports it; it does not import rclpy)."""
    try:
        from biped_planner.ros.messages import plan_from_msg
    except ImportError:
        return None
    return plan_from_msg


def plans(run: RunData, model, plan_from_msg=None) -> Plans:
    """The plan messages; the successful ones re-evaluated with ``plan_from_msg`` (from
    :func:`plan_reader`; None: the messages' numbers only) on ``model``."""
    infos, problems = [], []
    for m in run.plan_msgs:
        info = PlanInfo(request_id=str(m.request_id), success=bool(m.success),
                        message=str(m.message), stamp_s=stamp_ns(m) * 1e-9,
                        stride_m=float(m.stride_m), period_s=float(m.period_s),
                        impulse_weight=float(m.impulse_weight), cost=float(m.cost),
                        cost_continuous=float(m.cost_continuous),
                        cost_impulse=float(m.cost_impulse),
                        impulse_torques=tuple(float(x) for x in m.impulse_torques), evaluated=None)
        if info.success and plan_from_msg is not None:
            why = _not_evaluable(m)
            if why is None:
                try:
                    plan = plan_from_msg(m, model)
                    t_s = plan.sample_times(PLAN_RESAMPLE_HZ)
                    sampled = plan.evaluate(t_s)
                except ValueError as exc:       # plan_from_msg / Plan.evaluate refuse it
                    why = str(exc)
                else:
                    info = replace(info, evaluated=_plan_numbers(plan, t_s, sampled, model))
            if why is not None:
                problems.append(f"plan {info.request_id!r}: not evaluable ({why})")
        infos.append(info)
    notes = () if run.plan_msgs else (f"no {T_PLAN}: no comparison with the plan, J_H without W",)
    return Plans(plans=tuple(infos), notes=notes, problems=tuple(problems))


def plan_in_use(plans: Plans, walker: WalkerSeries | None, at_ns: int) -> PlanInfo | None:
    """The plan in use at stamp ``at_ns``: with several, the one whose stride is the walker
    state's (the last of equals); without walker states, the latest stamped at or before
    ``at_ns`` (else the first). None: no successful plan."""
    used = plans.used
    if not used:
        return None
    if len(used) == 1:
        return used[0]
    if walker is not None:
        k = max(0, int(at_or_before(walker.stamp_ns, at_ns)))
        stride = walker.stride_m[k]
        d = [abs(p.stride_m - stride) for p in used]
        best = min(d)
        return [p for p, di in zip(used, d, strict=True) if di == best][-1]
    before = [p for p in used if p.stamp_s * 1e9 <= at_ns]
    return before[-1] if before else used[0]


def tracking(run: RunData) -> Tracking | None:
    """RMS and max tracking error per actuated joint, walking mode only; None without walker
    states."""
    w = run.walker
    if w is None:
        return None
    ok = np.isfinite(w.error_rad).all(axis=1) & np.array([m == "walking" for m in w.mode])
    e = w.error_rad[ok]
    rms = max_abs = None
    if len(e):
        rms = dict(zip(ACTUATED_JOINTS, np.sqrt(np.mean(e ** 2, axis=0)).tolist(), strict=True))
        max_abs = dict(zip(ACTUATED_JOINTS, np.max(np.abs(e), axis=0).tolist(), strict=True))
    return Tracking(joints=ACTUATED_JOINTS, samples=int(ok.sum()),
                    source=f"{T_WALKER} error.positions", rms_error_rad=rms,
                    max_abs_error_rad=max_abs)


def torque_demand(run: RunData, model) -> TorqueDemand | None:
    """Per step of the walker states (a run of one ``step_index``): the peak |demanded torque|
    before the clip, the controller's saturated periods, the periods over ``model``'s effort
    limit counted from the demand, the peak |output torque|; None without walker states.
    Every mode's message counts (the damping of safe mode is a demand too)."""
    w = run.walker
    if w is None:
        return None
    limit = float(model.effort_limit)
    demand = np.abs(w.demanded_effort_nm)
    has_demand = np.isfinite(demand).all(axis=1)
    output = np.abs(w.effort_nm)
    n_rows = len(w.step_index)
    starts = np.concatenate([[0], np.flatnonzero(np.diff(w.step_index) != 0) + 1, [n_rows]])
    out = []
    for n, (a, b) in enumerate(zip(starts[:-1], starts[1:], strict=True)):
        rows = slice(int(a), int(b))
        k = has_demand[rows]
        peaks = demand[rows][k].max(axis=1) if k.any() else np.zeros(0)
        counts = w.saturated_periods[rows][k]
        outs = output[rows]
        outs = outs[np.isfinite(outs).all(axis=1)]
        step = int(w.step_index[a])
        out.append(StepDemand(
            step_index=step, samples=int(b - a),
            complete=bool(b < n_rows and (n > 0 or step == 0)),
            peak_demand_nm=float(peaks.max()) if len(peaks) else math.nan,
            saturated_periods=int(counts.max()) if len(counts) else None,
            periods_over_limit=int((peaks > limit).sum()) if len(peaks) else None,
            peak_output_nm=float(outs.max()) if len(outs) else math.nan))
    recorded = bool(has_demand.any())
    notes = () if recorded else (
        f"{T_WALKER}: no demanded_effort (a bag recorded before the field existed): the torque "
        f"demand and saturated periods are not recorded, the output torques are",)
    peaks = [s.peak_demand_nm for s in out if math.isfinite(s.peak_demand_nm)]
    counts = [s.saturated_periods for s in out if s.saturated_periods is not None]
    return TorqueDemand(
        source=f"{T_WALKER} demanded_effort, saturated_periods, output.effort, by step_index",
        effort_limit_nm=limit, recorded=recorded, steps=tuple(out),
        max_peak_demand_nm=max(peaks) if peaks else None,
        total_saturated_periods=sum(counts) if counts else None, notes=notes)


def efforts(run: RunData) -> Efforts:
    """The actuated efforts and measured rates the energy and J_L are computed from.

    The commands' efforts with the rates of the joint states of the same stamps (when more
    than 90 % of the commands have one); else the walker states' output efforts and feedback
    velocities; else none (``source`` None)."""
    notes = []
    cmd, chain = run.command, run.chain
    if cmd is not None and chain is not None:
        ns = cmd.stamp_ns
        k = np.minimum(np.searchsorted(chain.stamp_ns, ns), len(chain.stamp_ns) - 1)
        exact = chain.stamp_ns[k] == ns
        if exact.mean() > _MATCHED_STAMPS_MIN:
            u = np.full((len(ns), len(ACTUATED_JOINTS)), math.nan)
            for i in np.flatnonzero(exact):
                leg = chain.stance_leg[k[i]]
                if leg in LEGS:
                    u[i] = actuated_to_chain(cmd.effort_nm[i], leg)
            rates = np.where(exact[:, None], chain.qd_rad_s[k][:, _ACTUATED_COLUMNS], math.nan)
            good = np.isfinite(u).all(axis=1) & np.isfinite(rates).all(axis=1)
            return Efforts(source=f"{T_COMMAND} effort (held over each control period) x measured "
                                  f"rates of {T_JOINTS}",
                           stamp_ns=ns[good], effort_nm=u[good], rate_rad_s=rates[good])
        notes.append(f"{T_COMMAND} stamps do not match {T_JOINTS}: efforts from {T_WALKER}")
    if run.walker is not None:
        w = run.walker
        good = np.isfinite(w.effort_nm).all(axis=1) & np.isfinite(w.velocity_rad_s).all(axis=1)
        return Efforts(source=f"{T_WALKER} output.effort (held over each control period) x "
                              f"feedback.velocities (the measured rates)",
                       stamp_ns=w.stamp_ns[good], effort_nm=w.effort_nm[good],
                       rate_rad_s=w.velocity_rad_s[good], notes=tuple(notes))
    notes.append(f"energy, COT, J_L: skipped (need {T_COMMAND} with {T_JOINTS}, or {T_WALKER})")
    n_act = len(ACTUATED_JOINTS)
    return Efforts(source=None, stamp_ns=np.zeros(0, np.int64), effort_nm=np.zeros((0, n_act)),
                   rate_rad_s=np.zeros((0, n_act)), notes=tuple(notes))


def energy(run: RunData, efforts: Efforts, steps: Steps, plans: Plans, model) -> Energy | None:
    """Positive and net work per complete step and the cost of transport, against the plan in
    use at the first effort sample; None without efforts."""
    if efforts.source is None:
        return None
    held = _held(efforts, steps, model)
    complete = _complete_intervals(steps)
    strides = [steps.strikes[i].stride_m for i in complete]
    mg = model.total_mass * model.gravity
    work_c = float(sum(held.positive_j[i] for i in complete))
    dist_c = float(np.nansum(strides)) if strides else math.nan
    plan = _plan_at_first_effort(run, efforts, plans)
    evaluated = plan.evaluated if plan is not None else None
    plan_work = plan_cot = None
    if evaluated is not None:
        plan_work, plan_cot = evaluated.positive_work_per_step_j, evaluated.cost_of_transport
    return Energy(
        source=efforts.source, mass_kg=model.total_mass,
        positive_work_per_step_j=[held.positive_j[i] for i in complete],
        net_work_per_step_j=[held.net_j[i] for i in complete],
        mean_positive_work_per_step_j=float(np.mean([held.positive_j[i] for i in complete]))
        if complete else math.nan,
        total_positive_work_j=float(held.positive_total_j),
        total_net_work_j=float(held.net_total_j),
        distance_m=dist_c,
        cost_of_transport=work_c / (mg * dist_c) if complete and dist_c > 0 else math.nan,
        cot_definition="positive mechanical work of the actuated joints over the complete steps "
                       "/ (m g distance of those steps); switch impulses not included",
        plan_positive_work_per_step_j=plan_work, plan_cost_of_transport=plan_cot)


def costs(run: RunData, efforts: Efforts, steps: Steps, plans: Plans, model) -> Costs:
    """J_L (from the efforts), J_H (from the commands' switch impulses at the strikes) and
    their sum per step, each against the plan in use."""
    effort = effort_costs(run, efforts, steps, plans, model)
    impulse = impulse_costs(run, steps, plans)
    notes = () if run.command is not None else (f"J_H: skipped (no {T_COMMAND})",)
    if impulse is not None:
        notes += impulse.notes
    total = plan_total = None
    if effort is not None and impulse is not None and impulse.J_H_per_switch:
        total = effort.J_L_per_step_mean + impulse.J_H_per_switch_mean
        plan_total = effort.plan_J_L + impulse.plan_J_H
    return Costs(effort=effort, impulse=impulse, J_per_step=total, plan_J=plan_total, notes=notes)


def effort_costs(run: RunData, efforts: Efforts, steps: Steps, plans: Plans,
                 model) -> EffortCosts | None:
    """J_L per complete step against the plan in use at its start; None without efforts."""
    if efforts.source is None:
        return None
    held = _held(efforts, steps, model)
    complete = _complete_intervals(steps)
    plan = _plan_at_first_effort(run, efforts, plans)
    if steps.interval_start_ns is not None:
        step_plans = [plan_in_use(plans, run.walker, int(steps.interval_start_ns[i]))
                      for i in complete]
    else:
        step_plans = [plan for _ in complete]
    plan_jl = [p.cost_continuous if p is not None else math.nan for p in step_plans]
    jl_c = [held.jl[i] for i in complete]
    if plan_jl:
        plan_total = _nanmean(plan_jl)
    else:
        plan_total = plan.cost_continuous if plan is not None else math.nan
    mean = float(np.mean(jl_c)) if jl_c else math.nan
    ratio = mean / plan_total if jl_c and math.isfinite(plan_total) and plan_total != 0 else None
    return EffortCosts(
        effort_source=efforts.source,
        J_L_definition="integral of sum_i r_i u_i^2 dt (r_i = R/K_T^2 of the model)",
        J_L_total=float(held.jl_total), J_L_per_step=jl_c, plan_J_L_per_step=plan_jl,
        J_L_per_step_mean=mean, plan_J_L=plan_total, complete_steps=len(complete), J_L_ratio=ratio)


def impulse_costs(run: RunData, steps: Steps, plans: Plans) -> ImpulseCosts | None:
    """J_H of each heel strike (the switch impulse of the command in force) against the plan
    in use; None without commands or strikes."""
    cmd, contact, joints = run.command, run.contact, run.joints
    if cmd is None or not steps.strikes:
        return None
    sq, jh, plan_jh, w_used, du_chain, du_err, work = [], [], [], [], [], [], []
    unknown_leg = 0
    for ev in steps.strikes:
        k = int(at_or_before(cmd.stamp_ns, ev.stamp_ns - 1))       # last command before the strike
        if k < 0:
            continue
        du = cmd.switch_impulse_nms[k]
        sq.append(float(np.sum(du ** 2)))
        plan = plan_in_use(plans, run.walker, int(cmd.stamp_ns[k]))
        weight = plan.impulse_weight if plan is not None else math.nan
        w_used.append(weight)
        jh.append(weight * sq[-1])
        plan_jh.append(plan.cost_impulse if plan is not None else math.nan)
        if contact is not None:
            j = int(at_or_before(contact.stamp_ns, int(cmd.stamp_ns[k])))
            if j >= 0 and contact.stance_leg[j] not in LEGS:
                unknown_leg += 1
            elif j >= 0:
                c = actuated_to_chain(du, contact.stance_leg[j])
                du_chain.append(c.tolist())
                if plan is not None and len(plan.impulse_torques) == len(ACTUATED_JOINTS):
                    du_err.append(float(np.max(np.abs(c - np.array(plan.impulse_torques)))))
        if joints is not None:                       # work of the impulse, estimated
            i1 = int(at_or_before(joints.stamp_ns, ev.stamp_ns))
            if i1 >= 1 and joints.stamp_ns[i1] == ev.stamp_ns:
                qd0 = joints.velocity_rad_s[i1 - 1, _ACTUATED_PHYSICAL_COLUMNS]
                qd1 = joints.velocity_rad_s[i1, _ACTUATED_PHYSICAL_COLUMNS]
                work.append(float(np.sum(du * 0.5 * (qd0 + qd1))))
    plan0 = plans.used[0] if plans.used else None
    if plan_jh:
        plan_total = _nanmean(plan_jh)
    else:
        plan_total = plan0.cost_impulse if plan0 is not None else math.nan
    if w_used:
        first_weight = w_used[0]
    else:
        first_weight = plan0.impulse_weight if plan0 is not None else math.nan
    mean = float(np.mean(jh)) if jh else math.nan
    return ImpulseCosts(
        J_H_definition="W sum_i du_i^2 at each heel strike, du = switch_impulse of the command "
                       "in force",
        impulse_weight=first_weight,
        sum_du_squared_per_switch=sq, J_H_per_switch=jh, J_H_per_switch_mean=mean,
        plan_J_H_per_switch=plan_jh, plan_J_H=plan_total, switch_impulses_chain_nms=du_chain,
        max_abs_impulse_minus_plan_nms=max(du_err) if du_err else None,
        J_H_ratio=(mean / plan_total if jh and math.isfinite(plan_total) and plan_total != 0
                   else None),
        impulse_work_per_switch_j=work or None,
        impulse_work_note=("du . (qd_before + qd_after)/2 with the /joint_states rates of the "
                           "samples around the strike (the one before is up to a period early)")
        if work else None,
        notes=(f"J_H: {unknown_leg} switch impulse(s) not mapped to chain joints (the stance leg "
               f"of {T_CONTACT} is not 'left' or 'right')",) if unknown_leg else ())


# ============================================================================ helpers
@dataclass(frozen=True, eq=False)
class _Held:
    """Integrals of the efforts held over each sample: per step interval and in total."""

    positive_j: list              #: positive work per step interval (J)
    net_j: list                   #: net work per step interval (J)
    jl: list                      #: J_L per step interval
    positive_total_j: float
    net_total_j: float
    jl_total: float


def _held(efforts: Efforts, steps: Steps, model) -> _Held:
    ns = efforts.stamp_ns
    dt_s = np.diff(ns) * 1e-9
    # sample k holds over [t_k, t_k+1): the last sample has no interval
    u, rates, ns0 = efforts.effort_nm[:-1], efforts.rate_rad_s[:-1], ns[:-1]
    power = u * rates
    pos = np.maximum(power, 0.0).sum(axis=1) * dt_s
    net = power.sum(axis=1) * dt_s
    jl = (model.r_over_kt2 * u ** 2).sum(axis=1) * dt_s
    interval = _interval_of(steps, ns0)
    n_intervals = (len(steps.strikes) + 1) if steps.interval_start_ns is not None else 1

    def per_interval(v):
        return [float(v[interval == i].sum()) for i in range(n_intervals)]

    return _Held(positive_j=per_interval(pos), net_j=per_interval(net), jl=per_interval(jl),
                 positive_total_j=pos.sum(), net_total_j=net.sum(), jl_total=jl.sum())


def _plan_at_first_effort(run: RunData, efforts: Efforts, plans: Plans) -> PlanInfo | None:
    ns = efforts.stamp_ns
    return plan_in_use(plans, run.walker, int(ns[0])) if len(ns) else None


def _interval_of(steps: Steps, ns) -> np.ndarray:
    """Step interval of each stamp (0 = the bag's first interval), -1 before it."""
    if steps.interval_start_ns is None:
        return np.zeros(len(ns), int)
    return np.searchsorted(steps.interval_start_ns, ns, side="right") - 1


def _complete_intervals(steps: Steps) -> list[int]:
    """Step intervals that are whole steps: between two strikes (and the first one if the bag
    starts at step 0)."""
    return [i for i in range(len(steps.strikes)) if i > 0 or steps.first_interval_complete]


def _not_evaluable(msg) -> str | None:
    """Why a successful plan message cannot be rebuilt and evaluated (None: it can)."""
    if not len(msg.swing_params):
        return "no swing_params"
    n_coeffs = WaistBasis(int(msg.modes), 1.0).size   # the plan's alpha, beta coefficients
    if len(msg.alpha) != n_coeffs or len(msg.beta) != n_coeffs:
        return (f"{len(msg.alpha)} alpha and {len(msg.beta)} beta coefficients; "
                f"{int(msg.modes)} modes need {n_coeffs}")
    return None


def _plan_numbers(plan, t, sampled, model) -> PlanNumbers:
    """Work, COT and J_L of one step of ``plan`` from its state ``sampled`` at times ``t`` (s),
    and its zero dynamics' eigenvalue."""
    tau = sampled["tau"][:, _ACTUATED_COLUMNS]
    work, net = actuated_work_j(t, sampled["tau"], sampled["qd"])
    jl = float(_trapz((model.r_over_kt2 * tau ** 2).sum(axis=1), t))
    mg = model.total_mass * model.gravity
    return PlanNumbers(positive_work_per_step_j=work, net_work_per_step_j=net,
                       cost_of_transport=work / (mg * plan.spec.stride_m),
                       cost_continuous_resampled=jl,
                       zero_dynamics_eigenvalue=plan.zero_dynamics_eigenvalue())


def _nanmean(values) -> float:
    v = np.asarray(values, float)
    return float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else math.nan


def _trapz(y, t):
    y = np.asarray(y, float)
    dt = np.diff(t)
    mid = 0.5 * (y[1:] + y[:-1])
    return np.tensordot(dt, mid, axes=(0, 0))
