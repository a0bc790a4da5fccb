"""Impulses real motors can deliver (impulse_model pulse, issue 15): the planner keeps the
pulse within the effort limit on the 1 kHz resampling, counts its coil losses, and the
request's fields reach the wire and back."""
import dataclasses

import numpy as np
import pytest

from biped_planner.gait import GaitSpec, GaitSpecError
from biped_planner.model.dynamics import BipedModel
from biped_planner.model.params import load_robot
from biped_planner.planner import Planner


@pytest.fixture(scope="module")
def pulse_plan():
    plan = Planner().plan(GaitSpec(impulse_model="pulse"))
    assert plan.success, plan.message
    return plan


def _window_demand(plan) -> np.ndarray:
    """|demanded torque| (N x 4) at the 1 kHz times of the pulse window [0, D]."""
    t = np.arange(0.0, plan.spec.pulse_duration_s + 1e-12, 1e-3)
    return np.abs(plan.demanded_torques(t))


def test_a_binding_effort_limit_holds_on_the_1khz_resampling_of_the_pulse():
    """Table 1 with a 6 N m effort limit: the pulse window's constraint binds (the demand
    reaches the limit less its 1e-3 margin: measured 5.994 N m) and the 1 kHz resampling
    keeps to the limit; the gait pays for it (J 13.758 against 13.624 at 40 N m)."""
    params = dataclasses.replace(load_robot("table1"), effort_limit_nm=6.0)
    plan = Planner(model=BipedModel(params)).plan(GaitSpec(impulse_model="pulse"))
    assert plan.success, plan.message
    peak = _window_demand(plan).max()
    assert 0.99 * 6.0 < peak <= 6.0, peak
    assert plan.cost > 13.65                       # measured 13.758 (13.624 unconstrained)


def test_the_pulse_gait_against_the_ideal_and_no_impulse(pulse_plan):
    """J of the pulse gait between the ideal impulses' and no impulses' (measured 11.42 <
    13.62 < 19.38): the pulse's coil losses make it spend little on impulses (max |du|
    0.028 N m s against the ideal 0.24), its demand stays far within 40 N m (measured 6.53 N m
    on the 1 kHz resampling), and J_L holds the pulse's own losses."""
    planner = Planner()
    ideal = planner.plan(GaitSpec())
    none = planner.plan(GaitSpec(use_impulse=False))
    assert ideal.cost < pulse_plan.cost < none.cost, (ideal.cost, pulse_plan.cost, none.cost)
    assert np.abs(pulse_plan.impulse_torques).max() < 0.5 * np.abs(ideal.impulse_torques).max()
    assert pulse_plan.peak_demand_nm() < 0.5 * 40.0
    assert pulse_plan.cost == pytest.approx(pulse_plan.cost_continuous + pulse_plan.cost_impulse)
    # the pulse's torques deliver the plan's impulses on the same motors over D
    D = pulse_plan.spec.pulse_duration_s
    assert np.allclose(np.abs(pulse_plan.pulse_torque_nm()) * D,
                       np.abs(pulse_plan.impulse_torques)[::-1], rtol=1e-12)
    assert 0.0 < pulse_plan.pulse_lag_bound_rad() < 0.02      # measured 4.0 mrad


def test_the_pulse_coil_loss_is_the_windows_integral(pulse_plan):
    """J_L of the pulse gait minus J_L's quadrature of the continuous torques alone is the
    window's integral of (u + du/D)^2 - u^2 (R/K_T^2 = 1), by the trapezoid on 1 kHz/20."""
    D = pulse_plan.spec.pulse_duration_s
    t = np.linspace(0.0, D, 401)
    u = pulse_plan.evaluate(t)["tau"][:, 1:5]
    extra = np.trapezoid(((u + pulse_plan.pulse_torque_nm()) ** 2 - u ** 2).sum(axis=1), t)
    full = pulse_plan.sample_times(20000.0)
    j_cont = np.trapezoid((pulse_plan.evaluate(full)["tau"][:, 1:5] ** 2).sum(axis=1), full)
    assert pulse_plan.cost_continuous == pytest.approx(j_cont + extra, rel=2e-4)


@pytest.mark.parametrize("changes, field", [
    (dict(impulse_model="pulse", use_impulse=False), "impulse_model"),
    (dict(impulse_model="pulse", method="collocation"), "impulse_model"),
    (dict(impulse_model="pulse", pulse_duration_s=0.1), "pulse_duration_s"),
    (dict(impulse_model="kick"), "impulse_model"),
    (dict(pulse_duration_s=0.0), "pulse_duration_s"),
])
def test_a_bad_pulse_request_names_its_field(changes, field):
    with pytest.raises(GaitSpecError, match=f"^{field}:"):
        GaitSpec(**changes).validated(load_robot("table1"))


def test_the_request_carries_the_impulse_model_both_ways():
    from biped_msgs.msg import GaitRequest

    from biped_planner.ros.messages import request_from_spec, spec_from_request

    # the wire's defaults: ideal, and the planner's pulse duration (a time, carried to the
    # robot: 8 ms for Table 1) behind the sentinel 0.0
    assert spec_from_request(GaitRequest(), GaitSpec()).impulse_model == GaitSpec.impulse_model
    assert spec_from_request(GaitRequest(), GaitSpec()).pulse_duration_s == 0.008
    spec = GaitSpec(impulse_model="pulse", pulse_duration_s=0.005)
    assert spec_from_request(request_from_spec(spec), GaitSpec()) == spec


def test_a_pulse_plan_survives_the_wire(pulse_plan):
    from biped_planner.ros.messages import plan_from_msg, plan_to_msg

    back = plan_from_msg(plan_to_msg(pulse_plan))
    assert back.spec.impulse_model == "pulse"
    np.testing.assert_allclose(back.pulse_torque_nm(), pulse_plan.pulse_torque_nm())
    old = plan_to_msg(pulse_plan)
    old.impulse_model, old.pulse_duration_s = "", 0.0          # recorded before the fields
    assert plan_from_msg(old).spec.impulse_model == "ideal"


def test_a_pulse_plan_is_no_warm_start_for_an_ideal_request():
    """One planner, the pulse gait first: the ideal request still finds the golden optimum
    (warm-started from the pulse gait it converged to another, J 12.89)."""
    planner = Planner()
    assert planner.plan(GaitSpec(impulse_model="pulse")).success
    assert planner.plan(GaitSpec()).cost == pytest.approx(11.4238, abs=1e-4)


def test_the_zero_dynamics_eigenvalue_predicts_the_closed_loop_step_map(pulse_plan, plan):
    """Why the pulse gait forgets a model error slowly (docs/paper-reproduction.md): it lands
    with the CoM nearly level (vz -0.018 m/s against -0.350 m/s for the ideal impulses), so the
    strike keeps nearly all of the angular momentum about the stance foot: (sigma+/sigma-)^2 =
    0.967, and the closed loop's step-to-step map (finite differences of the walk, an
    independent measurement) has its dominant eigenvalue there: 0.9685 (measured 2026-12-24).
    sigma+ is sigma- about the new stance foot (the joint impulses are internal: ratio 1 to
    1e-6 measured)."""
    from biped_controller.app.closed_loop import step_map_eigenvalue

    model = pulse_plan.evaluator().model
    for p in (pulse_plan, plan):
        ev = p.evaluate([0.0, p.period_s])
        (q0, qf), (qd0, qdf) = ev["q"], ev["qd"]
        about_new_foot = float(model.angular_momentum(np.r_[0, 0, qf], np.r_[0, 0, qdf],
                                                      model.point(qf, "swing_foot")))
        after = float(model.angular_momentum(np.r_[0, 0, q0], np.r_[0, 0, qd0], np.zeros(2)))
        assert about_new_foot == pytest.approx(after, rel=1e-5)
    assert pulse_plan.touchdown_com_velocity_mps()[1] > -0.05 > -0.3 > \
        plan.touchdown_com_velocity_mps()[1]
    assert plan.zero_dynamics_eigenvalue() == pytest.approx(0.518, abs=1e-3)   # 0.5177
    predicted = pulse_plan.zero_dynamics_eigenvalue()
    assert predicted == pytest.approx(0.967, abs=3e-3)                         # 0.9673
    closed_loop, _ = step_map_eigenvalue(pulse_plan)
    assert closed_loop == pytest.approx(predicted, abs=0.004)                  # 0.0012 apart
