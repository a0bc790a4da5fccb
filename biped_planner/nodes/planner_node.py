"""planner_node: the upper level, a thin ROS shell around :class:`biped_planner.planner.Planner`.

Topics
  sub  /biped/gait_request   biped_msgs/GaitRequest   (reliable, keep all: a burst is queued in
                                                      DDS, never dropped there)
  pub  /biped/gait_response  biped_msgs/GaitPlan      exactly one answer per request: success,
                                                      failure, invalid, superseded or dropped
                                                      (reliable, keep all)
  pub  /biped/gait_plan      biped_msgs/GaitPlan      the plan in force (reliable,
                                                      transient_local, depth 1)
  pub  /biped/joint_trajectory trajectory_msgs/JointTrajectory  the plan in force, sampled
  pub  /biped/markers        visualization_msgs/MarkerArray     the robot, ~30 Hz (from the
                                                                plant's state)
  sub  /joint_states, /biped/contact                  for the markers (joints matched by the
                                                      robot's names and signs: a URDF robot's);
                                                      raw: only the latest is deserialized, by
                                                      the markers' timer
Parameters: robot (a shipped robot's name, a robot YAML or a URDF; default table1), nodes
(Chebyshev intervals), the default request's fields (stride_m, period_s, impulse_weight, ...:
the start-up gait; each defaults to GaitSpec.for_robot: the robot file's default gait where it
gives one), trajectory_rate_hz, markers_rate_hz, plan_at_startup (default true),
request_policy, request_queue_depth. All are checked at construction (a bad one: one line
naming it, exit code 2, before any build).

Requests. A request's robot-dependent fields left at their wire sentinel (GaitRequest.msg:
stride_m, period_s, impulse_weight, swing_height_m, touchdown_speed_mps) take the start-up
gait's values, so a partial request means this planner's defaults for its robot (``{stride_m:
0.3}`` to a rabbit planner: rabbit's 0.8 s period). Every answer and plan carries the robot's
``robot_id``. A request's fields are checked on arrival (an invalid one is answered at once with a
message naming the field and never replaces the plan in force; fields that are each valid but
give no swing path, a touch-down too fast for the swing height, are refused the same way when
the request is solved) and queued. ``request_policy``:

- ``latest`` (default): the newest request wins. A request still waiting when a newer one
  arrives is answered "superseded by request '<id>'"; the one being solved is finished.
- ``fifo``: every request is solved, in the order of arrival; at most ``request_queue_depth``
  (default 1000) wait, and a request beyond that is answered "dropped: queue full".

Solves run in a worker thread (the executor never blocks). A request for a problem structure
not built yet (other modes, torso mode, method: an NLP compiled to C, up to ~2 min) waits while
a second worker builds it; requests for built structures are solved meanwhile, not behind the
compile. A successful plan goes in force unless a request that arrived later already has its
plan in force (possible with ``fifo`` while a build runs: that answer says so). The default
gait is planned at start-up (or when ``plan_startup()`` is called, with plan_at_startup false).
On shutdown every request still waiting is answered "dropped: planner shutting down".
"""
from __future__ import annotations

import collections
import threading
from dataclasses import dataclass

from biped_msgs.msg import ContactState, GaitPlan, GaitRequest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from biped_planner.gait import GaitSpec, GaitSpecError, PlannerOptions
from biped_planner.model.dynamics import BipedModel
from biped_planner.model.params import DEFAULT_ROBOT
from biped_planner.model.urdf import RobotDescription
from biped_planner.planner import Planner
from biped_planner.ros.latest import LatestRaw
from biped_planner.ros.markers import robot_markers
from biped_planner.ros.messages import (
    TRAJECTORY_RATE_HZ,
    failure_msg,
    plan_to_msg,
    spec_from_request,
)
from biped_planner.ros.parameters import Group, NodeParameters, use_sim_time_by_default
from biped_planner.ros.qos import LATCHED, REQUEST_QOS, STREAM
from biped_planner.ros.runtime import counted_publisher, run_node
from biped_planner.settings import check_fields, setting

#: What ``request_policy`` may be (see the module docstring).
REQUEST_POLICIES = ("latest", "fifo")
#: Requests and answers: reliable, volatile, keep all. A depth-10 (keep last) request reader
#: dropped all but 10-20 of a burst of 200 in DDS, before the node saw them; a keep-last answer
#: writer can likewise overwrite answers a reader has not acknowledged yet.


@dataclass(frozen=True)
class PlannerNodeSettings:
    """The planner node's own parameters (read-only: taken at start-up)."""

    robot: str = setting(DEFAULT_ROBOT, "the robot: a shipped robot's name, a robot YAML or a "
                                        "URDF")
    trajectory_rate_hz: float = setting(TRAJECTORY_RATE_HZ, "sample rate of the plan on "
                                                            "biped/joint_trajectory (Hz)", gt=0)
    markers_rate_hz: float = setting(30.0, "rate of biped/markers (Hz, node clock)", gt=0)
    request_policy: str = setting("latest", "latest: the newest request wins; fifo: every "
                                            "request is solved in order", choices=REQUEST_POLICIES)
    request_queue_depth: int = setting(1000, "fifo: requests that may wait; one beyond is "
                                             "answered 'dropped: queue full'", ge=1)
    plan_at_startup: bool = setting(True, "plan the gait parameters' gait at start-up")

    def validated(self) -> "PlannerNodeSettings":
        """Check every field; raise FieldError naming the first bad one. Returns self."""
        return check_fields(self)


#: The node's default name (``-r __node:=NAME`` renames it).
NODE_NAME = "planner"

#: The planner's parameters: its own (read-only), the start-up gait (live: a set replans), the
#: solver's options (read-only). docs/parameters.md is generated from these.
PARAMETERS = (Group(PlannerNodeSettings), Group(GaitSpec, live=True), Group(PlannerOptions))


@dataclass(frozen=True)
class _Request:
    seq: int                 # arrival order (1, 2, ...)
    spec: GaitSpec           # validated
    request_id: str


class PlannerNode(Node):
    """The upper level's node: plans on requests, publishes the plan in force (see the module
    docstring)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        use_sim_time_by_default(self)
        self.parameters = NodeParameters(self)
        node_settings = self.parameters.declare(PARAMETERS[0])
        description = RobotDescription.of(node_settings.robot)
        params = description.params
        self.joints = description.joints                # /joint_states' names, for the markers
        self.trajectory_rate_hz = node_settings.trajectory_rate_hz
        self.request_policy = node_settings.request_policy
        self.request_queue_depth = node_settings.request_queue_depth
        options = self.parameters.declare(PARAMETERS[2])
        self.robot_id = params.robot_id
        self.model = BipedModel(params)
        self.planner = Planner(self.model, options, progress=lambda m: self.get_logger().info(m))
        # the start-up gait (default: the robot file's, GaitSpec.for_robot): its fields are
        # parameters of the same names, live (a set replans); a request's fields left at
        # their wire sentinel take its values
        self.defaults = self.parameters.declare(
            PARAMETERS[1], GaitSpec.for_robot(params),
            validate=self.planner.validate,
            on_change=self._on_gait_parameters)
        self._startup = self.defaults.replace(request_id="startup")
        self.parameters.watch()
        self.messages_sent = collections.Counter()         # per topic, what this node sent
        self.pub_response = counted_publisher(self, self.messages_sent, GaitPlan,
                                              "biped/gait_response", REQUEST_QOS)
        self.pub_plan = counted_publisher(self, self.messages_sent, GaitPlan,
                                          "biped/gait_plan", LATCHED)
        self.pub_traj = counted_publisher(self, self.messages_sent, JointTrajectory,
                                          "biped/joint_trajectory", LATCHED)
        # STREAM (reliable, depth 1000) as the plant's streams: a recorder a moment behind
        # loses nothing (depth 10 lost 2 of 359 under two demos at once on 2 cores)
        self.pub_markers = counted_publisher(self, self.messages_sent, MarkerArray,
                                             "biped/markers", STREAM)
        self.create_subscription(GaitRequest, "biped/gait_request", self._on_request,
                                 REQUEST_QOS)
        # the markers' state: the latest joint state and contact, kept as bytes (raw) and
        # deserialized only when the markers' timer draws them
        self._joint_state, self._contact = LatestRaw(JointState), LatestRaw(ContactState)
        self.create_subscription(JointState, "joint_states", self._joint_state.on_message, 10,
                                 raw=True)
        self.create_subscription(ContactState, "biped/contact", self._contact.on_message, 10,
                                 raw=True)
        self.create_timer(1.0 / node_settings.markers_rate_hz, self._publish_markers)
        self._cv = threading.Condition()
        self._pending: collections.deque[_Request] = collections.deque()  # arrival order
        self._builds: collections.deque[GaitSpec] = collections.deque()   # structures to build
        self._build_keys: set[tuple] = set()          # structures queued or being built
        self._solving: _Request | None = None
        self._building: GaitSpec | None = None
        self._seq = 0
        self._in_force: _Request | None = None
        self._stop = False
        self._answer_lock = threading.Lock()     # publishing from the threads vs destroy
        self._destroyed = False
        self.answers = 0
        self._worker = threading.Thread(target=self._work, name="planner-worker", daemon=True)
        self._builder = threading.Thread(target=self._build_work, name="planner-builder",
                                         daemon=True)
        self._worker.start()
        self._builder.start()
        if node_settings.plan_at_startup:
            self.plan_startup()

    def _on_gait_parameters(self, spec: GaitSpec, names) -> None:
        """A set of gait parameters (checked by then): the new defaults, planned now."""
        self.defaults = spec
        self._startup = spec.replace(request_id="startup")
        request_id = "parameters:" + ",".join(names)
        self.get_logger().info(f"gait parameters set ({', '.join(names)}): replanning")
        self._enqueue(spec.replace(request_id=request_id), request_id)

    def plan_startup(self) -> None:
        """Plan the gait of the node's parameters (done at start-up unless ``plan_at_startup``
        is false: then whoever starts the node calls this, e.g. once a recorder listens)."""
        self._enqueue(self._startup, "startup")

    # ------------------------------------------------------------------ requests
    def _on_request(self, msg: GaitRequest):
        spec = None
        try:
            spec = spec_from_request(msg, self.defaults)
        except (TypeError, ValueError) as exc:
            self._answer(failure_msg(None, msg.request_id, f"request: {exc}"))
            return
        try:               # the fields (cheap); the swing path's feasibility when it is solved
            spec = spec.validated(self.model.params)
        except GaitSpecError as exc:
            self.get_logger().warning(f"request '{msg.request_id}' rejected: {exc}")
            self._answer(failure_msg(spec, msg.request_id, str(exc)))
            return
        self._enqueue(spec, msg.request_id)

    def _enqueue(self, spec: GaitSpec, request_id: str):
        answers = []
        with self._cv:
            self._seq += 1
            request = _Request(self._seq, spec, request_id)
            if self.request_policy == "latest":
                answers += [failure_msg(old.spec, old.request_id,
                                        f"superseded by request '{request_id}'")
                            for old in self._pending]
                self._pending.clear()
            elif len(self._pending) >= self.request_queue_depth:
                answers.append(failure_msg(
                    spec, request_id, f"dropped: queue full ({len(self._pending)} requests "
                    f"waiting, request_queue_depth {self.request_queue_depth})"))
                request = None
            if request is not None:
                self._pending.append(request)
                key = self.planner.structure(spec)
                if not self.planner.is_built(spec) and key not in self._build_keys:
                    self._build_keys.add(key)
                    self._builds.append(spec)
                self._cv.notify_all()
        if request is None:
            self.get_logger().warning(f"request '{request_id}' dropped: queue full",
                                      throttle_duration_sec=1.0)
        for msg in answers:
            self._answer(msg)

    def idle(self) -> bool:
        """True when no request waits or is being solved and no structure is being built."""
        with self._cv:
            return (not self._pending and self._solving is None and not self._builds
                    and self._building is None)

    def solving(self) -> bool:
        """True while a request is being solved and none waits behind it."""
        with self._cv:
            return self._solving is not None and not self._pending

    def building(self) -> bool:
        """True while a problem structure is being built (its requests wait; others do not)."""
        with self._cv:
            return self._building is not None

    def waiting(self) -> int:
        """How many requests wait (for the solver or for a build)."""
        with self._cv:
            return len(self._pending)

    def _next_ready(self) -> _Request | None:
        """The first waiting request whose structure is built (caller holds ``_cv``)."""
        return next((r for r in self._pending if self.planner.is_built(r.spec)), None)

    def _work(self):
        while True:
            with self._cv:
                while not self._stop and (request := self._next_ready()) is None:
                    self._cv.wait(0.5)
                if self._stop:
                    return
                self._pending.remove(request)
                self._solving = request
            try:
                self._solve(request)
            finally:
                with self._cv:
                    self._solving = None
                    self._cv.notify_all()

    def _build_work(self):
        while True:
            with self._cv:
                while not self._stop and not self._builds:
                    self._cv.wait(0.5)
                if self._stop:
                    return
                spec = self._builds.popleft()
                key = self.planner.structure(spec)
                if not any(self.planner.structure(r.spec) == key for r in self._pending):
                    self._build_keys.discard(key)         # its requests were superseded
                    continue
                self._building = spec
            error = None
            try:
                self.planner.build(spec)
            except Exception as exc:  # noqa: BLE001 - the node keeps running whatever happens
                error = f"planner error: building the NLP failed: {type(exc).__name__}: {exc}"
            failed = []
            with self._cv:
                self._building = None
                self._build_keys.discard(key)
                if error is not None:
                    failed = [r for r in self._pending if self.planner.structure(r.spec) == key]
                    for r in failed:
                        self._pending.remove(r)
                self._cv.notify_all()
                if self._stop:
                    return
            if error is not None:
                self.get_logger().error(error)
            for r in failed:
                self._answer(failure_msg(r.spec, r.request_id, error))

    def _solve(self, request: _Request):
        spec, request_id = request.spec, request.request_id
        # stamps: the node's clock (sim time with a plant) when the answer goes out
        try:
            plan = self.planner.plan(spec)
        except GaitSpecError as exc:
            self.get_logger().warning(f"request '{request_id}' rejected: {exc}")
            self._answer(failure_msg(spec, request_id, str(exc), self._now()))
            return
        except Exception as exc:  # noqa: BLE001 - the node keeps running whatever happens
            self.get_logger().error(f"request '{request_id}' failed: {type(exc).__name__}: {exc}")
            self._answer(failure_msg(spec, request_id,
                                     f"planner error: {type(exc).__name__}: {exc}", self._now()))
            return
        msg = plan_to_msg(plan, self._now(), self.trajectory_rate_hz)
        in_force = False
        if plan.success:
            with self._cv:
                newer = self._in_force
                in_force = newer is None or newer.seq < request.seq
                if in_force:
                    self._in_force = request
            if not in_force:
                msg.message += (f"; not put in force: request '{newer.request_id}' arrived later "
                                f"and its plan is in force")
        self._answer(msg)
        if in_force:
            self._publish(self.pub_plan, msg)
            self._publish(self.pub_traj, msg.trajectory)
            self.get_logger().info(f"plan '{request_id}' in force: S = {spec.stride_m} m, t_f = "
                                   f"{spec.period_s} s, J = {plan.cost:.4g}, "
                                   f"{plan.solve_time_s * 1e3:.0f} ms")
            note = plan.stability_note()
            if note:
                self.get_logger().warning(f"plan '{request_id}': {note}")
        elif not plan.success:
            self.get_logger().warning(f"request '{request_id}': {plan.message}")

    def _now(self):
        return self.get_clock().now().to_msg()

    def _answer(self, msg: GaitPlan):
        msg.robot_id = self.robot_id              # every answer names this planner's robot
        if msg.header.stamp.sec == 0 and msg.header.stamp.nanosec == 0:
            msg.header.stamp = self._now()        # refusals too: sent at the node's time
        self._publish(self.pub_response, msg, answer=True)

    def _publish(self, publisher, msg, answer: bool = False):
        """Publish from any thread (``answer``: count it in ``answers``); nothing once the node
        is destroyed (a solve that outlived destroy_node's wait ends quietly)."""
        with self._answer_lock:
            if self._destroyed:
                return
            publisher.publish(msg)
            self.answers += answer

    # ------------------------------------------------------------------ markers
    def _publish_markers(self):
        joint_state, contact = self._joint_state.take(), self._contact.take()
        if joint_state is None or contact is None:
            return
        self.pub_markers.publish(robot_markers(self.model, joint_state, contact,
                                               self._now(), self.joints))

    def destroy_node(self):
        """Answer every waiting request ("dropped: planner shutting down"), stop the workers
        (a build in progress finishes in the background: a compile cannot be interrupted),
        then destroy the node."""
        with self._cv:
            self._stop = True
            left, self._pending = list(self._pending), collections.deque()
            self._cv.notify_all()
        for r in left:
            try:
                self._answer(failure_msg(r.spec, r.request_id, "dropped: planner shutting down"))
            except Exception:  # noqa: BLE001 - the context may be gone already (Ctrl-C)
                break
        self._worker.join(timeout=5.0)
        self._builder.join(timeout=0.5)
        with self._answer_lock:              # no answer is being published while it goes
            self._destroyed = True
            return super().destroy_node()


def main(args=None) -> int:
    """Executable ``planner_node``."""
    return run_node(PlannerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
