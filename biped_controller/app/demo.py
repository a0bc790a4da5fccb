"""``biped demo``: planner, controller and plant nodes in one process, one executor, over topics.

The nodes are the same classes ``ros2 run`` starts; here they share an executor (and a ROS
context of their own). The plant runs in lockstep, so the run is deterministic. Progress: a
line per step. The summary (and ``--json``) reports steps walked, falls, RMS tracking error
per joint, the dominant eigenvalue of the nominal loop's step-to-step map (finite differences,
without ROS), sim and wall time, and the plans used. With a bag, the recorder runs in a child
process (:mod:`biped_controller.app.recorder_process`) and the start-up plan waits until it
has matched every publisher.
"""
from __future__ import annotations

import collections
import json
import os
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biped_planner.model.joints import ACTUATED_JOINTS


@dataclass
class DemoConfig:
    steps: int = 20
    stride_m: float = 0.2
    period_s: float = 0.6
    mass_factors: tuple = (1.0,) * 5
    push_ns: float = 0.0
    push_time_s: float | None = None          # default: the middle of the 5th step
    mode: str = "phase-ct"
    replan_stride_m: float | None = None      # publish a GaitRequest with this stride ...
    replan_at_step: int = 5                   # ... when this step starts
    eigenvalue: bool = True
    wall_timeout_s: float = 600.0
    bag_dir: str | None = ""                  # "": runs/<timestamp>/; None: no bag
    analyze: bool = True                      # write the analysis next to the bag
    extra_plant_params: dict = field(default_factory=dict)


def run_demo(cfg: DemoConfig, progress=print) -> dict:
    import rclpy
    from biped_msgs.msg import GaitRequest
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from biped_controller.nodes.controller_node import ControllerNode
    from biped_controller.nodes.plant_node import PlantNode
    from biped_planner.nodes.planner_node import PlannerNode
    from biped_planner.ros.qos import RELIABLE
    from biped_planner.ros.runtime import counted_publisher

    push_time = cfg.push_time_s if cfg.push_time_s is not None else 4.5 * cfg.period_s
    context = rclpy.Context()
    # Ctrl-C ends the walk between control ticks (a flag the loop checks): rclpy's own handler
    # raised KeyboardInterrupt inside the executor's C++ callbacks, which came out as an
    # unrelated RuntimeError. A second Ctrl-C interrupts as usual.
    stop_requested = threading.Event()
    previous_handler = None
    if threading.current_thread() is threading.main_thread():
        previous_handler = signal.getsignal(signal.SIGINT)
        if previous_handler is None:                  # installed outside Python (rclpy's)
            previous_handler = signal.default_int_handler

        def on_sigint(_signum, _frame):
            stop_requested.set()
            signal.signal(signal.SIGINT, previous_handler)
        signal.signal(signal.SIGINT, on_sigint)
    rclpy.init(context=context, args=[], signal_handler_options=SignalHandlerOptions.NO)
    sim = [Parameter("use_sim_time", value=True)]
    recorder = None
    bag_dir = None
    try:
        if cfg.bag_dir is not None:
            from biped_controller.app.recorder_process import RecorderProcess
            from biped_controller.bags.writer import check_new_bag_folder, default_bag_name

            bag = check_new_bag_folder(cfg.bag_dir or Path("runs") / default_bag_name())  # fail early
            # its own process (started first: it imports rclpy while we build the nodes)
            recorder = RecorderProcess(str(bag))
        planner = PlannerNode(context=context, parameter_overrides=sim + [
            Parameter("stride_m", value=float(cfg.stride_m)), Parameter("period_s", value=float(cfg.period_s)),
            Parameter("plan_at_startup", value=recorder is None)])
        # the controller needs no /clock: it stamps with the state it answers, its timers are wall
        controller = ControllerNode(context=context, parameter_overrides=[Parameter("mode", value=cfg.mode)])
        plant_params = [Parameter("mass_factors", value=[float(x) for x in cfg.mass_factors]),
                        Parameter("inertia_factors", value=[float(x) for x in cfg.mass_factors]),
                        Parameter("push_impulse_ns", value=float(cfg.push_ns)),
                        Parameter("push_time_s", value=float(push_time) if cfg.push_ns else -1.0),
                        Parameter("max_steps", value=int(cfg.steps))]
        plant_params += [Parameter(k, value=v) for k, v in cfg.extra_plant_params.items()]
        plant = PlantNode(context=context, parameter_overrides=plant_params)
        executor = EventsExecutor(context=context)
        nodes = [planner, controller, plant]
        for n in nodes:
            executor.add_node(n)
        demo_sent = collections.Counter()
        request_pub = counted_publisher(controller, demo_sent, GaitRequest, "/biped/gait_request", RELIABLE)
        if recorder is not None:
            # nothing volatile is published before the start-up plan (the plant starts on it):
            # plan once every publisher has matched the recorder, and the bag misses nothing
            bag_dir = recorder.wait_ready()
            missing = recorder.wait_subscribed(nodes)
            if missing:
                progress(f"demo: the recorder has not subscribed to {', '.join(missing)}: their "
                         "first messages may be missing from the bag")
            progress(f"recording to {bag_dir} (recorder process {recorder.process.pid})")
            planner.plan_startup()
        wall0 = time.perf_counter()
        sim_wall0 = None
        last_step, replanned = -1, False
        interrupted = False
        try:
            while rclpy.ok(context=context) and not stop_requested.is_set():
                executor.spin_once(timeout_sec=0.05)
                if plant.started and sim_wall0 is None:
                    sim_wall0 = time.perf_counter()
                p = plant.plant
                if p.step_index != last_step and plant.started:
                    last_step = p.step_index
                    if last_step > 0:
                        progress(f"step {last_step:3d}  t = {p.t:6.3f} s  stance {p.stance_leg:<5}  "
                                 f"x = {p.stance_foot_x:6.3f} m  plan S = {controller.controller.plan.spec.stride_m} m")
                    if cfg.replan_stride_m and last_step == cfg.replan_at_step and not replanned:
                        req = GaitRequest(stride_m=float(cfg.replan_stride_m), period_s=float(cfg.period_s),
                                          request_id=f"replan-S{cfg.replan_stride_m}")
                        request_pub.publish(req)
                        replanned = True
                        progress(f"step {last_step:3d}: published GaitRequest stride {cfg.replan_stride_m} m")
                if p.fallen or p.step_index >= cfg.steps:
                    # let the last state's answer (and anything in flight) be processed, so that a
                    # run of separate processes with the same max_steps sees exactly the same
                    t_drain = time.perf_counter()
                    while time.perf_counter() - t_drain < 0.3:
                        executor.spin_once(timeout_sec=0.05)
                    break
                if time.perf_counter() - wall0 > cfg.wall_timeout_s:
                    progress("demo: wall-clock timeout")
                    break
        except (KeyboardInterrupt, ExternalShutdownException):
            interrupted = True
        interrupted = interrupted or stop_requested.is_set() or not rclpy.ok(context=context)
        if interrupted:
            progress(f"demo: interrupted at step {plant.plant.step_index}")
        wall = time.perf_counter() - (sim_wall0 or wall0)
        p = plant.plant
        errors = np.array(controller.errors) if controller.errors else np.zeros((0, 4))
        rms = np.sqrt(np.mean(errors ** 2, axis=0)) if len(errors) else np.full(4, np.nan)
        strides = [e for e in plant.events if e.kind == "heel_strike"]
        result = {
            "steps_walked": int(p.step_index), "fell": bool(p.fallen), "fall_reason": p.fall_reason,
            "rms_tracking_error_rad": dict(zip(ACTUATED_JOINTS, (float(x) for x in rms))),
            "sim_time_s": float(p.t), "wall_time_s": float(wall),
            "real_time_factor": float(p.t / wall) if wall > 0 else float("nan"),
            "plans_used": int(controller.plans_taken), "replans_requested": int(controller.replans_requested),
            "planner_answers": int(planner.answers),
            "messages_per_topic": dict(sum((n.messages_sent for n in (planner, controller, plant)),
                                           collections.Counter(demo_sent))),
            "step_times_s": [float(e.time_s) for e in strides],
            "footholds_m": [float(x) for x in plant.footholds],
            "controller_latency_s": {"p50": _pct(controller.latencies_s, 50), "p99": _pct(controller.latencies_s, 99)},
            "config": {"steps": cfg.steps, "stride_m": cfg.stride_m, "period_s": cfg.period_s,
                       "mass_factors": list(cfg.mass_factors), "push_ns": cfg.push_ns,
                       "push_time_s": push_time if cfg.push_ns else None, "mode": cfg.mode},
        }
        plan = controller.controller.plan if controller.controller else None
        result["interrupted"] = interrupted
        if recorder is not None:
            result["bag"] = str(bag_dir)
            if interrupted:                              # finish the bag now, no waiting
                recorder.interrupt()
            else:
                # the bag is complete once it holds what the nodes sent (bounded wait)
                counts = recorder.wait_counts(result["messages_per_topic"])
                short = {t: (counts.get(t, 0), n) for t, n in result["messages_per_topic"].items()
                         if counts.get(t, 0) < n}
                if short:
                    progress("demo: the bag is short of what was sent (recorded, sent): "
                             + ", ".join(f"{t} {c}/{n}" for t, (c, n) in sorted(short.items())))
                result["messages_recorded"] = dict(recorder.stop()["counts"])
            recorder = None
        for n in nodes:
            executor.remove_node(n)
            n.destroy_node()
    finally:
        if recorder is not None:            # an error or Ctrl-C on the way: finish the bag
            recorder.interrupt()
        if context.ok():
            rclpy.shutdown(context=context)
        if previous_handler is not None and not stop_requested.is_set():
            signal.signal(signal.SIGINT, previous_handler)
    if result["interrupted"]:
        return result                   # Ctrl-C: no analysis, no eigenvalue
    if "bag" in result and cfg.analyze:
        from biped_controller.analysis import analyze_bag

        out = Path(str(result["bag"]).rstrip("/") + "_analysis")
        report = analyze_bag(result["bag"], out)
        result["analysis"] = {"dir": str(out), "steps": report["steps"], "figures": report["figures"]}
        progress(f"analysis of the bag: {out}/report.md")
    if cfg.eigenvalue and plan is not None:
        from biped_controller.app.closed_loop import step_map_eigenvalue

        try:
            lam, _ = step_map_eigenvalue(plan)
            result["step_map_eigenvalue"] = lam
        except RuntimeError as exc:
            result["step_map_eigenvalue"] = None
            result["step_map_error"] = str(exc)
    return result


def _pct(values, q):
    return float(np.percentile(values, q)) if values else float("nan")


def summary_lines(r: dict) -> list[str]:
    rms = ", ".join(f"{k} {np.degrees(v):.3f}" for k, v in r["rms_tracking_error_rad"].items())
    lines = [f"walked {r['steps_walked']} steps" + (f", FELL: {r['fall_reason']}" if r["fell"] else ", no fall"),
             f"RMS tracking error (deg): {rms}",
             f"sim {r['sim_time_s']:.2f} s in {r['wall_time_s']:.2f} s wall: {r['real_time_factor']:.2f}x real time",
             f"plans used {r['plans_used']}, replans requested {r['replans_requested']}"]
    if "step_map_eigenvalue" in r:
        lam = r["step_map_eigenvalue"]
        lines.append(f"step-to-step map, dominant |eigenvalue|: {lam:.3f}" if lam is not None
                     else f"step-to-step map: {r.get('step_map_error')}")
    return lines


def write_json(r: dict, path) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(r, indent=1))


def demo_environment():
    """Environment defaults for a self-contained graph on this machine (platform notes)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
