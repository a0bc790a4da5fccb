"""The run data: the time series of one bag's topics, and the chain states derived from them.

:func:`run_data` builds a :class:`RunData` from a :class:`~.read.BagData` with one free
function per topic (:func:`joint_series`, :func:`contact_series`, :func:`command_series`,
:func:`walker_series`) and :func:`chain_states`. The results are plain frozen dataclasses of
numpy arrays: they are not changed afterwards, and every metric and figure reads them.

Conventions:

* Times are header stamps, i.e. sim time: ``stamp_ns`` (int64, ns) and ``time_s``
  (``stamp_ns * 1e-9``, s). Every series is sorted by stamp and keeps one message per stamp
  (the first: a lockstep state or command re-sent carries the same stamp and content).
* Joints: the joint states and the commands are in physical joints (``left_*`` / ``right_*``:
  :data:`~biped_planner.model.joints.PHYSICAL_JOINTS`, the actuated ones in
  :data:`~biped_planner.model.joints.ACTUATED_PHYSICAL` order); the walker state and the
  chain states are in chain joints, rooted at the stance foot
  (:data:`~biped_planner.model.joints.CHAIN_JOINTS`, the actuated ones in
  :data:`~biped_planner.model.joints.ACTUATED_JOINTS` order). The stance leg in force maps one
  to the other (:mod:`biped_planner.model.joints`).
* Units: rad, rad/s, N m (efforts), N m s (impulses), N, m. Values are matched to joints by
  name; NaN marks a value a message lacks (a joint not named, an array of the wrong length).
* A series is None when its topic has no decodable message (the joint states also when no
  message names all six physical joints).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from biped_planner.model.joints import (
    ACTUATED_JOINTS,
    ACTUATED_PHYSICAL,
    CHAIN_JOINTS,
    LEGS,
    PHYSICAL_JOINTS,
    physical_to_chain,
)

from .read import T_COMMAND, T_CONTACT, T_JOINTS, T_PLAN, T_WALKER, BagData

#: The two values of ``ContactState.ground_force``: force of the ground on the stance foot.
GROUND_FORCE_AXES = ("x", "z")


@dataclass(frozen=True, eq=False)
class JointSeries:
    """``/joint_states`` (sensor_msgs/JointState): the six physical joints, N samples."""

    stamp_ns: np.ndarray          #: (N,) int64 header stamps (ns)
    time_s: np.ndarray            #: (N,) the same in s
    position_rad: np.ndarray      #: (N, 6) joint angles, PHYSICAL_JOINTS order (rad)
    #: (N, 6) joint rates, PHYSICAL_JOINTS order (rad/s); a row of NaN where the message has
    #: no velocities (``velocity`` not as long as ``name``)
    velocity_rad_s: np.ndarray
    has_velocity: np.ndarray      #: (N,) bool: the message had velocities


@dataclass(frozen=True, eq=False)
class ContactSeries:
    """``/biped/contact`` (biped_msgs/ContactState): the plant's contact state, N samples."""

    stamp_ns: np.ndarray          #: (N,) int64 header stamps (ns)
    time_s: np.ndarray            #: (N,) the same in s
    stance_leg: tuple             #: (N,) "left" or "right", as sent
    step_index: np.ndarray        #: (N,) int: steps taken (0 until the first heel strike)
    #: (N, 2) force of the ground on the stance foot, GROUND_FORCE_AXES (N); NaN when the
    #: message has fewer than two values
    ground_force_n: np.ndarray
    stance_foot_x_m: np.ndarray   #: (N,) world x of the stance foot (m)
    fallen: np.ndarray            #: (N,) bool
    fall_reason: tuple            #: (N,) str, "" while not fallen


@dataclass(frozen=True, eq=False)
class CommandSeries:
    """``/biped/command`` (biped_msgs/JointCommand): the controller's commands, N samples.

    A command is stamped with the state it answers and holds until the next one."""

    stamp_ns: np.ndarray          #: (N,) int64 header stamps (ns)
    time_s: np.ndarray            #: (N,) the same in s
    #: (N, 4) joint torques, ACTUATED_PHYSICAL order (N m), held until the next command;
    #: NaN: not sent
    effort_nm: np.ndarray
    #: (N, 4) joint impulses to apply at the coming heel strike, ACTUATED_PHYSICAL order
    #: (N m s); 0 where the message has none
    switch_impulse_nms: np.ndarray
    step_index: np.ndarray        #: (N,) int: the step the command belongs to


@dataclass(frozen=True, eq=False)
class WalkerSeries:
    """``/biped/walker_state`` (biped_msgs/WalkerState): the controller's view, N samples.

    The (N, 4) arrays are the actuated chain joints, ACTUATED_JOINTS order; NaN where the
    message has no such value (e.g. no reference once stopped)."""

    stamp_ns: np.ndarray          #: (N,) int64 header stamps (ns)
    time_s: np.ndarray            #: (N,) the same in s
    reference_rad: np.ndarray     #: (N, 4) the plan's joint angles (``reference.positions``)
    position_rad: np.ndarray      #: (N, 4) measured joint angles (``feedback.positions``)
    velocity_rad_s: np.ndarray    #: (N, 4) measured joint rates (``feedback.velocities``)
    error_rad: np.ndarray         #: (N, 4) actual - reference (``error.positions``)
    effort_nm: np.ndarray         #: (N, 4) output torques (``output.effort``, N m)
    phase: np.ndarray             #: (N,) measured phase of the step, in [0, 1]
    step_index: np.ndarray        #: (N,) int
    stance_leg: tuple             #: (N,) "left" or "right"
    stride_m: np.ndarray          #: (N,) stride of the plan in use (m)
    period_s: np.ndarray          #: (N,) period of the plan in use (s)
    fallen: np.ndarray            #: (N,) bool
    mode: tuple                   #: (N,) "walking", "safe" or "stopped"
    reason: tuple                 #: (N,) str: why the mode (e.g. "robot fell: ...")


@dataclass(frozen=True, eq=False)
class ChainStates:
    """Chain coordinates of each ``/joint_states`` sample (N, the joint series' samples).

    The stance leg in force at a sample is that of the last ``/biped/contact`` stamped at or
    before it (without contact states, the last ``/biped/walker_state``)."""

    stamp_ns: np.ndarray          #: (N,) int64 header stamps of the joint states (ns)
    time_s: np.ndarray            #: (N,) the same in s
    #: (N, 5) chain joint angles, CHAIN_JOINTS order (rad); a row of NaN where the stance leg
    #: is not known (before the first contact / walker state, or not "left"/"right")
    q_rad: np.ndarray
    #: (N, 5) chain joint rates (rad/s); 0 where the joint state has no velocities, NaN where
    #: the stance leg is not known
    qd_rad_s: np.ndarray
    stance_leg: tuple             #: (N,) "left", "right", or None: none in force yet
    #: (N,) world x of the stance foot in force (m); NaN: not known (no contact state yet, or
    #: the stance leg comes from the walker state, which has no foot position)
    stance_foot_x_m: np.ndarray


@dataclass(frozen=True, eq=False)
class RunData:
    """Everything the analysis uses of one bag, as series (built by :func:`run_data`)."""

    joints: JointSeries | None          #: None: no joint state with the six physical joints
    contact: ContactSeries | None       #: None: no ``/biped/contact``
    command: CommandSeries | None       #: None: no ``/biped/command``
    walker: WalkerSeries | None         #: None: no ``/biped/walker_state``
    #: the decoded ``/biped/gait_plan`` messages (GaitPlan fields), in log-time order
    plan_msgs: tuple
    #: None: no joint states, or neither contact nor walker states for the stance leg
    chain: ChainStates | None
    #: what building the series found wrong with the messages (dropped messages), one line each
    problems: tuple = ()


def run_data(bag: BagData) -> RunData:
    """The run data of a decoded bag: one series per topic and the chain states."""
    joints, dropped = joint_series(bag.messages.get(T_JOINTS, []))
    problems = []
    if dropped:
        problems.append(f"{T_JOINTS}: {dropped} message(s) without the joints {PHYSICAL_JOINTS}")
    contact = contact_series(bag.messages.get(T_CONTACT, []))
    walker = walker_series(bag.messages.get(T_WALKER, []))
    plan_msgs = tuple(m for _, m in sorted(bag.messages.get(T_PLAN, []), key=_log_time))
    command = command_series(bag.messages.get(T_COMMAND, []))
    return RunData(joints=joints, contact=contact, command=command, walker=walker,
                   plan_msgs=plan_msgs, chain=chain_states(joints, contact, walker),
                   problems=tuple(problems))


def stamp_ns(msg) -> int:
    """The header stamp of a message, in ns (sim time)."""
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def joint_series(entries) -> tuple[JointSeries | None, int]:
    """The joint states of ``entries`` ([(log_time_ns, JointState)]) and how many messages
    were dropped because they do not name all PHYSICAL_JOINTS (or their positions do not
    match the names)."""
    ns, msgs = _sorted_unique(entries)
    keep, pos, vel, has_vel = [], [], [], []
    for k, m in enumerate(msgs):
        names = list(m.name)
        if any(n not in names for n in PHYSICAL_JOINTS) or len(m.position) != len(names):
            continue
        keep.append(k)
        pos.append(_by_name(names, m.position, PHYSICAL_JOINTS))
        has_vel.append(len(m.velocity) == len(names))
        vel.append(_by_name(names, m.velocity, PHYSICAL_JOINTS) if has_vel[-1]
                   else np.full(len(PHYSICAL_JOINTS), math.nan))
    dropped = len(msgs) - len(keep)
    if not keep:
        return None, dropped
    return JointSeries(stamp_ns=ns[keep], time_s=ns[keep] * 1e-9, position_rad=np.array(pos),
                       velocity_rad_s=np.array(vel), has_velocity=np.array(has_vel)), dropped


def contact_series(entries) -> ContactSeries | None:
    """The contact states of ``entries`` ([(log_time_ns, ContactState)]); None if empty."""
    ns, msgs = _sorted_unique(entries)
    if not msgs:
        return None
    n_axes = len(GROUND_FORCE_AXES)
    force = np.array([list(m.ground_force)[:n_axes] if len(m.ground_force) >= n_axes
                      else [math.nan] * n_axes for m in msgs], float)
    return ContactSeries(stamp_ns=ns, time_s=ns * 1e-9,
                         stance_leg=tuple(str(m.stance_leg) for m in msgs),
                         step_index=np.array([int(m.step_index) for m in msgs]),
                         ground_force_n=force,
                         stance_foot_x_m=np.array([float(m.stance_foot_x_m) for m in msgs]),
                         fallen=np.array([bool(m.fallen) for m in msgs]),
                         fall_reason=tuple(str(m.fall_reason) for m in msgs))


def command_series(entries) -> CommandSeries | None:
    """The commands of ``entries`` ([(log_time_ns, JointCommand)]); None if empty."""
    ns, msgs = _sorted_unique(entries)
    if not msgs:
        return None
    effort = np.array([_by_name(list(m.joint_names), m.effort, ACTUATED_PHYSICAL) for m in msgs])
    impulse = np.array([_by_name(list(m.joint_names), m.switch_impulse, ACTUATED_PHYSICAL, 0.0)
                        if len(m.switch_impulse) else np.zeros(len(ACTUATED_PHYSICAL))
                        for m in msgs])
    return CommandSeries(stamp_ns=ns, time_s=ns * 1e-9, effort_nm=effort,
                         switch_impulse_nms=impulse,
                         step_index=np.array([int(m.step_index) for m in msgs]))


def walker_series(entries) -> WalkerSeries | None:
    """The walker states of ``entries`` ([(log_time_ns, WalkerState)]); None if empty."""
    ns, msgs = _sorted_unique(entries)
    if not msgs:
        return None

    def actuated(point, attr):
        return np.array([_by_name(list(m.joint_names), getattr(getattr(m, point), attr),
                                  ACTUATED_JOINTS) for m in msgs])

    return WalkerSeries(
        stamp_ns=ns, time_s=ns * 1e-9,
        reference_rad=actuated("reference", "positions"),
        position_rad=actuated("feedback", "positions"),
        velocity_rad_s=actuated("feedback", "velocities"),
        error_rad=actuated("error", "positions"),
        effort_nm=actuated("output", "effort"),
        phase=np.array([float(m.phase) for m in msgs]),
        step_index=np.array([int(m.step_index) for m in msgs]),
        stance_leg=tuple(str(m.stance_leg) for m in msgs),
        stride_m=np.array([float(m.stride_m) for m in msgs]),
        period_s=np.array([float(m.period_s) for m in msgs]),
        fallen=np.array([bool(m.fallen) for m in msgs]),
        mode=tuple(str(m.mode) for m in msgs), reason=tuple(str(m.reason) for m in msgs))


def chain_states(joints: JointSeries | None, contact: ContactSeries | None,
                 walker: WalkerSeries | None) -> ChainStates | None:
    """Chain q, qd of each joint-state sample, with the stance leg and foot x in force.

    None without joint states, or without contact and walker states (no stance leg)."""
    if joints is None:
        return None
    if contact is not None:
        k = at_or_before(contact.stamp_ns, joints.stamp_ns)
        legs = tuple(contact.stance_leg[i] if i >= 0 else None for i in k)
        foot_x_m = np.where(k >= 0, contact.stance_foot_x_m[np.maximum(k, 0)], math.nan)
    elif walker is not None:
        k = at_or_before(walker.stamp_ns, joints.stamp_ns)
        legs = tuple(walker.stance_leg[i] if i >= 0 else None for i in k)
        foot_x_m = np.full(len(k), math.nan)
    else:
        return None
    n_chain = len(CHAIN_JOINTS)
    q = np.full((len(legs), n_chain), math.nan)
    qd = np.full((len(legs), n_chain), math.nan)
    no_rates = np.zeros(len(PHYSICAL_JOINTS))     # a state without velocities: at rest
    for i, leg in enumerate(legs):
        if leg in LEGS:
            q[i] = physical_to_chain(joints.position_rad[i], leg)
            rates = joints.velocity_rad_s[i] if joints.has_velocity[i] else no_rates
            qd[i] = physical_to_chain(rates, leg)
    return ChainStates(stamp_ns=joints.stamp_ns, time_s=joints.time_s, q_rad=q, qd_rad_s=qd,
                       stance_leg=legs, stance_foot_x_m=foot_x_m)


def at_or_before(stamps_ns: np.ndarray, ns):
    """Index of the last of the sorted ``stamps_ns`` <= ``ns`` (-1: none): an int array for an
    array ``ns``, a numpy integer for one stamp."""
    return np.searchsorted(stamps_ns, ns, side="right") - 1


# ----------------------------------------------------------------------------- helpers
def _log_time(entry) -> int:
    return entry[0]


def _sorted_unique(entries):
    """(stamp_ns array, msgs) sorted by stamp, one message per stamp (the first: a re-sent
    lockstep state or command carries the same stamp and content)."""
    if not entries:
        return np.zeros(0, np.int64), []
    ns = np.array([stamp_ns(m) for _, m in entries], np.int64)
    order = np.argsort(ns, kind="stable")
    ns, msgs = ns[order], [entries[i][1] for i in order]
    keep = np.concatenate([[True], np.diff(ns) != 0])
    return ns[keep], [m for m, k in zip(msgs, keep, strict=True) if k]


def _by_name(names, values, wanted, default=math.nan) -> np.ndarray:
    """``values`` (parallel to ``names``) in the order of ``wanted``; ``default`` for a name
    not given, and for all when the lengths differ."""
    values = list(values)
    if len(values) != len(names):
        return np.full(len(wanted), default)
    index = {n: i for i, n in enumerate(names)}
    return np.array([float(values[index[n]]) if n in index else default for n in wanted])
