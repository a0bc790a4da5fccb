"""biped_msgs: defaults of GaitRequest and CDR round trips through rclpy.serialization."""
import pytest
from biped_msgs.msg import ContactState, GaitPlan, GaitRequest, JointCommand, WalkerState
from builtin_interfaces.msg import Duration
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

CHAIN = ["stance_ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee"]


def test_gait_request_defaults():
    r = GaitRequest()
    assert r.stride_m == pytest.approx(0.2)
    assert r.period_s == pytest.approx(0.6)
    assert r.impulse_weight == pytest.approx(10.0)
    assert r.use_impulse is True
    assert r.modes == 2
    assert r.swing_height_m == pytest.approx(0.04)
    assert r.touchdown_speed_mps == pytest.approx(0.05)
    assert r.method == "fourier-sqp"
    assert r.torso == "exact"
    assert r.request_id == ""


def test_walker_state_mode_constants():
    assert WalkerState.MODE_WALKING == "walking"
    assert WalkerState.MODE_SAFE == "safe"
    assert WalkerState.MODE_STOPPED == "stopped"


def _point(k):
    return JointTrajectoryPoint(
        positions=[0.1 * k + i for i in range(5)],
        velocities=[-0.2 * k + i for i in range(5)],
        accelerations=[0.3 * k - i for i in range(5)],
        effort=[1.5 * k + i for i in range(5)],
        time_from_start=Duration(sec=0, nanosec=100_000_000 * k),
    )


def _filled_gait_plan():
    plan = GaitPlan()
    plan.header.frame_id = "stance_foot"
    plan.header.stamp.sec = 12
    plan.header.stamp.nanosec = 345
    plan.request_id = "req-7"
    plan.success = True
    plan.message = "ok"
    plan.stride_m = 0.25
    plan.period_s = 0.55
    plan.impulse_weight = 3.0
    plan.use_impulse = False
    plan.modes = 3
    plan.swing_height_m = 0.05
    plan.touchdown_speed_mps = 0.07
    plan.method = "collocation"
    plan.torso = "linear"
    plan.alpha = [0.01 * i for i in range(10)]
    plan.beta = [0.5 - 0.01 * i for i in range(10)]
    plan.swing_param_names = ["a", "b", "c"]
    plan.swing_params = [1.0, 2.0, 3.0]
    plan.torso_scheme = "chebyshev-rectangular"
    plan.torso_nodes = 16
    plan.torso_coeffs = [0.1, -0.02, 0.003]
    plan.cost = 1.25
    plan.cost_continuous = 1.0
    plan.cost_impulse = 0.25
    plan.solve_time_s = 0.4
    plan.build_time_s = 0.2
    plan.iterations = 17
    plan.constraint_violation = 1e-9
    plan.max_abs_ankle_torque = 1e-6
    plan.min_normal_force_n = 80.0
    plan.com_height_range_m = 0.012
    plan.trajectory = JointTrajectory(joint_names=CHAIN, points=[_point(k) for k in range(4)])
    plan.trajectory.header.frame_id = "base"
    plan.impulse_torques = [0.1, 0.2, 0.3, 0.4]
    plan.ground_impulse = [0.5, 6.0]
    return plan


def test_gait_plan_round_trip():
    plan = _filled_gait_plan()
    data = serialize_message(plan)
    assert isinstance(data, bytes) and len(data) > 0
    back = deserialize_message(data, GaitPlan)
    assert back == plan
    assert back.trajectory.joint_names == CHAIN
    assert len(back.trajectory.points) == 4
    assert back.trajectory.points[3].time_from_start.nanosec == 300_000_000
    assert list(back.alpha) == pytest.approx(list(plan.alpha))


@pytest.mark.parametrize(
    "msg",
    [
        GaitRequest(request_id="r1", stride_m=0.3, use_impulse=False, method="fourier-ipopt"),
        WalkerState(joint_names=CHAIN, reference=_point(1), feedback=_point(2), error=_point(3),
                    output=_point(4), step_index=5, stance_leg="left", phase=0.5,
                    mode=WalkerState.MODE_SAFE, reason="test"),
        JointCommand(joint_names=["left_knee", "right_knee"], effort=[1.0, -2.0],
                     switch_impulse=[0.1, 0.2], step_index=3),
        ContactState(stance_leg="right", left_in_contact=False, right_in_contact=True,
                     step_index=9, ground_force=[1.0, 250.0], fallen=True, fall_reason="x"),
    ],
    ids=lambda m: type(m).__name__,
)
def test_other_messages_round_trip(msg):
    assert deserialize_message(serialize_message(msg), type(msg)) == msg
