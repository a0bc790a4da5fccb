"""Node behaviours: superseded requests, markers, safe mode, free-running plant, gait adjustment."""
import time

import pytest

from biped_controller.control.gait_adjust import AdjustConfig, GaitAdjuster


@pytest.fixture
def ros(domain):
    """A fresh context on a domain of its own; yields (context, executor, spin_until)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    ex = SingleThreadedExecutor(context=ctx)

    def spin_until(cond, timeout=120.0):
        t0 = time.time()
        while not cond() and time.time() - t0 < timeout:
            ex.spin_once(timeout_sec=0.05)
        return cond()

    yield ctx, ex, spin_until
    for node in list(ex.get_nodes()):
        ex.remove_node(node)
        node.destroy_node()
    rclpy.shutdown(context=ctx)


def test_gait_adjuster_requests_a_replan_only_for_a_persistent_deviation():
    adj = GaitAdjuster(0.2, 0.6, AdjustConfig(gain=0.5, stride_threshold_m=0.03, persist_steps=2))
    assert adj.on_touchdown(0.6, 0.2) is None                  # on plan
    assert adj.on_touchdown(0.6, 0.2) is None
    assert adj.on_touchdown(0.5, 0.25) is None                 # fast once: not yet
    wanted = adj.on_touchdown(0.5, 0.25)                       # fast twice: replan
    assert wanted is not None
    stride, period = wanted
    assert stride > 0.2 + 0.03 and 0.4 <= period < 0.6
    assert adj.on_touchdown(0.5, 0.25) is None                 # one request per plan
    adj.set_plan(*wanted)
    assert adj.on_touchdown(wanted[1], wanted[0]) is None


def test_planner_node_answers_queued_requests_as_superseded(ros):
    from biped_msgs.msg import GaitPlan, GaitRequest

    from biped_planner.nodes.planner_node import PlannerNode
    from biped_planner.ros.qos import RELIABLE

    ctx, ex, spin_until = ros
    planner = PlannerNode(context=ctx)
    import rclpy

    probe = rclpy.create_node("probe", context=ctx)
    answers = []
    probe.create_subscription(GaitPlan, "/biped/gait_response", answers.append, RELIABLE)
    pub = probe.create_publisher(GaitRequest, "/biped/gait_request", RELIABLE)
    ex.add_node(planner)
    ex.add_node(probe)
    assert spin_until(lambda: any(a.request_id == "startup" for a in answers))
    # three requests at once: the first is being solved, the second is superseded by the third
    for rid, stride in (("a", 0.18), ("b", 0.19), ("c", 0.21)):
        pub.publish(GaitRequest(request_id=rid, stride_m=stride))
    assert spin_until(lambda: {"a", "b", "c"} <= {a.request_id for a in answers})
    by_id = {a.request_id: a for a in answers}
    assert by_id["c"].success
    superseded = [a for a in answers if "superseded" in a.message]
    assert superseded and all(not a.success for a in superseded)
    assert by_id["b"].message.startswith("superseded") or by_id["a"].message.startswith("superseded")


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

    ctx, ex, spin_until = ros
    planner = PlannerNode(context=ctx)
    plant = PlantNode(context=ctx, parameter_overrides=[Parameter("lockstep", value=False)])
    controller = ControllerNode(context=ctx, parameter_overrides=[Parameter("state_timeout_s", value=0.5)])
    probe = rclpy.create_node("probe", context=ctx)
    markers, states, clocks = [], [], []
    probe.create_subscription(MarkerArray, "/biped/markers", markers.append, 10)
    probe.create_subscription(WalkerState, "/biped/walker_state", states.append, RELIABLE)
    probe.create_subscription(Clock, "/clock", clocks.append, 10)
    effort = probe.create_publisher(Float64MultiArray, "/biped/effort_controller/commands", 10)
    for n in (planner, plant, controller, probe):
        ex.add_node(n)
    # free-running: the plant advances on its wall timer, with or without commands
    assert spin_until(lambda: len(clocks) > 50)
    effort.publish(Float64MultiArray(data=[0.0, 0.0, 0.0, 0.0]))
    effort.publish(Float64MultiArray(data=[1.0, 2.0]))              # malformed: ignored, no crash
    t_a = clocks[-1].clock.sec + 1e-9 * clocks[-1].clock.nanosec
    assert spin_until(lambda: clocks[-1].clock.sec + 1e-9 * clocks[-1].clock.nanosec > t_a + 0.02)
    # markers of the robot from the plant's state (~30 Hz, node clock)
    assert spin_until(lambda: len(markers) > 0)
    assert len(markers[-1].markers) == 5 and markers[-1].markers[0].header.frame_id == "world"
    assert states and states[-1].mode in (WalkerState.MODE_WALKING, WalkerState.MODE_STOPPED)
    # no more state: the controller goes to safe mode (damping only) and says so
    ex.remove_node(plant)
    plant.destroy_node()
    assert spin_until(lambda: states and states[-1].mode == WalkerState.MODE_SAFE, timeout=10.0)
    assert "no state" in states[-1].reason


@pytest.mark.parametrize("module, params, field", [
    ("biped_controller.nodes.plant_node", ["mass_factors:=[1.0, -1.0]"], "mass_factors"),
    ("biped_controller.nodes.controller_node", ["mode:=bogus"], "mode"),
])
def test_node_executable_with_a_bad_parameter_exits_2_naming_it(module, params, field, domain):
    import subprocess
    import sys

    argv = [sys.executable, "-m", module, "--ros-args"]
    for p in params:
        argv += ["-p", p]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and f"error: {field}" in r.stderr, r.stderr
    assert r.stderr.startswith(module.rsplit(".", 1)[1] + ": error:")
