"""biped_msgs: the request's wire defaults are GaitSpec's, and every message survives a CDR
round trip through rclpy.serialization (hypothesis draws the field values)."""
from biped_msgs.msg import ContactState, GaitPlan, GaitRequest, JointCommand, WalkerState
from builtin_interfaces.msg import Duration
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from biped_planner.gait import METHODS, TORSO_MODES, GaitSpec
from biped_planner.model.joints import ACTUATED_PHYSICAL, CHAIN_JOINTS
from biped_planner.ros.messages import request_from_spec, spec_from_request

FLOATS = st.floats(allow_nan=False, width=64)
TEXT = st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=24)
ROUND_TRIPS = settings(max_examples=60, deadline=None)


def test_request_wire_defaults_are_the_gait_spec_defaults():
    """GaitRequest.msg's defaults are the documented wire contract; GaitSpec is the code's
    single source: they must agree field by field."""
    assert spec_from_request(GaitRequest()) == GaitSpec()
    assert request_from_spec(GaitSpec()) == GaitRequest()


@ROUND_TRIPS
@given(stride=FLOATS, period=FLOATS, weight=FLOATS, use_impulse=st.booleans(),
       modes=st.integers(-2**31, 2**31 - 1), method=st.sampled_from(METHODS + ("other",)),
       torso=st.sampled_from(TORSO_MODES), request_id=TEXT)
def test_request_and_spec_round_trip_through_cdr(stride, period, weight, use_impulse, modes,
                                                  method, torso, request_id):
    spec = GaitSpec(stride_m=stride, period_s=period, impulse_weight=weight,
                    use_impulse=use_impulse, modes=modes, method=method, torso=torso,
                    request_id=request_id)
    wire = serialize_message(request_from_spec(spec))
    assert spec_from_request(deserialize_message(wire, GaitRequest)) == spec


def _point(values):
    v = list(values)
    return JointTrajectoryPoint(positions=v, velocities=v[::-1], accelerations=v, effort=v[::-1],
                                time_from_start=Duration(sec=1, nanosec=5))


@ROUND_TRIPS
@given(numbers=st.lists(FLOATS, min_size=5, max_size=5), text=TEXT,
       counts=st.integers(0, 2**31 - 1), flag=st.booleans(), points=st.integers(0, 4))
def test_every_message_round_trips_through_cdr(numbers, text, counts, flag, points):
    point = _point(numbers)
    plan = GaitPlan(request_id=text, success=flag, message=text, stride_m=numbers[0],
                    modes=counts, alpha=numbers, beta=numbers[::-1], swing_params=numbers,
                    torso_coeffs=numbers, cost=numbers[1], iterations=counts,
                    impulse_torques=numbers[:4], ground_impulse=numbers[:2],
                    trajectory=JointTrajectory(joint_names=list(CHAIN_JOINTS),
                                               points=[point] * points))
    messages = [
        plan,
        WalkerState(joint_names=list(CHAIN_JOINTS[1:]), reference=point, feedback=point,
                    error=point, output=point, step_index=counts, stance_leg=text,
                    phase=numbers[2], mode=WalkerState.MODE_SAFE, reason=text, fallen=flag),
        JointCommand(joint_names=list(ACTUATED_PHYSICAL), effort=numbers[:4],
                     switch_impulse=numbers[1:], step_index=counts),
        ContactState(stance_leg=text, left_in_contact=flag, right_in_contact=not flag,
                     step_index=counts, ground_force=numbers[:2], fallen=flag, fall_reason=text),
    ]
    for msg in messages:
        back = deserialize_message(serialize_message(msg), type(msg))
        assert back == msg, type(msg).__name__
