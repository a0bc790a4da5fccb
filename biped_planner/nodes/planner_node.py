"""planner_node: the upper level, a thin ROS shell around :class:`biped_planner.planner.Planner`.

Topics
  sub  /biped/gait_request   biped_msgs/GaitRequest   (reliable, depth 10)
  pub  /biped/gait_response  biped_msgs/GaitPlan      every answer: success, failure, superseded
  pub  /biped/gait_plan      biped_msgs/GaitPlan      the plan in force (reliable,
                                                      transient_local, depth 1)
  pub  /biped/joint_trajectory trajectory_msgs/JointTrajectory  the plan in force, sampled
  pub  /biped/markers        visualization_msgs/MarkerArray     the robot, ~30 Hz (from the
                                                                plant's state)
  sub  /joint_states, /biped/contact                  for the markers
Parameters: params_file (robot YAML, '' = Table 1), nodes (Chebyshev intervals), the default
request's fields (stride_m, period_s, impulse_weight, ...), trajectory_rate_hz, markers_rate_hz,
plan_at_startup (default true).

Solves run in a worker thread (the executor never blocks). The newest request wins: a request
still queued when a newer one arrives is answered "superseded". An invalid request is answered
with a message naming the field and never replaces the plan in force. The default gait is
planned at start-up (or when ``plan_startup()`` is called, with plan_at_startup false).
"""
from __future__ import annotations

import collections
import threading

from biped_msgs.msg import ContactState, GaitPlan, GaitRequest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from biped_planner import checks
from biped_planner.gait import GaitSpec, GaitSpecError, PlannerOptions
from biped_planner.model.dynamics import BipedModel
from biped_planner.model.params import load_params
from biped_planner.planner import Planner
from biped_planner.ros.markers import robot_markers
from biped_planner.ros.messages import (
    SPEC_FIELDS,
    TRAJECTORY_RATE_HZ,
    failure_msg,
    plan_to_msg,
    spec_from_request,
)
from biped_planner.ros.qos import LATCHED, RELIABLE
from biped_planner.ros.runtime import counted_publisher, run_node


class PlannerNode(Node):
    """The upper level's node: plans on requests, publishes the plan in force (see the module
    docstring)."""
    def __init__(self, **kwargs):
        super().__init__("planner", **kwargs)
        defaults = GaitSpec()
        for f in SPEC_FIELDS:
            self.declare_parameter(f, getattr(defaults, f))
        params_file = self.declare_parameter("params_file", "").value
        nodes = self.declare_parameter("nodes", PlannerOptions.nodes).value
        self.trajectory_rate_hz = checks.number(
            "trajectory_rate_hz",
            self.declare_parameter("trajectory_rate_hz", TRAJECTORY_RATE_HZ).value, gt=0)
        markers_rate = checks.number(
            "markers_rate_hz", self.declare_parameter("markers_rate_hz", 30.0).value, gt=0)
        self.model = BipedModel(load_params(params_file or None))
        self.planner = Planner(self.model, PlannerOptions(nodes=int(nodes)),
                               progress=lambda m: self.get_logger().info(m))
        self.messages_sent = collections.Counter()         # per topic, what this node sent
        self.pub_response = counted_publisher(self, self.messages_sent, GaitPlan,
                                              "/biped/gait_response", RELIABLE)
        self.pub_plan = counted_publisher(self, self.messages_sent, GaitPlan,
                                          "/biped/gait_plan", LATCHED)
        self.pub_traj = counted_publisher(self, self.messages_sent, JointTrajectory,
                                          "/biped/joint_trajectory", LATCHED)
        self.pub_markers = counted_publisher(self, self.messages_sent, MarkerArray,
                                             "/biped/markers", 10)
        self.create_subscription(GaitRequest, "/biped/gait_request", self._on_request, RELIABLE)
        self.create_subscription(JointState, "/joint_states", self._on_joint_states, 10)
        self.create_subscription(ContactState, "/biped/contact", self._on_contact, 10)
        self.create_timer(1.0 / markers_rate, self._publish_markers)
        self._joint_state: JointState | None = None
        self._contact: ContactState | None = None
        self._cv = threading.Condition()
        self._queued: tuple[GaitSpec, str] | None = None
        self._busy = False
        self._stop = False
        self.answers = 0
        self._worker = threading.Thread(target=self._work, name="planner-worker", daemon=True)
        self._worker.start()
        if self.declare_parameter("plan_at_startup", True).value:
            self.plan_startup()

    def plan_startup(self) -> None:
        """Plan the gait of the node's parameters (done at start-up unless ``plan_at_startup``
        is false: then whoever starts the node calls this, e.g. once a recorder listens)."""
        startup = GaitSpec(**{f: self.get_parameter(f).value for f in SPEC_FIELDS},
                           request_id="startup")
        self._enqueue(startup, "startup")

    # ------------------------------------------------------------------ requests
    def _on_request(self, msg: GaitRequest):
        try:
            spec = spec_from_request(msg)
        except (TypeError, ValueError) as exc:
            self._answer(failure_msg(None, msg.request_id, f"request: {exc}"))
            return
        self._enqueue(spec, msg.request_id)

    def _enqueue(self, spec: GaitSpec, request_id: str):
        with self._cv:
            if self._queued is not None:
                old_spec, old_id = self._queued
                self._answer(failure_msg(old_spec, old_id, f"superseded by request '{request_id}'"))
            self._queued = (spec, request_id)
            self._cv.notify()

    def idle(self) -> bool:
        """True when no request is queued or being solved."""
        with self._cv:
            return self._queued is None and not self._busy

    def solving(self) -> bool:
        """True while a request is being solved and none waits behind it."""
        with self._cv:
            return self._busy and self._queued is None

    def _work(self):
        while True:
            with self._cv:
                while self._queued is None and not self._stop:
                    self._cv.wait(0.5)
                if self._stop:
                    return
                spec, request_id = self._queued
                self._queued = None
                self._busy = True
            try:
                self._solve(spec, request_id)
            finally:
                with self._cv:
                    self._busy = False

    def _solve(self, spec: GaitSpec, request_id: str):
        stamp = self.get_clock().now().to_msg()
        try:
            plan = self.planner.plan(spec)
        except GaitSpecError as exc:
            self.get_logger().warning(f"request '{request_id}' rejected: {exc}")
            self._answer(failure_msg(spec, request_id, str(exc), stamp))
            return
        except Exception as exc:  # noqa: BLE001 - the node keeps running whatever happens
            self.get_logger().error(f"request '{request_id}' failed: {type(exc).__name__}: {exc}")
            self._answer(failure_msg(spec, request_id,
                                     f"planner error: {type(exc).__name__}: {exc}", stamp))
            return
        msg = plan_to_msg(plan, stamp, self.trajectory_rate_hz)
        self._answer(msg)
        if plan.success:
            self.pub_plan.publish(msg)
            self.pub_traj.publish(msg.trajectory)
            self.get_logger().info(f"plan '{request_id}' in force: S = {spec.stride_m} m, t_f = "
                                   f"{spec.period_s} s, J = {plan.cost:.4g}, "
                                   f"{plan.solve_time_s * 1e3:.0f} ms")
        else:
            self.get_logger().warning(f"request '{request_id}': {plan.message}")

    def _answer(self, msg: GaitPlan):
        self.answers += 1
        self.pub_response.publish(msg)

    # ------------------------------------------------------------------ markers
    def _on_joint_states(self, msg):
        self._joint_state = msg

    def _on_contact(self, msg):
        self._contact = msg

    def _publish_markers(self):
        if self._joint_state is None or self._contact is None:
            return
        self.pub_markers.publish(robot_markers(self.model, self._joint_state, self._contact,
                                               self.get_clock().now().to_msg()))

    def destroy_node(self):
        """Stop the planner's worker thread, then destroy the node."""
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._worker.join(timeout=5.0)
        return super().destroy_node()


def main(args=None) -> int:
    """Executable ``planner_node``."""
    return run_node(PlannerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
