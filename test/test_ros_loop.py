"""The closed loop over ROS topics: the one-process demo, replanning by topic, the planner
node's answers to bad requests, and separate processes reproducing the one-process run."""
import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ros_env

from biped_controller.app.closed_loop import run_loop
from biped_controller.app.demo import DemoConfig, mass_factors_for, run_demo
from biped_planner.gait import GaitSpec
from biped_planner.model.joints import ACTUATED_JOINTS
from biped_planner.planner import plan_gait

VENV = Path(sys.prefix)
QUIET = {"progress": lambda line: None}
# probe_s=0 below: each test walks in its own domain (domain_coordinator), so there is no other
# graph to look for; the look itself is tested in test_recorder_faults.py
STRIDE_M = GaitSpec().stride_m


@pytest.mark.slow
def test_demo_walks_20_steps_over_topics(domain):
    r = run_demo(DemoConfig(steps=20, bag_dir=None, domain_id=domain, probe_s=0), **QUIET)
    assert r["steps_walked"] == 20 and not r["fell"], r["fall_reason"]
    assert r["step_map_eigenvalue"] < 1.0                          # stable; measured 0.41
    assert set(r["rms_tracking_error_rad"]) == set(ACTUATED_JOINTS)
    # the same cores as without ROS: measured 0.004-0.005 deg RMS, strides within 2e-7 m
    assert max(r["rms_tracking_error_rad"].values()) < np.radians(0.016)
    np.testing.assert_allclose(np.diff(r["footholds_m"]), STRIDE_M, atol=1.5e-6)


def test_the_pulse_gait_over_topics_keeps_within_the_motors(domain):
    """impulse_model pulse from the planner node's parameter to the controller over the
    GaitPlan: 6 steps, every step's demand within the effort limit (measured 6.53-6.70 N m of
    40), no period beyond it, no plant substep at it."""
    r = run_demo(DemoConfig(steps=6, impulse_model="pulse", eigenvalue=False, bag_dir=None,
                            domain_id=domain, probe_s=0), **QUIET)
    assert r["steps_walked"] == 6 and not r["fell"], r["fall_reason"]
    assert r["config"]["impulse_model"] == "pulse"
    assert len(r["peak_demand_nm"]) == 6 and max(r["peak_demand_nm"]) < r["effort_limit_nm"]
    assert sum(r["saturated_periods"]) == 0 and sum(r["saturated_substeps"]) == 0


@pytest.mark.slow
def test_replanning_request_on_the_topic_is_taken_at_a_step_boundary(domain):
    longer_m = 1.2 * STRIDE_M
    r = run_demo(DemoConfig(steps=17, replan_stride_m=longer_m, replan_at_step=5,
                            eigenvalue=False, bag_dir=None, domain_id=domain, probe_s=0), **QUIET)
    assert r["steps_walked"] == 17 and not r["fell"], r["fall_reason"]
    assert r["plans_used"] == 2
    strides = np.diff(r["footholds_m"])
    np.testing.assert_allclose(strides[:4], STRIDE_M, atol=1.5e-6)
    assert np.sum(np.abs(strides - longer_m) < 1.5e-6) >= 10       # >= 10 steps at the new one


def test_planner_node_answers_bad_requests_and_keeps_the_plan(ros):
    import rclpy
    from biped_msgs.msg import GaitPlan, GaitRequest
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from biped_planner.nodes.planner_node import PlannerNode
    from biped_planner.ros.qos import LATCHED

    ros.add(PlannerNode(context=ros.context))
    probe = ros.add(rclpy.create_node("probe", context=ros.context))
    answers, in_force = [], []
    probe.create_subscription(GaitPlan, "/biped/gait_response", answers.append,
                              QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE))
    probe.create_subscription(GaitPlan, "/biped/gait_plan", in_force.append, LATCHED)
    pub = probe.create_publisher(GaitRequest, "/biped/gait_request", 10)
    assert ros.spin_until(lambda: len(in_force) >= 1)             # the default gait at start-up
    assert in_force[-1].success and in_force[-1].request_id == "startup"
    assert ros.spin_until(lambda: pub.get_subscription_count() >= 1)   # the planner listens
    for rid, field, kw in (("bad-period", "period_s", {"period_s": -1.0}),
                           ("bad-method", "method", {"method": "magic"}),
                           ("bad-modes", "modes", {"modes": 0}),
                           ("bad-stride", "stride_m", {"stride_m": float("nan")})):
        pub.publish(GaitRequest(request_id=rid, **kw))
        assert ros.spin_until(lambda rid=rid: any(a.request_id == rid for a in answers))
        a = [a for a in answers if a.request_id == rid][-1]
        assert not a.success and a.message.startswith(field), a.message
    assert len(in_force) == 1                                     # never replaced by a failure
    shorter_m = 0.9 * STRIDE_M
    pub.publish(GaitRequest(request_id="good", stride_m=shorter_m))
    assert ros.spin_until(lambda: any(a.request_id == "good" for a in answers))
    good = [a for a in answers if a.request_id == "good"][-1]
    assert good.success and good.stride_m == shorter_m            # the node kept running
    assert ros.spin_until(lambda: in_force[-1].request_id == "good")
    assert len(good.trajectory.points) > 100


@pytest.mark.slow
def test_separate_processes_reproduce_the_one_process_run(domain, ros, tmp_path):
    import rclpy
    from biped_msgs.msg import WalkerState
    from sensor_msgs.msg import JointState

    from biped_planner.ros.qos import RELIABLE

    steps = 5
    embedded = run_demo(DemoConfig(steps=steps, eigenvalue=False, bag_dir=None, domain_id=domain,
                                    probe_s=0),
                        **QUIET)
    probe = ros.add(rclpy.create_node("probe", context=ros.context))
    stamps = {"state": None, "answer": None}
    probe.create_subscription(JointState, "/joint_states",
                              lambda m: stamps.__setitem__("state", m.header.stamp), RELIABLE)
    probe.create_subscription(WalkerState, "/biped/walker_state",
                              lambda m: stamps.__setitem__("answer", m.header.stamp), RELIABLE)
    exe = VENV / "lib" / "biped_locomotion"
    plant_json, ctl_json = tmp_path / "plant.json", tmp_path / "controller.json"
    common = dict(env=ros_env(domain), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [
        subprocess.Popen([str(exe / "planner_node")], **common),    # sim time: its default
        subprocess.Popen([str(exe / "controller_node"), "--ros-args",
                          "-p", f"summary_json:={ctl_json}"], **common),
        subprocess.Popen([str(exe / "plant_node"), "--ros-args", "-p", f"max_steps:={steps}",
                          "-p", "pace:=fast",
                          "-p", f"summary_json:={plant_json}"], **common),
    ]
    try:
        # the plant writes its summary at its last state; the run is over once the controller
        # has answered that state (its walker state carries the stamp)
        assert ros.spin_until(lambda: plant_json.exists(), timeout_s=240), "the run did not finish"
        assert ros.spin_until(lambda: stamps["answer"] is not None
                              and stamps["answer"] == stamps["state"], timeout_s=30)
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


# Over ROS: the uniform factors and one seeded per-link draw (the factors reach the plant node
# as parameters); all seven mismatches, the five seeded draws included, walk without ROS in
# test_closed_loop.py::test_model_mismatch_walks_20_steps, with the same plant and controller
# cores (15-35 s each over ROS here, ~2 s without).
@pytest.mark.slow
@pytest.mark.parametrize("factors", [(1.1,) * 5, (0.9,) * 5, mass_factors_for(seed=0)],
                         ids=["x1.1", "x0.9", "seed0"])
def test_demo_with_model_mismatch_walks_20_steps(domain, factors):
    r = run_demo(DemoConfig(steps=20, mass_factors=factors, eigenvalue=False, bag_dir=None,
                            domain_id=domain, probe_s=0), **QUIET)
    assert r["steps_walked"] == 20 and not r["fell"], (factors, r["fall_reason"])


@pytest.mark.slow
def test_demo_walks_another_robot_20_steps_and_compiles_nothing(domain):
    """`biped demo --robot rabbit` (its file's gait: 0.4 m in 0.8 s): the planner, controller
    and plant nodes take the robot by name; the compiled functions serve it (the cache gains
    no file)."""
    from biped_planner.compiled import cached_functions

    run_loop(plan_gait(), 1)                    # Table 1's functions compiled (or loaded)
    before = cached_functions()
    r = run_demo(DemoConfig(robot="rabbit", steps=20, stride_m=0.4, period_s=0.8,
                            eigenvalue=False, bag_dir=None, domain_id=domain, probe_s=0),
                 **QUIET)
    assert r["steps_walked"] == 20 and not r["fell"], r["fall_reason"]
    assert cached_functions() == before


@pytest.mark.slow
@pytest.mark.parametrize("impulse_ns", [0.3, -0.3])
def test_demo_push_at_mid_step_then_ten_more_steps(domain, impulse_ns):
    cfg = DemoConfig(steps=16, push_ns=impulse_ns, eigenvalue=False, bag_dir=None,
                     domain_id=domain, probe_s=0)
    r = run_demo(cfg, **QUIET)
    assert r["steps_walked"] == 16 and not r["fell"], r["fall_reason"]
    assert sum(t > cfg.push_time for t in r["step_times_s"]) >= 10    # the middle of step 5


@pytest.mark.bench
@pytest.mark.slow
def test_bench_loop_prints_its_figures(domain):
    """`biped bench loop`'s contract: real-time factors without ROS, over ROS in one process
    (bare and recorded) and as separate processes (bare and recorded), the recorder's CPU per
    message against a bare raw subscription's, the controller's callback latency and the
    messages per tick per topic, the recorder child's share of a core at 1x real time (zero
    loss), each printed and finite (the values are benchmark figures)."""
    from biped_controller.app.bench.loop import bench_loop

    lines = []
    r = bench_loop(steps=2, out=lines.append, domain_id=domain, recorder_s=1.0)
    text = "\n".join(lines)
    for key in ("bare_real_time_factor", "ros_real_time_factor", "ros_recorded_real_time_factor",
                "processes_real_time_factor", "processes_recorded_real_time_factor",
                "recorder_cpu_ratio"):
        assert np.isfinite(r[key]) and r[key] > 0, key
        assert f"{r[key]:.2f}x" in text, key
    for key in ("recorder_cpu_us_per_msg", "bare_subscription_cpu_us_per_msg",
                "controller_callback_p50_us", "controller_callback_p99_us"):
        assert np.isfinite(r[key]) and r[key] > 0, key
        assert f"{r[key]:.0f} us" in text, key
    assert r["controller_callback_p99_us"] >= r["controller_callback_p50_us"]
    share = r["recorder_core_share_realtime"]                 # Linux: /proc is there
    assert 0 < share < 2 and f"{100 * share:.1f} % of one core" in text
    assert r["recorder_realtime_lost"] == 0 and "lost 0" in text
    for topic, per_tick in r["messages_per_tick"].items():
        assert np.isfinite(per_tick) and f"{topic} {per_tick:.3f}" in text, topic
    # one state per 1 ms tick; TF from the state publisher (the demo's every topic)
    assert r["messages_per_tick"]["/joint_states"] == pytest.approx(1.0, abs=0.01)
    assert r["messages_per_tick"]["/tf"] > 0


@pytest.mark.bench
@pytest.mark.slow
def test_bench_profile_prints_where_a_tick_goes(domain):
    """`biped bench profile`'s contract: every timed part of the demo's tick and the message
    floor, printed and finite; a callback holds at least the parts under it."""
    from biped_controller.app.bench.profile import PARTS, bench_profile

    lines = []
    r = bench_profile(steps=1, out=lines.append, domain_id=domain)
    text = "\n".join(lines)
    parts = r["demo"]["parts_us_per_tick"]
    assert set(parts) == {label for *_, label in PARTS}
    for label, us in parts.items():
        assert np.isfinite(us) and us > 0 and f"{label + ':':<60} {us:6.1f}" in text, label
    assert parts["plant: command callback (all below)"] >= (
        parts["plant: integration (ExactPlant.advance)"]
        + parts["plant: publish the state (5 messages)"])
    assert r["demo"]["wall_us_per_tick"] > parts["controller: state callback (all below)"]
    floor = r["floor"]["wall_us_per_tick"]
    assert 0 < floor and f"{floor:.0f} us wall" in text


def test_observers_at_a_lower_rate_see_every_nth_state_and_the_walk_is_the_same(domain):
    """observer_rate_hz 100 at 1 kHz control: /joint_states, /biped/contact and /biped/imu
    carry one state in ten, /biped/plant_state every one; what is walked does not change
    (the controller reads the plant state only)."""
    cfg = dict(steps=2, eigenvalue=False, bag_dir=None, domain_id=domain, probe_s=0)
    every = run_demo(DemoConfig(**cfg), **QUIET)
    tenth = run_demo(DemoConfig(**cfg, extra_plant_params={"observer_rate_hz": 100.0}), **QUIET)
    states = tenth["messages_per_topic"]["/biped/plant_state"]
    assert states == every["messages_per_topic"]["/joint_states"]
    for topic in ("/joint_states", "/biped/contact", "/biped/imu"):
        # t = 0, 0.01, ... up to the last state: states / 10 rounded up
        assert tenth["messages_per_topic"][topic] == -(-states // 10), topic
    assert tenth["footholds_m"] == every["footholds_m"]
    assert tenth["step_times_s"] == every["step_times_s"]
