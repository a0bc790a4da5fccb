"""The closed loop without ROS (the same plant and controller cores the nodes run)."""
import numpy as np
import pytest

from biped_controller.app.closed_loop import run_loop, step_map_eigenvalue
from biped_controller.app.demo import mass_factors_for
from biped_controller.control.config import ControllerConfig
from biped_controller.sim.config import PlantConfig
from biped_planner.gait import GaitSpec


def test_nominal_walk_and_stable_step_map(plan):
    r = run_loop(plan, 100)                               # the goal: 100 steps
    assert not r.fell and r.steps == 100, r.fall_reason
    rms = np.degrees(r.rms_error_rad)
    print("RMS output error (deg):", rms)
    assert np.all(rms < 0.016)                   # measured 0.0038-0.0054 deg (2026-12-15)
    lam, eig = step_map_eigenvalue(plan)
    print("dominant |eigenvalue| of the step-to-step map:", lam)
    assert lam < 1.0                             # stable; measured 0.41


def test_time_indexed_pd_baseline_falls(plan):
    r = run_loop(plan, 20, controller_config=ControllerConfig(mode="time-pd"))
    assert r.fell and r.steps <= 6, (r.steps, r.fall_reason)   # measured: falls in step 2


def test_nominal_walk_100_steps_in_mujoco(plan):
    r = run_loop(plan, 100, PlantConfig(engine="mujoco"))
    assert not r.fell and r.steps == 100, r.fall_reason
    rms = np.degrees(r.rms_error_rad)
    print("RMS output error in MuJoCo (deg):", rms)
    assert np.all(rms < 0.02)                    # measured 0.0057-0.0069 deg (2026-12-24)


#: Robustness holds in both plant engines (the MuJoCo rows: issue 14).
ENGINES = ("exact", "mujoco")


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("factors", [(1.1,) * 5, (0.9,) * 5] + [
    mass_factors_for(seed=k) for k in range(5)],
    ids=["x1.1", "x0.9"] + [f"seed{k}" for k in range(5)])
def test_model_mismatch_walks_20_steps(plan, factors, engine):
    r = run_loop(plan, 20, PlantConfig(engine=engine, mass_factors=factors,
                                       inertia_factors=factors))
    assert not r.fell and r.steps == 20, (factors, r.fall_reason)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("impulse_ns", [0.3, -0.3])
def test_push_at_mid_step_then_ten_more_steps(plan, impulse_ns, engine):
    push_time = 4.5 * plan.period_s                       # the middle of the 5th step
    r = run_loop(plan, 16, PlantConfig(engine=engine, push_impulse_ns=impulse_ns,
                                       push_time_s=push_time))
    assert not r.fell and r.steps == 16, r.fall_reason
    assert sum(t > push_time for t in r.step_times) >= 10


@pytest.fixture(scope="module")
def pulse_plan():
    """The default gait with impulse_model pulse (a Planner of its own: the session's keeps
    the last plan it made for its tests)."""
    from biped_planner.planner import Planner

    p = Planner().plan(GaitSpec(impulse_model="pulse"))
    assert p.success, p.message
    return p


@pytest.mark.parametrize("engine", ENGINES)
def test_a_pulse_plan_stays_within_the_effort_limit(pulse_plan, engine):
    """Honest torque accounting (issue 15 item 3): with impulse_model pulse the controller's
    demand before any clip stays within the effort limit at every control period of 20 steps,
    and neither plant has a substep at the limit (the ideal plan's impulse, a 2-timestep pulse
    in MuJoCo, is beyond it: test_demo_bag's MuJoCo demo counts it)."""
    r = run_loop(pulse_plan, 20, PlantConfig(engine=engine))
    assert not r.fell and r.steps == 20, r.fall_reason
    assert len(r.peak_demand_nm) == len(r.saturated_periods) == len(r.saturated_substeps) == 20
    limit = pulse_plan.evaluator().model.effort_limit
    # measured 2026-12-24: 6.52-6.71 N m (exact), 6.53-6.65 N m (MuJoCo) a step, of 40 N m;
    # at most 2.8 % above the plan's peak demand (6.53 N m)
    assert max(r.peak_demand_nm) <= limit
    np.testing.assert_allclose(r.peak_demand_nm, pulse_plan.peak_demand_nm(), rtol=0.085)
    assert sum(r.saturated_periods) == 0 and sum(r.saturated_substeps) == 0, (
        r.saturated_periods, r.saturated_substeps)


def test_new_plan_is_taken_at_a_step_boundary(planner, plan):
    longer = planner.plan(GaitSpec(stride_m=1.2 * plan.spec.stride_m))
    assert longer.success, longer.message
    r = run_loop(plan, 18, new_plan=(5, longer))
    assert not r.fell and r.steps == 18, r.fall_reason
    strides = np.diff(r.footholds_m)
    # the walked strides are the planned ones (measured within 1.8e-7 m and 4.1e-7 m)
    np.testing.assert_allclose(strides[:4], plan.spec.stride_m, atol=1.5e-6)
    np.testing.assert_allclose(strides[-10:], longer.spec.stride_m, atol=1.5e-6)
    # nothing jumps at the switch of plans: measured max |output error| 1.3e-3 rad
    assert np.all(r.tracking.max_abs() < 4e-3)


def test_phase_reference_reproduces_the_exact_plan(plan, rng):
    """The reference h(s) is the plan itself re-expressed in the phase: compared with the exact
    evaluator at random times (not at its interpolation points) to 1e-7 rad."""
    from biped_controller.control.reference import PhaseReference

    ref = PhaseReference(plan)
    t = rng.uniform(0.0, plan.period_s, 200)
    ev = plan.evaluate(t)
    s = (ev["com"][:, 0] - ref.com_x0) / (ref.com_x1 - ref.com_x0)
    h, h1, _ = ref.evaluate(s)
    assert np.max(np.abs(h.T - ev["q"][:, 1:5])) < 1e-7
    # and its phase derivative times the measured phase rate gives the plan's joint rates
    model = plan.evaluator().model
    sdot = np.array([float(np.asarray(model.com_velocity(q, qd))[0, 0])
                     for q, qd in zip(ev["q"], ev["qd"], strict=True)])
    sdot /= ref.com_x1 - ref.com_x0
    assert np.max(np.abs((h1 * sdot).T - ev["qd"][:, 1:5])) < 1e-5
