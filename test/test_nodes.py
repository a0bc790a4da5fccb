"""Node behaviours: requests queued behind a solve (latest, fifo), markers, safe mode,
free-running plant, gait adjustment, bad parameters."""
import subprocess
import sys

import numpy as np
import pytest
from conftest import ros_env

from biped_controller.control.gait_adjust import AdjustConfig, GaitAdjuster
from biped_controller.sim import sensors
from biped_planner.gait import GaitSpec


def test_gait_adjuster_requests_a_replan_only_for_a_persistent_deviation():
    spec = GaitSpec()
    config = AdjustConfig(gain=0.5, stride_threshold_m=0.03, persist_steps=2)
    adj = GaitAdjuster(spec.stride_m, spec.period_s, config)
    on_plan = (spec.period_s, spec.stride_m)
    fast = (0.5 / 0.6 * spec.period_s, 1.25 * spec.stride_m)        # 25 % longer, 17 % quicker
    assert adj.on_touchdown(*on_plan) is None
    assert adj.on_touchdown(*on_plan) is None
    assert adj.on_touchdown(*fast) is None                          # fast once: not yet
    wanted = adj.on_touchdown(*fast)                                # fast twice: replan
    assert wanted is not None
    stride, period = wanted
    assert stride > spec.stride_m + config.stride_threshold_m
    assert config.period_min_s <= period < spec.period_s
    assert adj.on_touchdown(*fast) is None                          # one request per plan
    adj.set_plan(*wanted)
    assert adj.on_touchdown(wanted[1], wanted[0]) is None


def test_gait_adjuster_learns_a_persistent_slowdown_instead_of_chasing_it():
    """A robot heavier than the controller's model walks every plan about 20 % slower (rabbit
    x1.1: 0.96-0.98 s for 0.8 s). Asking for the period it walks gave a slower plan that it
    walked slower again, until it fell (0.93, 1.12, 1.27 s): the adjuster now learns the time
    ratio and asks for nothing; a faster walk on top of it is still answered."""
    spec = GaitSpec()
    config = AdjustConfig()
    adj = GaitAdjuster(spec.stride_m, spec.period_s, config)
    slow = (1.2 * spec.period_s, spec.stride_m)
    for _ in range(30):
        assert adj.on_touchdown(*slow) is None
    assert adj.time_ratio == pytest.approx(1.2, rel=1e-3)
    fast = (0.5 / 0.6 * slow[0], 1.25 * spec.stride_m)     # 25 % longer, 17 % quicker than now
    assert adj.on_touchdown(*fast) is None
    wanted = adj.on_touchdown(*fast)
    assert wanted is not None and wanted[0] > spec.stride_m + config.stride_threshold_m
    assert wanted[1] < spec.period_s                       # a quicker plan than the one in use


@pytest.mark.parametrize("policy", ["latest", "fifo"])
def test_requests_queued_behind_a_solve_by_policy(ros, policy):
    """While the planner solves one request, two more arrive. latest: the second is answered
    "superseded" as soon as the third arrives; the first and the third are solved. fifo: all
    three are solved, in the order they arrived. Either way: one answer per request."""
    import rclpy
    from biped_msgs.msg import GaitPlan, GaitRequest
    from rclpy.parameter import Parameter

    from biped_planner.nodes.planner_node import PlannerNode
    from biped_planner.ros.qos import REQUEST_QOS

    planner = ros.add(PlannerNode(context=ros.context, parameter_overrides=[
        Parameter("request_policy", value=policy)]))
    probe = ros.add(rclpy.create_node("probe", context=ros.context))
    answers = []
    probe.create_subscription(GaitPlan, "/biped/gait_response", answers.append, REQUEST_QOS)
    pub = probe.create_publisher(GaitRequest, "/biped/gait_request", REQUEST_QOS)
    assert ros.spin_until(lambda: any(a.request_id == "startup" for a in answers))
    assert ros.spin_until(lambda: pub.get_subscription_count() >= 1 and planner.idle())
    stride_m = GaitSpec().stride_m
    # an extreme weight: the solver iterates to its limit from both starts (seconds), and the
    # request fails without leaving anything behind
    pub.publish(GaitRequest(request_id="a", impulse_weight=1e300))
    assert ros.spin_until(planner.solving)
    pub.publish(GaitRequest(request_id="b", stride_m=0.95 * stride_m))
    pub.publish(GaitRequest(request_id="c", stride_m=1.05 * stride_m))
    assert ros.spin_until(lambda: {"a", "b", "c"} <= {a.request_id for a in answers})
    by_id = {a.request_id: a for a in answers}
    assert not by_id["a"].success and "superseded" not in by_id["a"].message
    if policy == "latest":
        assert not by_id["b"].success and by_id["b"].message == "superseded by request 'c'"
    else:
        assert by_id["b"].success, by_id["b"].message
        assert [a.request_id for a in answers] == ["startup", "a", "b", "c"]
    assert by_id["c"].success, by_id["c"].message
    assert len(answers) == 4                                        # startup, a, b, c: once each


def test_markers_safe_mode_and_free_running_plant(ros):
    import rclpy
    from biped_msgs.msg import WalkerState
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray
    from visualization_msgs.msg import MarkerArray

    from biped_controller.nodes.controller_node import ControllerNode
    from biped_controller.nodes.plant_node import PlantNode
    from biped_planner.nodes.planner_node import PlannerNode
    from biped_planner.ros.qos import RELIABLE

    planner = PlannerNode(context=ros.context)
    plant = PlantNode(context=ros.context, parameter_overrides=[Parameter("lockstep", value=False)])
    controller = ControllerNode(context=ros.context,
                                parameter_overrides=[Parameter("state_timeout_s", value=0.5)])
    probe = rclpy.create_node("probe", context=ros.context)
    markers, states, clocks = [], [], []
    probe.create_subscription(MarkerArray, "/biped/markers", markers.append, 10)
    probe.create_subscription(WalkerState, "/biped/walker_state", states.append, RELIABLE)
    probe.create_subscription(Clock, "/clock", clocks.append, 10)
    effort = probe.create_publisher(Float64MultiArray, "/biped/effort_controller/commands", 10)
    ros.add(planner, plant, controller, probe)
    # free-running: the plant advances on its wall timer, with or without commands
    assert ros.spin_until(lambda: len(clocks) > 50)
    effort.publish(Float64MultiArray(data=[0.0, 0.0, 0.0, 0.0]))
    effort.publish(Float64MultiArray(data=[1.0, 2.0]))              # malformed: ignored, no crash

    def sim_time(msg):
        return msg.clock.sec + 1e-9 * msg.clock.nanosec
    t_a = sim_time(clocks[-1])
    assert ros.spin_until(lambda: sim_time(clocks[-1]) > t_a + 0.02)
    # markers of the robot from the plant's state (~30 Hz, node clock)
    assert ros.spin_until(lambda: len(markers) > 0)
    assert len(markers[-1].markers) == 5 and markers[-1].markers[0].header.frame_id == "world"
    assert ros.spin_until(lambda: len(states) > 0)                  # the controller answers
    # no more state: the controller goes to safe mode (damping only) and says so
    ros.executor.remove_node(plant)
    plant.destroy_node()
    assert ros.spin_until(lambda: states[-1].mode == WalkerState.MODE_SAFE, timeout_s=10.0)
    assert "no state" in states[-1].reason


def test_a_controller_without_a_plan_does_not_answer_the_plant(ros, plan):
    """A plant state before any plan gets no command (a lockstep plant waits and re-sends it:
    answering zero torques made a plant walk on them and fall before its first step, once in
    CI); the re-sent state is answered once the plan is there."""
    from biped_msgs.msg import PlantState

    from biped_controller.nodes.controller_node import ControllerNode
    from biped_planner.model.joints import chain_to_physical
    from biped_planner.ros.messages import plan_to_msg

    controller = ControllerNode(context=ros.context)
    ev = plan.evaluate([0.0])
    state = PlantState()
    state.header.stamp.nanosec = 1000
    state.contact.stance_leg = "left"
    names = list(controller.joints.names)
    state.joint_state.name = names
    state.joint_state.position = [float(x) for x in
                                  controller.joints.to_wire(chain_to_physical(ev["q"][0], "left"))]
    state.joint_state.velocity = [float(x) for x in
                                  controller.joints.to_wire(chain_to_physical(ev["qd"][0], "left"))]
    controller._on_plant_state(state)
    assert not controller.answered(state.header.stamp)
    controller._on_plan(plan_to_msg(plan))
    controller._on_plant_state(state)                       # the plant's watchdog re-sends it
    assert controller.answered(state.header.stamp)
    controller.destroy_node()


def _record_plan_lines(logger, lines):
    """Append (level, line) to ``lines`` for each line about a plan that ``logger`` logs at info
    or warning level (each still logged; rclpy wants one call site per level)."""
    info, warning = logger.info, logger.warning

    def log_info(line, **kw):
        lines.extend([("info", line)] if line.startswith("plan '") else [])
        return info(line, **kw)

    def log_warning(line, **kw):
        lines.extend([("warning", line)] if line.startswith("plan '") else [])
        return warning(line, **kw)

    logger.info, logger.warning = log_info, log_warning


def test_plant_and_controller_take_only_their_robots_plan(ros):
    """A plant and a controller of rabbit: a plan made for Table 1 is ignored with one warning
    each, naming both ids and robots; a later rabbit plan is taken, and the plant starts from
    its posture evaluated with rabbit's legs (not Table 1's); a plan made without robot_id is
    taken by the controller with one info line."""
    import rclpy
    from biped_msgs.msg import GaitPlan
    from rclpy.parameter import Parameter

    from biped_controller.nodes.controller_node import ControllerNode
    from biped_controller.nodes.plant_node import PlantNode
    from biped_planner.model.dynamics import BipedModel
    from biped_planner.model.params import load_robot
    from biped_planner.planner import Planner
    from biped_planner.ros.messages import plan_from_msg, plan_to_msg
    from biped_planner.ros.qos import LATCHED

    rabbit, table1 = load_robot("rabbit"), load_robot("table1")
    model = BipedModel(rabbit)
    right = plan_to_msg(Planner(model).plan(GaitSpec.for_robot(rabbit).replace(
        request_id="rabbit")))
    assert right.success and right.robot_id == rabbit.robot_id, right.message
    wrong = plan_to_msg(plan_from_msg(right))            # the same numbers, made for Table 1
    wrong.request_id = "table1"
    assert wrong.robot_id == table1.robot_id
    robot = [Parameter("robot", value="rabbit")]
    plant = PlantNode(context=ros.context, parameter_overrides=robot + [
        Parameter("max_steps", value=1)])
    controller = ControllerNode(context=ros.context, parameter_overrides=robot)
    # the controller's defaults are rabbit's (Table 1's carried to its units), not Table 1's
    from biped_controller.control.config import ControllerConfig
    from biped_controller.control.gait_adjust import AdjustConfig

    assert controller.config == ControllerConfig.for_robot(rabbit)
    assert controller.config.kp != ControllerConfig().kp
    assert controller.adjust_config == AdjustConfig.for_robot(rabbit)
    logged = {plant: [], controller: []}
    for node, lines in logged.items():                   # what each node logs about plans
        _record_plan_lines(node.get_logger(), lines)
    starts = []
    reset = plant.plant.reset
    plant.plant.reset = lambda q, qd, *a, **kw: (starts.append(q), reset(q, qd, *a, **kw))
    probe = rclpy.create_node("probe", context=ros.context)
    pub = probe.create_publisher(GaitPlan, "/biped/gait_plan", LATCHED)
    ros.add(plant, controller, probe)
    assert ros.spin_until(lambda: pub.get_subscription_count() >= 2)
    pub.publish(wrong)
    assert ros.spin_until(lambda: all(logged.values()))
    ids = f"robot {table1.robot_id} (table1), not for this node's robot {rabbit.robot_id} (rabbit)"
    for lines in logged.values():
        assert lines == [("warning", f"plan 'table1' ignored: it was made for {ids}")]
    assert not plant.started and controller.controller is None      # and both keep running
    pub.publish(right)
    assert ros.spin_until(lambda: plant.started and controller.controller is not None)
    q0 = plan_from_msg(right, model).evaluate([0.0])["q"][0]
    assert len(starts) == 1 and np.allclose(starts[0], q0, atol=1e-12)
    assert not np.allclose(plan_from_msg(right).evaluate([0.0])["q"][0], q0, atol=1e-2)
    old = plan_to_msg(plan_from_msg(right, model))
    old.request_id, old.robot_id = "old", ""
    pub.publish(old)
    assert ros.spin_until(lambda: len(logged[controller]) == 2)
    assert logged[controller][1][0] == "info"
    assert logged[controller][1][1].startswith("plan 'old' carries no robot_id")
    assert [len(lines) for lines in logged.values()] == [1, 2]   # the plant had started


def test_a_urdf_robot_on_the_wire(ros):
    """Plant and controller of ``robot:=rabbit_hand_written.urdf`` (rabbit's numbers, its own
    joint names, the left leg's joints about -y): /robot_description is the URDF byte for byte,
    /joint_states and the commands carry its names and its signs, and a plan made for rabbit
    (the same robot_id: the same numbers) walks: two heel strikes, no fall."""
    from pathlib import Path

    import rclpy
    from biped_msgs.msg import GaitPlan, JointCommand
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from biped_controller.nodes.controller_node import ControllerNode
    from biped_controller.nodes.plant_node import PlantNode
    from biped_planner.model.dynamics import BipedModel
    from biped_planner.model.params import load_robot, load_urdf_robot
    from biped_planner.planner import Planner
    from biped_planner.ros.messages import plan_to_msg
    from biped_planner.ros.qos import LATCHED, STREAM

    urdf_path = Path(__file__).parent / "data" / "rabbit_hand_written.urdf"
    rabbit, urdf = load_robot("rabbit"), load_urdf_robot(urdf_path)
    names, signs = urdf.joints.names, np.array(urdf.joints.signs, float)
    assert names[0] == "l_hip_pitch" and signs[0] == -1 and urdf.params.robot_id == rabbit.robot_id
    plan = plan_to_msg(Planner(BipedModel(rabbit)).plan(GaitSpec.for_robot(rabbit).replace(
        request_id="rabbit")))
    assert plan.success, plan.message
    robot = [Parameter("robot", value=str(urdf_path))]
    plant = PlantNode(context=ros.context, parameter_overrides=robot + [
        Parameter("max_steps", value=2)])
    controller = ControllerNode(context=ros.context, parameter_overrides=robot)
    probe = rclpy.create_node("probe", context=ros.context)
    descriptions, states, commands = [], [], []
    probe.create_subscription(String, "/robot_description", descriptions.append, LATCHED)
    probe.create_subscription(JointState, "/joint_states", states.append, STREAM)
    probe.create_subscription(JointCommand, "/biped/command", commands.append, STREAM)
    pub = probe.create_publisher(GaitPlan, "/biped/gait_plan", LATCHED)
    ros.add(plant, controller, probe)
    assert ros.spin_until(lambda: descriptions and pub.get_subscription_count() >= 2
                          and probe.count_publishers("/joint_states") >= 1)
    assert descriptions[-1].data == urdf_path.read_text()           # verbatim
    pub.publish(plan)
    assert ros.spin_until(lambda: plant.plant.fallen or plant.plant.step_index >= 2)
    assert not plant.plant.fallen, plant.plant.fall_reason
    assert sum(e.kind == "heel_strike" for e in plant.events) == 2
    # the last state published, as the probe got it: the URDF's names, the physical values
    # times the URDF's signs
    assert ros.spin_until(lambda: states and states[-1].header.stamp == plant.state_stamp)
    assert all(list(m.name) == list(names) for m in states)
    _, pos, vel, eff = sensors.physical_joint_state(plant.plant.sensor_state())
    for got, physical in ((states[-1].position, pos), (states[-1].velocity, vel),
                          (states[-1].effort, eff)):
        np.testing.assert_array_equal(np.array(got), signs * physical)
    assert commands and all(list(c.joint_names) == list(urdf.joints.actuated_names)
                            for c in commands)
    assert controller.plans_taken == 1 and controller.mode == "walking"


@pytest.mark.parametrize("module, params, field", [
    ("biped_controller.nodes.plant_node", ["mass_factors:=[1.0, -1.0]"], "mass_factors"),
    ("biped_controller.nodes.controller_node", ["mode:=bogus"], "mode"),
    ("biped_controller.nodes.recorder_node", ["regex:=(unclosed"], "regex"),
    ("biped_controller.nodes.replay_node", [], "bag"),
])
def test_node_executable_with_a_bad_parameter_exits_2_naming_it(module, params, field, domain,
                                                                 tmp_path):
    argv = [sys.executable, "-m", module, "--ros-args"]
    for p in params:
        argv += ["-p", p]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=120, env=ros_env(domain),
                       cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and f"error: {field}" in r.stderr, r.stderr
    assert r.stderr.startswith(module.rsplit(".", 1)[1] + ": error:")
    assert list(tmp_path.iterdir()) == []                          # nothing was written
