"""The run data: the time series of one bag's topics, and the chain states derived from them.

:func:`run_data` streams the messages of a :class:`~.read.BagData` (one at a time, none
kept but the few plans) into one series per topic, then derives :func:`chain_states`. Each
message becomes a row of per-topic columns as it arrives (``array.array`` of numbers, lists of
shared strings): memory grows by the values a message carries, not by its decoded object
(a 200-step demo bag: about half a million messages). The same per-topic functions take lists
of messages (:func:`joint_series`, :func:`contact_series`, :func:`command_series`,
:func:`walker_series`). The results are plain frozen dataclasses of numpy arrays (strings:
tuples of shared ``str``): they are not changed afterwards, and every metric and figure reads
them.

Conventions:

* Times are header stamps, i.e. sim time: ``stamp_ns`` (int64, ns) and ``time_s``
  (``stamp_ns * 1e-9``, s). Every series is sorted by stamp and keeps one message per stamp
  (the first: a lockstep state or command re-sent carries the same stamp and content).
* Joints: the joint states and the commands are in physical joints (``left_*`` / ``right_*``:
  :data:`~biped_planner.model.joints.PHYSICAL_JOINTS`, the actuated ones in
  :data:`~biped_planner.model.joints.ACTUATED_PHYSICAL` order), read from the messages by the
  robot's wire names and signs (a :class:`~biped_planner.model.joints.JointNaming`: a URDF
  robot's own, e.g. ``l_knee_pitch`` about -y; by default the project's); the walker state and the
  chain states are in chain joints, rooted at the stance foot
  (:data:`~biped_planner.model.joints.CHAIN_JOINTS`, the actuated ones in
  :data:`~biped_planner.model.joints.ACTUATED_JOINTS` order). The stance leg in force maps one
  to the other (:mod:`biped_planner.model.joints`).
* Units: rad, rad/s, N m (efforts), N m s (impulses), N, m. Values are matched to joints by
  name; NaN marks a value a message lacks (a joint not named, an array of the wrong length).
* A series is None when its topic has no decodable message (the joint states also when no
  message names all six physical joints, by the robot's wire names).
"""
from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

import numpy as np

from biped_planner.model.joints import (
    ACTUATED_JOINTS,
    CHAIN_JOINTS,
    LEGS,
    PHYSICAL_JOINTS,
    JointNaming,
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
    #: (N, 4) the torques demanded before the effort-limit clip (``demanded_effort``, N m);
    #: NaN where the message has none (a bag recorded before the field existed)
    demanded_effort_nm: np.ndarray
    #: (N,) the step's control periods so far whose demand exceeded the effort limit
    #: (``saturated_periods``); NaN where the demand is not recorded
    saturated_periods: np.ndarray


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
    #: the decoded ``/biped/gait_plan`` messages (GaitPlan fields), in log-time order: the only
    #: messages kept (one per plan, not one per control tick)
    plan_msgs: tuple
    #: None: no joint states, or neither contact nor walker states for the stance leg
    chain: ChainStates | None
    #: what building the series found wrong with the messages (dropped messages), one line each
    problems: tuple = ()


def run_data(bag: BagData, joints: JointNaming | None = None) -> RunData:
    """The run data of a bag: its messages streamed (:meth:`~.read.BagData.messages`, one at a
    time) into one series per topic, and the chain states. No message is kept but the plans:
    each is reduced to its row of the arrays as it arrives. ``joints``: the robot's joint names
    and signs in the joint states and commands (None: the project's)."""
    joints = joints if joints is not None else JointNaming()
    builders = {T_JOINTS: _JointBuilder(joints), T_CONTACT: _ContactBuilder(),
                T_COMMAND: _CommandBuilder(joints), T_WALKER: _WalkerBuilder()}
    plans = []
    for topic, log_time_ns, msg in bag.messages():
        builder = builders.get(topic)
        if builder is not None:
            builder.add(msg)
        elif topic == T_PLAN:
            plans.append((log_time_ns, msg))
    return _run_data(builders, plans)


def joint_series(entries, joints: JointNaming | None = None) -> tuple[JointSeries | None, int]:
    """The joint states of ``entries`` ([(log_time_ns, JointState)]) and how many messages
    were dropped because they do not name all six joints (``joints``' names; None: the
    project's PHYSICAL_JOINTS), or their positions do not match the names."""
    return _built(_JointBuilder(joints or JointNaming()), entries).series()


def contact_series(entries) -> ContactSeries | None:
    """The contact states of ``entries`` ([(log_time_ns, ContactState)]); None if empty."""
    return _built(_ContactBuilder(), entries).series()


def command_series(entries, joints: JointNaming | None = None) -> CommandSeries | None:
    """The commands of ``entries`` ([(log_time_ns, JointCommand)]), read with ``joints``
    (None: the project's names); None if empty."""
    return _built(_CommandBuilder(joints or JointNaming()), entries).series()


def walker_series(entries) -> WalkerSeries | None:
    """The walker states of ``entries`` ([(log_time_ns, WalkerState)]); None if empty."""
    return _built(_WalkerBuilder(), entries).series()


def stamp_ns(msg) -> int:
    """The header stamp of a message, in ns (sim time)."""
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


# ----------------------------------------------------------------------------- builders
def _run_data(builders: dict, plans: list) -> RunData:
    """The RunData of filled builders; each builder is dropped once its series is built (its
    columns and the series' arrays are the same size: not all of both at once)."""
    builder = builders.pop(T_JOINTS)
    joints, dropped = builder.series()
    problems = []
    if dropped:
        problems.append(f"{T_JOINTS}: {dropped} message(s) without the joints "
                        f"{builder.joints.names}")
    contact = builders.pop(T_CONTACT).series()
    walker = builders.pop(T_WALKER).series()
    plan_msgs = tuple(m for _, m in sorted(plans, key=_log_time))
    command = builders.pop(T_COMMAND).series()
    return RunData(joints=joints, contact=contact, command=command, walker=walker,
                   plan_msgs=plan_msgs, chain=chain_states(joints, contact, walker),
                   problems=tuple(problems))


def _built(builder, entries):
    for _, msg in entries:
        builder.add(msg)
    return builder


class _Builder:
    """The columns of one topic, appended one message at a time (``add``), then sorted by
    stamp with one row per stamp (``series``).

    Numbers go to ``array.array`` columns (8 bytes a value, no Python object per value);
    strings to lists of shared strings (one object per distinct text, not per message)."""

    #: column -> (array typecode, values per row)
    COLUMNS: dict = {}
    #: the columns of strings
    TEXT: tuple = ()

    def __init__(self):
        self.stamp_ns = array("q")
        self.columns = {name: array(code) for name, (code, _) in self.COLUMNS.items()}
        self.text = {name: [] for name in self.TEXT}
        self._strings: dict = {}

    def row(self, msg, **values) -> None:
        """Append the message's stamp and its values (numbers, sequences of numbers, str)."""
        self.stamp_ns.append(stamp_ns(msg))
        for name, value in values.items():
            if name in self.text:
                value = str(value)
                self.text[name].append(self._strings.setdefault(value, value))
            elif self.COLUMNS[name][1] == 1:
                self.columns[name].append(value)
            else:
                self.columns[name].extend(value)

    def rows(self) -> np.ndarray | None:
        """The rows to keep, sorted by stamp, the first of each stamp (a re-sent lockstep state
        or command carries the same stamp and content); None: no message."""
        ns = np.frombuffer(self.stamp_ns, np.int64)
        if not len(ns):
            return None
        order = np.argsort(ns, kind="stable")
        keep = np.concatenate([[True], np.diff(ns[order]) != 0])
        return order[keep]

    def column(self, name, rows) -> np.ndarray:
        """Column ``name`` at ``rows``: (n,) or (n, width), its dtype from the typecode."""
        code, width = self.COLUMNS[name]
        values = np.frombuffer(self.columns[name], _DTYPES[code])
        if width != 1:
            values = values.reshape(-1, width)
        return values[rows]

    def texts(self, name, rows) -> tuple:
        """String column ``name`` at ``rows``."""
        col = self.text[name]
        return tuple(col[i] for i in rows)

    def stamps(self, rows) -> dict:
        """``stamp_ns`` and ``time_s`` of ``rows``."""
        ns = np.frombuffer(self.stamp_ns, np.int64)[rows]
        return {"stamp_ns": ns, "time_s": ns * 1e-9}


_DTYPES = {"q": np.int64, "d": np.float64, "b": np.bool_}
_N_PHYSICAL, _N_ACTUATED, _N_FORCE = len(PHYSICAL_JOINTS), len(ACTUATED_JOINTS), 2


class _JointBuilder(_Builder):
    COLUMNS = {"valid": ("b", 1), "position_rad": ("d", _N_PHYSICAL),
               "velocity_rad_s": ("d", _N_PHYSICAL), "has_velocity": ("b", 1)}
    _NONE = [math.nan] * _N_PHYSICAL

    def __init__(self, joints: JointNaming):
        super().__init__()
        self.joints = joints

    def add(self, m) -> None:
        names = list(m.name)
        valid = self.joints.has_all(names) and len(m.position) == len(names)
        has_vel = valid and len(m.velocity) == len(names)
        self.row(m, valid=valid,
                 position_rad=self.joints.lookup(names, m.position) if valid else self._NONE,
                 velocity_rad_s=self.joints.lookup(names, m.velocity) if has_vel
                 else self._NONE,
                 has_velocity=has_vel)

    def series(self) -> tuple[JointSeries | None, int]:
        rows = self.rows()
        if rows is None:
            return None, 0
        keep = rows[self.column("valid", rows)]
        dropped = len(rows) - len(keep)
        if not len(keep):
            return None, dropped
        return JointSeries(**self.stamps(keep), position_rad=self.column("position_rad", keep),
                           velocity_rad_s=self.column("velocity_rad_s", keep),
                           has_velocity=self.column("has_velocity", keep)), dropped


class _ContactBuilder(_Builder):
    COLUMNS = {"step_index": ("q", 1), "ground_force_n": ("d", _N_FORCE),
               "stance_foot_x_m": ("d", 1), "fallen": ("b", 1)}
    TEXT = ("stance_leg", "fall_reason")

    def add(self, m) -> None:
        force = list(m.ground_force)
        self.row(m, stance_leg=m.stance_leg, step_index=int(m.step_index),
                 ground_force_n=[float(x) for x in force[:_N_FORCE]] if len(force) >= _N_FORCE
                 else [math.nan] * _N_FORCE,
                 stance_foot_x_m=float(m.stance_foot_x_m), fallen=bool(m.fallen),
                 fall_reason=m.fall_reason)

    def series(self) -> ContactSeries | None:
        rows = self.rows()
        if rows is None:
            return None
        return ContactSeries(**self.stamps(rows), stance_leg=self.texts("stance_leg", rows),
                             step_index=self.column("step_index", rows),
                             ground_force_n=self.column("ground_force_n", rows),
                             stance_foot_x_m=self.column("stance_foot_x_m", rows),
                             fallen=self.column("fallen", rows),
                             fall_reason=self.texts("fall_reason", rows))


class _CommandBuilder(_Builder):
    COLUMNS = {"effort_nm": ("d", _N_ACTUATED), "switch_impulse_nms": ("d", _N_ACTUATED),
               "step_index": ("q", 1)}
    _NO_IMPULSE = [0.0] * _N_ACTUATED

    def __init__(self, joints: JointNaming):
        super().__init__()
        self.joints = joints

    def add(self, m) -> None:
        names = list(m.joint_names)
        lookup = self.joints.lookup
        self.row(m, effort_nm=lookup(names, m.effort, actuated=True),
                 switch_impulse_nms=lookup(names, m.switch_impulse, actuated=True, default=0.0)
                 if len(m.switch_impulse) else self._NO_IMPULSE,
                 step_index=int(m.step_index))

    def series(self) -> CommandSeries | None:
        rows = self.rows()
        if rows is None:
            return None
        return CommandSeries(**self.stamps(rows), effort_nm=self.column("effort_nm", rows),
                             switch_impulse_nms=self.column("switch_impulse_nms", rows),
                             step_index=self.column("step_index", rows))


class _WalkerBuilder(_Builder):
    _ACTUATED = {"reference_rad": ("reference", "positions"),
                 "position_rad": ("feedback", "positions"),
                 "velocity_rad_s": ("feedback", "velocities"),
                 "error_rad": ("error", "positions"), "effort_nm": ("output", "effort")}
    COLUMNS = {**{name: ("d", _N_ACTUATED) for name in _ACTUATED}, "phase": ("d", 1),
               "step_index": ("q", 1), "stride_m": ("d", 1), "period_s": ("d", 1),
               "fallen": ("b", 1), "demanded_effort_nm": ("d", _N_ACTUATED),
               "saturated_periods": ("d", 1)}
    TEXT = ("stance_leg", "mode", "reason")

    def add(self, m) -> None:
        names = list(m.joint_names)
        # absent from a bag recorded before the fields existed (its schema has none)
        demand = _by_name(names, getattr(m, "demanded_effort", ()), ACTUATED_JOINTS)
        recorded = not all(math.isnan(x) for x in demand)
        self.row(m, **{name: _by_name(names, getattr(getattr(m, point), attr), ACTUATED_JOINTS)
                       for name, (point, attr) in self._ACTUATED.items()},
                 phase=float(m.phase), step_index=int(m.step_index), stance_leg=m.stance_leg,
                 stride_m=float(m.stride_m), period_s=float(m.period_s), fallen=bool(m.fallen),
                 mode=m.mode, reason=m.reason, demanded_effort_nm=demand,
                 saturated_periods=float(getattr(m, "saturated_periods", 0)) if recorded
                 else math.nan)

    def series(self) -> WalkerSeries | None:
        rows = self.rows()
        if rows is None:
            return None
        return WalkerSeries(
            **self.stamps(rows), **{name: self.column(name, rows) for name in self._ACTUATED},
            phase=self.column("phase", rows), step_index=self.column("step_index", rows),
            stance_leg=self.texts("stance_leg", rows), stride_m=self.column("stride_m", rows),
            period_s=self.column("period_s", rows), fallen=self.column("fallen", rows),
            mode=self.texts("mode", rows), reason=self.texts("reason", rows),
            demanded_effort_nm=self.column("demanded_effort_nm", rows),
            saturated_periods=self.column("saturated_periods", rows))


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


def _by_name(names, values, wanted, default=math.nan) -> list:
    """``values`` (parallel to ``names``) in the order of ``wanted``, as floats; ``default``
    for a name not given, and for all when the lengths differ."""
    values = list(values)
    if len(values) != len(names):
        return [default] * len(wanted)
    index = {n: i for i, n in enumerate(names)}
    return [float(values[index[n]]) if n in index else default for n in wanted]
