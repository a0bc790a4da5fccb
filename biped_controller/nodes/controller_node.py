"""controller_node: the lower level, a thin ROS shell around :class:`WalkingController`.

Topics
  sub  /biped/gait_plan       biped_msgs/GaitPlan (transient_local): a new plan is taken at the
                              next step boundary, blended in; a plan for another robot
                              (robot_id) is ignored with one warning, one without robot_id
                              taken with one info line
  sub  /biped/plant_state     biped_msgs/PlantState: the robot's state (joint state and
                              contact, one stamp); each one triggers one control step
  pub  /biped/command         biped_msgs/JointCommand, stamp = the state it answers
  pub  /biped/walker_state    biped_msgs/WalkerState at the control rate: with the torques
                              demanded before the effort-limit clip (``demanded_effort``)
                              and the step's control periods whose demand exceeded the
                              limit so far (``saturated_periods``, restarted at each step)
  pub  /biped/gait_request    biped_msgs/GaitRequest when the gait adjustment asks for a replan
A second publisher of its inputs while walking (another graph in the same ROS domain) is
warned about once per new count (:class:`biped_controller.nodes.plant_node.PublisherWatch`).
Parameters: mode (phase-ct | time-pd), kp, kd, pd_kp, pd_kd (4 each), state_timeout_s (wall
clock: without state for longer, safe mode = damping only), robot (the nominal model: a
shipped robot's name, a robot YAML or a URDF), adjust (bool), adjust_gain, stride/period
thresholds.
Joints on the wire: the robot's (:class:`~biped_planner.model.urdf.RobotDescription`): a URDF
robot's joint names and signs in the plant state's joint state (read by name, as on
/joint_states) and on /biped/command, else the project's ``left_*`` / ``right_*``.
The messages it publishes per tick are made once and filled (a publish serializes at once).
"""
from __future__ import annotations

import collections
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from biped_msgs.msg import (
    ContactState,
    GaitPlan,
    GaitRequest,
    JointCommand,
    PlantState,
    WalkerState,
)
from rclpy.node import Node
from sensor_msgs.msg import JointState

from biped_controller.control.accounting import DemandAccount
from biped_controller.control.config import ControllerConfig
from biped_controller.control.gait_adjust import AdjustConfig, GaitAdjuster
from biped_controller.control.law import WalkingController
from biped_controller.nodes.plant_node import PublisherWatch
from biped_planner.fileio import write_text_atomic
from biped_planner.model.dynamics import BipedModel
from biped_planner.model.joints import ACTUATED_JOINTS
from biped_planner.model.params import DEFAULT_ROBOT
from biped_planner.model.urdf import RobotDescription
from biped_planner.ros.messages import (
    chain_state_from_joint_state,
    plan_from_msg,
    plan_verdict,
    request_from_spec,
)
from biped_planner.ros.messages import float64_array as _f64
from biped_planner.ros.parameters import Group, NodeParameters, use_sim_time_by_default
from biped_planner.ros.qos import LATCHED, RELIABLE, REQUEST_QOS, STREAM
from biped_planner.ros.runtime import counted_publisher, run_node
from biped_planner.settings import check_fields, setting
from biped_planner.stats import LogHistogram, RunningRms


@dataclass(frozen=True)
class ControllerNodeSettings:
    """The controller node's own parameters (read-only: taken at start-up)."""

    robot: str = setting(DEFAULT_ROBOT, "the nominal model: a shipped robot's name, a robot "
                                        "YAML or a URDF")
    state_timeout_s: float = setting(2.0, "without a state for longer (wall clock): safe mode, "
                                          "damping only (s)", gt=0)
    summary_json: str = setting("", "write the run's summary to this file on shutdown (empty: "
                                    "none)")

    def validated(self) -> "ControllerNodeSettings":
        """Check every field; raise FieldError naming the first bad one. Returns self."""
        return check_fields(self)


#: The node's default name (``-r __node:=NAME`` renames it).
NODE_NAME = "controller"

#: The controller's parameters: its own (read-only), the control law's (gains, blending and
#: impulses live: taken at the next step boundary), the gait adjustment's under ``adjust.``
#: (live). docs/parameters.md is generated from these.
PARAMETERS = (Group(ControllerNodeSettings),
              Group(ControllerConfig, live=WalkingController.LIVE_FIELDS),
              Group(AdjustConfig, prefix="adjust.", live=True))


class ControllerNode(Node):
    """The lower level's node: control steps on the plant's states (see the module docstring)."""
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        use_sim_time_by_default(self)
        self.parameters = NodeParameters(self)
        own = self.parameters.declare(PARAMETERS[0])
        self.robot = own.robot
        description = RobotDescription.of(self.robot)
        self.joints = description.joints                # the robot's joints on the wire
        self.model = BipedModel(description.params)
        self.state_timeout_s = own.state_timeout_s
        self.summary_json = own.summary_json
        # the defaults in the robot's units (Table 1: as given in ControllerConfig, AdjustConfig)
        self.config = self.parameters.declare(
            PARAMETERS[1], ControllerConfig.for_robot(self.model.params),
            on_change=self._on_config)
        self.adjust_config = self.parameters.declare(
            PARAMETERS[2], AdjustConfig.for_robot(self.model.params),
            on_change=self._on_adjust_config)
        self.parameters.watch()
        self.controller: WalkingController | None = None
        self.adjuster: GaitAdjuster | None = None
        self.messages_sent = collections.Counter()         # per topic, what this node sent
        self.pub_cmd = counted_publisher(self, self.messages_sent, JointCommand, "biped/command",
                                         STREAM)
        self.pub_state = counted_publisher(self, self.messages_sent, WalkerState,
                                           "biped/walker_state", STREAM)
        self.pub_request = counted_publisher(self, self.messages_sent, GaitRequest,
                                             "biped/gait_request", REQUEST_QOS)
        self.create_subscription(GaitPlan, "biped/gait_plan", self._on_plan, LATCHED)
        self.create_subscription(PlantState, "biped/plant_state", self._on_plant_state,
                                 RELIABLE)
        self.publisher_watch = PublisherWatch(self, ("biped/plant_state", "biped/gait_plan"))
        self.create_timer(0.1, self._watchdog, clock=rclpy.clock.Clock())   # wall clock
        self._contact: ContactState | None = None       # of the latest state
        self._last_state_wall = None    # wall time of the last state (None: none yet)
        self._step_index = None
        self._touchdown = None          # (sim time, stance foot x) of the last touch-down
        self._last_cmd: JointCommand | None = None
        self.mode = WalkerState.MODE_WALKING
        self.reason = "waiting for a plan"
        self.plans_taken = 0
        self._msg = _TickMessages(self.joints.actuated_names)
        self.replans_requested = 0
        self.tracking = RunningRms(4)   # output error (4, rad) of every control step
        self.latency_s = LogHistogram()  # wall time of each control callback (s)
        #: torque accounting, per step (the state's step_index) ended: the peak |demand|
        #: before the clip (N m) and the control periods whose demand exceeded the effort limit
        self.account = DemandAccount(self.model.effort_limit)
        self._said_waiting = False      # the one line about states before a plan

    # ------------------------------------------------------------------ parameters
    def _on_config(self, config: ControllerConfig, names) -> None:
        """Gains, blending or impulse settings set (checked by then): taken at the next step
        boundary."""
        self.config = config
        if self.controller is not None:
            self.controller.set_config(config)
        self.get_logger().info(f"{', '.join(names)} set: taken at the next step boundary")

    def _on_adjust_config(self, config: AdjustConfig, names) -> None:
        """Gait adjustment settings set: used from the next touch-down on."""
        self.adjust_config = config
        if self.adjuster is not None:
            self.adjuster.set_config(config)
        self.get_logger().info(f"{', '.join(names)} set: used from the next touch-down on")

    # ------------------------------------------------------------------ inputs
    def _on_plan(self, msg: GaitPlan):
        if not msg.success:
            return
        if not plan_verdict(msg, self.model.params, self.robot).log(self.get_logger()):
            return                                      # another robot's plan
        try:
            plan = plan_from_msg(msg, self.model)
            if self.controller is None:
                self.controller = WalkingController(self.model, plan, self.config)
                self.adjuster = GaitAdjuster(plan.spec.stride_m, plan.spec.period_s,
                                             self.adjust_config)
                self.plans_taken = 1
                self.reason = ""
            else:
                self.controller.set_plan(plan)
        except ValueError as exc:
            self.get_logger().error(f"plan '{msg.request_id}' not usable: {exc}")

    def _on_plant_state(self, msg: PlantState):
        t0 = time.perf_counter()
        js, c = msg.joint_state, msg.contact
        self._contact = c
        self._last_state_wall = time.monotonic()
        if self._last_cmd is not None and self._last_cmd.header.stamp == msg.header.stamp:
            # a re-sent state (lockstep watchdog): same answer
            self.pub_cmd.publish(self._last_cmd)
            return
        if self.mode == WalkerState.MODE_SAFE:
            self.mode, self.reason = WalkerState.MODE_WALKING, "state is back"
        self.control(msg.header.stamp, js, c)
        self.latency_s.add(time.perf_counter() - t0)

    def answered(self, stamp) -> bool:
        """True once a command answering the state stamped ``stamp`` has been sent."""
        return self._last_cmd is not None and self._last_cmd.header.stamp == stamp

    # ------------------------------------------------------------------ control step
    def control(self, stamp, js: JointState, c: ContactState):
        """One control step: the command answering the state of ``stamp`` (its joint state
        and contact): the law's torques and switch impulses while walking, damping in safe
        mode; then the walker state. Before a plan: no answer at all (a plant that has its
        plan before this node does waits in lockstep and re-sends its state, instead of
        walking on zero torques: seen once in CI, the plant fell before its first step)."""
        if self.controller is None:
            if not self._said_waiting:
                self._said_waiting = True
                self.get_logger().info("a plant state before any plan: not answered until "
                                       "a plan arrives")
            return
        q, qd = chain_state_from_joint_state(js, c.stance_leg, self.joints)
        t = stamp.sec + 1e-9 * stamp.nanosec
        cmd = self._msg.command
        cmd.header.stamp = stamp
        cmd.step_index = c.step_index
        if c.fallen:
            self.mode, self.reason = WalkerState.MODE_STOPPED, f"robot fell: {c.fall_reason}"
        if self.mode != WalkerState.MODE_WALKING:
            # damping in safe mode: not clipped here, the demand is u
            u = self.controller.safe_output(qd)
            cmd.effort = _f64(self.joints.command_to_wire(u, c.stance_leg))
            cmd.switch_impulse = [0.0] * 4
            self.pub_cmd.publish(cmd)
            self._last_cmd = cmd
            self.account.add(u, c.step_index)
            self._publish_state(stamp, c, q, qd, None, u, u)
            return
        if self._step_index != c.step_index:
            self._on_touchdown(t, q, qd, c)
        out = self.controller.compute(t, q, qd)
        cmd.effort = _f64(self.joints.command_to_wire(out.u, c.stance_leg))
        cmd.switch_impulse = _f64(self.joints.command_to_wire(out.du_switch, c.stance_leg))
        self.pub_cmd.publish(cmd)
        self._last_cmd = cmd
        self.tracking.add(out.error)
        self.account.add(out.demand, c.step_index)
        self._publish_state(stamp, c, q, qd, out, out.u, out.demand)

    def _on_touchdown(self, t, q, qd, c: ContactState):
        first = self._step_index is None
        self._step_index = c.step_index
        if self.controller.start_step(t, q, qd, c.step_index):
            self.plans_taken += 1
            spec = self.controller.plan.spec
            self.adjuster.set_plan(spec.stride_m, spec.period_s)
            self.get_logger().info(f"step {c.step_index}: took plan '{spec.request_id}' "
                                   f"(S = {spec.stride_m} m)")
        if not first and self._touchdown is not None:
            t0, x0 = self._touchdown
            wanted = self.adjuster.on_touchdown(t - t0, c.stance_foot_x_m - x0)
            if wanted is not None:
                spec = self.controller.plan.spec.replace(stride_m=wanted[0], period_s=wanted[1],
                                                         request_id=f"adjust-{c.step_index}")
                self.pub_request.publish(request_from_spec(spec))
                self.replans_requested += 1
                self.get_logger().info(f"gait adjustment: requesting S = {wanted[0]} m, "
                                       f"t_f = {wanted[1]} s")
        self._touchdown = (t, c.stance_foot_x_m)

    def _publish_state(self, stamp, c, q, qd, out, u, demand):
        msg = self._msg.walker_state
        msg.header.stamp = stamp
        msg.feedback.positions, msg.feedback.velocities = _f64(q[1:5]), _f64(qd[1:5])
        msg.output.effort = _f64(u)
        msg.demanded_effort = _f64(demand)
        msg.saturated_periods = int(self.account.step_saturated)
        if out is not None:
            msg.reference.positions = _f64(out.reference)
            msg.error.positions, msg.error.velocities = _f64(out.error), _f64(out.error_rate)
            msg.phase = float(out.phase)
        else:                                           # no law output: empty, as when made
            msg.reference.positions = msg.error.positions = msg.error.velocities = []
            msg.phase = 0.0
        msg.step_index = c.step_index
        msg.stance_leg = c.stance_leg
        if self.controller is not None:
            msg.stride_m = float(self.controller.plan.spec.stride_m)
            msg.period_s = float(self.adjuster.period_in_use_s)
        msg.fallen = bool(c.fallen)
        msg.mode = self.mode
        msg.reason = self.reason
        self.pub_state.publish(msg)

    def _watchdog(self):
        if self.controller is not None:                 # walking: a second graph's inputs?
            self.publisher_watch.check()
        if self.mode != WalkerState.MODE_SAFE and self._last_state_wall is not None \
                and time.monotonic() - self._last_state_wall > self.state_timeout_s:
            self.mode = WalkerState.MODE_SAFE
            self.reason = f"no state for {self.state_timeout_s:g} s (wall clock): damping only"
            self.get_logger().warning(self.reason)
            if self._contact is not None:
                c = self._contact
                self._publish_state(c.header.stamp, c, np.zeros(5), np.zeros(5), None, np.zeros(4),
                                    np.zeros(4))


    def summary(self) -> dict:
        """The run seen from the controller: control steps, steps, RMS tracking error per joint
        (rad), plans used, replans requested; per step ended (entry k: step k, from strike k
        to strike k + 1; the step in progress at the end is not in them) the peak |demanded
        torque| before the clip (N m) and the control periods whose demand exceeded the effort
        limit (``effort_limit_nm``, the controller's model's)."""
        rms = self.tracking.rms()
        return {"control_steps": self.tracking.count, "steps": self._step_index or 0,
                "rms_tracking_error_rad": dict(zip(ACTUATED_JOINTS, (float(x) for x in rms),
                                                   strict=True)),
                "plans_used": self.plans_taken, "replans_requested": self.replans_requested,
                "effort_limit_nm": float(self.model.effort_limit),
                "peak_demand_nm": list(self.account.peak_demand_nm),
                "saturated_periods": list(self.account.saturated_periods)}

    def destroy_node(self):
        """Write the summary (parameter ``summary_json``) and destroy the node."""
        if self.summary_json:
            import json

            write_text_atomic(self.summary_json, json.dumps(self.summary(), indent=1))
        return super().destroy_node()


class _TickMessages:
    """The controller's per-tick messages, made once (joint names) and filled per tick."""

    def __init__(self, actuated_names):
        self.command = JointCommand(joint_names=list(actuated_names))
        self.walker_state = WalkerState(joint_names=list(ACTUATED_JOINTS))


def main(args=None) -> int:
    """Executable ``controller_node``."""
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
