"""plant_node: the simulated robot, a thin ROS shell around
:mod:`biped_controller.sim` (an engine behind the plant protocol: ``engine`` exact | mujoco).

Topics
  pub  /clock                 rosgraph_msgs/Clock        sim time, every control period
  pub  /biped/plant_state     biped_msgs/PlantState      joint state + contact, every control
                                                         period: the controller's input
  pub  /joint_states          sensor_msgs/JointState     left_*/right_* hips, knees, passive
                                                         ankles (at observer_rate_hz)
  pub  /biped/imu             sensor_msgs/Imu            torso orientation, rate, specific force
                                                         (at observer_rate_hz)
  pub  /biped/contact         biped_msgs/ContactState    stance leg, contacts, step, fall (at
                                                         observer_rate_hz)
  pub  /robot_description     std_msgs/String            two-leg URDF (transient_local)
  sub  /biped/command         biped_msgs/JointCommand    efforts + impulses for the coming strike
                              (matched by joint name)
  sub  /biped/effort_controller/commands std_msgs/Float64MultiArray (free-running mode only;
                              [left_hip, left_knee, right_hip, right_knee] efforts, no impulses)
Joints on the wire: the robot's :class:`~biped_planner.model.urdf.RobotDescription`. For a
robot from a URDF (``robot`` a ``.urdf`` or a YAML with ``urdf:``) /robot_description is that
URDF verbatim and /joint_states, /biped/command and the effort array use its joint names and
signs (URDF value = sign x physical value, :class:`~biped_planner.model.joints.JointNaming`);
for any other robot, ``biped_urdf`` and the names above, every sign +1.
  sub  /biped/gait_plan       biped_msgs/GaitPlan        the first plan for this robot sets the
                              initial state (the plan evaluated with this plant's robot); a
                              plan for another robot (robot_id) is ignored with one warning,
                              one without robot_id taken with one info line
Lockstep (default, deterministic): the plant advances one control period only when the
command answering its latest state (same stamp) has arrived; sim time stops meanwhile, so the
timeout (re-publish the state) is on the wall clock. Free-running: it advances on a wall timer
with the latest command.
Pace (``pace``, :mod:`biped_controller.sim.pacing`): ``realtime`` (the default) publishes the
state of sim time t no earlier than wall time wall0 + t - t0 (wall0, t0: the start-up state),
waiting when ahead and going on at full speed when behind (the lag: summary() and a throttled
warning); ``fast``: as soon as it is computed (``biped demo``'s default). Either way the walk is
the same: pacing only delays a publish.
A second publisher of /biped/command or /biped/gait_plan while walking (another graph in the
same ROS domain: a second demo, a replay) is warned about once per new count
(:class:`PublisherWatch`): its messages are mixed with ours.
Observers (/joint_states, /biped/contact, /biped/imu) get the state of every control period
by default (``observer_rate_hz`` 0); at a lower rate, the states whose sim time reaches the next
multiple of 1 / observer_rate_hz, with the same stamps and values as /biped/plant_state.
Parameters: control_period_s, observer_rate_hz, internal_step_s, mu, lockstep, lockstep_timeout_s,
mass_factors, inertia_factors (5 each), push_impulse_ns, push_time_s (< 0: none),
impulse_spread_s, noise_position_rad, noise_velocity_radps, noise_seed, delay_periods,
pace (fast | realtime), robot (a shipped robot's name, a robot YAML or a URDF; the true robot,
before the factors).
"""
from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from biped_msgs.msg import ContactState, GaitPlan, JointCommand, PlantState
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, String

from biped_controller.control.config import CONTROL_PERIOD_S
from biped_controller.sim import sensors
from biped_controller.sim.config import PlantConfig, mujoco_timesteps
from biped_controller.sim.engines import make_plant
from biped_controller.sim.pacing import PACES, PaceSchedule
from biped_planner.checks import FieldError
from biped_planner.fileio import write_text_atomic
from biped_planner.model.joints import actuated_to_chain
from biped_planner.model.urdf import RobotDescription
from biped_planner.ros.messages import float64_array as _f64
from biped_planner.ros.messages import plan_from_msg, plan_verdict
from biped_planner.ros.parameters import Group, NodeParameters
from biped_planner.ros.qos import LATCHED, RELIABLE, STREAM
from biped_planner.ros.runtime import counted_publisher, run_node
from biped_planner.settings import check_fields, setting


class PublisherWatch:
    """Watches a node's input topics for more publishers than it expects (one each): another
    graph in the same ROS domain (a second ``biped demo``, a ``biped replay``) mixes its
    messages into ours. :meth:`check` (call it from a timer; it queries the graph at most every
    ``period_s``) logs one warning per topic and new publisher count and returns the new
    warnings; ``warnings`` keeps them all."""

    def __init__(self, node: Node, topics, expected: int = 1, period_s: float = 1.0):
        self._node = node
        self._seen = {t: int(expected) for t in topics}
        self._period_s = float(period_s)
        self._next = 0.0
        self.warnings: list = []

    def check(self) -> list:
        """Query the graph (if ``period_s`` has passed); returns the warnings it gave now."""
        now = time.monotonic()
        if now < self._next:
            return []
        self._next = now + self._period_s
        new = []
        for topic, seen in self._seen.items():
            infos = self._node.get_publishers_info_by_topic(topic)
            if len(infos) <= seen:
                continue
            self._seen[topic] = len(infos)
            names = ", ".join(sorted({endpoint_node(i) for i in infos}))
            new.append(f"{len(infos)} publishers of {self._node.resolve_topic_name(topic)} "
                       f"({names}): another graph in this ROS domain (a second demo, a replay)? "
                       "Its messages are mixed with ours; run each robot under a namespace of "
                       "its own (biped demo --namespace /robot2) or on another ROS_DOMAIN_ID")
            self._node.get_logger().warning(new[-1])
        self.warnings += new
        return new


def endpoint_node(info) -> str:
    """``/ns/name`` of a TopicEndpointInfo's node (``?`` while discovery has not named it)."""
    name = info.node_name
    if not name or name == "_NODE_NAME_UNKNOWN_":
        return "?"
    ns = info.node_namespace.rstrip("/")
    return f"{ns}/{name}"


def stamp_of(t: float) -> Time:
    """A builtin_interfaces/Time of t seconds (rounded to the nanosecond)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


@dataclass(frozen=True)
class PlantNodeSettings:
    """The plant node's own parameters (read-only: taken at start-up)."""

    control_period_s: float = setting(CONTROL_PERIOD_S, "sim time the plant advances per "
                                                        "command (s)", gt=0)
    lockstep: bool = setting(True, "advance only when the command answering the latest state "
                                   "has arrived (deterministic); false: on a wall timer")
    lockstep_timeout_s: float = setting(1.0, "lockstep: re-publish the state after this long "
                                             "without an answer (wall clock, s)", gt=0)
    max_steps: int = setting(0, "stop stepping after this many steps (0: never)", ge=0)
    summary_json: str = setting("", "write the run's summary to this file at the end (empty: "
                                    "none)")
    noise_position_rad: float = setting(0.0, "standard deviation of the joint position noise "
                                             "on joint_states (rad)", ge=0)
    noise_velocity_radps: float = setting(0.0, "standard deviation of the joint velocity "
                                               "noise (rad/s)", ge=0)
    noise_seed: int = setting(0, "seed of the noise", ge=0)
    delay_periods: int = setting(0, "joint_states and contact this many control periods late",
                                 ge=0)
    observer_rate_hz: float = setting(0.0, "rate of /joint_states, /biped/contact and "
                                           "/biped/imu in sim time (Hz; 0: every control "
                                           "period, the control rate; /biped/plant_state is "
                                           "always every period)", ge=0)
    pace: str = setting("realtime", "realtime: the state of sim time t goes out no earlier than "
                                    "t - t0 of wall time after the first one (t0): waits when "
                                    "ahead, never skips; fast: as soon as it is computed",
                        choices=PACES)

    def validated(self) -> "PlantNodeSettings":
        """Check every field; raise FieldError naming the first bad one. Returns self."""
        check_fields(self)
        if self.observer_rate_hz * self.control_period_s > 1.0 + 1e-9:
            raise FieldError(f"observer_rate_hz: {self.observer_rate_hz:g} Hz is above the "
                             f"control rate {1.0 / self.control_period_s:g} Hz "
                             "(1 / control_period_s); 0 means the control rate")
        return self


#: The node's default name (``-r __node:=NAME`` renames it).
NODE_NAME = "plant"
#: pace realtime: a wait up to this long before a state is due is slept in the callback, a
#: longer one is a one-shot wall timer (the executor stays free meanwhile). Measured here
#: (2 cores, 2026-12-23): time.sleep overshoots by 75 us (p50; p99 104-178 us for 0.1-2 ms)
#: and costs no CPU; a one-shot timer on the EventsExecutor is as late (86-118 us p50, p99
#: ~200 us) and costs ~60 us of CPU to create and destroy. A wait is never longer than one
#: control period (the previous state went out at or after its own due time), so up to 500 Hz
#: control the plant sleeps, blocking the executor less than a period; slower rates use the
#: timer.
PACE_SLEEP_MAX_S = 2e-3

#: The plant's parameters (all read-only): its own and the simulation's (PlantConfig).
#: docs/parameters.md is generated from these.
PARAMETERS = (Group(PlantNodeSettings), Group(PlantConfig))


class PlantNode(Node):
    """The simulated robot's node (see the module docstring)."""
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.parameters = NodeParameters(self)
        own = self.parameters.declare(PARAMETERS[0])
        self.config = self.parameters.declare(PARAMETERS[1])
        self.control_period_s = own.control_period_s
        self.lockstep = own.lockstep
        self.lockstep_timeout_s = own.lockstep_timeout_s
        self.max_steps = own.max_steps                  # > 0: stop stepping after that many
        self.summary_json = own.summary_json
        self.noise = (own.noise_position_rad, own.noise_velocity_radps)
        self.rng = np.random.default_rng(own.noise_seed)
        self.pace = PaceSchedule(own.pace)
        self._pace_clock = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
        self._pace_timer = None         # a one-shot timer holding a state not yet due
        self.delay = collections.deque(maxlen=own.delay_periods + 1)
        #: the robot as the graph sees it: its /robot_description and its joints on the wire
        self.description = RobotDescription.of(self.config.robot)
        self.joints = self.description.joints
        if self.config.engine == "mujoco":             # before any work: exit 2 if not
            mujoco_timesteps(self.config, self.control_period_s, "control_period_s")
        self.plant = make_plant(self.config, params=self.description.params)
        self.started = False
        self.messages_sent = collections.Counter()         # per topic, what this node sent
        self.pub_clock = counted_publisher(self, self.messages_sent, Clock, "/clock", STREAM)
        self.pub_state = counted_publisher(self, self.messages_sent, PlantState,
                                           "biped/plant_state", STREAM)
        self.pub_js = counted_publisher(self, self.messages_sent, JointState, "joint_states",
                                        STREAM)
        self.pub_imu = counted_publisher(self, self.messages_sent, Imu, "biped/imu", STREAM)
        self.pub_contact = counted_publisher(self, self.messages_sent, ContactState,
                                             "biped/contact", STREAM)
        self.pub_desc = counted_publisher(self, self.messages_sent, String, "robot_description",
                                          LATCHED)
        self.pub_desc.publish(String(data=self.description.urdf_text))
        self.create_subscription(JointCommand, "biped/command", self._on_command, RELIABLE)
        self.create_subscription(Float64MultiArray, "biped/effort_controller/commands",
                                 self._on_effort, 10)
        self.create_subscription(GaitPlan, "biped/gait_plan", self._on_plan, LATCHED)
        self._u, self._du = np.zeros(4), np.zeros(4)
        self._state_stamp = None
        self.observer_period_s = (1.0 / own.observer_rate_hz if own.observer_rate_hz > 0
                                  else 0.0)
        self._next_observer_s = 0.0             # sim time of the next observer publish
        # the messages, made once and filled per tick (a publish serializes at once)
        self._msg = _StateMessages(self.joints.names)
        self._last_publish_wall = time.monotonic()
        #: per step, the results: heel-strike times (sim s), footholds (world x, m) and the
        #: substeps of the step the strike ended whose torques met the effort limit
        self.step_times_s: list[float] = []
        self.footholds: list[float] = []
        self.saturated_substeps: list[int] = []
        self.publisher_watch = PublisherWatch(self, ("biped/command", "biped/gait_plan"))
        wall = rclpy.clock.Clock()
        if self.lockstep:
            self.create_timer(0.05, self._lockstep_watchdog, clock=wall)
        else:
            self.create_timer(self.control_period_s, self._free_tick, clock=wall)

    # ------------------------------------------------------------------ start
    def _on_plan(self, msg: GaitPlan):
        if self.started or not msg.success:
            return
        if not plan_verdict(msg, self.plant.params, self.config.robot).log(self.get_logger()):
            return                                      # another robot's plan
        # the posture of this plant's robot (the lengths: the mismatch factors do not move it)
        plan = plan_from_msg(msg, self.plant.model)
        ev = plan.evaluate([0.0])
        self.plant.reset(ev["q"][0], ev["qd"][0], "left")
        self.started = True
        self.get_logger().info(f"starting from plan '{msg.request_id}' (S = {msg.stride_m} m)")
        self.publish_paced()                            # the pace's origin

    # ------------------------------------------------------------------ commands
    def _on_command(self, msg: JointCommand):
        if not self.started or self.plant.fallen:
            return
        if self.lockstep and (msg.header.stamp != self._state_stamp or self.publish_pending):
            return                                      # answers an older state
        try:
            self._u = self._chain(msg.joint_names, msg.effort)
            self._du = (self._chain(msg.joint_names, msg.switch_impulse)
                        if len(msg.switch_impulse) else np.zeros(4))
        except ValueError as exc:
            self.get_logger().error(f"bad command: {exc}")
            return
        if self.lockstep:
            self.tick()

    def _on_effort(self, msg: Float64MultiArray):
        if self.lockstep:
            return
        if len(msg.data) != 4 or not all(math.isfinite(x) for x in msg.data):
            self.get_logger().error(f"effort command: need 4 finite values "
                                    f"[{', '.join(self.joints.actuated_names)}]")
            return
        physical = self.joints.to_wire(msg.data, actuated=True)     # the wire's signs off
        self._u = actuated_to_chain(physical, self.plant.stance_leg)
        self._du = np.zeros(4)

    def _chain(self, names, values) -> np.ndarray:
        u = self.joints.command_from_wire(names, values, self.plant.stance_leg, "joint_names")
        if not np.all(np.isfinite(u)):
            raise ValueError("non-finite value")
        return u

    # ------------------------------------------------------------------ stepping
    def tick(self):
        """Advance one control period with the latest command, then publish the state (until
        max_steps steps or a fall)."""
        if self.max_steps and self.plant.step_index >= self.max_steps:
            return
        events = self.plant.advance(self._u, self._du, self.control_period_s)
        for ev in events:
            if ev.kind == "fall":
                self.get_logger().warning(f"fall at t = {ev.time_s:.3f} s: {ev.reason}")
            if ev.kind == "heel_strike":
                self.step_times_s.append(float(ev.time_s))
                self.footholds.append(self.plant.stance_foot_x)
                self.saturated_substeps.append(int(ev.saturated_substeps))
        self.publish_paced()

    def publish_paced(self):
        """Publish the state when the pace lets it (sleeping up to PACE_SLEEP_MAX_S, or on a
        one-shot wall timer), count its lag; at the run's end, write the summary."""
        wait_s = self.pace.wait_s(self.plant.t)
        if wait_s > PACE_SLEEP_MAX_S:
            self._pace_timer = self.create_timer(wait_s, self._on_pace_timer,
                                                 clock=self._pace_clock)
            return
        if wait_s > 0:
            time.sleep(wait_s)                          # never short: time.sleep is at least dt
        self.publish_state()
        self.pace.published(self.plant.t)
        line = self.pace.lag_warning()
        if line:
            self.get_logger().warning(line)
        if self.summary_json and (self.plant.fallen
                                  or (self.max_steps and self.plant.step_index >= self.max_steps)):
            self.write_summary()

    def _on_pace_timer(self):
        self._pace_timer.cancel()
        self.destroy_timer(self._pace_timer)            # one-shot
        self._pace_timer = None
        self.publish_paced()                            # due now (or a sleep of what is left)

    @property
    def publish_pending(self) -> bool:
        """True while a computed state waits for its due time (pace realtime)."""
        return self._pace_timer is not None

    def summary(self) -> dict:
        """The run seen from the plant: steps, fall, sim time (s), footholds (world x, m),
        step times (sim time of each heel strike, s), saturated substeps (per heel strike: the
        step it ended's substeps whose torques met the effort limit; exact: RK4 substeps,
        MuJoCo: timesteps; :class:`~biped_controller.sim.protocol.PlantEvent`), messages sent
        per topic, the pace and its lag figures (s; None when fast: see
        :meth:`~biped_controller.sim.pacing.PaceSchedule.summary`)."""
        p = self.plant
        return {"steps": int(p.step_index), "fell": bool(p.fallen), "fall_reason": p.fall_reason,
                "sim_time_s": float(p.t), "footholds_m": [float(x) for x in self.footholds],
                "step_times_s": list(self.step_times_s),
                "saturated_substeps": list(self.saturated_substeps),
                "messages_per_topic": dict(self.messages_sent), **self.pace.summary()}

    def write_summary(self):
        """Write :meth:`summary` to the ``summary_json`` file."""
        import json

        write_text_atomic(self.summary_json, json.dumps(self.summary(), indent=1))

    def _free_tick(self):
        if self.started and not self.plant.fallen and not self.publish_pending:
            self.publisher_watch.check()
            self.tick()

    def _lockstep_watchdog(self):
        done = self.plant.fallen or (self.max_steps and self.plant.step_index >= self.max_steps)
        if self.started and not done:
            self.publisher_watch.check()
        if (self.started and not done and not self.publish_pending
                and time.monotonic() - self._last_publish_wall > self.lockstep_timeout_s):
            self.publish_state()                        # a lost message must not stall the loop

    @property
    def events(self):
        """The plant's latest events (bounded:
        :data:`~biped_controller.sim.protocol.EVENTS_KEPT`)."""
        return self.plant.events

    @property
    def state_stamp(self):
        """The stamp of the latest state published (None before the first)."""
        return self._state_stamp

    # ------------------------------------------------------------------ sensors
    def publish_state(self):
        """Publish /clock and /biped/plant_state of the current state, and the observers'
        topics (contact, IMU, joint states) when due (``observer_rate_hz``), all with one stamp
        (the sim time). Joint states and contact ``delay_periods`` late, with noise if asked."""
        p = self.plant
        stamp = stamp_of(p.t)
        self._state_stamp = stamp
        self._last_publish_wall = time.monotonic()
        m = self._msg
        m.clock.clock = stamp
        self.pub_clock.publish(m.clock)
        sensed = p.sensor_state()
        _, pos, vel, eff = sensors.physical_joint_state(sensed)
        self.delay.append((pos.copy(), vel.copy(), eff.copy(), self._contact_values(sensed)))
        d_pos, d_vel, d_eff, contact = self.delay[0]
        if self.noise[0] > 0 or self.noise[1] > 0:
            d_pos = d_pos + self.rng.normal(0.0, self.noise[0], 6)
            d_vel = d_vel + self.rng.normal(0.0, self.noise[1], 6)
        js, c = m.joint_state, m.contact
        js.header.stamp = c.header.stamp = m.state.header.stamp = stamp
        js.position, js.velocity, js.effort = (_f64(self.joints.to_wire(v))
                                               for v in (d_pos, d_vel, d_eff))
        (c.stance_leg, c.left_in_contact, c.right_in_contact, c.step_index, c.ground_force,
         c.stance_foot_x_m, c.fallen, c.fall_reason) = contact
        self.pub_state.publish(m.state)
        if self.observer_period_s > 0:                  # else: every period
            if p.t < self._next_observer_s - 1e-12:
                return
            # due: the next one is the next multiple of the observer period after this state
            self._next_observer_s = ((math.floor(p.t / self.observer_period_s + 1e-9) + 1)
                                     * self.observer_period_s)
        self.pub_contact.publish(c)
        imu, mi = sensors.imu(sensed), m.imu
        mi.header.stamp = stamp
        half = 0.5 * imu["pitch_rad"]
        mi.orientation.w, mi.orientation.y = math.cos(half), math.sin(half)
        mi.angular_velocity.y = imu["pitch_rate_radps"]
        mi.linear_acceleration.x, mi.linear_acceleration.z = (
            float(v) for v in imu["specific_force_mps2"])
        self.pub_imu.publish(mi)
        self.pub_js.publish(js)

    def _contact_values(self, sensed) -> tuple:
        """The ContactState fields of the current state (stance_leg ... fall_reason)."""
        p = self.plant
        c = sensors.contact_state(sensed)
        return (p.stance_leg, bool(c["left"]), bool(c["right"]), int(p.step_index),
                _f64(c["ground_force_n"]), float(p.stance_foot_x), bool(p.fallen),
                p.fall_reason)


class _StateMessages:
    """The plant's messages, made once (names, frames) and filled per tick: /clock, the
    controller's PlantState (its joint state and contact are the observers' messages too), and
    the IMU."""

    def __init__(self, joint_names):
        self.clock = Clock()
        self.joint_state = JointState(name=list(joint_names))
        self.contact = ContactState()
        self.state = PlantState(joint_state=self.joint_state, contact=self.contact)
        self.imu = Imu()
        self.imu.header.frame_id = "torso"


def main(args=None) -> int:
    """Executable ``plant_node``."""
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
