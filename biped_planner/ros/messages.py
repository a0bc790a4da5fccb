"""Conversions between the planner's core types and biped_msgs (the only place that knows both).

``GaitRequest`` <-> :class:`GaitSpec`; :class:`Plan` <-> ``GaitPlan``. A ``GaitPlan`` carries
everything needed to evaluate the plan exactly (coefficients, swing parameters, torso series),
so ``plan_from_msg(plan_to_msg(p))`` evaluates identically to ``p``, and the ``robot_id`` of
the robot it was made for: :func:`plan_verdict` decides whether a plant or a controller takes
it.

A request's robot-dependent fields (:data:`DEFAULT_SENTINELS`) default on the wire to a
sentinel meaning "the planner's default for its robot": :func:`spec_from_request` fills them
in from the ``defaults`` it is given (the planner node's start-up gait).
"""
from __future__ import annotations

import array
import functools
import math
import warnings
from typing import NamedTuple

import numpy as np
from biped_msgs.msg import GaitPlan, GaitRequest
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from biped_planner.gait import GaitSpec
from biped_planner.model.joints import CHAIN_JOINTS, JointNaming
from biped_planner.model.params import RobotParams, load_params, load_robot, shipped_robots
from biped_planner.plan import Plan
from biped_planner.trajectory import SwingPath

#: Sampling rate (Hz) of the trajectory a GaitPlan carries (the planner node's default).
TRAJECTORY_RATE_HZ = 200.0
SPEC_FIELDS = ("stride_m", "period_s", "impulse_weight", "use_impulse", "modes", "swing_height_m",
               "touchdown_speed_mps", "method", "torso", "impulse_model", "pulse_duration_s",
               "max_zero_dynamics_eigenvalue")
#: GaitRequest's wire default of each robot-dependent field (the fields a robot file's
#: ``default_gait`` may give), meaning "the planner's default for its robot": 0.0 where a
#: value must be > 0, -1.0 where 0 means something (no impulse cost, a tangential
#: touch-down). Every sentinel is an invalid value, so no valid request is lost to it.
DEFAULT_SENTINELS = {"stride_m": 0.0, "period_s": 0.0, "impulse_weight": -1.0,
                     "swing_height_m": 0.0, "touchdown_speed_mps": -1.0, "pulse_duration_s": 0.0}


def spec_from_request(msg: GaitRequest, defaults: GaitSpec) -> GaitSpec:
    """A GaitSpec from a request: a field at its :data:`DEFAULT_SENTINELS` value takes
    ``defaults``' value (the planner's current default for its robot), any other value is
    taken as given (not validated here: GaitSpec.validated names bad fields)."""
    fields = {}
    for f in SPEC_FIELDS:
        value = _py(getattr(msg, f))
        if f in DEFAULT_SENTINELS and value == DEFAULT_SENTINELS[f]:
            value = getattr(defaults, f)
        fields[f] = value
    return GaitSpec(**fields, request_id=msg.request_id)


def request_from_spec(spec: GaitSpec) -> GaitRequest:
    """The explicit GaitRequest of a spec: ``spec_from_request(request_from_spec(s), d) == s``
    whatever the defaults ``d``. A field at its sentinel (an invalid value anyway) would read
    back as the planner's default: ValueError naming the field."""
    msg = GaitRequest()
    for f in SPEC_FIELDS:
        value = getattr(spec, f)
        if f in DEFAULT_SENTINELS and value == DEFAULT_SENTINELS[f]:
            raise ValueError(f"{f}: {value!r} is GaitRequest's sentinel for the planner's "
                             f"default; an explicit request cannot carry it")
        setattr(msg, f, value)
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
    msg.robot_id = plan_robot_id(plan)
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


def plan_robot_id(plan: Plan) -> str:
    """The robot_id of the robot a plan was made for: its model's robot; Table 1's for a plan
    without a model (:meth:`Plan.evaluator` evaluates it with Table 1's)."""
    return (plan.model.params if plan.model is not None else load_params()).robot_id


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
    """The Plan a GaitPlan describes, evaluated with ``model`` (exactly like the planner's
    when it is the model of the plan's robot; None: Table 1's). ``robot_id`` is not checked
    here: :func:`plan_verdict` does."""
    fields = {f: _py(getattr(msg, f)) for f in SPEC_FIELDS}
    if not fields["impulse_model"]:          # a GaitPlan recorded before it had the field
        fields.update(impulse_model=GaitSpec.impulse_model,
                      pulse_duration_s=GaitSpec.pulse_duration_s)
    spec = GaitSpec(**fields, request_id=msg.request_id)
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


class PlanVerdict(NamedTuple):
    """What a node does with a GaitPlan (:func:`plan_verdict`): ``take`` it or not, and the
    one line it logs (empty: nothing to say; an info line with ``take``, a warning without)."""

    take: bool
    line: str

    def log(self, logger) -> bool:
        """Log the line on ``logger`` (an rclpy logger: info with take, warning without);
        returns ``take``."""
        if self.line:
            (logger.info if self.take else logger.warning)(self.line)
        return self.take


def plan_verdict(msg: GaitPlan, robot: RobotParams, robot_name: str = "") -> PlanVerdict:
    """Is this plan for the node's ``robot`` (``robot_name``: what its ``robot`` parameter
    says, for the line)? Taken when its ``robot_id`` is the robot's; refused, with a line naming
    both ids (and the robots' names where known), when it is another robot's; taken with an
    info line when it carries none (a message made without it, or read from a bag recorded
    before GaitPlan had ``robot_id``; such a bag's raw bytes do not decode as today's GaitPlan,
    so a replay cannot deliver them)."""
    own = robot.robot_id
    request = f"plan '{msg.request_id}'"
    if msg.robot_id == own:
        return PlanVerdict(True, "")
    if not msg.robot_id:
        return PlanVerdict(True, f"{request} carries no robot_id (made without one, or recorded "
                                 f"before GaitPlan had one?): taken as made for this node's robot "
                                 f"{_robot_label(own, robot_name)}")
    return PlanVerdict(False, f"{request} ignored: it was made for robot "
                              f"{_robot_label(msg.robot_id)}, not for this node's robot "
                              f"{_robot_label(own, robot_name)}")


def _robot_label(robot_id: str, name: str = "") -> str:
    """``<id> (<name>)``: ``name``, else the shipped robot with that id; ``<id>`` alone when
    neither is known."""
    name = name or shipped_robot_ids().get(robot_id, "")
    return f"{robot_id} ({name})" if name else robot_id


@functools.lru_cache(maxsize=1)
def shipped_robot_ids() -> dict[str, str]:
    """robot_id -> name of every shipped robot (their files read once per process)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")            # rabbit's published inertias warn
        return {load_robot(name).robot_id: name for name in shipped_robots()}


_PROJECT_JOINTS = JointNaming()          # the project's joint names, every sign +1


def chain_state_from_joint_state(joint_state, stance_leg: str,
                                 joints: JointNaming | None = None):
    """Chain q, qd from a sensor_msgs/JointState of the physical joints, matched by name and
    sign with ``joints`` (the robot's :class:`~biped_planner.model.joints.JointNaming`; None:
    the project's names). ValueError naming a missing joint; no velocities: qd = 0."""
    joints = joints if joints is not None else _PROJECT_JOINTS
    return joints.chain_state(joint_state.name, joint_state.position, joint_state.velocity,
                              stance_leg)


def float64_array(values) -> array.array:
    """A float64[] field value: array.array skips rclpy's per-element checks of a list (made
    from the bytes: 4x faster than from the elements, the same values)."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=float).ravel().tobytes())
    return out
