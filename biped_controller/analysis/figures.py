"""The figures of a run: one free function per PNG, each taking what it draws.

Each function writes its figure to ``path`` and returns None, or returns why it drew nothing
(a short reason for the report's ``skipped_figures``). :func:`draw_figures` draws all of
:data:`FIGURES` whose topics the bag has. Matplotlib's Agg canvas on a bare ``Figure``: no
pyplot state, no display.

What comes from where:

* planned vs actual joints (joint_tracking.png), tracking error (tracking_error.png), torques
  (torques.png): ``/biped/walker_state`` (reference, feedback, error, output effort; actuated
  chain joints); the torques from ``/biped/command`` (physical joints) without it.
* stick figure (stick_figure.png), waist and CoM paths (paths.png): ``/joint_states`` mapped
  to chain coordinates with the stance leg of ``/biped/contact`` (``physical_to_chain``, in
  :mod:`.run`), the model's points / CoM, shifted by ``stance_foot_x_m``. The world points
  are computed once (:func:`world_points`) and passed to both.
* steps.png: the strikes of :func:`.metrics.steps` and the plan in use at the start; with
  ``/biped/walker_state``, the peak torque per step (:func:`.metrics.torque_demand`: demanded
  before the clip, and sent) against the effort limit.

Conventions: time axes are header stamps (sim time, s); the heel strikes are grey vertical
lines. Joint angles are drawn in degrees, of the actuated chain joints (ACTUATED_JOINTS)
unless the title says physical. World frame: x forward from the start (the stance foot x of
``/biped/contact`` plus the model's points in the stance-foot frame), z up from the ground (m).
"""
from __future__ import annotations

import gc
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from biped_planner.model.dynamics import POINT_NAMES
from biped_planner.model.joints import ACTUATED_JOINTS, ACTUATED_PHYSICAL, other_leg

from .metrics import PlanInfo, Plans, Steps, TorqueDemand, Tracking, plan_in_use
from .read import T_COMMAND, T_CONTACT, T_JOINTS, T_WALKER
from .run import ChainStates, CommandSeries, RunData, WalkerSeries

#: Figure file names and the topics each needs (all of them, or one of a tuple).
FIGURES = {
    "joint_tracking.png": (T_WALKER,),
    "tracking_error.png": (T_WALKER,),
    "torques.png": ((T_WALKER, T_COMMAND),),
    "stick_figure.png": (T_JOINTS, T_CONTACT),
    "paths.png": (T_JOINTS, T_CONTACT),
    "steps.png": (T_CONTACT,),
}

_NO_WORLD_POINTS = "no joint state with a known stance leg and stance foot position"
#: States per CasADi map call of :func:`world_points` (each state is evaluated alone: the
#: block size does not change a value).
_WORLD_BLOCK = 10_000
_STANCE_LEG_POINTS = [POINT_NAMES.index(p) for p in ("stance_foot", "stance_knee", "hip")]
_SWING_LEG_POINTS = [POINT_NAMES.index(p) for p in ("hip", "swing_knee", "swing_foot")]
_TORSO_POINTS = [POINT_NAMES.index(p) for p in ("hip", "head")]
_HIP = POINT_NAMES.index("hip")
_X, _Z = 0, 1                     # rows of the model's points and CoM
_LEG_COLOR = {"left": "C0", "right": "C3"}


@dataclass(frozen=True, eq=False)
class WorldPoints:
    """The model's points and CoM in the world frame at the chain states that allow it."""

    index: np.ndarray             #: (n,) rows of the chain states used (finite q and foot x)
    time_s: np.ndarray            #: (n,) their stamps (s)
    stance_leg: tuple             #: (n,) "left" or "right"
    points_m: np.ndarray          #: (2, n, 6) x and z rows of POINT_NAMES, world frame (m)
    com_m: np.ndarray             #: (2, n) x and z of the CoM, world frame (m)


def world_points(chain: ChainStates | None, model) -> WorldPoints | None:
    """The chain points and CoM of every chain state with a finite q and stance foot x,
    shifted by the stance foot x; None when there is no such state."""
    if chain is None:
        return None
    ok = np.isfinite(chain.q_rad).all(axis=1) & np.isfinite(chain.stance_foot_x_m)
    if not ok.any():
        return None
    idx = np.flatnonzero(ok)
    n = len(idx)
    points = np.empty((2, n, len(POINT_NAMES)))
    com = np.empty((2, n))
    # in blocks: one CasADi map over a 200-step walk's 120 000 states held ~100 MB at once
    for a in range(0, n, _WORLD_BLOCK):
        q = chain.q_rad[idx[a:a + _WORLD_BLOCK]]
        m = len(q)
        points[:, a:a + m] = np.asarray(model.points.map(m)(q.T), float).reshape(
            2, m, len(POINT_NAMES))
        com[:, a:a + m] = np.asarray(model.com.map(m)(q.T), float).reshape(2, m)
    offset_m = chain.stance_foot_x_m[idx]
    points[_X] += offset_m[:, None]
    com[_X] += offset_m
    return WorldPoints(index=idx, time_s=chain.time_s[idx],
                       stance_leg=tuple(chain.stance_leg[i] for i in idx), points_m=points,
                       com_m=com)


def missing_for(needs, present) -> str | None:
    """Why a figure needing ``needs`` (topics; a tuple: one of them) cannot be drawn with the
    topics ``present``; None: it can."""
    missing = []
    for need in needs:
        alts = need if isinstance(need, tuple) else (need,)
        if not any(t in present for t in alts):
            missing.append(" or ".join(alts))
    return f"missing {', '.join(missing)}" if missing else None


def draw_figures(out_dir, present, run: RunData, steps: Steps, plans: Plans,
                 tracking: Tracking | None, model, frame_period_s: float,
                 torque_demand: TorqueDemand | None = None) -> tuple[list, dict]:
    """Draw every figure of :data:`FIGURES` whose topics are in ``present`` (the topics with
    decoded messages) into ``out_dir`` (``torque_demand``: the peak torques per step of
    steps.png; None: not drawn). Returns (paths written, {name: why skipped})."""
    out = Path(out_dir)
    strikes = steps.strikes
    missing_topics = {name: missing_for(needs, present) for name, needs in FIGURES.items()}
    world = None
    if missing_topics["stick_figure.png"] is None or missing_topics["paths.png"] is None:
        world = world_points(run.chain, model)        # once, for both

    def draw_steps(path):
        start_ns = steps.interval_start_ns
        plan = plan_in_use(plans, run.walker, int(start_ns[0])) if start_ns is not None else None
        return steps_figure(path, strikes, plan, torque_demand)

    draw = {
        "joint_tracking.png": lambda path: joint_tracking(path, run.walker, strikes),
        "tracking_error.png": lambda path: tracking_error(path, run.walker, strikes, tracking),
        "torques.png": lambda path: torques(path, run.walker, run.command, strikes,
                                            float(model.effort_limit)),
        "stick_figure.png": lambda path: stick_figure(path, world, strikes, frame_period_s),
        "paths.png": lambda path: paths(path, world, strikes),
        "steps.png": draw_steps,
    }
    written, skipped = [], {}
    for name in FIGURES:
        why = missing_topics[name]
        if why is None:
            why = draw[name](out / name)
            # a Figure is a reference cycle (figure, canvas, axes, artists): collect it now,
            # so that the next figure reuses its memory (a 200-step walk: tens of MB each)
            gc.collect()
        if why is None:
            written.append(str(out / name))
        else:
            skipped[name] = why
    return written, skipped


# ============================================================================ figures
def joint_tracking(path, walker: WalkerSeries | None, strikes) -> str | None:
    """Planned (reference) vs actual (feedback) angle of each actuated chain joint."""
    if walker is None:
        return f"missing {T_WALKER}"
    fig, axes = _figure(len(ACTUATED_JOINTS), 1, (9, 8), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ACTUATED_JOINTS, strict=True)):
        _strike_lines(ax, strikes)
        ax.plot(walker.time_s, np.degrees(walker.reference_rad[:, i]), "--", color="k", lw=1.0,
                label="planned (reference)")
        ax.plot(walker.time_s, np.degrees(walker.position_rad[:, i]), color="C0", lw=1.0,
                label="actual (feedback)")
        ax.set_ylabel(f"{name} (deg)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("Planned vs actual actuated joint angles (chain joints of the stance leg)")
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def tracking_error(path, walker: WalkerSeries | None, strikes,
                   tracking: Tracking | None) -> str | None:
    """Tracking error of each actuated chain joint, its RMS (from ``tracking``) in the legend."""
    if walker is None:
        return f"missing {T_WALKER}"
    fig, axes = _figure(1, 1, (9, 4))
    ax = axes[0]
    _strike_lines(ax, strikes)
    rms = (tracking.rms_error_rad if tracking is not None else None) or {}
    for i, name in enumerate(ACTUATED_JOINTS):
        r = rms.get(name, math.nan)
        ax.plot(walker.time_s, np.degrees(walker.error_rad[:, i]), lw=0.9,
                label=f"{name} (RMS {np.degrees(r):.3g} deg)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("error = actual - reference (deg)")
    ax.set_title("Tracking error")
    ax.legend(fontsize=8)
    return _save(fig, path)


def torques(path, walker: WalkerSeries | None, command: CommandSeries | None, strikes,
            effort_limit_nm: float) -> str | None:
    """Joint torques: the walker states' output (chain joints), else the commands' (physical
    joints); the effort limit drawn when the peak exceeds half of it."""
    if walker is None and command is None:
        return f"missing {T_WALKER} or {T_COMMAND}"
    fig, axes = _figure(1, 1, (9, 4))
    ax = axes[0]
    _strike_lines(ax, strikes)
    if walker is not None:
        for i, name in enumerate(ACTUATED_JOINTS):
            ax.plot(walker.time_s, walker.effort_nm[:, i], lw=0.9, label=name)
        ax.set_title(f"Joint torques ({T_WALKER} output effort, chain joints)")
        effort_nm = walker.effort_nm
    else:
        for i, name in enumerate(ACTUATED_PHYSICAL):
            ax.plot(command.time_s, command.effort_nm[:, i], lw=0.9, label=name)
        ax.set_title(f"Joint torques ({T_COMMAND} effort, physical joints; no {T_WALKER})")
        effort_nm = command.effort_nm
    if np.nanmax(np.abs(effort_nm)) > 0.5 * effort_limit_nm:     # the limit, when it matters
        for s in (-effort_limit_nm, effort_limit_nm):
            ax.axhline(s, color="r", lw=0.6, ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("torque (N m)")
    ax.legend(fontsize=8)
    return _save(fig, path)


def stick_figure(path, world: WorldPoints | None, strikes, frame_period_s: float) -> str | None:
    """The walk as stick figures, a frame every ``frame_period_s`` (later = darker), with
    the footholds of the strikes."""
    if world is None:
        return _NO_WORLD_POINTS
    P, t, legs = world.points_m, world.time_s, world.stance_leg
    frames = np.unique(np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, frame_period_s)))
    frames = frames[frames < len(t)]
    # sized by the walk (equal axes): a short walk gets a narrow figure, not white margins
    span_x = float(np.ptp(P[_X, frames])) + 0.2
    span_z = max(float(np.max(P[_Z, frames])), 0.3) + 0.05
    fig, axes = _figure(1, 1, (float(np.clip(1.5 + 3.0 * span_x / span_z, 6.0, 16.0)), 4.2))
    ax = axes[0]
    for n, f in enumerate(frames):
        a = 0.25 + 0.75 * n / max(1, len(frames) - 1)
        x, z = P[_X, f], P[_Z, f]
        st = legs[f]
        sw = other_leg(st)
        ax.plot(x[_STANCE_LEG_POINTS], z[_STANCE_LEG_POINTS], color=_LEG_COLOR[st], alpha=a, lw=1.2)
        ax.plot(x[_SWING_LEG_POINTS], z[_SWING_LEG_POINTS], color=_LEG_COLOR[sw], alpha=a, lw=1.2)
        ax.plot(x[_TORSO_POINTS], z[_TORSO_POINTS], color="k", alpha=a, lw=1.6)
    for ev in strikes:
        if math.isfinite(ev.stance_foot_x_m):
            ax.plot(ev.stance_foot_x_m, 0.0, "k^", ms=4)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(f"Actual walk from {T_JOINTS} + {T_CONTACT}: a frame every {frame_period_s:g} s\n"
                 f"(left leg blue, right leg red, torso black; later = darker)", fontsize=10)
    return _save(fig, path)


def paths(path, world: WorldPoints | None, strikes) -> str | None:
    """Waist (hip) and CoM paths in the world frame, and their x against time."""
    if world is None:
        return _NO_WORLD_POINTS
    P, C, t = world.points_m, world.com_m, world.time_s
    fig, axes = _figure(2, 1, (11, 6))
    ax = axes[0]
    ax.plot(P[_X, :, _HIP], P[_Z, :, _HIP], color="C0", lw=1.0, label="waist (hip)")
    ax.plot(C[_X], C[_Z], color="C1", lw=1.0, label="centre of mass")
    feet = [e.stance_foot_x_m for e in strikes if math.isfinite(e.stance_foot_x_m)]
    ax.plot(feet, np.zeros(len(feet)), "k^", ms=4, label="footholds")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title("Waist and CoM paths in the world frame")
    ax.legend(fontsize=8)
    ax = axes[1]
    _strike_lines(ax, strikes)
    ax.plot(t, P[_X, :, _HIP], color="C0", lw=1.0, label="waist x")
    ax.plot(t, C[_X], color="C1", lw=1.0, label="CoM x")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x (m)")
    ax.legend(fontsize=8)
    return _save(fig, path)


def steps_figure(path, strikes, plan: PlanInfo | None,
                 demand: TorqueDemand | None = None) -> str | None:
    """Duration and stride of each step, against the plan's t_f and S (``plan``: the plan in
    use at the start; None: not drawn); with ``demand``, a third panel: the peak |torque| of
    each step, demanded before the clip and sent, with the effort limit."""
    if not strikes:
        return "no step change in the bag"
    n = [e.step_index for e in strikes]
    rows = 3 if demand is not None and demand.steps else 2
    # durations and strides at the strike ending them; the torques at their own step (its own x)
    fig, axes = _figure(rows, 1, (8, 3 * rows))
    axes[1].sharex(axes[0])
    axes[0].tick_params(labelbottom=False)
    axes[0].plot(n, [e.duration_s for e in strikes], "o-", color="C0", label="actual")
    axes[0].set_ylabel("step duration (s)")
    axes[0].set_title("Steps: duration (strike to strike) and stride (change of stance_foot_x_m)")
    axes[1].plot(n, [e.stride_m for e in strikes], "o-", color="C2", label="actual")
    axes[1].set_ylabel("stride (m)")
    axes[1].set_xlabel("step index (after the strike)")
    if plan is not None:
        axes[0].axhline(plan.period_s, color="k", ls="--", lw=0.8, label="plan t_f")
        axes[1].axhline(plan.stride_m, color="k", ls="--", lw=0.8, label="plan S")
        axes[0].legend(fontsize=8)
        axes[1].legend(fontsize=8)
    if rows == 3:
        ax = axes[2]
        k = [s.step_index for s in demand.steps]
        if demand.recorded:
            ax.plot(k, [s.peak_demand_nm for s in demand.steps], "o-", color="C3",
                    label="demanded (before the clip)")
        ax.plot(k, [s.peak_output_nm for s in demand.steps], "s--", color="C0", ms=4,
                label="sent (output)" if demand.recorded else "sent (output; demand not "
                                                              "recorded)")
        ax.axhline(demand.effort_limit_nm, color="r", ls=":", lw=1.0,
                   label=f"effort limit {demand.effort_limit_nm:g} N m")
        ax.set_ylim(bottom=0.0)
        ax.set_ylabel("peak |torque| (N m)")
        ax.set_xlabel("step (step k: from strike k to strike k + 1; the last may be partial)")
        ax.legend(fontsize=8)
    for ax in axes[1:]:
        ax.xaxis.get_major_locator().set_params(integer=True)
    return _save(fig, path)


# ============================================================================ helpers
def _strike_lines(ax, strikes):
    for ev in strikes:
        ax.axvline(ev.time_s, color="0.8", lw=0.6, zorder=0)


def _figure(rows, cols, size, sharex=False):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False).ravel()
    return fig, list(axes)


def _save(fig, path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return None
