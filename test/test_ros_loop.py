"""The closed loop over ROS topics: the one-process demo, replanning by topic, the planner
node's answers to bad requests, and separate processes reproducing the one-process run."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from biped_controller.app.demo import DemoConfig, run_demo

VENV = Path(sys.prefix)
def test_demo_walks_20_steps_over_topics(domain, tmp_path):
    r = run_demo(DemoConfig(steps=20, bag_dir=None), progress=lambda line: None)
    assert r["steps_walked"] == 20 and not r["fell"], r["fall_reason"]
    assert r["step_map_eigenvalue"] < 1.0
    for key in ("rms_tracking_error_rad", "sim_time_s", "wall_time_s", "real_time_factor", "plans_used"):
        assert key in r
    assert set(r["rms_tracking_error_rad"]) == {"stance_knee", "stance_hip", "swing_hip", "swing_knee"}
    assert max(r["rms_tracking_error_rad"].values()) < np.radians(0.1)
    np.testing.assert_allclose(np.diff(r["footholds_m"]), 0.2, atol=0.005)
    (tmp_path / "demo.json").write_text(json.dumps(r))


def test_replanning_request_on_the_topic_is_taken_at_a_step_boundary(domain):
    r = run_demo(DemoConfig(steps=17, replan_stride_m=0.24, replan_at_step=5, eigenvalue=False, bag_dir=None),
                 progress=lambda line: None)
    assert r["steps_walked"] == 17 and not r["fell"], r["fall_reason"]
    assert r["plans_used"] == 2
    strides = np.diff(r["footholds_m"])
    np.testing.assert_allclose(strides[:4], 0.2, atol=0.005)
    assert np.sum(np.abs(strides - 0.24) < 0.005) >= 10            # >= 10 steps at the new stride


def test_planner_node_answers_bad_requests_and_keeps_the_plan(domain):
    import rclpy
    from biped_msgs.msg import GaitPlan, GaitRequest
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from biped_planner.nodes.planner_node import PlannerNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    try:
        planner = PlannerNode(context=ctx)
        probe = rclpy.create_node("probe", context=ctx)
        answers, in_force = [], []
        probe.create_subscription(GaitPlan, "/biped/gait_response", answers.append,
                                  QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE))
        probe.create_subscription(GaitPlan, "/biped/gait_plan", in_force.append,
                                  QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                             durability=DurabilityPolicy.TRANSIENT_LOCAL))
        pub = probe.create_publisher(GaitRequest, "/biped/gait_request", 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(planner)
        ex.add_node(probe)

        def spin_until(cond, timeout=120.0):
            t0 = time.time()
            while not cond() and time.time() - t0 < timeout:
                ex.spin_once(timeout_sec=0.05)
            assert cond()

        spin_until(lambda: len(in_force) >= 1)                      # the default gait at start-up
        assert in_force[-1].success and in_force[-1].request_id == "startup"
        time.sleep(0.5)
        for rid, kw in (("bad-period", {"period_s": -1.0}), ("bad-method", {"method": "magic"}),
                        ("bad-modes", {"modes": 0}), ("bad-stride", {"stride_m": float("nan")})):
            pub.publish(GaitRequest(request_id=rid, **kw))
            spin_until(lambda: any(a.request_id == rid for a in answers))
            a = [a for a in answers if a.request_id == rid][-1]
            field = {"bad-period": "period_s", "bad-method": "method", "bad-modes": "modes",
                     "bad-stride": "stride_m"}[rid]
            assert not a.success and a.message.startswith(field), a.message
        assert len(in_force) == 1                                    # never replaced by a failure
        pub.publish(GaitRequest(request_id="good", stride_m=0.18))
        spin_until(lambda: any(a.request_id == "good" for a in answers))
        good = [a for a in answers if a.request_id == "good"][-1]
        assert good.success and abs(good.stride_m - 0.18) < 1e-12    # the node kept running
        spin_until(lambda: in_force[-1].request_id == "good")
        assert len(good.trajectory.points) > 100 and len(good.alpha) == 7
        planner.destroy_node()
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_separate_processes_reproduce_the_one_process_run(domain, tmp_path):
    steps = 5
    embedded = run_demo(DemoConfig(steps=steps, eigenvalue=False, bag_dir=None), progress=lambda line: None)
    exe = VENV / "lib" / "biped_locomotion"
    plant_json, ctl_json = tmp_path / "plant.json", tmp_path / "controller.json"
    common = dict(env=dict(os.environ), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [
        subprocess.Popen([str(exe / "planner_node"), "--ros-args", "-p", "use_sim_time:=true"], **common),
        subprocess.Popen([str(exe / "controller_node"), "--ros-args", "-p", f"summary_json:={ctl_json}"], **common),
        subprocess.Popen([str(exe / "plant_node"), "--ros-args", "-p", f"max_steps:={steps}",
                          "-p", f"summary_json:={plant_json}"], **common),
    ]
    try:
        t0 = time.time()
        while not plant_json.exists() and time.time() - t0 < 240:
            time.sleep(0.2)
        assert plant_json.exists(), "the separate-process run did not finish"
        time.sleep(1.0)
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    plant_summary = json.loads(plant_json.read_text())
    ctl_summary = json.loads(ctl_json.read_text())
    assert plant_summary["steps"] == embedded["steps_walked"] == steps
    np.testing.assert_allclose(plant_summary["footholds_m"], embedded["footholds_m"], atol=1e-12)
    for joint, value in embedded["rms_tracking_error_rad"].items():
        assert ctl_summary["rms_tracking_error_rad"][joint] == pytest.approx(value, abs=1e-9)


@pytest.mark.parametrize("factors", [(1.1,) * 5, (0.9,) * 5] + [
    tuple(float(x) for x in np.random.default_rng(k).uniform(0.9, 1.1, 5)) for k in range(5)],
    ids=["x1.1", "x0.9"] + [f"seed{k}" for k in range(5)])
def test_demo_with_model_mismatch_walks_20_steps(domain, factors):
    r = run_demo(DemoConfig(steps=20, mass_factors=factors, eigenvalue=False, bag_dir=None), progress=lambda line: None)
    assert r["steps_walked"] == 20 and not r["fell"], (factors, r["fall_reason"])


@pytest.mark.parametrize("impulse_ns", [0.3, -0.3])
def test_demo_push_at_mid_step_then_ten_more_steps(domain, impulse_ns):
    r = run_demo(DemoConfig(steps=16, push_ns=impulse_ns, eigenvalue=False, bag_dir=None), progress=lambda line: None)
    push_time = 4.5 * 0.6
    assert r["config"]["push_time_s"] == pytest.approx(push_time)
    assert r["steps_walked"] == 16 and not r["fell"], r["fall_reason"]
    assert sum(t > push_time for t in r["step_times_s"]) >= 10


def test_bench_loop_prints_its_figures(domain):
    """`biped bench loop`'s contract: real-time factors over ROS (bare and recorded), without
    ROS, and the controller's callback latency (the values are benchmark figures)."""
    from biped_controller.app.bench.loop import bench_loop

    lines = []
    r = bench_loop(steps=2, out=lines.append)
    text = "\n".join(lines)
    for key in ("ros_real_time_factor", "ros_recorded_real_time_factor", "bare_real_time_factor",
                "controller_callback_p50_us", "controller_callback_p99_us"):
        assert np.isfinite(r[key]) and r[key] > 0, key
        assert f"{r[key]:.2f}x" in text or f"{r[key]:.0f} us" in text, key
    assert r["controller_callback_p99_us"] >= r["controller_callback_p50_us"]
    assert r["messages_per_tick"]["/joint_states"] == pytest.approx(1.0, abs=0.01)  # one state per 1 ms tick
