"""Conversions between the planner's core types and biped_msgs (the only place that knows both).

``GaitRequest`` <-> :class:`GaitSpec`; :class:`Plan` <-> ``GaitPlan``. A ``GaitPlan`` carries
everything needed to evaluate the plan exactly (coefficients, swing parameters, torso series),
so ``plan_from_msg(plan_to_msg(p))`` evaluates identically to ``p``.
"""
from __future__ import annotations

import array
import math

import numpy as np
from biped_msgs.msg import GaitPlan, GaitRequest
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from biped_planner.gait import GaitSpec
from biped_planner.model.joints import CHAIN_JOINTS, PHYSICAL_JOINTS, physical_to_chain
from biped_planner.plan import Plan
from biped_planner.trajectory import SwingPath

#: Sampling rate (Hz) of the trajectory a GaitPlan carries (the planner node's default).
TRAJECTORY_RATE_HZ = 200.0
SPEC_FIELDS = ("stride_m", "period_s", "impulse_weight", "use_impulse", "modes", "swing_height_m",
               "touchdown_speed_mps", "method", "torso")


def spec_from_request(msg: GaitRequest) -> GaitSpec:
    """A GaitSpec from a request (not validated here: GaitSpec.validated names bad fields)."""
    return GaitSpec(**{f: _py(getattr(msg, f)) for f in SPEC_FIELDS}, request_id=msg.request_id)


def request_from_spec(spec: GaitSpec) -> GaitRequest:
    """The GaitRequest of a spec (the inverse of :func:`spec_from_request`)."""
    msg = GaitRequest()
    for f in SPEC_FIELDS:
        setattr(msg, f, getattr(spec, f))
    msg.request_id = spec.request_id
    return msg


def _py(value):
    return value.item() if isinstance(value, np.generic) else value


def _finite(x: float) -> float:
    return float(x) if x is not None and math.isfinite(float(x)) else float("nan")


def joint_trajectory(plan: Plan, rate_hz: float, stamp=None) -> JointTrajectory:
    """The plan sampled at ``rate_hz`` as a JointTrajectory of the chain joints (positions,
    velocities, accelerations, efforts); empty for a failed plan."""
    traj = JointTrajectory()
    if stamp is not None:
        traj.header.stamp = stamp
    traj.joint_names = list(CHAIN_JOINTS)
    if not plan.success:
        return traj
    t = plan.sample_times(rate_hz)
    ev = plan.evaluate(t)
    for i, ti in enumerate(t):
        pt = JointTrajectoryPoint()
        pt.positions = ev["q"][i].tolist()
        pt.velocities = ev["qd"][i].tolist()
        pt.accelerations = ev["qdd"][i].tolist()
        pt.effort = ev["tau"][i].tolist()
        sec = int(ti)
        pt.time_from_start = Duration(sec=sec, nanosec=int(round((ti - sec) * 1e9)))
        traj.points.append(pt)
    return traj


def plan_to_msg(plan: Plan, stamp=None, rate_hz: float = TRAJECTORY_RATE_HZ,
                message: str | None = None) -> GaitPlan:
    """The GaitPlan of a plan (its trajectory sampled at ``rate_hz``)."""
    msg = GaitPlan()
    if stamp is not None:
        msg.header.stamp = stamp
    spec = plan.spec
    msg.request_id = spec.request_id
    msg.success = bool(plan.success)
    msg.message = message if message is not None else plan.message
    for f in SPEC_FIELDS:
        setattr(msg, f, getattr(spec, f))
    msg.alpha = [float(x) for x in plan.alpha]
    msg.beta = [float(x) for x in plan.beta]
    msg.swing_param_names = list(SwingPath.PARAM_NAMES)
    msg.swing_params = [float(x) for x in (plan.swing.params() if plan.swing else [])]
    msg.torso_scheme = plan.torso_scheme
    msg.torso_nodes = int(plan.torso_nodes)
    msg.torso_coeffs = [float(x) for x in plan.torso_coeffs]
    for f in ("cost", "cost_continuous", "cost_impulse", "solve_time_s", "build_time_s",
              "constraint_violation", "max_abs_ankle_torque", "min_normal_force_n",
              "com_height_range_m"):
        setattr(msg, f, _finite(getattr(plan, f)))
    msg.iterations = int(plan.iterations)
    msg.trajectory = joint_trajectory(plan, rate_hz, stamp)
    msg.impulse_torques = [float(x) for x in plan.impulse_torques]
    msg.ground_impulse = [float(x) for x in plan.ground_impulse]
    return msg


def failure_msg(spec: GaitSpec | None, request_id: str, message: str, stamp=None) -> GaitPlan:
    """An answer without a plan (invalid request, failed solve, superseded)."""
    msg = GaitPlan()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.request_id = request_id
    msg.success = False
    msg.message = message
    if spec is not None:
        for f in SPEC_FIELDS:
            try:
                setattr(msg, f, getattr(spec, f))
            except (TypeError, ValueError, AssertionError):
                pass                      # a bad field stays at its default in the echo
    for f in ("cost", "cost_continuous", "cost_impulse", "constraint_violation",
              "max_abs_ankle_torque", "min_normal_force_n", "com_height_range_m"):
        setattr(msg, f, float("nan"))
    return msg


def plan_from_msg(msg: GaitPlan, model=None) -> Plan:
    """The Plan a GaitPlan describes (evaluates exactly like the planner's)."""
    spec = GaitSpec(**{f: _py(getattr(msg, f)) for f in SPEC_FIELDS}, request_id=msg.request_id)
    return Plan(spec=spec, success=bool(msg.success), message=msg.message,
                alpha=np.array(msg.alpha, float), beta=np.array(msg.beta, float),
                swing=SwingPath.from_params(msg.swing_params) if len(msg.swing_params) else None,
                torso_coeffs=np.array(msg.torso_coeffs, float), torso_nodes=int(msg.torso_nodes),
                torso_scheme=msg.torso_scheme, cost=msg.cost, cost_continuous=msg.cost_continuous,
                cost_impulse=msg.cost_impulse, solve_time_s=msg.solve_time_s,
                build_time_s=msg.build_time_s,
                iterations=msg.iterations, constraint_violation=msg.constraint_violation,
                impulse_torques=np.array(msg.impulse_torques, float),
                ground_impulse=np.array(msg.ground_impulse, float),
                max_abs_ankle_torque=msg.max_abs_ankle_torque,
                min_normal_force_n=msg.min_normal_force_n,
                com_height_range_m=msg.com_height_range_m, model=model)


def chain_state_from_joint_state(joint_state, stance_leg: str):
    """Chain q, qd from a sensor_msgs/JointState of the physical joints (matched by name)."""
    index = {n: i for i, n in enumerate(joint_state.name)}
    try:
        pos = np.array([joint_state.position[index[n]] for n in PHYSICAL_JOINTS])
        vel = np.array([joint_state.velocity[index[n]] for n in PHYSICAL_JOINTS]) \
            if len(joint_state.velocity) == len(joint_state.name) else np.zeros(6)
    except KeyError as exc:
        raise ValueError(f"joint_states: missing joint {exc.args[0]}") from None
    return physical_to_chain(pos, stance_leg), physical_to_chain(vel, stance_leg)


def float64_array(values) -> array.array:
    """A float64[] field value: array.array skips rclpy's per-element checks of a list."""
    return array.array("d", np.asarray(values, dtype=float).ravel())
