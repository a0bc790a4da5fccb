"""biped_msgs: the request's wire defaults mean GaitSpec's (the robot-dependent fields' are
sentinels for the planner's default for its robot), every message survives a CDR round trip
through rclpy.serialization (hypothesis draws the field values), a plan names its robot and a
node takes only its own robot's plans."""
import re
from pathlib import Path

import pytest
from biped_msgs.msg import ContactState, GaitPlan, GaitRequest, JointCommand, WalkerState
from builtin_interfaces.msg import Duration
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from biped_planner.gait import METHODS, TORSO_MODES, GaitSpec, GaitSpecError
from biped_planner.model.joints import ACTUATED_PHYSICAL, CHAIN_JOINTS
from biped_planner.model.params import DEFAULT_GAIT_KEYS, load_robot
from biped_planner.ros.messages import (
    DEFAULT_SENTINELS,
    plan_verdict,
    request_from_spec,
    spec_from_request,
)

FLOATS = st.floats(allow_nan=False, width=64)
TEXT = st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=24)
ROUND_TRIPS = settings(max_examples=60, deadline=None)
GAIT_REQUEST_MSG = Path(__file__).resolve().parents[1] / "msg_defs" / "msg" / "GaitRequest.msg"
#: defaults no request means: a round trip that used them would show
ODD_DEFAULTS = GaitSpec(stride_m=9.0, period_s=9.0, impulse_weight=9.0, swing_height_m=9.0,
                        touchdown_speed_mps=9.0)


def test_request_wire_defaults_are_the_gait_spec_defaults():
    """GaitRequest.msg's defaults are the documented wire contract; GaitSpec is the code's
    single source: an empty request means the defaults it is read with, and the robot-dependent
    fields are exactly those a robot file's default gait may give."""
    assert spec_from_request(GaitRequest(), defaults=GaitSpec()) == GaitSpec()
    assert spec_from_request(GaitRequest(), defaults=ODD_DEFAULTS) == ODD_DEFAULTS
    assert set(DEFAULT_SENTINELS) == set(DEFAULT_GAIT_KEYS)
    wire = GaitRequest()
    for f in DEFAULT_SENTINELS:
        assert getattr(wire, f) == DEFAULT_SENTINELS[f], f
    explicit = request_from_spec(GaitSpec())
    for f in ("use_impulse", "modes", "method", "torso", "impulse_model"):    # every robot's
        assert getattr(wire, f) == getattr(explicit, f) == getattr(GaitSpec(), f), f
    assert spec_from_request(explicit, defaults=ODD_DEFAULTS) == GaitSpec()


def test_the_sentinels_are_documented_in_the_msg_file():
    """Each robot-dependent field's line in GaitRequest.msg gives its sentinel as the default
    and says what it means; the header explains it once."""
    text = GAIT_REQUEST_MSG.read_text()
    assert "the planner's current default for its robot" in text
    for f, sentinel in DEFAULT_SENTINELS.items():
        line = re.search(rf"^float64 {f} (\S+) +#(.*)$", text, re.MULTILINE)
        assert line is not None, f
        assert float(line[1]) == sentinel, f
        assert f"{sentinel:.1f} = the planner's default" in line[2], f


def test_a_partial_request_means_the_planners_defaults_for_its_robot():
    """{stride_m: 0.3} to a planner of rabbit (its file's gait: 0.4 m in 0.8 s) plans rabbit's
    period with that stride; to table1_x2 (its file's gait: every robot-dependent field) it
    takes that file's impulse weight, swing height and touch-down speed."""
    rabbit = load_robot("rabbit")
    spec = spec_from_request(GaitRequest(stride_m=0.3), defaults=GaitSpec.for_robot(rabbit))
    assert (spec.stride_m, spec.period_s) == (0.3, 0.8)
    assert spec == GaitSpec.for_robot(rabbit).replace(stride_m=0.3)
    assert spec.validated(rabbit) is spec
    x2 = load_robot("table1_x2")
    spec = spec_from_request(GaitRequest(stride_m=0.3, request_id="p"),
                             defaults=GaitSpec.for_robot(x2))
    assert spec == GaitSpec.for_robot(x2).replace(stride_m=0.3, request_id="p")
    assert spec.impulse_weight != GaitSpec().impulse_weight


@pytest.mark.parametrize("field, value", [("stride_m", -0.5), ("period_s", -0.0001),
                                          ("swing_height_m", -1.0), ("impulse_weight", -0.5),
                                          ("touchdown_speed_mps", -0.999)])
def test_only_the_sentinel_means_default_any_other_value_is_checked(field, value):
    """A value near but not at the sentinel is taken as given, and GaitSpec.validated refuses
    it naming the field."""
    spec = spec_from_request(GaitRequest(**{field: value}), defaults=GaitSpec())
    assert getattr(spec, field) == value
    with pytest.raises(GaitSpecError, match=rf"^{field}:"):
        spec.validated(load_robot())


def test_zero_weight_and_a_tangential_touchdown_are_values_not_defaults():
    spec = spec_from_request(GaitRequest(impulse_weight=0.0, touchdown_speed_mps=0.0),
                             defaults=ODD_DEFAULTS)
    assert spec.impulse_weight == 0.0 and spec.touchdown_speed_mps == 0.0


@pytest.mark.parametrize("field", sorted(DEFAULT_SENTINELS))
def test_an_explicit_request_cannot_carry_a_sentinel(field):
    with pytest.raises(ValueError, match=rf"^{field}: .*sentinel"):
        request_from_spec(GaitSpec().replace(**{field: DEFAULT_SENTINELS[field]}))


def _not(sentinel):
    return FLOATS.filter(lambda x: x != sentinel)


@ROUND_TRIPS
@given(stride=_not(0.0), period=_not(0.0), weight=_not(-1.0), height=_not(0.0),
       touchdown=_not(-1.0), use_impulse=st.booleans(), modes=st.integers(-2**31, 2**31 - 1),
       method=st.sampled_from(METHODS + ("other",)), torso=st.sampled_from(TORSO_MODES),
       request_id=TEXT)
def test_request_and_spec_round_trip_through_cdr(stride, period, weight, height, touchdown,
                                                  use_impulse, modes, method, torso, request_id):
    """An explicit spec (no field at its sentinel) comes back as itself, whatever the
    defaults it is read with."""
    spec = GaitSpec(stride_m=stride, period_s=period, impulse_weight=weight,
                    use_impulse=use_impulse, modes=modes, swing_height_m=height,
                    touchdown_speed_mps=touchdown, method=method, torso=torso,
                    request_id=request_id)
    wire = serialize_message(request_from_spec(spec))
    assert spec_from_request(deserialize_message(wire, GaitRequest), ODD_DEFAULTS) == spec


def _point(values):
    v = list(values)
    return JointTrajectoryPoint(positions=v, velocities=v[::-1], accelerations=v, effort=v[::-1],
                                time_from_start=Duration(sec=1, nanosec=5))


@ROUND_TRIPS
@given(numbers=st.lists(FLOATS, min_size=5, max_size=5), text=TEXT,
       counts=st.integers(0, 2**31 - 1), flag=st.booleans(), points=st.integers(0, 4))
def test_every_message_round_trips_through_cdr(numbers, text, counts, flag, points):
    point = _point(numbers)
    plan = GaitPlan(request_id=text, success=flag, message=text, robot_id=text,
                    stride_m=numbers[0],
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


def test_a_plan_message_names_the_robot_it_was_made_for():
    """GaitPlan.robot_id is the robot_id of the plan's model (Table 1's for a plan without a
    model, which evaluates with Table 1's); a failure echo of the request carries none."""
    from biped_planner.model.dynamics import BipedModel
    from biped_planner.plan import Plan
    from biped_planner.ros.messages import failure_msg, plan_to_msg

    rabbit = load_robot("rabbit")
    plan = Plan(spec=GaitSpec(), success=False, message="not solved", model=BipedModel(rabbit))
    assert plan_to_msg(plan).robot_id == rabbit.robot_id
    assert plan_to_msg(Plan(spec=GaitSpec(), success=False, message="")).robot_id \
        == load_robot("table1").robot_id
    assert failure_msg(GaitSpec(), "r", "superseded").robot_id == ""


def test_a_node_takes_its_own_robots_plans_only():
    """plan_verdict: the node's own robot_id: taken silently; another robot's: refused with one
    line naming both ids and both robots; no robot_id (an old bag): taken with one line."""
    rabbit, table1 = load_robot("rabbit"), load_robot("table1")
    heavier = rabbit.with_factors(mass_factors=(1.1,) * 5)      # still rabbit
    assert plan_verdict(GaitPlan(robot_id=rabbit.robot_id), heavier, "rabbit") == (True, "")
    take, line = plan_verdict(GaitPlan(request_id="startup", robot_id=table1.robot_id), rabbit,
                              "rabbit")
    assert not take
    assert line == (f"plan 'startup' ignored: it was made for robot {table1.robot_id} (table1), "
                    f"not for this node's robot {rabbit.robot_id} (rabbit)")
    take, line = plan_verdict(GaitPlan(request_id="x", robot_id="0123456789abcdef"), rabbit,
                              "/some/robot.yaml")
    assert not take and "robot 0123456789abcdef, not" in line and "(/some/robot.yaml)" in line
    take, line = plan_verdict(GaitPlan(request_id="old"), rabbit)
    assert take and line.startswith("plan 'old' carries no robot_id")
    assert f"robot {rabbit.robot_id} (rabbit)" in line           # a shipped robot: its name


def test_a_verdict_logs_one_line_at_its_level():
    logged = []

    class Logger:
        def info(self, line):
            logged.append(("info", line))

        def warning(self, line):
            logged.append(("warning", line))

    rabbit, table1 = load_robot("rabbit"), load_robot("table1")
    for robot_id in (rabbit.robot_id, table1.robot_id, ""):
        plan_verdict(GaitPlan(robot_id=robot_id), rabbit).log(Logger())
    assert [level for level, _ in logged] == ["warning", "info"]
