"""Cross-check of the Fourier planner by Hermite-Simpson direct collocation of the same step.

Tolerances below were measured on the default GaitSpec() with N = 40 intervals (h = 15 ms):

* passive-ankle residual of the collocation's interpolant (the ankle torque needed to follow
  the interpolated q(t) exactly, inverse dynamics with q'' = d/dt of the quadratic qd):
  max 0.380 N m at 1 kHz (rms 0.036), near the end of the step where the swing leg is fastest.
  It is the interpolant's acceleration error, second order in h: 1.43 / 0.380 / 0.088 / 0.021
  N m for N = 20 / 40 / 80 / 160. Bound: 0.6 N m (about 1 % of the ankle's gravity scale
  m g L = 47 N m, and 60 % above the measurement);
* RK4 of the plant (0.25 ms) from the collocation's initial state under the interpolated
  torques (held over each step at their midpoint value): over 0.1 s the joints stay within
  1.3e-5 rad and 2.2e-3 rad/s of the collocation (about 2e-5 rad up to 0.2 s; tenths of a
  radian by the end of the step, once the unstable passive ankle has amplified the
  discretisation error). Bounds: 1e-4 rad, 2e-2 rad/s over 0.1 s.
"""
import dataclasses

import numpy as np
import pytest

from biped_planner.collocation import (
    DEFAULT_INTERVALS,
    CollocationPlan,
    plan_collocation,
    transcription_for,
)
from biped_planner.gait import GaitSpec, PlannerOptions
from biped_planner.model import default_model

ANKLE_RESIDUAL_TOL_NM = 0.6
RK4_DT_S = 0.25e-3
RK4_HORIZON_S = 0.1
RK4_Q_TOL_RAD = 1e-4
RK4_QD_TOL_RADPS = 2e-2


@pytest.fixture(scope="module")
def fourier(plan):
    return plan                     # the default Fourier plan (conftest)


@pytest.fixture(scope="module")
def colloc(planner, fourier):
    p = planner.plan(GaitSpec(method="collocation"))
    assert isinstance(p, CollocationPlan)
    assert p.success, p.message
    return p


def test_collocation_is_a_lower_bound_on_the_fourier_cost(fourier, colloc):
    print(f"J_fourier = {fourier.cost:.6f} (J_L {fourier.cost_continuous:.4f}, "
          f"J_H {fourier.cost_impulse:.4f}); "
          f"J_collocation = {colloc.cost:.6f} (J_L {colloc.cost_continuous:.4f}, "
          f"J_H {colloc.cost_impulse:.4f}); "
          f"solve {colloc.solve_time_s:.3f} s, build {colloc.build_time_s:.3f} s, "
          f"{colloc.iterations} iterations")
    assert colloc.cost <= fourier.cost * (1 + 1e-3)
    assert colloc.iterations > 0 and colloc.solve_time_s > 0
    # the cost's Simpson quadrature agrees with the dense resampling of the quadratic u(t)
    t = colloc.sample_times(4000.0)
    dense = np.trapezoid((colloc.controls(t) ** 2).sum(axis=1), t)
    assert dense == pytest.approx(colloc.cost_continuous, rel=1e-4)


def test_fourier_plan_on_the_grid_has_the_fourier_cost(planner, fourier):
    """The two transcriptions measure the same J: the Fourier plan sampled on the collocation
    grid (Simpson) costs what the Fourier NLP says (Clenshaw-Curtis), and it satisfies the
    collocation's constraints up to their discretisation."""
    tr, _ = transcription_for(planner.model, DEFAULT_INTERVALS, True, planner.options)
    t = tr.grid_times(fourier.period_s)
    ws = fourier.evaluate(t)
    ev = tr.evaluate(tr.pack(ws["q"], ws["qd"], ws["tau"][:, 1:5], fourier.impulse_torques),
                     tr.parameters(fourier.spec))
    assert float(ev["J_L"].item()) == pytest.approx(fourier.cost_continuous, rel=1e-4)
    assert float(ev["J_H"].item()) == pytest.approx(fourier.cost_impulse, rel=1e-9)
    g = ev["g"].ravel()
    for name, a, b in tr.constraint_blocks:
        v = max(0.0, float(np.max(tr.lbg[a:b] - g[a:b])), float(np.max(g[a:b] - tr.ubg[a:b])))
        assert v < 2e-3, name            # measured: Hermite-Simpson defects 4e-4, leg spans 3e-5


def test_with_the_swing_foot_on_the_fourier_path_the_gap_is_small(planner, fourier):
    """swing="path": the same feasible set as the Fourier NLP but for the waist and torso
    (free here, two Fourier modes / a Chebyshev BVP there). Measured: J = 10.786 vs 11.424
    (-5.6 %). Uncompiled (no C build in the test)."""
    options = dataclasses.replace(planner.options, codegen=False)
    p = plan_collocation(GaitSpec(method="collocation"), fourier, planner.model, options,
                         swing="path")
    print(f"swing on the Fourier path: J = {p.cost:.4f} vs {fourier.cost:.4f}; {p.message}")
    assert p.success, p.message
    assert 0.83 * fourier.cost < p.cost <= fourier.cost * (1 + 1e-3)   # measured -5.6 %
    ev = p.evaluate(p.grid_t[1:-1])
    (fx, fz), _, _ = fourier.swing.evaluate(p.grid_t[1:-1])
    np.testing.assert_allclose(ev["swing_foot"], np.column_stack([fx, fz]), atol=1e-6)


def test_the_cached_nlp_is_reused(planner, colloc):
    """The same request from the same warm start (the Fourier plan the first solve used: the
    planner's last plan, which other tests change) reuses the built NLP and finds the same."""
    again = plan_collocation(GaitSpec(method="collocation"), colloc.warm_start, planner.model,
                             planner.options)
    assert again.success and again.build_time_s == 0.0
    assert again.cost == pytest.approx(colloc.cost, rel=1e-9)


def test_fourier_plan_leaves_no_ankle_torque_at_1khz(fourier):
    assert fourier.ankle_torque_resampled(1000.0) < 1e-3


def test_collocation_interpolant_nearly_satisfies_the_passive_ankle(colloc):
    t = colloc.sample_times(1000.0)
    ev = colloc.evaluate(t)
    assert set(ev) == {"q", "qd", "qdd", "tau", "force", "com", "hip", "swing_foot"}
    assert all(v.shape[0] == t.size for v in ev.values())
    # evaluate's qdd is the forward dynamics under u: tau = ID(q, qd, qdd) = [0, u]
    assert np.max(np.abs(ev["tau"][:, 0])) < 1e-9
    np.testing.assert_allclose(ev["tau"][:, 1:], colloc.controls(t), atol=1e-9)
    # the interpolated path itself needs a small ankle torque (second order in h)
    residual = colloc.ankle_torque_resampled(1000.0)
    print(f"collocation interpolant: max |ankle torque| at 1 kHz {residual:.4f} N m")
    assert residual < ANKLE_RESIDUAL_TOL_NM
    assert colloc.max_abs_ankle_torque == pytest.approx(residual)


def test_plant_under_the_planned_torques_follows_the_collocation(colloc):
    m = default_model()
    n = int(round(RK4_HORIZON_S / RK4_DT_S))
    ts = np.arange(n + 1) * RK4_DT_S
    ref = colloc.evaluate(ts)
    u = colloc.controls(ts[:-1] + 0.5 * RK4_DT_S)       # torques held over each step (midpoint)
    q, qd = ref["q"][0].copy(), ref["qd"][0].copy()
    dq = dqd = 0.0
    for k in range(n):
        qn, qdn = m.rk4_step(q, qd, u[k], RK4_DT_S)
        q, qd = np.asarray(qn).ravel(), np.asarray(qdn).ravel()
        dq = max(dq, float(np.max(np.abs(q - ref["q"][k + 1]))))
        dqd = max(dqd, float(np.max(np.abs(qd - ref["qd"][k + 1]))))
    print(f"RK4 over {RK4_HORIZON_S} s: max |dq| {dq:.2e} rad, max |dqd| {dqd:.2e} rad/s")
    assert dq < RK4_Q_TOL_RAD and dqd < RK4_QD_TOL_RADPS


def test_constraints_and_impact_periodicity(colloc):
    m = default_model()
    assert colloc.constraint_violation < 1e-6
    tf, S = colloc.period_s, colloc.spec.stride_m
    ev = colloc.evaluate([0.0, tf])
    res = m.impact(ev["q"][1], ev["qd"][1], colloc.impulse_torques)
    np.testing.assert_allclose(res.q, ev["q"][0], atol=1e-6)
    np.testing.assert_allclose(res.qd, ev["qd"][0], atol=1e-6)
    np.testing.assert_allclose(res.ground_impulse, colloc.ground_impulse, atol=1e-9)
    lam_x, lam_z = colloc.ground_impulse
    opt = PlannerOptions()
    assert lam_z >= opt.min_ground_impulse * m.params.impulse_scale_ns - 1e-9
    assert abs(lam_x) <= opt.mu * lam_z + 1e-9
    assert res.trailing_foot_velocity[1] >= -1e-9                 # the old stance foot lifts
    # swing foot from (-S, 0) to (+S, 0), landing at least at the touchdown speed,
    # never below ground
    np.testing.assert_allclose(ev["swing_foot"][0], [-S, 0.0], atol=1e-6)
    np.testing.assert_allclose(ev["swing_foot"][1], [S, 0.0], atol=1e-6)
    vz = float(np.asarray(m.swing_foot_velocity(ev["q"][1], ev["qd"][1]))[1, 0])
    assert vz <= -colloc.spec.touchdown_speed_mps + 1e-6
    assert np.min(colloc.evaluate(colloc.grid_t)["swing_foot"][:, 1]) >= -1e-6
    # knees forward, stance contact kept at the grid points
    assert np.all(colloc.grid_q[:, 1] <= 1e-8) and np.all(colloc.grid_q[:, 4] >= -1e-8)
    weight_n = m.total_mass * m.gravity
    assert colloc.min_normal_force_n >= opt.normal_force_margin * weight_n - 1e-6
    assert colloc.max_friction_ratio <= opt.mu + 1e-6


def test_json_round_trip_keeps_the_trajectory(colloc):
    import json

    d = json.loads(colloc.to_json(250.0))
    assert d["method"] == "collocation" and len(d["trajectory"]["positions"]) == 151
    back = CollocationPlan.from_dict(d, default_model())
    t = np.linspace(0.0, colloc.period_s, 37)
    np.testing.assert_allclose(back.evaluate(t)["q"], colloc.evaluate(t)["q"], atol=1e-12)
