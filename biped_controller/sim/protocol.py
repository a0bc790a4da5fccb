"""The plant protocol: what every engine (:mod:`.plant`, the exact hybrid model;
:mod:`.mujoco_engine`, MuJoCo) offers the closed loop, the plant node and the benchmarks, and the
records they share (:class:`PlantEvent`, :class:`SensorState`).

An engine is made by :func:`biped_controller.sim.engines.make_plant` from a
:class:`~.config.PlantConfig` (``engine``). Its state is read in the chain coordinates of the
current stance leg (``q``, ``qd``: rooted at the stance foot, which is at world
``(stance_foot_x, 0)``); commands are the four actuated chain torques and the joint impulses
of the coming heel strike, in the same labels. The sensors are free functions of
:meth:`PlantEngine.sensor_state` (:mod:`.sensors`), the fall reasons one list
(:data:`FALL_REASONS`, classified in :mod:`.falls`).
"""
from __future__ import annotations

import collections
from dataclasses import dataclass
from typing import Optional, Protocol

import numpy as np

from biped_planner.model.dynamics import BipedModel
from biped_planner.model.joints import other_leg
from biped_planner.model.params import RobotParams, load_robot

from .config import PlantConfig
from .falls import fall_thresholds

__all__ = ["PlantEngine", "PlantBase", "PlantEvent", "SensorState", "FALL_REASONS",
           "EVENTS_KEPT"]

#: Every reason string a fall can carry (either engine).
FALL_REASONS = ("hip too low", "torso on the ground", "knee on the ground", "stance foot lifting",
                "stance foot slipping", "slip at heel strike",
                "trailing foot pushed into the ground", "slip at push", "solver divergence")

#: How many of its latest events a plant keeps in ``events`` (a heel strike's is ~1.5 kB with
#: its states: a walk of any length holds at most ~1.5 MB of them).
EVENTS_KEPT = 1000


@dataclass
class PlantEvent:
    """Something that happened inside advance().

    kind: ``"heel_strike"``, ``"push"`` or ``"fall"``. For a heel strike, ``stance_leg`` and
    ``step_index`` are the new ones, ``q_minus``/``qd_minus`` the pre-impact state (old labels;
    MuJoCo: at the new foot's first contact), ``q_plus``/``qd_plus`` the relabelled post-impact
    state (MuJoCo: when the strike is reported, the contact settled), ``joint_impulse_nms`` the
    joint impulses applied in the impact (old labels; zeros when spread), and
    ``pulse_torque_nm`` the torque pulse (new labels) delivered for ``pulse_duration_s``
    afterwards when impulse_spread_s > 0. ``ground_impulse_ns`` is the impulse of the ground on
    the (new) stance foot [x, z]; ``trailing_impulse_ns`` the one on the old stance foot (a
    double impact; MuJoCo: over the contact's settling); for a push, the base reaction impulse
    (and q/qd minus/plus the state just before/after the push).
    """

    kind: str
    time_s: float
    step_index: int
    stance_leg: str
    reason: str = ""
    ground_impulse_ns: Optional[np.ndarray] = None
    trailing_foot_velocity_mps: Optional[np.ndarray] = None
    joint_impulse_nms: Optional[np.ndarray] = None
    commanded_joint_impulse_nms: Optional[np.ndarray] = None
    pulse_torque_nm: Optional[np.ndarray] = None
    pulse_duration_s: float = 0.0
    q_minus: Optional[np.ndarray] = None
    qd_minus: Optional[np.ndarray] = None
    q_plus: Optional[np.ndarray] = None
    qd_plus: Optional[np.ndarray] = None
    swing_foot_height_m: float = float("nan")
    push_impulse_ns: float = 0.0
    trailing_impulse_ns: Optional[np.ndarray] = None      # double impact: on the old stance foot
    #: heel strike: the step just ended's substeps (exact: RK4 substeps; MuJoCo: timesteps)
    #: whose torques met the effort limit (an ideal impulse in MuJoCo's 2-timestep pulse is
    #: beyond it and counts; the exact engine's impact map has no substeps)
    saturated_substeps: int = 0


@dataclass(frozen=True)
class SensorState:
    """What the sensors read, at one instant (SI; world x/z; angles about +y).

    ``q``, ``qd`` (5, chain, current stance leg), ``u_applied`` (4, the applied chain torques),
    ``points`` (2 x 6, :data:`~biped_planner.model.dynamics.POINT_NAMES`, relative to
    ``(stance_foot_x, 0)``), ``ground_force_n`` (force of the ground on the stance foot),
    ``in_contact`` (leg -> the foot touches the ground), ``torso_acceleration_mps2`` (the
    torso CoM's), ``swing_foot_velocity_mps``, ``gravity_mps2``.
    """

    t_s: float
    stance_leg: str
    step_index: int
    stance_foot_x: float
    q: np.ndarray
    qd: np.ndarray
    u_applied: np.ndarray
    points: np.ndarray
    ground_force_n: np.ndarray
    in_contact: dict
    torso_acceleration_mps2: np.ndarray
    swing_foot_velocity_mps: np.ndarray
    gravity_mps2: float


class PlantEngine(Protocol):
    """What an engine offers (see the module docstring). Attributes are read-only for callers."""

    config: PlantConfig
    params: RobotParams            # the true robot (mismatch factors applied)
    model: BipedModel              # the true robot's model (for plans and energies, not stepping)
    effort_limit_nm: float
    fall_thresholds: dict
    t: float
    q: np.ndarray
    qd: np.ndarray
    stance_leg: str
    step_index: int
    stance_foot_x: float
    fallen: bool
    fall_reason: str
    u_applied: np.ndarray
    events: "collections.deque[PlantEvent]"   # noqa: F821 - the latest EVENTS_KEPT

    def reset(self, q, qd, stance_leg: str = "left", t_s: float = 0.0) -> None:
        """Start from chain state (q, qd) with ``stance_leg`` on the ground at world x = 0."""

    def advance(self, u, du_switch, duration_s: float) -> list[PlantEvent]:
        """Integrate ``duration_s`` with torques ``u`` held (saturated), ``du_switch`` the joint
        impulses of a heel strike inside the call; returns the events in order. May end
        early at a heel strike (``stop_at_heel_strike``) and, MuJoCo, late by the strike's
        settling (at most ``ceil(5 solref[0] / timestep)`` timesteps)."""

    def sensor_state(self) -> SensorState:
        """The sensors' inputs at the current state."""

    def energy(self) -> float:
        """Total mechanical energy (J)."""


class PlantBase:
    """What both engines keep the same way: the walk's bookkeeping (stance leg, step count,
    clock, fall, foothold, events, the push's state), the torques' clip and a fall's event."""

    config: PlantConfig
    effort_limit_nm: float

    def _init_robot(self, config: PlantConfig | None, params: RobotParams | None):
        """The plant's config and its true robot: ``params`` (default: ``config.robot``) with
        the mismatch factors, its model, effort limit and fall thresholds (in the nominal
        robot's units)."""
        self.config = config if config is not None else PlantConfig()
        cfg = self.config
        base = params if params is not None else load_robot(cfg.robot)
        self.params = base.with_factors(cfg.mass_factors, cfg.inertia_factors)
        self.model = BipedModel(self.params)          # the TRUE model
        self.effort_limit_nm = float(self.params.effort_limit_nm)
        #: The fall thresholds in SI for this robot: hip, head, knee heights (m), joint rate.
        self.fall_thresholds = fall_thresholds(cfg, base)

    def _reset_walk(self, stance_leg: str, t_s: float):
        """The bookkeeping of a walk starting now on ``stance_leg`` at world x = 0."""
        other_leg(stance_leg)                           # validates
        self.stance_leg = stance_leg
        self.step_index = 0
        self.t = float(t_s)
        self.fallen = False
        self.fall_reason = ""
        self.stance_foot_x = 0.0
        self.u_applied = np.zeros(4)
        #: the latest EVENTS_KEPT events, oldest first (a long walk's memory stays bounded)
        self.events: collections.deque[PlantEvent] = collections.deque(maxlen=EVENTS_KEPT)
        self._push_done = self.config.push_time_s < 0 or self.config.push_impulse_ns == 0.0
        #: substeps whose torques met the effort limit: in all, and in the current step
        self.saturated_substeps = 0
        self.step_saturated_substeps = 0

    def _at_limit(self, u) -> bool:
        """True if any of the torques u (4, N m) meets the effort limit."""
        return bool(np.any(np.abs(u) >= self.effort_limit_nm * (1.0 - 1e-9)))

    def _count_saturated(self, u, n: int = 1):
        """Count n substeps with torques u (4, N m) if any meets the effort limit."""
        if self._at_limit(u):
            self._add_saturated(n)

    def _add_saturated(self, n: int):
        """n more substeps at the effort limit, in all and in the current step."""
        self.saturated_substeps += n
        self.step_saturated_substeps += n

    def _end_step_count(self) -> int:
        """The current step's saturated substeps, the count restarted (at a heel strike)."""
        n, self.step_saturated_substeps = self.step_saturated_substeps, 0
        return n

    def saturate(self, u) -> np.ndarray:
        """Torques clipped to the effort limit (both signs)."""
        lim = self.effort_limit_nm
        return np.minimum(np.maximum(np.asarray(u, dtype=float).reshape(4), -lim), lim)

    def _fall(self, reason: str, **extra) -> PlantEvent:
        """Fallen now, for ``reason`` (one of FALL_REASONS): the fall's event."""
        self.fallen = True
        self.fall_reason = reason
        return PlantEvent("fall", self.t, self.step_index, self.stance_leg, reason=reason, **extra)
