"""``biped demo``: planner, controller, plant and state publisher nodes in one process, one
executor, over topics.

The nodes are the same classes ``ros2 run`` starts; here they share an executor (and a ROS
context of their own, on ``DemoConfig.domain_id``). The plant runs in lockstep, so the run is
deterministic. Progress: a line per step (with the step's peak demanded torque). The summary
(and ``--json``) reports steps walked, falls, RMS tracking error per joint, the dominant
eigenvalue of the nominal loop's step-to-step map (finite differences, without ROS), sim and
wall time, the plans used, and per step the torque accounting: the controller's peak demand
before the clip (``peak_demand_nm``) and its control periods beyond the effort limit
(``saturated_periods``), the plant's substeps at the limit (``saturated_substeps``).
With a bag, the recorder runs in a child process (:mod:`biped_controller.app.recorder_process`)
and the start-up plan waits until it has matched every publisher.
The plant's pace is ``DemoConfig.pace``: ``"fast"`` (the default, as fast as the loop goes) or
``"realtime"`` (sim time held back to wall time); the walk is the same
(:mod:`biped_controller.sim.pacing`). Its engine is ``DemoConfig.engine`` (the plant node's
``engine``: ``"exact"``, the default, or ``"mujoco"``). The eigenvalue is the exact engine's
alone: with MuJoCo it is not estimated, and the summary says so (``step_map_skipped``).

What ends a demo early, with the summary (and ``--json``) of what was walked:
- a start-up plan that fails (a valid but infeasible gait): at once, with the planner's message
  (``startup_plan_error``; exit 1, as ``biped plan``);
- the recorder child ending on its own (killed, or a full disk): noticed within a few control
  ticks of its exit (the kernel's teardown of the child takes ~5-15 ms), said in one line
  (``recorder_error``, ``bag_finished``); the walk stops there. A killed recorder's bag is not
  finished: ``biped bag recover`` saves all but its last ``flush_period_s``;
- Ctrl-C (``interrupted``, exit 130).
Before anything starts the demo looks at its ROS domain for another graph publishing its topics
(:data:`GRAPH_TOPICS`: a second demo, a replay) and refuses to start (:class:`DomainInUse`):
two graphs in one domain mix their messages. ``domain_id="auto"`` takes a free domain
(``domain_coordinator``) instead of ``$ROS_DOMAIN_ID``.
"""
from __future__ import annotations

import collections
import contextlib
import dataclasses
import json
import os
import re
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biped_controller.control.config import MODES, ControllerConfig
from biped_controller.sim.config import ENGINES
from biped_controller.sim.pacing import PACES
from biped_planner import checks
from biped_planner.fileio import write_text_atomic
from biped_planner.gait import GaitSpec
from biped_planner.model.params import DEFAULT_ROBOT, RobotParams

#: Per-link mass factors of ``--mass-seed K``: uniform in this range, seeded with K.
MASS_SEED_RANGE = (0.9, 1.1)
#: The most steps a demo can be asked for: the plant's ``max_steps`` is an int64 parameter.
MAX_STEPS = 2**63 - 1
#: The topics another graph in the demo's ROS domain must not publish: the plant's state and
#: clock, the commands, the plan in force (a second demo, or a replay of a demo's bag).
GRAPH_TOPICS = ("/clock", "/biped/plant_state", "/joint_states", "/biped/imu", "/biped/contact",
                "/biped/command", "/biped/gait_plan")
#: How long the demo looks for such a graph before it starts (s). A fresh participant here
#: saw an existing publisher of /clock after 0.13-0.30 s in 64 of 72 tries, but after 1.5-3.7 s
#: in the other 8 (Fast DDS, 2026-12-15, 2 cores; more initial announcements did not help:
#: the late ones wait for a periodic re-announcement, every 3 s): 0.5 s missed a running demo
#: about one time in nine. The plant and controller also warn if a second publisher of their
#: inputs appears while walking.
PROBE_S = 4.0


class DomainInUse(checks.FieldError):
    """Another graph publishes the demo's topics in its ROS domain (message: one line naming
    its nodes and what to do)."""


def mass_factors_for(scale: float | None = None, seed: int | None = None) -> tuple:
    """The five per-link mass (and inertia) factors of ``--mass-scale X`` (X for every link)
    or ``--mass-seed K`` (seeded draws in MASS_SEED_RANGE); nominal (1.0) without either."""
    if scale is not None and seed is not None:
        raise checks.FieldError("mass_scale: give --mass-scale or --mass-seed, not both")
    if scale is not None:
        return (checks.number("mass_scale", scale, gt=0),) * 5
    if seed is not None:
        seed = checks.integer("mass_seed", seed, ge=0)
        return tuple(float(x) for x in np.random.default_rng(seed).uniform(*MASS_SEED_RANGE, 5))
    return (1.0,) * 5


@dataclass
class DemoConfig:
    """What the demo walks. Gait defaults are GaitSpec's; SI units in the names."""

    robot: str = DEFAULT_ROBOT                # a shipped robot's name or a robot YAML
    steps: int = 20
    stride_m: float = GaitSpec.stride_m
    period_s: float = GaitSpec.period_s
    impulse_model: str = GaitSpec.impulse_model   # the planner's: ideal or pulse
    pulse_duration_s: float = GaitSpec.pulse_duration_s
    max_zero_dynamics_eigenvalue: float = GaitSpec.max_zero_dynamics_eigenvalue   # 0: no bound
    mass_factors: tuple = (1.0,) * 5          # per chain link, on mass and inertia
    push_ns: float = 0.0
    push_time_s: float | None = None          # None: the middle of the 5th step
    mode: str = ControllerConfig.mode
    replan_stride_m: float | None = None      # publish a GaitRequest with this stride ...
    replan_at_step: int = 5                   # ... when this step starts
    eigenvalue: bool = True
    wall_timeout_s: float = 600.0             # stop if no step starts for this long (wall)
    bag_dir: str | None = ""                  # "": runs/<timestamp>/; None: no bag
    analyze: bool = True                      # write the analysis next to the bag
    domain_id: int | str | None = None        # None: $ROS_DOMAIN_ID; "auto": a free domain
    probe_s: float = PROBE_S                  # look for another graph in the domain this long
    namespace: str = ""                       # the robot's nodes and topics under it ("": none)
    pace: str = "fast"                        # the plant's pace: fast or realtime (PACES)
    engine: str = "exact"                     # the plant's engine: exact or mujoco (ENGINES)
    extra_plant_params: dict = field(default_factory=dict)

    @property
    def push_time(self) -> float:
        """When the push comes (s of sim time)."""
        return self.push_time_s if self.push_time_s is not None else 4.5 * self.period_s

    def validated(self, robot: RobotParams) -> "DemoConfig":
        """Check every field for ``robot``; raise FieldError naming the first bad one.
        Returns self."""
        leg_length_m = robot.leg_length_m
        checks.integer("steps", self.steps, ge=1, le=MAX_STEPS)
        GaitSpec(stride_m=self.stride_m, period_s=self.period_s,
                 impulse_model=self.impulse_model, pulse_duration_s=self.pulse_duration_s,
                 max_zero_dynamics_eigenvalue=self.max_zero_dynamics_eigenvalue
                 ).validated(robot)
        checks.numbers("mass_factors", self.mass_factors, length=5, gt=0)
        checks.number("push_ns", self.push_ns)
        if self.push_time_s is not None:
            checks.number("push_time_s", self.push_time_s, ge=0)
        checks.one_of("mode", self.mode, MODES)
        if self.replan_stride_m is not None:
            checks.number("replan_stride_m", self.replan_stride_m, gt=0, lt=leg_length_m)
        checks.integer("replan_at_step", self.replan_at_step, ge=1)
        checks.number("wall_timeout_s", self.wall_timeout_s, gt=0)
        if self.domain_id is not None and self.domain_id != "auto":
            checks.integer("domain_id", self.domain_id, ge=0, le=232)
        checks.number("probe_s", self.probe_s, ge=0)
        checks.ros_namespace("namespace", self.namespace)
        checks.one_of("pace", self.pace, PACES)
        checks.one_of("engine", self.engine, ENGINES)
        return self


class _CtrlC:
    """Ctrl-C ends the walk between control ticks (a flag the loop checks): rclpy's own
    handler raised KeyboardInterrupt inside the executor's C++ callbacks, which came out as an
    unrelated RuntimeError. A second Ctrl-C interrupts as usual."""

    def __init__(self):
        self.requested = threading.Event()
        self._previous = None

    def __enter__(self) -> "_CtrlC":
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.getsignal(signal.SIGINT)
            if self._previous is None:                  # installed outside Python (rclpy's)
                self._previous = signal.default_int_handler
            signal.signal(signal.SIGINT, self._on_sigint)
        return self

    def _on_sigint(self, _signum, _frame):
        self.requested.set()
        signal.signal(signal.SIGINT, self._previous)

    def __exit__(self, *exc) -> None:
        if self._previous is not None and not self.requested.is_set():
            signal.signal(signal.SIGINT, self._previous)


def run_demo(cfg: DemoConfig, progress=print) -> dict:
    """Walk ``cfg.steps`` steps over ROS topics; returns the summary (see the module
    docstring). The config must be valid (:meth:`DemoConfig.validated`). DomainInUse if another
    graph publishes the demo's topics in its ROS domain (nothing has started then)."""
    from biped_planner.ros.runtime import ros_context

    with contextlib.ExitStack() as stack:
        if cfg.domain_id == "auto":
            cfg = dataclasses.replace(cfg, domain_id=stack.enter_context(_free_domain()))
            progress(f"ROS domain {cfg.domain_id} (--domain-id auto): ROS_DOMAIN_ID="
                     f"{cfg.domain_id} shows it in ros2 topic echo, RViz, Foxglove")
        ctrl_c = stack.enter_context(_CtrlC())
        context = stack.enter_context(ros_context(domain_id=cfg.domain_id))
        if cfg.probe_s > 0:
            progress(f"looking {cfg.probe_s:g} s for another graph in ROS domain "
                     f"{context.get_domain_id()}")
        check_domain_free(context, cfg.probe_s, namespace=cfg.namespace)
        result, plan = _walk(cfg, context, ctrl_c.requested, progress)
        result["ros_domain_id"] = int(context.get_domain_id())
    if result["interrupted"]:
        return result                   # Ctrl-C: no analysis, no eigenvalue
    if "bag" in result and cfg.analyze and _analysable(result):
        from biped_controller.analysis import analyze_bag

        out = Path(str(result["bag"]).rstrip("/") + "_analysis")
        # the bag's /robot_description is the model; the robot file adds R/K_T^2 and gravity
        report = analyze_bag(result["bag"], out, robot=cfg.robot, namespace=cfg.namespace)
        result["analysis"] = {"dir": str(out), "steps": report["steps"],
                              "figures": report["figures"]}
        progress(f"analysis of the bag: {out}/report.md")
    if cfg.eigenvalue and plan is not None and cfg.engine != "exact":
        # MuJoCo's step map has no usable finite-difference derivative: its strike lands on the
        # timestep grid (0.1 ms) once the contact has settled, and a perturbed state is not in
        # contact equilibrium. step_map_eigenvalue(plan_gait(), plant_config=PlantConfig(
        # engine="mujoco"), eps=E) gave |lambda| 250, 3600, 163 at E = 1e-6, 1e-5, 1e-4 and a
        # slipping perturbed step at 1e-3 and 1e-2 (exact engine: 0.41; 2026-12-24, 5-6 s each)
        result["step_map_skipped"] = (f"not estimated with engine {cfg.engine} (the exact "
                                      f"engine's alone)")
    elif cfg.eigenvalue and plan is not None:
        from biped_controller.app.closed_loop import step_map_eigenvalue

        try:
            from biped_controller.sim.config import PlantConfig

            lam, _ = step_map_eigenvalue(plan, plant_config=PlantConfig(robot=cfg.robot),
                                         control_period_s=result["control_period_s"])
            result["step_map_eigenvalue"] = lam
        except RuntimeError as exc:
            result["step_map_eigenvalue"] = None
            result["step_map_error"] = str(exc)
    return result


def _analysable(result: dict) -> bool:
    """A bag worth analysing: a walk was recorded and the recorder finished it normally (after
    a recorder failure the bag needs ``biped bag recover`` first, or the disk is full)."""
    return (result["steps_walked"] > 0 and "recorder_error" not in result
            and "startup_plan_error" not in result)


@contextlib.contextmanager
def _free_domain():
    """A ROS domain id no other user of ``domain_coordinator`` holds, for the with block."""
    try:
        from domain_coordinator import domain_id
    except ImportError:
        raise checks.FieldError("domain_id: --domain-id auto needs the domain_coordinator "
                                "package (ros-jazzy-domain-coordinator)") from None
    with domain_id() as d:
        yield int(d)


def check_domain_free(context, window_s: float = PROBE_S, topics=GRAPH_TOPICS,
                      namespace: str = "") -> None:
    """Look ``window_s`` for publishers of ``topics`` (within ``namespace``) in the context's
    ROS domain (before the demo's own nodes exist); DomainInUse naming them and what to do if
    there are any."""
    topics = [checks.ros_namespace("namespace", namespace) + t for t in topics]
    from rclpy.node import Node

    from biped_controller.nodes.plant_node import endpoint_node

    if window_s <= 0:
        return
    node = Node("demo_domain_probe", context=context)
    try:
        deadline = time.monotonic() + window_s
        found = {}
        while not found and time.monotonic() < deadline:
            found = {t: infos for t in topics if (infos := node.get_publishers_info_by_topic(t))}
            if not found:
                time.sleep(0.02)
        if not found:
            return
        # the node names come with a participant's discovery data, a moment after its topics
        names_by = time.monotonic() + 1.0
        while time.monotonic() < names_by and any(
                endpoint_node(i) == "?" for infos in found.values() for i in infos):
            time.sleep(0.02)
            found = {t: node.get_publishers_info_by_topic(t) or infos
                     for t, infos in found.items()}
    finally:
        node.destroy_node()
    domain = context.get_domain_id()
    nodes = sorted({endpoint_node(i) for infos in found.values() for i in infos})
    others = [d for d in (1, 2, 3) if d != domain][0]
    raise DomainInUse(
        f"domain_id: ROS domain {domain} is in use: {', '.join(nodes)} publish "
        f"{', '.join(sorted(found))} (another biped demo, or a replay?); two graphs in one "
        f"domain mix their messages. Run this robot under a namespace of its own: biped demo "
        f"--namespace /robot2 ...; or in another domain: ROS_DOMAIN_ID={others} biped demo ..., "
        f"or biped demo --domain-id auto")


def _recorder_env(cfg: DemoConfig) -> dict | None:
    """The recorder child's environment: ours, on the demo's domain."""
    if cfg.domain_id is None:
        return None
    return dict(os.environ, ROS_DOMAIN_ID=str(cfg.domain_id))


class _Answers:
    """The planner's answers on /biped/gait_response, as the demo sees them: the latest, to end
    a demo whose start-up plan failed."""

    def __init__(self, node):
        from biped_msgs.msg import GaitPlan

        from biped_planner.ros.qos import REQUEST_QOS

        self.latest = None
        self.subscription = node.create_subscription(GaitPlan, "biped/gait_response",
                                                     self._on_answer, REQUEST_QOS)

    def _on_answer(self, msg) -> None:
        self.latest = msg

    def failed(self) -> str | None:
        """The latest answer's message if it is a failure (None if it succeeded or none
        came)."""
        msg = self.latest
        if msg is None or msg.success:
            return None
        return f"request '{msg.request_id}': {msg.message}"


def _walk(cfg: DemoConfig, context, stop_requested: threading.Event, progress):
    """Start the nodes (and the recorder child), walk, stop; returns (summary, plan)."""
    import rclpy
    from biped_msgs.msg import GaitRequest
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from biped_controller.nodes.controller_node import ControllerNode
    from biped_controller.nodes.plant_node import PlantNode
    from biped_planner.nodes.planner_node import PlannerNode
    from biped_planner.nodes.state_publisher_node import StatePublisherNode
    from biped_planner.ros.qos import REQUEST_QOS
    from biped_planner.ros.runtime import counted_publisher, namespace_arguments, spin_until

    recorder = None
    try:
        if cfg.bag_dir is not None:
            from biped_controller.app.recorder_process import RecorderProcess
            from biped_controller.bags.writer import check_new_bag_folder, default_bag_name

            bag = check_new_bag_folder(cfg.bag_dir or Path("runs") / default_bag_name())
            # its own process (started first: it imports rclpy while we build the nodes)
            ns = checks.ros_namespace("namespace", cfg.namespace)
            recorder = RecorderProcess(str(bag), env=_recorder_env(cfg), namespace=ns,
                                       regex=f"{re.escape(ns)}/.*" if ns else "",
                                       use_sim_time=True)
        # the start-up plan waits until the demo listens for the planner's answer (and, with a
        # bag, until the recorder has matched every publisher)
        robot = [Parameter("robot", value=str(cfg.robot))]
        # every node on sim time (their default), under the namespace if one is given
        remaps = namespace_arguments(cfg.namespace)
        planner = PlannerNode(context=context, cli_args=remaps, parameter_overrides=robot + [
            Parameter("stride_m", value=float(cfg.stride_m)),
            Parameter("period_s", value=float(cfg.period_s)),
            Parameter("impulse_model", value=str(cfg.impulse_model)),
            Parameter("pulse_duration_s", value=float(cfg.pulse_duration_s)),
            Parameter("max_zero_dynamics_eigenvalue",
                      value=float(cfg.max_zero_dynamics_eigenvalue)),
            Parameter("plan_at_startup", value=False)])
        # (the controller stamps with the state it answers, its timers are wall)
        controller = ControllerNode(context=context, cli_args=remaps, parameter_overrides=robot + [
            Parameter("mode", value=cfg.mode)])
        factors = [float(x) for x in cfg.mass_factors]
        plant_params = [Parameter("mass_factors", value=factors),
                        Parameter("inertia_factors", value=factors),
                        Parameter("push_impulse_ns", value=float(cfg.push_ns)),
                        Parameter("push_time_s", value=float(cfg.push_time) if cfg.push_ns
                                  else -1.0),
                        Parameter("max_steps", value=int(cfg.steps)),
                        Parameter("pace", value=str(cfg.pace)),
                        Parameter("engine", value=str(cfg.engine))] + robot
        plant_params += [Parameter(k, value=v) for k, v in cfg.extra_plant_params.items()]
        plant = PlantNode(context=context, cli_args=remaps, parameter_overrides=plant_params)
        # TF of the plant's joint states and contact (/tf, /tf_static: RViz, Foxglove, the bag)
        state_publisher = StatePublisherNode(context=context, cli_args=remaps)
        executor = EventsExecutor(context=context)
        nodes = [planner, controller, plant, state_publisher]
        for n in nodes:
            executor.add_node(n)
        demo_sent = collections.Counter()
        request_pub = counted_publisher(controller, demo_sent, GaitRequest, "biped/gait_request",
                                        REQUEST_QOS)
        answers = _Answers(controller)
        bag_dir = None
        if recorder is not None:
            # nothing volatile is published before the start-up plan (the plant starts on it):
            # plan once every publisher has matched the recorder, and the bag misses nothing
            bag_dir = recorder.wait_ready()
            missing = recorder.wait_subscribed(nodes)
            if missing:
                progress(f"demo: the recorder has not subscribed to {', '.join(missing)}: their "
                         "first messages may be missing from the bag")
            progress(f"recording to {bag_dir} (recorder process {recorder.process.pid})")
        spin_until(executor, lambda: planner.pub_response.get_subscription_count() > 0,
                   timeout_s=10.0)
        planner.plan_startup()
        wall0 = time.perf_counter()
        sim_wall0 = None
        recorder_cpu0 = None
        last_step, replanned = -1, False
        progress_wall = wall0                   # when the last step started (wall)
        interrupted = False
        plan_error = recorder_error = None
        try:
            while rclpy.ok(context=context) and not stop_requested.is_set():
                executor.spin_once(timeout_sec=0.05)
                if recorder is not None and recorder.ended():
                    recorder_error = recorder.end_reason()    # killed, or a full disk
                    break
                if plant.started and sim_wall0 is None:
                    sim_wall0 = time.perf_counter()
                    recorder_cpu0 = recorder.cpu_time_s() if recorder is not None else None
                if not plant.started and answers.latest is not None:
                    plan_error = answers.failed()
                    if plan_error is not None and planner.idle():   # nothing else coming
                        break
                p = plant.plant
                if p.step_index != last_step and plant.started:
                    last_step, progress_wall = p.step_index, time.perf_counter()
                    if last_step > 0:
                        # the step just ended's peak demand: complete (lockstep: the command
                        # that walked it to the strike has been computed)
                        # (in lockstep the step's account is complete once the plant left it)
                        peak = controller.account.peak_of(last_step - 1)
                        progress(f"step {last_step:3d}  t = {p.t:6.3f} s  stance "
                                 f"{p.stance_leg:<5}  x = {p.stance_foot_x:6.3f} m  plan S = "
                                 f"{controller.controller.plan.spec.stride_m} m"
                                 + (f"  peak |tau| {peak:.2f} N m" if peak is not None else ""))
                    if cfg.replan_stride_m and last_step == cfg.replan_at_step and not replanned:
                        req = GaitRequest(stride_m=float(cfg.replan_stride_m),
                                          period_s=float(cfg.period_s),
                                          impulse_model=str(cfg.impulse_model),
                                          pulse_duration_s=float(cfg.pulse_duration_s),
                                          max_zero_dynamics_eigenvalue=float(
                                              cfg.max_zero_dynamics_eigenvalue),
                                          request_id=f"replan-S{cfg.replan_stride_m}")
                        request_pub.publish(req)
                        replanned = True
                        progress(f"step {last_step:3d}: published GaitRequest stride "
                                 f"{cfg.replan_stride_m} m")
                if p.fallen or p.step_index >= cfg.steps:
                    # the controller's answer to the last state is part of the run (a run of
                    # separate processes with the same max_steps sees it too): spin until it
                    # has answered, not for a fixed time
                    deadline = time.monotonic() + 10.0
                    while ((plant.publish_pending or not controller.answered(plant.state_stamp))
                           and time.monotonic() < deadline):
                        executor.spin_once(timeout_sec=0.05)
                    break
                if time.perf_counter() - progress_wall > cfg.wall_timeout_s:
                    # a stalled graph; a long walk (biped demo --steps 6000) is not one
                    progress(f"demo: wall-clock timeout: no step for {cfg.wall_timeout_s:g} s")
                    break
        except (KeyboardInterrupt, ExternalShutdownException):
            interrupted = True
        interrupted = interrupted or stop_requested.is_set() or not rclpy.ok(context=context)
        if interrupted:
            progress(f"demo: interrupted at step {plant.plant.step_index}")
        if plan_error is not None and not plant.started:
            progress(f"demo: the start-up plan failed: {plan_error}")
        wall = time.perf_counter() - (sim_wall0 or wall0)
        recorder_cpu1 = recorder.cpu_time_s() if recorder is not None else None
        result = _summary(cfg, planner, controller, plant, demo_sent, wall,
                          others=(state_publisher,))
        result["interrupted"] = interrupted
        result["control_period_s"] = float(plant.control_period_s)
        result["pacing"] = plant.pace.summary()
        if recorder_cpu0 is not None and recorder_cpu1 is not None and wall > 0:
            # the recorder child's CPU time over the walk's wall time: its share of one core
            result["recorder_core_share"] = (recorder_cpu1 - recorder_cpu0) / wall
        # a second graph that appeared in the domain while walking (the nodes warned then)
        result["graph_warnings"] = (plant.publisher_watch.warnings
                                    + controller.publisher_watch.warnings)
        if plan_error is not None and not plant.started:
            result["startup_plan_error"] = plan_error
        plan = controller.controller.plan if controller.controller else None
        if recorder is not None:
            result["bag"] = str(bag_dir)
            if recorder_error is None and interrupted:   # finish the bag now, no waiting
                recorder.interrupt()
            elif recorder_error is None:
                recorder_error = _finish_recording(recorder, result, progress)
            if recorder_error is not None:
                result["recorder_error"] = recorder_error
                result["bag_finished"] = recorder.bag_finished()
                progress(_recorder_failure_line(recorder_error, result, plant.plant))
            recorder = None
        for n in nodes:
            executor.remove_node(n)
            n.destroy_node()
        return result, plan
    finally:
        if recorder is not None:            # an error or Ctrl-C on the way: finish the bag
            recorder.interrupt()


def _finish_recording(recorder, result: dict, progress) -> str | None:
    """Wait (bounded) until the bag holds what the nodes sent, then stop the recorder; returns
    None, or why the recorder ended on its own meanwhile."""
    from biped_controller.app.recorder_process import RecorderDied

    try:
        counts = recorder.wait_counts(result["messages_per_topic"])
        short = {t: (counts.get(t, 0), n) for t, n in result["messages_per_topic"].items()
                 if counts.get(t, 0) < n}
        if short:
            progress("demo: the bag is short of what was sent (recorded, sent): "
                     + ", ".join(f"{t} {c}/{n}" for t, (c, n) in sorted(short.items())))
        result["messages_recorded"] = dict(recorder.stop()["counts"])
    except RecorderDied as exc:
        return str(exc)
    return None


def _recorder_failure_line(error: str, result: dict, p) -> str:
    """The one line that says the recorder ended on its own, where, and what to do."""
    from biped_controller.nodes.recorder_node import DEFAULT_FLUSH_PERIOD_S

    bag = result["bag"]
    line = f"demo: {error}, at step {p.step_index} (t = {p.t:.3f} s): the walk stops there"
    if not result["bag_finished"]:
        line += (f"; the bag {bag} is not finished: biped bag recover {bag} saves what the "
                 f"recorder had written (all but its last {DEFAULT_FLUSH_PERIOD_S:g} s at most)")
    return line


def _summary(cfg: DemoConfig, planner, controller, plant, demo_sent, wall_s: float,
             others=()) -> dict:
    """The run's summary (the ``--json`` keys); ``others``: more nodes whose messages count."""
    p = plant.plant
    sent = sum((n.messages_sent for n in (planner, controller, plant, *others)),
               collections.Counter(demo_sent))
    ctl = controller.summary()
    return {
        "steps_walked": int(p.step_index), "fell": bool(p.fallen), "fall_reason": p.fall_reason,
        "rms_tracking_error_rad": ctl["rms_tracking_error_rad"],
        "sim_time_s": float(p.t), "wall_time_s": float(wall_s),
        "real_time_factor": float(p.t / wall_s) if wall_s > 0 else float("nan"),
        "plans_used": int(controller.plans_taken),
        "replans_requested": int(controller.replans_requested),
        "planner_answers": int(planner.answers),
        "messages_per_topic": dict(sent),
        "step_times_s": list(plant.step_times_s),
        "footholds_m": [float(x) for x in plant.footholds],
        # torque accounting per step (entry k: step k, strike k to k + 1): the controller's
        # peak |demand| before the clip (N m) and its periods beyond the effort limit, the
        # plant's substeps at the limit
        "effort_limit_nm": ctl["effort_limit_nm"],
        "peak_demand_nm": ctl["peak_demand_nm"], "saturated_periods": ctl["saturated_periods"],
        "saturated_substeps": list(plant.saturated_substeps),
        # to the histogram's resolution (LogHistogram: 0.5 %)
        "controller_latency_s": {"p50": controller.latency_s.percentile(50),
                                 "p99": controller.latency_s.percentile(99)},
        "config": {"steps": cfg.steps, "stride_m": cfg.stride_m, "period_s": cfg.period_s,
                   "mass_factors": list(cfg.mass_factors), "push_ns": cfg.push_ns,
                   "push_time_s": cfg.push_time if cfg.push_ns else None, "mode": cfg.mode,
                   "pace": cfg.pace, "engine": cfg.engine,
                   "impulse_model": cfg.impulse_model,
                   "pulse_duration_s": cfg.pulse_duration_s,
                   "max_zero_dynamics_eigenvalue": cfg.max_zero_dynamics_eigenvalue},
    }


def summary_lines(r: dict) -> list[str]:
    """The summary as lines for a terminal."""
    rms = ", ".join(f"{k} {np.degrees(v):.3f}" for k, v in r["rms_tracking_error_rad"].items())
    lines = [f"walked {r['steps_walked']} steps"
             + (f", FELL: {r['fall_reason']}" if r["fell"] else ", no fall"),
             f"RMS tracking error (deg): {rms}",
             f"sim {r['sim_time_s']:.2f} s in {r['wall_time_s']:.2f} s wall: "
             f"{r['real_time_factor']:.2f}x real time",
             f"plans used {r['plans_used']}, replans requested {r['replans_requested']}"]
    if r.get("peak_demand_nm"):
        lines.append(f"torque: peak demand {max(r['peak_demand_nm']):.2f} N m (limit "
                     f"{r['effort_limit_nm']:g} N m), control periods beyond the limit "
                     f"{sum(r['saturated_periods'])}, plant substeps at the limit "
                     f"{sum(r['saturated_substeps'])}")
    if "step_map_eigenvalue" in r:
        lam = r["step_map_eigenvalue"]
        lines.append(f"step-to-step map, dominant |eigenvalue|: {lam:.3f}" if lam is not None
                     else f"step-to-step map: {r.get('step_map_error')}")
    elif "step_map_skipped" in r:
        lines.append(f"step-to-step map: {r['step_map_skipped']}")
    return lines


def write_json(r: dict, path) -> None:
    """Write the summary as JSON (the folder is created)."""
    write_text_atomic(path, json.dumps(r, indent=1))


def demo_environment():
    """Environment defaults for a self-contained graph on this machine (platform notes)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
