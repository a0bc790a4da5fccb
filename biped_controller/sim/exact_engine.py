"""The exact plant: the true five-link biped as the paper models it (the project's own rigid
hybrid model), integrated with RK4, with heel strikes (the impact map), a push, contact checks
and fall detection, behind the plant protocol (:mod:`.protocol`). Pure Python (numpy + the
project's CasADi model); a thin ROS node wraps it.

One-model rule: no dynamics is written here. The plant only calls the functions of
:class:`biped_planner.model.dynamics.BipedModel` (``rk4_step``, ``forward_dynamics``,
``ground_reaction``, ``points``, ``swing_foot_velocity``, ``impact_map``, ``mass_matrix``,
``torso_com_jacobian``, ``com_velocity``), some of them composed into fused CasADi functions
for speed. The plant's model is the *true* one, built from ``RobotParams.with_factors`` with
the mismatch factors of :class:`PlantConfig`; the controller keeps the nominal model.

Integration (``advance``): torques held over the call, RK4 substeps of ``internal_step_s``
(the last one shortened to end exactly at the requested duration). The substeps are evaluated
in blocks of ``block_substeps`` by ONE fused CasADi function (compiled to C when a compiler
is available) that also returns, at each substep end, the swing foot's position and vertical
velocity, the stance ground force, the heights of the hip, the knees and the head, and a flag
that is nonzero when anything happened (a swing-foot crossing or a fall condition). A block
whose flags are all zero is accepted as is; otherwise the first flagged substep is handled:
a heel strike is located inside it by the Illinois (regula falsi) method on a shortened RK4
step from the substep's start, to ``|z_swing| < guard_tolerance_m``.

Sign conventions (ROS): x forward, z up, angles and moments about +y,
``(r x F)_y = r_z F_x - r_x F_z``. The chain coordinates are rooted at the current stance
foot, which sits at ``(stance_foot_x, 0)`` in the world.
"""
from __future__ import annotations

import functools
import math
from typing import Optional

import casadi as ca
import numpy as np

from biped_planner import checks
from biped_planner.compiled import BufferedFunction
from biped_planner.model.dynamics import (
    ACTUATED_RELABEL,
    N_ROBOT,
    generic_functions,
)
from biped_planner.model.joints import other_leg
from biped_planner.model.params import RobotParams

from .config import PlantConfig
from .falls import fall_reason
from .protocol import PlantBase, PlantEvent, SensorState

__all__ = ["ExactPlant"]

# Inputs of the fused functions (block, probe, sensors): state and torques first; then the
# block's substep lengths and parameters, the probe's one step length.
_IN_Q, _IN_QD, _IN_U = slice(0, 5), slice(5, 10), slice(10, 14)
_IN_DT = 14
# Rows of the fused block's output (one column per substep end); the probe's output is the
# same first rows (state, then swing foot x, z, vz).
_Q, _QD = slice(0, 5), slice(5, 10)
_SWX, _SWZ, _SWVZ, _FX, _FZ, _HIPZ, _SKNZ, _WKNZ, _HEADZ, _FLAG, _CUM, _CHK = range(10, 22)
_NPAR = 5      # mu, then the fall thresholds in SI (Plant.fall_thresholds)


# ------------------------------------------------------------------------- fused functions
def _fused_block(n: int) -> ca.Function:
    """n RK4 substeps of the model with diagnostics at each substep end, for any robot.

    Input x = [q(5), qd(5), u(4), dt(n), mu, hip_min, head_min, knee_min, qd_max, robot
    (N_ROBOT: the true model's robot_vector, mismatch included)]; output
    Y (22 x n): rows q, qd, swing foot x, z, vz, ground force Fx, Fz, hip z, stance knee z,
    swing knee z, head z, flag (> 0 when a crossing or a fall condition holds at this substep),
    the cumulative flag (> 0 when any substep so far is flagged) and sum(q) + sum(qd) (not
    finite when the state is not).
    """
    x = ca.SX.sym("x", 14 + n + _NPAR + N_ROBOT)
    q, qd, u = x[_IN_Q], x[_IN_QD], x[_IN_U]
    dts = x[_IN_DT:_IN_DT + n]
    mu, hip_min, head_min, knee_min, qd_max = (x[_IN_DT + n + i] for i in range(_NPAR))
    model = _Bound(x[-N_ROBOT:])
    z_prev = model.points(q)[1, 5]
    cols = []
    cum = 0
    for k in range(n):
        q, qd = model.rk4_step(q, qd, u, dts[k])
        qdd = model.forward_dynamics(q, qd, u)
        force = model.ground_reaction(q, qd, qdd)
        pts = model.points(q)
        vz = model.swing_foot_velocity(q, qd)[1]
        z = pts[1, 5]
        cross = (z_prev > 0) * (z <= 0) * (vz < 0) * (pts[0, 5] > 0)
        fall = ((force[1] <= 0) + (ca.fabs(force[0]) > mu * force[1]) + (pts[1, 2] < hip_min)
                + (pts[1, 3] < head_min) + (pts[1, 1] < knee_min) + (pts[1, 4] < knee_min)
                + ca.sum1(ca.fabs(qd) > qd_max))
        flag = cross + fall
        cum = cum + flag
        cols.append(ca.vertcat(q, qd, pts[0, 5], z, vz, force, pts[1, 2], pts[1, 1], pts[1, 4],
                               pts[1, 3], flag, cum, ca.sum1(q) + ca.sum1(qd)))
        z_prev = z
    return ca.Function(f"plant_block{n}", [x], [ca.horzcat(*cols)], {"cse": True})


def _probe() -> ca.Function:
    """One RK4 step of length s: x = [q, qd, u, s, robot] -> [q(5), qd(5), swing x, z, vz]."""
    x = ca.SX.sym("x", 15 + N_ROBOT)
    model = _Bound(x[-N_ROBOT:])
    q, qd = model.rk4_step(x[_IN_Q], x[_IN_QD], x[_IN_U], x[_IN_DT])
    pts = model.points(q)
    vz = model.swing_foot_velocity(q, qd)[1]
    return ca.Function("plant_probe", [x], [ca.vertcat(q, qd, pts[0, 5], pts[1, 5], vz)],
                       {"cse": True})


def _sensors() -> ca.Function:
    """x = [q, qd, u, robot] -> [qdd(5), ground force(2), torso CoM acceleration(2),
    points(12, x/z per point), swing foot velocity(2)]."""
    x = ca.SX.sym("x", 14 + N_ROBOT)
    model = _Bound(x[-N_ROBOT:])
    q, qd, u = x[_IN_Q], x[_IN_QD], x[_IN_U]
    qdd = model.forward_dynamics(q, qd, u)
    force = model.ground_reaction(q, qd, qdd)
    jac = model.torso_com_jacobian(q)
    vel = ca.mtimes(jac, qd)
    acc = ca.mtimes(jac, qdd) + ca.mtimes(ca.jacobian(vel, q), qd)
    pts = model.points(q)
    return ca.Function("plant_sensors", [x], [ca.vertcat(qdd, force, acc, ca.vec(pts),
                                                          model.swing_foot_velocity(q, qd))],
                       {"cse": True})


class _Bound:
    """The generic model functions with a symbolic robot vector bound (for the fused
    functions above): ``_Bound(robot).points(q)`` is ``generic_functions()["points"](q,
    robot)``."""

    def __init__(self, robot):
        self._robot = robot

    def __getattr__(self, name):
        fn = generic_functions()[name]
        return lambda *args: fn(*args, self._robot)


@functools.lru_cache(maxsize=8)
def _plant_functions(n: int) -> tuple[ca.Function, ca.Function, ca.Function]:
    """The fused block of n substeps, the probe and the sensors (one set for every robot)."""
    return _fused_block(n), _probe(), _sensors()


@functools.lru_cache(maxsize=8)
def _compiled_plant_functions(n: int) -> tuple[ca.Function, ...] | None:
    """:func:`_plant_functions` as compiled C (once per process and n; None without a
    working compiler: the virtual machine is used)."""
    sx = _plant_functions(n)
    try:
        from biped_planner.compiled import compile_functions
        fns = compile_functions({f.name(): f for f in sx})
    except Exception:                               # no working compiler: keep the VM
        return None
    return None if fns is None else tuple(fns[f.name()] for f in sx)


def _col(y) -> np.ndarray:
    return np.asarray(y, dtype=float).reshape(-1)


class ExactPlant(PlantBase):
    """The simulated biped, exact engine. State: chain coordinates ``q``, ``qd`` of the current
    stance leg."""

    def __init__(self, config: PlantConfig | None = None, params: RobotParams | None = None):
        self._init_robot(config, params)
        cfg = self.config
        n = int(cfg.block_substeps)
        self._n = n
        self._block_sx, self._probe_sx, self._sensors_sx = _plant_functions(n)
        self._par = np.array([cfg.mu, *self.fall_thresholds.values()])
        self._use(self._block_sx, self._probe_sx, self._sensors_sx)
        self._compiled = None if cfg.compile else False
        self.reset(np.zeros(5), np.zeros(5))

    # ------------------------------------------------------------------ set-up
    @property
    def compiled(self) -> bool:
        """True once the fused functions run as compiled C."""
        return bool(self._compiled)

    def _ensure_compiled(self):
        if self._compiled is not None:
            return
        self._compiled = False
        fns = _compiled_plant_functions(self._n)
        if fns:
            self._use(*fns)
            self._compiled = True

    def _use(self, block: ca.Function, probe: ca.Function, sensors: ca.Function):
        self._block, self._probe, self._sensors = (BufferedFunction(block), BufferedFunction(probe),
                                                   BufferedFunction(sensors))
        self._block.x[_IN_DT + self._n:_IN_DT + self._n + _NPAR] = self._par
        for fn in (self._block, self._probe, self._sensors):
            fn.x[-N_ROBOT:] = self.model.robot          # the true robot, mismatch included
        self._sensor_key = self._sensor_cache = None    # _sensor_values' last answer

    def reset(self, q, qd, stance_leg: str = "left", t_s: float = 0.0):
        """Start from chain state (q, qd) with ``stance_leg`` on the ground at world x = 0."""
        self._reset_walk(stance_leg, t_s)
        self.q = np.asarray(q, dtype=float).reshape(5).copy()
        self.qd = np.asarray(qd, dtype=float).reshape(5).copy()
        self._pulse = np.zeros(4)
        self._pulse_end = -math.inf
        s = self._sensor_values(np.zeros(4))
        self._force_x, self._force_z = (float(v) for v in s["force"])
        self._swing_z = float(s["points"][1, 5])

    # ------------------------------------------------------------------ stepping
    @property
    def ground_force(self) -> np.ndarray:
        """Force of the ground on the stance foot [x, z] (N) at the last substep end."""
        return np.array([self._force_x, self._force_z])

    def advance(self, u, du_switch, duration_s: float) -> list[PlantEvent]:
        """Integrate for ``duration_s`` with torques ``u`` (4, saturated at the effort limit)
        held; ``du_switch`` (4, N m s) are the joint impulses applied at a heel strike inside
        this call. Both are in the chain labels of the stance leg at the call's start; after a
        strike inside the call the same physical motors keep their torques (relabelled, see
        :meth:`relabel_torques`). Returns the events (heel strikes, push, fall) in order.
        Once fallen, does nothing and returns []."""
        if self.fallen:
            return []
        self._ensure_compiled()
        u_cmd = self.saturate(u)
        du = np.zeros(4) if du_switch is None else np.asarray(du_switch, dtype=float).reshape(4)
        duration_s = checks.number("duration_s", duration_s, ge=0)
        t_end = self.t + duration_s
        eps = 1e-12
        out: list[PlantEvent] = []
        cfg = self.config
        while not self.fallen:
            if not self._push_done and cfg.push_time_s <= self.t + eps:
                out.extend(self._apply_push())
                continue
            if t_end - self.t <= eps:
                break
            seg_end = t_end
            if not self._push_done and cfg.push_time_s < seg_end:
                seg_end = cfg.push_time_s
            pulsing = self.t < self._pulse_end - eps
            if pulsing:
                seg_end = min(seg_end, self._pulse_end)
                u_app = self.saturate(u_cmd + self._pulse)
            else:
                u_app = u_cmd
            ev = self._segment(u_app, seg_end - self.t, du)
            if ev is None:
                self.t = seg_end                             # snap: no drift of the clock
                continue
            out.append(ev)
            if ev.kind == "heel_strike":
                if cfg.stop_at_heel_strike:
                    # the foot switch triggers a control update: the period ends here, at the
                    # strike, and the next command applies from this instant
                    self.events.extend(out)
                    return out
                # the torques stay on the same physical motors: relabel them to the new chain
                u_cmd = self.relabel_torques(u_cmd)
                du = np.zeros(4)                             # the impulses were spent
        if not self.fallen:
            self.t = t_end
        self.events.extend(out)
        return out

    def _segment(self, u: np.ndarray, T: float, du: np.ndarray) -> Optional[PlantEvent]:
        """Integrate T seconds with u held; stop at the first heel strike or fall."""
        h = self.config.internal_step_s
        n_sub = max(1, int(math.ceil(T / h - 1e-9)))
        dts = np.full(n_sub, h)
        dts[-1] = T - (n_sub - 1) * h
        t_seg = self.t
        ends = np.cumsum(dts).tolist()                    # substep end times from t_seg
        self.u_applied = u
        N = self._n
        blk_fn = self._block
        x = blk_fn.x
        x[_IN_U] = u
        for start in range(0, n_sub, N):
            stop = min(start + N, n_sub)
            m = stop - start
            x[_IN_Q] = self.q
            x[_IN_QD] = self.qd
            x[_IN_DT:_IN_DT + m] = dts[start:stop]
            if m < N:
                x[_IN_DT + m:_IN_DT + N] = 0.0        # padded substeps: dt = 0, no change
            Y = blk_fn.call()
            j = m - 1
            chk = Y[_CHK, j]
            if Y[_CUM, j] == 0.0 and chk - chk == 0.0:    # nothing happened, state finite
                self._count_saturated(u, m)
                self.q = Y[_Q, j].copy()
                self.qd = Y[_QD, j].copy()
                self.t = t_seg + ends[stop - 1]
                self._force_x, self._force_z = float(Y[_FX, j]), float(Y[_FZ, j])
                self._swing_z = float(Y[_SWZ, j])
                continue
            # something happened: handle the first flagged (or non-finite) substep
            Y = Y[:, :m].copy()
            bad = (Y[_FLAG] != 0) | ~np.isfinite(Y[0:10]).all(axis=0)
            k = int(np.flatnonzero(bad)[0])
            t0 = t_seg + (ends[start + k - 1] if start + k > 0 else 0.0)
            q0 = Y[_Q, k - 1] if k > 0 else self.q
            qd0 = Y[_QD, k - 1] if k > 0 else self.qd
            z0 = Y[_SWZ, k - 1] if k > 0 else self._swing_z
            col = Y[:, k]
            self._count_saturated(u, k + 1)
            if (z0 > 0 and col[_SWZ] <= 0 and col[_SWVZ] < 0
                    and col[_SWX] > self.config.strike_min_ahead_m):
                return self._heel_strike(q0, qd0, u, t0, float(dts[start + k]), z0, col, du)
            self.q, self.qd = col[_Q].copy(), col[_QD].copy()
            self.t = t_seg + ends[start + k]
            self._force_x, self._force_z = float(col[_FX]), float(col[_FZ])
            self._swing_z = float(col[_SWZ])
            return self._fall(self._fall_reason(col))
        return None

    def relabel_torques(self, u_old) -> np.ndarray:
        """Actuated torques (4) in the chain labels after a heel strike, for the same physical
        motors: generalised forces map as tau_new = RELABEL^-T tau_old (a signed permutation)."""
        return ACTUATED_RELABEL @ np.asarray(u_old, float).reshape(4)

    def _fall_reason(self, col: np.ndarray) -> str:
        """The reason of a flagged substep's column (a flag without a readable one: solver
        divergence)."""
        if not np.isfinite(col).all():
            return "solver divergence"
        return fall_reason(self.fall_thresholds, col[_QD], col[_HIPZ], col[_HEADZ],
                           (col[_SKNZ], col[_WKNZ]), force=col[_FX:_FZ + 1],
                           mu=self.config.mu) or "solver divergence"

    def _locate(self, q0, qd0, u, dt, z0, z1):
        """Illinois method for the swing-foot crossing in a substep of length dt."""
        tol = self.config.guard_tolerance_m
        probe = self._probe
        x = probe.x
        x[_IN_Q], x[_IN_QD], x[_IN_U] = q0, qd0, u
        a, fa, b, fb = 0.0, float(z0), float(dt), float(z1)
        best = None
        side = 0
        for _ in range(self.config.guard_max_iterations):
            s = (a * fb - b * fa) / (fb - fa) if fb != fa else 0.5 * (a + b)
            if not (a < s < b):
                s = 0.5 * (a + b)
            x[_IN_DT] = s
            r = probe.call()[:, 0].copy()
            fs = r[_SWZ]
            best = (s, r)
            if abs(fs) < tol or b - a < 1e-15:
                break
            if fs > 0:
                a, fa = s, fs
                if side == +1:
                    fb *= 0.5
                side = +1
            else:
                b, fb = s, fs
                if side == -1:
                    fa *= 0.5
                side = -1
        return best

    def _heel_strike(self, q0, qd0, u, t0, dt, z0, col, du) -> PlantEvent:
        cfg = self.config
        s, r = self._locate(q0, qd0, u, dt, z0, col[_SWZ])
        q_minus, qd_minus = r[_Q].copy(), r[_QD].copy()
        self.t = float(t0 + s)
        spread = cfg.impulse_spread_s > 0
        du_map = np.zeros(4) if spread else du
        qp, qdp, lam, vtr, _ = self.model.impact_map(q_minus, qd_minus, du_map)
        qp, qdp, lam, vtr = _col(qp), _col(qdp), _col(lam), _col(vtr)
        extra = dict(ground_impulse_ns=lam, trailing_foot_velocity_mps=vtr,
                     joint_impulse_nms=du_map, commanded_joint_impulse_nms=du.copy(),
                     q_minus=q_minus, qd_minus=qd_minus, q_plus=qp, qd_plus=qdp,
                     swing_foot_height_m=float(r[_SWZ]))
        if not (lam[1] > 0 and abs(lam[0]) <= cfg.mu * lam[1]):
            self.q, self.qd = q_minus, qd_minus
            return self._fall("slip at heel strike", **extra)
        if vtr[1] < -cfg.trailing_foot_tolerance_mps:
            # the old stance foot would move into the ground: a double impact, in which it takes
            # a normal impulse (it must push, not pull) that stops its vertical motion
            qp, qdp, lam, lam1, qdep = (_col(v) for v in
                                        self.model.impact_map_double(q_minus, qd_minus, du_map))
            extra.update(q_plus=qp, qd_plus=qdp, ground_impulse_ns=lam,
                         trailing_foot_velocity_mps=qdep[0:2],
                         trailing_impulse_ns=np.array([0.0, lam1[0]]))
            ok = lam1[0] >= 0 and lam[1] > 0 and abs(lam[0]) <= cfg.mu * lam[1]
            if not ok:
                self.q, self.qd = q_minus, qd_minus
                return self._fall("trailing foot pushed into the ground", **extra)
        self.stance_foot_x += float(r[_SWX])
        self.q, self.qd = qp, qdp
        self.stance_leg = other_leg(self.stance_leg)
        self.step_index += 1
        pulse, T = None, 0.0
        if spread:
            T = cfg.impulse_spread_s
            pulse = self.saturate(self.relabel_torques(du) / T)
            self._pulse, self._pulse_end = pulse, self.t + T
        else:
            self._pulse, self._pulse_end = np.zeros(4), -math.inf
        self.u_applied = self.relabel_torques(u)
        s2 = self._sensor_values(self.u_applied)
        self._force_x, self._force_z = (float(v) for v in s2["force"])
        self._swing_z = float(s2["points"][1, 5])
        return PlantEvent("heel_strike", self.t, self.step_index, self.stance_leg,
                          pulse_torque_nm=pulse, pulse_duration_s=T,
                          saturated_substeps=self._end_step_count(), **extra)

    # ------------------------------------------------------------------ push
    def push_response(self, impulse_ns: float, q=None):
        """Velocity jump and base reaction impulse of the pinned chain for a horizontal impulse
        on the torso CoM: dqd = M^-1 J^T [P, 0]; ground impulse = m dv_com - [P, 0]."""
        q = self.q if q is None else np.asarray(q, float)
        M = np.asarray(self.model.mass_matrix(q), float)
        J = np.asarray(self.model.torso_com_jacobian(q), float)
        dqd = np.linalg.solve(M, J.T @ np.array([impulse_ns, 0.0]))
        dv = _col(self.model.com_velocity(q, dqd))
        ground = self.model.total_mass * dv - np.array([impulse_ns, 0.0])
        return dqd, ground

    def _apply_push(self) -> list[PlantEvent]:
        cfg = self.config
        self._push_done = True
        P = cfg.push_impulse_ns
        dqd, lam = self.push_response(P)
        lam_check = lam + cfg.push_contact_window_s * self._sensor_values(self.u_applied)["force"]
        qd_minus = self.qd.copy()
        self.qd = self.qd + dqd
        out = [PlantEvent("push", self.t, self.step_index, self.stance_leg, ground_impulse_ns=lam,
                          push_impulse_ns=P, q_minus=self.q.copy(), qd_minus=qd_minus,
                          q_plus=self.q.copy(), qd_plus=self.qd.copy())]
        if not (lam_check[1] >= 0 and abs(lam_check[0]) <= cfg.mu * lam_check[1]):
            out.append(self._fall("slip at push", ground_impulse_ns=lam, push_impulse_ns=P))
        return out

    # ------------------------------------------------------------------ sensors
    def _sensor_values(self, u) -> dict:
        """The sensors' function at (q, qd, u); the last answer is kept for the same inputs
        (contact_state and imu ask for it on every tick). Its arrays are read-only."""
        key = (self.q.tobytes(), self.qd.tobytes(), np.asarray(u, float).tobytes())
        if key == self._sensor_key:
            return self._sensor_cache
        sens = self._sensors
        sens.x[_IN_Q], sens.x[_IN_QD], sens.x[_IN_U] = self.q, self.qd, u
        v = sens.call()[:, 0].copy()
        v.flags.writeable = False
        self._sensor_key = key
        self._sensor_cache = {"qdd": v[0:5], "force": v[5:7], "torso_acc": v[7:9],
                              "points": v[9:21].reshape(6, 2).T, "swing_vel": v[21:23]}
        return self._sensor_cache

    def sensor_state(self) -> SensorState:
        """The sensors' inputs at the current state (the pinned model's ground force; the
        swing foot is never in contact: a strike relabels at once)."""
        s = self._sensor_values(self.u_applied)
        F = s["force"]
        return SensorState(t_s=self.t, stance_leg=self.stance_leg, step_index=self.step_index,
                           stance_foot_x=self.stance_foot_x, q=self.q.copy(), qd=self.qd.copy(),
                           u_applied=np.array(self.u_applied, float), points=s["points"],
                           ground_force_n=F,
                           in_contact={self.stance_leg: bool(F[1] > 0),
                                       other_leg(self.stance_leg): False},
                           torso_acceleration_mps2=s["torso_acc"],
                           swing_foot_velocity_mps=s["swing_vel"],
                           gravity_mps2=self.model.gravity)

    def energy(self) -> float:
        """Total mechanical energy of the current state (J, the true model)."""
        return self.model.total_energy(self.q, self.qd)
