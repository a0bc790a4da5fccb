"""The MuJoCo plant: the robot of :mod:`.mjcf` advanced by ``mj_step`` alone (no BipedModel
dynamics, no impact map in its loop), behind the plant protocol (:mod:`.protocol`).

Each timestep is ``mj_step1`` (positions, velocities, collisions), the checks below on that
state, the torques, then ``mj_step2`` (forces, integration). The commanded torques go to the
motors (``ctrl``, clipped by ``ctrlrange`` = the effort limit); the joint impulses of a heel
strike go to ``qfrc_applied`` as an unlimited torque pulse du / (n h) over the first
n = ``mujoco_impulse_steps`` timesteps of the new foot's contact (with ``impulse_spread_s`` >
0: du / T over T, added to the commanded torques and clipped to the limit, as the exact
engine's spread impulses).

Heel strike: the swing foot's first contact with the floor ahead of the stance foot starts
it (the pre-impact state is recorded); it is reported, the legs relabelled and the stance
foot moved, once the new foot's normal velocity is >= -``mujoco_strike_settle_mps`` or after
ceil(5 solref[0] / h) timesteps (solref[0] as MuJoCo uses it: at least 2 h). The controller is
told then, after the impact has resolved (told mid-impact, it saturates and falls). So an
advance that meets a strike ends at the report (``stop_at_heel_strike``), possibly a few
timesteps after the requested duration.

Falls: a knee or torso geom touching the floor; the pose's thresholds and the joint rates as in
the exact engine (:func:`.falls.fall_reason`); the stance foot risen more than
``mujoco_lift_tolerance_m`` ("stance foot lifting") or slid more than
``mujoco_slip_tolerance_m`` since its touchdown ("stance foot slipping"). A push is a
horizontal force P / h on the torso's CoM for one timestep.

State in chain coordinates: MuJoCo's qpos is (root_x, root_z, root_pitch, left_hip, left_knee,
right_hip, right_knee) with the torso at the root. The chain angles of a stance leg are a
linear map of the last five (:func:`chain_map`), the stance foot's world position is its site's.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from biped_planner import checks
from biped_planner.model.joints import (
    LEGS,
    actuated_to_chain,
    actuated_to_physical,
    other_leg,
    physical_matrix,
)
from biped_planner.model.params import RobotParams

from . import mjcf
from .config import PlantConfig, mujoco_timesteps
from .falls import fall_reason
from .protocol import PlantBase, PlantEvent, SensorState

__all__ = ["MujocoPlant", "chain_map"]

_ROWS = [0, 1, 3, 4]            # physical_matrix rows of left_hip, left_knee, right_hip, right_knee
#: What the fast path saves to step back (MuJoCo's whole integration state).
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def chain_map(stance_leg: str) -> np.ndarray:
    """G (5 x 5): MuJoCo's (root_pitch, left_hip, left_knee, right_hip, right_knee) = G q for
    chain angles q of ``stance_leg`` (rates alike). root_pitch is the torso's absolute pitch
    q1 + q2 + q3; the hips and knees are the physical joints
    (:mod:`~biped_planner.model.joints`)."""
    return np.vstack([[1.0, 1.0, 1.0, 0.0, 0.0], physical_matrix(stance_leg)[_ROWS]])


_G = {leg: chain_map(leg) for leg in LEGS}
_G_INV = {leg: np.linalg.inv(g) for leg, g in _G.items()}


class MujocoPlant(PlantBase):
    """The simulated biped in MuJoCo (see the module docstring)."""

    #: Take a quiet control period in one mj_step call (:meth:`_fast_block`); False: always
    #: one timestep at a time (the same walk: test/test_mujoco_engine.py).
    fast_path: bool = True
    #: The fast path needs the swing foot this far above the floor (m).
    fast_path_clearance_m: float = 1e-3

    def __init__(self, config: PlantConfig | None = None, params: RobotParams | None = None):
        self._init_robot(config, params)     # self.model: plans and checks, never stepping
        cfg = self.config
        self.mjcf = mjcf.mjcf_xml(self.params, cfg)
        self.mj = mujoco.MjModel.from_xml_string(self.mjcf)
        self.data = mujoco.MjData(self.mj)
        m = self.mj
        h = float(m.opt.timestep)
        self.timestep_s = h
        gid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
        sid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)  # noqa: E731
        self._floor = gid(mjcf.FLOOR)
        self._foot_geom = {leg: gid(mjcf.FOOT_GEOMS[leg]) for leg in LEGS}
        self._fall_geoms = {gid(mjcf.KNEE_GEOMS[leg]): "knee on the ground" for leg in LEGS}
        self._fall_geoms[gid(mjcf.TORSO_GEOM)] = "torso on the ground"
        self._site = {name: sid(name) for name in mjcf.SITES}
        self._torso_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso")
        # solref[0] as MuJoCo uses it (raised to 2 timesteps): the strike's settling bound
        tc = max(float(cfg.mujoco_solref[0]), 2.0 * h)
        self.settle_steps = int(math.ceil(5.0 * tc / h - 1e-9))
        th = self.fall_thresholds
        # the hot path's pose check: these sites' heights against these minima
        self._pose_sites = np.array([self._site[n] for n in ("hip", "head", "left_knee",
                                                               "right_knee")])
        self._pose_min = np.array([th["hip_min_height_m"], th["head_min_height_m"],
                                   th["knee_min_height_m"], th["knee_min_height_m"]])
        self._rate_max = th["max_joint_rate_radps"]
        self._jac = np.zeros((3, m.nv))
        self._saved = np.zeros(mujoco.mj_stateSize(m, _STATE))
        self._force6 = np.zeros(6)
        self._acc6 = np.zeros(6)
        self.reset(np.zeros(5), np.zeros(5))

    # ------------------------------------------------------------------ state
    def reset(self, q, qd, stance_leg: str = "left", t_s: float = 0.0):
        """Start from chain state (q, qd) with ``stance_leg`` on the ground at world x = 0."""
        other_leg(stance_leg)
        q = np.asarray(q, float).reshape(5)
        qd = np.asarray(qd, float).reshape(5)
        m, d = self.mj, self.data
        mujoco.mj_resetData(m, d)
        G = _G[stance_leg]
        d.qpos[2:7] = G @ q
        d.qvel[2:7] = G @ qd
        mujoco.mj_kinematics(m, d)
        foot = d.site_xpos[self._site[f"{stance_leg}_foot"]]
        d.qpos[0], d.qpos[1] = -foot[0], -foot[2]        # the stance foot at (0, 0)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, self._jac, None, self._site[f"{stance_leg}_foot"])
        # root velocity that keeps the stance foot at rest (the slides' columns are identity)
        d.qvel[0:2] = -(self._jac[[0, 2], 2:] @ d.qvel[2:])
        d.time = float(t_s)
        self._t0, self._steps = float(t_s), 0
        self._reset_walk(stance_leg, t_s)
        self._touchdown_x = 0.0
        self._tau = np.zeros(4)                  # the motors' torques (physical, JOINTS order)
        self._strike = None                      # a heel strike in progress (dict)
        self._pulse = np.zeros(4)                # physical, added to qfrc_applied
        self._pulse_steps = 0
        self._pulse_limited = False
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        self._read_state()

    def _read_state(self):
        """q, qd of the current stance leg from MuJoCo's qpos/qvel."""
        Gi = _G_INV[self.stance_leg]
        self.q = Gi @ self.data.qpos[2:7]
        self.qd = Gi @ self.data.qvel[2:7]

    def _foot(self, leg: str) -> np.ndarray:
        return self.data.site_xpos[self._site[f"{leg}_foot"]]

    def _site_velocity(self, name: str) -> np.ndarray:
        """World linear velocity (x, z) of a site (after mj_step1 / mj_forward)."""
        mujoco.mj_jacSite(self.mj, self.data, self._jac, None, self._site[name])
        v = self._jac @ self.data.qvel
        return np.array([v[0], v[2]])

    # ------------------------------------------------------------------ stepping
    def advance(self, u, du_switch, duration_s: float) -> list[PlantEvent]:
        """Integrate ``duration_s`` with the torques ``u`` (4, chain labels of the stance leg at
        the call's start) held on their motors, ``du_switch`` (4, N m s, the same labels) the
        joint impulses of a heel strike in this call. Returns the events in order; once fallen,
        does nothing. See the module docstring for strikes, falls and pushes."""
        if self.fallen:
            return []
        duration_s = checks.number("duration_s", duration_s, ge=0)
        u_cmd = self.saturate(u)
        du = np.zeros(4) if du_switch is None else np.asarray(du_switch, float).reshape(4)
        m, d, cfg = self.mj, self.data, self.config
        h = self.timestep_s
        self._tau = actuated_to_physical(u_cmd, self.stance_leg)
        du_phys = actuated_to_physical(du, self.stance_leg)
        d.ctrl[:] = self._tau
        tau_at_limit = self._at_limit(self._tau)         # held over the call: tested once
        n = mujoco_timesteps(cfg, duration_s)
        out: list[PlantEvent] = []
        k = n if n and self._fast_block(n) else 0
        while k < n or self._strike is not None:
            mujoco.mj_step1(m, d)
            t = self.t
            if not self._push_done and cfg.push_time_s <= t + 0.5 * h:
                out.append(self._start_push())
            fall = self._check(du, du_phys)
            if fall is not None:
                out.append(fall)
                break
            if self._pulse_steps > 0:
                self._pulse_steps -= 1
                pulse = self._pulse
                if self._pulse_limited:      # a spread impulse: within the motors' limit
                    pulse = self.saturate(self._tau + pulse) - self._tau
                d.qfrc_applied[3:7] = pulse
                self._count_saturated(self._tau + pulse)
            else:
                d.qfrc_applied[3:7] = 0.0
                if tau_at_limit:
                    self._add_saturated(1)
            mujoco.mj_step2(m, d)
            d.xfrc_applied[self._torso_body, 0] = 0.0       # a push lasts one timestep
            k += 1
            self._steps += 1
            self.t = self._t0 + self._steps * h          # no drift of the clock
            if self._strike is not None:
                ev = self._settle()
                if ev is not None:
                    out.append(ev)
                    du, du_phys = np.zeros(4), np.zeros(4)      # spent
                    if cfg.stop_at_heel_strike:
                        break
        mujoco.mj_forward(m, d)
        self._read_state()
        self.u_applied = actuated_to_chain(self._tau, self.stance_leg)
        if not self.fallen:
            reason = self._contact_fall() or self._pose_fall()
            if reason:
                out.append(self._fall(reason))
        self.events.extend(out)
        return out

    def _fast_block(self, n: int) -> bool:
        """The fast path: the n timesteps of a period in one ``mj_step`` call when nothing can
        happen inside it: no strike in progress, no impulse pulse, no push due, and the swing
        foot at least :attr:`fast_path_clearance_m` above the floor at the start and at the end
        (an event needs the foot on the floor, and to dip there and back within one period it
        would need thousands of m/s^2). If the end fails that, the state is put back and the
        caller steps one timestep at a time. Falls are then checked at the period's end (the
        caller's last check), not at each timestep. True when the n timesteps were taken."""
        cfg = self.config
        if (not self.fast_path or self._strike is not None or self._pulse_steps > 0
                or (not self._push_done
                    and cfg.push_time_s < self.t + (n + 0.5) * self.timestep_s)):
            return False
        swing_foot = self._site[f"{other_leg(self.stance_leg)}_foot"]
        clear = self.fast_path_clearance_m
        m, d = self.mj, self.data
        if d.site_xpos[swing_foot, 2] <= clear:
            return False
        mujoco.mj_getState(m, d, self._saved, _STATE)
        d.qfrc_applied[3:7] = 0.0
        mujoco.mj_step(m, d, n)
        mujoco.mj_kinematics(m, d)
        if d.site_xpos[swing_foot, 2] <= clear:
            mujoco.mj_setState(m, d, self._saved, _STATE)
            return False
        self._steps += n
        self.t = self._t0 + self._steps * self.timestep_s
        self._count_saturated(self._tau, n)           # (held over the block)
        return True

    def _contact_fall(self) -> str:
        """'knee on the ground' / 'torso on the ground' if such a geom touches the floor in
        the current contacts ('' if none)."""
        d = self.data
        for g1, g2 in d.contact.geom[:d.ncon]:
            other = g2 if g1 == self._floor else g1
            if other in self._fall_geoms:
                return self._fall_geoms[other]
        return ""

    def _check(self, du, du_phys):
        """After mj_step1: a fall, or the start of a heel strike (returns a fall event or
        None). The hot path: a few numpy reads per timestep, the reason named only on a fall."""
        d = self.data
        n = d.ncon
        if n:
            swing = other_leg(self.stance_leg)
            swing_geom = self._foot_geom[swing]
            for g1, g2 in d.contact.geom[:n]:
                other = g2 if g1 == self._floor else g1
                if other in self._fall_geoms:
                    self._read_state()
                    return self._fall(self._fall_geoms[other])
                if (other == swing_geom and self._strike is None
                        and self._foot(swing)[0] - self._foot(self.stance_leg)[0]
                        > self.config.strike_min_ahead_m):
                    self._start_strike(du, du_phys)
        x = d.site_xpos
        lo = self._pose_min
        if ((x[self._pose_sites, 2] < lo).any()
                or np.abs(_G_INV[self.stance_leg] @ d.qvel[2:7]).max() > self._rate_max
                or (self._strike is None and self._foot_moved())):
            self._read_state()
            reason = self._pose_fall()
            if reason:
                return self._fall(reason)
        return None

    def _foot_moved(self) -> bool:
        """The stance foot rose or slid beyond its tolerances."""
        foot = self._foot(self.stance_leg)
        cfg = self.config
        return (foot[2] > cfg.mujoco_lift_tolerance_m
                or abs(foot[0] - self._touchdown_x) > cfg.mujoco_slip_tolerance_m)

    def _pose_fall(self) -> str:
        """The fall reason of the current state ('' if none): the stance foot's lift and slide,
        the pose thresholds, the joint rates (q, qd read)."""
        if self._strike is None and self._foot_moved():
            foot = self._foot(self.stance_leg)
            return ("stance foot lifting" if foot[2] > self.config.mujoco_lift_tolerance_m
                    else "stance foot slipping")
        x = self.data.site_xpos
        s = self._site
        return fall_reason(self.fall_thresholds, self.qd, x[s["hip"], 2], x[s["head"], 2],
                           (x[s["left_knee"], 2], x[s["right_knee"], 2]))

    def _start_strike(self, du, du_phys):
        cfg = self.config
        swing = other_leg(self.stance_leg)
        self._read_state()
        self._strike = {"t_s": self.t, "steps": 0, "q_minus": self.q.copy(),
                        "qd_minus": self.qd.copy(), "du": du.copy(),
                        "height": float(self._foot(swing)[2]), "impulse": np.zeros(2),
                        "trailing": np.zeros(2)}
        if cfg.impulse_spread_s > 0:
            steps = max(1, int(round(cfg.impulse_spread_s / self.timestep_s)))
            self._pulse_limited = True
        else:
            steps = int(cfg.mujoco_impulse_steps)
            self._pulse_limited = False
        self._pulse = du_phys / (steps * self.timestep_s)
        self._pulse_steps = steps
        self._strike["pulse_s"] = steps * self.timestep_s

    def _settle(self):
        """After a timestep of a strike in progress: accumulate the feet's ground impulses;
        report the strike when settled (returns the event) or None."""
        st = self._strike
        st["steps"] += 1
        d, m = self.data, self.mj
        swing = other_leg(self.stance_leg)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        st["impulse"] += self.timestep_s * self._ground_force(swing)
        st["trailing"] += self.timestep_s * self._ground_force(self.stance_leg)
        vz = self._site_velocity(f"{swing}_foot")[1]
        if vz < -self.config.mujoco_strike_settle_mps and st["steps"] < self.settle_steps:
            return None
        self._strike = None
        old = self.stance_leg
        self.stance_leg = swing
        self.step_index += 1
        self.stance_foot_x = float(self._foot(swing)[0])
        self._touchdown_x = self.stance_foot_x
        self._read_state()
        T = st["pulse_s"] if self._pulse_limited else 0.0
        return PlantEvent(
            "heel_strike", self.t, self.step_index, self.stance_leg,
            ground_impulse_ns=st["impulse"].copy(), trailing_impulse_ns=st["trailing"].copy(),
            trailing_foot_velocity_mps=self._site_velocity(f"{old}_foot"),
            joint_impulse_nms=np.zeros(4) if self._pulse_limited else st["du"],
            commanded_joint_impulse_nms=st["du"], q_minus=st["q_minus"],
            qd_minus=st["qd_minus"], q_plus=self.q.copy(), qd_plus=self.qd.copy(),
            swing_foot_height_m=st["height"], saturated_substeps=self._end_step_count(),
            pulse_torque_nm=(self.saturate(actuated_to_chain(self._pulse, self.stance_leg))
                             if self._pulse_limited else None),
            pulse_duration_s=T)

    def _start_push(self) -> PlantEvent:
        self._push_done = True
        P = self.config.push_impulse_ns
        self.data.xfrc_applied[self._torso_body, 0] = P / self.timestep_s
        self._read_state()
        return PlantEvent("push", self.t, self.step_index, self.stance_leg, push_impulse_ns=P,
                          q_minus=self.q.copy(), qd_minus=self.qd.copy())

    # ------------------------------------------------------------------ sensors
    def _ground_force(self, leg: str) -> np.ndarray:
        """Force of the floor on a foot [x, z] (N), from the current contacts."""
        d, m = self.data, self.mj
        total = np.zeros(3)
        geom = self._foot_geom[leg]
        for i in range(d.ncon):
            c = d.contact[i]
            if geom not in (c.geom1, c.geom2):
                continue
            mujoco.mj_contactForce(m, d, i, self._force6)
            frame = c.frame.reshape(3, 3)             # rows: normal, tangents (geom1 -> geom2)
            f = frame.T @ self._force6[:3]            # on geom2, from geom1
            total += f if c.geom2 == geom else -f
        return np.array([total[0], total[2]])

    @property
    def ground_force(self) -> np.ndarray:
        """Force of the ground on the stance foot [x, z] (N) now."""
        return self._ground_force(self.stance_leg)

    def sensor_state(self) -> SensorState:
        """The sensors' inputs at the current state (after an advance: mj_forward's)."""
        d, m = self.data, self.mj
        x = d.site_xpos
        s = self._site
        stance, swing = self.stance_leg, other_leg(self.stance_leg)
        # POINT_NAMES' sites: stance foot, stance knee, hip, head, swing knee, swing foot
        sites = [s[n] for n in (f"{stance}_foot", f"{stance}_knee", "hip", "head",
                                f"{swing}_knee", f"{swing}_foot")]
        pts = x[sites][:, [0, 2]].T - np.array([[self.stance_foot_x], [0.0]])
        mujoco.mj_rnePostConstraint(m, d)            # cacc (mj_forward leaves it stale)
        mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_SITE, s["torso_com"],
                                     self._acc6, 0)
        g = self.params.gravity_mps2
        acc = np.array([self._acc6[3], self._acc6[5] - g])   # MuJoCo's includes -gravity
        feet = {leg: False for leg in LEGS}
        for g1, g2 in d.contact.geom[:d.ncon]:
            for leg in LEGS:
                if self._foot_geom[leg] in (g1, g2):
                    feet[leg] = True
        return SensorState(t_s=self.t, stance_leg=stance, step_index=self.step_index,
                           stance_foot_x=self.stance_foot_x, q=self.q.copy(), qd=self.qd.copy(),
                           u_applied=self.u_applied.copy(), points=pts,
                           ground_force_n=self._ground_force(stance), in_contact=feet,
                           torso_acceleration_mps2=acc,
                           swing_foot_velocity_mps=self._site_velocity(f"{swing}_foot"),
                           gravity_mps2=g)

    def energy(self) -> float:
        """Total mechanical energy of the current state (J), MuJoCo's own (kinetic +
        potential, the floor at z = 0 of the foot points)."""
        mujoco.mj_energyPos(self.mj, self.data)
        mujoco.mj_energyVel(self.mj, self.data)
        return float(self.data.energy[0] + self.data.energy[1])
