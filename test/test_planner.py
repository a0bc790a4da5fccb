"""The paper's planner: boundary conditions, torso BVP accuracy, dynamics, derivatives, trends."""
import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from biped_planner.fourier_nlp import FourierTranscription
from biped_planner.gait import MAX_MODES, GaitSpec, GaitSpecError, PlannerOptions
from biped_planner.model import RELABEL, default_model
from biped_planner.model.urdf import shipped_urdf_path
from biped_planner.planner import Planner
from biped_planner.trajectory import SwingPath


def test_default_plan_converges_within_its_constraints(plan):
    opt, m = PlannerOptions(), default_model()
    weight_n = m.total_mass * m.gravity
    assert plan.constraint_violation < opt.constraint_tol
    # the normal-force margin is kept to the end of the step, friction inside the cone
    assert plan.min_normal_force_n >= opt.normal_force_margin * weight_n - 1e-6
    assert plan.max_friction_ratio <= opt.mu + 1e-6
    lam_x, lam_z = plan.ground_impulse
    assert lam_z > 0 and abs(lam_x) <= opt.mu * lam_z + 1e-9     # switching impulse in the cone
    assert plan.iterations > 0


def test_default_plan_cost_is_the_golden_one(plan):
    """Regression of the default gait's optimum: J = 11.423760 (measured 2026-12-15,
    11.42375985; different starts into the same minimum agree to 2e-9)."""
    assert abs(plan.cost - 11.4238) < 2e-4


# The W table of docs/paper-reproduction.md (`biped figures`), row by row: W -> (J, J_L, J_H,
# CoM height range in m) as w_study keeps them (measured 2026-12-15; two runs bitwise equal).
# Starts that land in the same minimum agree to J 1.7e-9, J_L and J_H 3.0e-5 (a flat direction
# trades one for the other at W = 10), CoM range 2.6e-7 at most (measured over the cold start
# and warm starts from both neighbours, every W); the bounds are about 3x those.
W_TABLE = {
    0.001: (7.942443438933987, 7.91986603191541, 0.022577407018577314, 0.10063740626115769),
    0.01: (8.099340466691896, 8.080264661353356, 0.01907580533853918, 0.052892722217913024),
    0.1: (8.253853932337709, 8.086116823082207, 0.16773710925550162, 0.0495634605489817),
    1.0: (9.318467703078804, 8.696156424447231, 0.6223112786315722, 0.038788409664182844),
    10.0: (11.42375984992133, 10.017430875857325, 1.4063289740640048, 0.02713765727134465),
    100.0: (13.600135755778346, 13.414795763639269, 0.185339992139077, 0.01963220007924199),
    1000.0: (13.795477067617686, 13.766490155714232, 0.02898691190345423, 0.019266792973644198),
}
W_TOL = (5e-9, 1e-4, 1e-4, 1e-6)


@pytest.mark.slow
def test_w_study_reproduces_the_table_row_by_row(planner):
    from biped_planner.figures import DEFAULT_WEIGHTS, w_study

    plans = w_study(planner, DEFAULT_WEIGHTS)
    assert [p.spec.impulse_weight for p in plans] == sorted(W_TABLE)
    for p in plans:
        want = W_TABLE[p.spec.impulse_weight]
        got = (p.cost, p.cost_continuous, p.cost_impulse, p.com_height_range_m)
        assert p.success, (p.spec.impulse_weight, p.message)
        for name, g, w, tol in zip(("J", "J_L", "J_H", "com_range_m"), got, want, W_TOL,
                                   strict=True):
            assert abs(g - w) < tol, (p.spec.impulse_weight, name, g, w)


def test_boundary_conditions_hold(plan):
    m = default_model()
    ev = plan.evaluate([0.0, plan.period_s])
    S = plan.spec.stride_m
    # waist periodic with the stride shift (Eqs. 21-23)
    np.testing.assert_allclose(ev["hip"][1] - [S, 0.0], ev["hip"][0], atol=1e-12)
    # torso continuity (Eq. 28): absolute pitch phi3 = q1 + q2 + q3
    assert abs(ev["q"][0, :3].sum() - ev["q"][1, :3].sum()) < 1e-9
    # the legs swap: q(0) is the relabelled q(t_f)
    np.testing.assert_allclose(ev["q"][0], RELABEL @ ev["q"][1], atol=1e-9)
    # momentum at the switch (Eq. 14): the plant's impact map with the planned joint impulses
    # takes the end of the step exactly to the start of the next
    res = m.impact(ev["q"][1], ev["qd"][1], plan.impulse_torques)
    np.testing.assert_allclose(res.q, ev["q"][0], atol=1e-9)
    np.testing.assert_allclose(res.qd, ev["qd"][0], atol=1e-9)
    np.testing.assert_allclose(res.ground_impulse, plan.ground_impulse, atol=1e-9)
    foot = m.point(ev["q"][1], "swing_foot")
    sig_minus = float(m.angular_momentum(np.r_[0, 0, ev["q"][1]], np.r_[0, 0, ev["qd"][1]], foot))
    sig_plus = float(m.angular_momentum(np.r_[0, 0, ev["q"][0]], np.r_[0, 0, ev["qd"][0]], [0, 0]))
    assert abs(sig_plus - sig_minus) < 1e-9
    # the old stance foot leaves the ground at rest, then accelerates upwards (z_c''(0) > 0)
    assert abs(res.trailing_foot_velocity[1]) < 1e-9
    (_, _), (_, _), (_, zdd) = plan.swing.evaluate(0.0)
    assert zdd > 0


def test_exact_torso_leaves_no_ankle_torque(plan):
    # at the BVP nodes the residual is zero to rounding (measured 2.5e-14 N m)
    assert plan.max_abs_ankle_torque < 1e-12
    # resampled at 1 kHz, between the nodes: the Chebyshev series' error (measured 9.1e-5 N m)
    assert plan.ankle_torque_resampled(1000.0) < 3e-4


def test_linear_torso_leaves_a_few_newton_metres(planner, plan):
    """Near the exact optimum (warm-started from it, as docs/paper-reproduction.md measures;
    from the default guess the linear mode lands on another optimum, J 12.118)."""
    lin = planner.plan(GaitSpec(torso="linear"), warm_start=plan)
    assert lin.success, lin.message
    residual = lin.ankle_torque_resampled(1000.0)
    print(f"linear torso: max |ankle torque| {residual:.3f} N m, J = {lin.cost:.4f} vs exact "
          f"{plan.cost:.4f}")
    assert 0.55 < residual < 5.0                        # measured 1.655 N m (docs: 1.66)
    assert abs(lin.cost - plan.cost) / plan.cost < 0.023      # measured 0.76 % low (docs: 0.8 %)


def test_exported_efforts_match_pinocchio_rnea(plan):
    traj = json.loads(plan.to_json())["trajectory"]
    model = pin.buildModelFromUrdf(str(shipped_urdf_path()))
    data = model.createData()
    q, qd, qdd, tau = (np.array(traj[k])
                       for k in ("positions", "velocities", "accelerations", "efforts"))
    assert traj["joint_names"] == ["stance_ankle", "stance_knee", "stance_hip", "swing_hip",
                                   "swing_knee"]
    for i in range(0, len(q), 25):
        np.testing.assert_allclose(pin.rnea(model, data, q[i], qd[i], qdd[i]), tau[i], atol=1e-9)


def test_cost_quadrature_matches_dense_resampling(plan):
    t = plan.sample_times(4000.0)
    tau = plan.evaluate(t)["tau"][:, 1:]
    dense = np.trapezoid((tau ** 2).sum(axis=1), t)
    assert dense == pytest.approx(plan.cost_continuous, rel=6e-7)     # measured 2.0e-7


def test_gradient_and_jacobian_match_finite_differences(planner, plan, rng):
    tr, _ = planner.transcription(plan.spec)
    p = tr.parameters(plan.spec, plan.swing, 1.0, planner.model)
    x = tr.pack(plan.alpha, plan.beta) + rng.normal(0.0, 2e-3, tr.nx)
    f, grad, g, jac = (np.asarray(v, float) for v in tr.jac_fg_fn(x, p))
    h = 1e-6
    fd_grad = np.zeros(tr.nx)
    fd_jac = np.zeros((g.size, tr.nx))
    for i in range(tr.nx):
        e = np.zeros(tr.nx)
        e[i] = h
        fp, _, gp, _ = tr.jac_fg_fn(x + e, p)
        fm, _, gm, _ = tr.jac_fg_fn(x - e, p)
        fd_grad[i] = (float(fp) - float(fm)) / (2 * h)
        fd_jac[:, i] = (np.asarray(gp).ravel() - np.asarray(gm).ravel()) / (2 * h)
    np.testing.assert_allclose(grad.ravel(), fd_grad, rtol=1e-5, atol=1e-6 * np.abs(fd_grad).max())
    scale = np.maximum(np.abs(fd_jac).max(axis=1, keepdims=True), 1e-3)
    assert np.max(np.abs(jac - fd_jac) / scale) < 1e-5


def test_iteration_zero_is_not_reported_as_success(planner):
    strict = Planner(options=PlannerOptions(max_iter=0, multi_start=0))
    p = strict.plan(GaitSpec())
    assert not p.success
    assert "not stationary" in p.message or "violation" in p.message


@pytest.mark.parametrize("field, value", [
    ("period_s", 0.0),
    ("period_s", -0.6),
    ("stride_m", 0.0),
    ("stride_m", 0.45),
    ("impulse_weight", -1.0),
    ("modes", 0),
    ("modes", MAX_MODES + 1),
    ("stride_m", float("nan")),
    ("impulse_weight", float("inf")),
    ("method", "newton"),
    ("torso", "rigid"),
])
def test_bad_input_names_the_field(planner, field, value):
    with pytest.raises(GaitSpecError) as err:
        planner.plan(GaitSpec().replace(**{field: value}))
    assert str(err.value).startswith(field + ":")


@pytest.mark.parametrize("modes", [MAX_MODES + 1, 8])
def test_more_modes_than_the_limit_are_refused_naming_it(modes):
    """A request for 8 modes compiled for ~120 s and then failed; beyond MAX_MODES (4: the
    most that tests plan) is refused at validation, before any build."""
    with pytest.raises(GaitSpecError) as err:
        GaitSpec(modes=modes).validated(default_model().params)
    assert str(err.value) == f"modes: must be an integer <= {MAX_MODES}, got {modes}"


@pytest.mark.slow
@pytest.mark.parametrize("modes", range(1, MAX_MODES + 1))
def test_every_supported_number_of_modes_is_planned(planner, modes):
    """Modes 1 to MAX_MODES converge (each structure compiles once: ~2 min with an empty
    compile cache, seconds from it). Measured J: 14.2897, 11.4238, 10.8577, 10.8358 for 1-4
    modes; more modes, more freedom: J does not rise."""
    p = planner.plan(GaitSpec(modes=modes), use_last=False)
    assert p.success, (modes, p.message)
    assert len(p.alpha) == 3 * modes + 1
    if modes > 1:
        fewer = planner.plan(GaitSpec(modes=modes - 1), use_last=False)
        assert p.cost <= fewer.cost * (1 + 1e-6), (modes, p.cost, fewer.cost)


def test_failed_and_extreme_requests_leave_no_state_behind():
    """The issue's sequence: t_f = 1e-9 s, W = 1e300, S = 0.35 m in t_f = 0.2 s, then a valid
    S = 0.21 m, which failed ("constraint violation 2.47e+08"; here 9.7e+08 after W = 1e300
    alone, or 24 iterations instead of 10 after the whole sequence) because the solvers kept
    their state (qpOASES hot-starts from the last QP's working set). t_f = 1e-9 s is now
    refused before any work (the swing foot would outrun the joint speed limit), so t_f =
    0.01 s, just above that bound, takes its place as a request the solver fails on. The good
    request gives the same J and iteration count as on a fresh Planner, bit for bit."""
    good = GaitSpec(stride_m=0.21)
    fresh = Planner().plan(good)
    assert fresh.success, fresh.message
    planner = Planner()
    with pytest.raises(GaitSpecError, match="^period_s: "):
        planner.plan(GaitSpec(period_s=1e-9))
    for bad in (GaitSpec(period_s=0.01), GaitSpec(impulse_weight=1e300),
                GaitSpec(stride_m=0.35, period_s=0.2)):
        p = planner.plan(bad)
        assert not p.success, bad
    assert planner.last_plan is None                       # nothing to warm-start from
    after = planner.plan(good)
    assert after.success, after.message
    assert (after.cost, after.iterations) == (fresh.cost, fresh.iterations)
    np.testing.assert_array_equal(np.r_[after.alpha, after.beta], np.r_[fresh.alpha, fresh.beta])


def test_a_request_gets_the_plan_of_a_fresh_planner_whatever_came_before():
    """A W sweep, then the default request: the golden optimum, as on a fresh Planner (the
    last plan used to warm-start any request of the same step: after W = 135 the default
    request found J 12.89 and every later one kept it; W = 20 after W = 135 found 13.29
    against 12.44). A re-request of the same gait still starts from its own optimum."""
    planner = Planner()
    for w in (135.0, 20.0):
        swept = planner.plan(GaitSpec(impulse_weight=w))
        assert swept.success, swept.message
        assert swept.cost == pytest.approx(Planner().plan(GaitSpec(impulse_weight=w)).cost,
                                           rel=1e-9)
    again = planner.plan(GaitSpec())
    assert again.cost == pytest.approx(11.4238, abs=1e-4)
    assert planner.plan(GaitSpec(request_id="re-request")).cost == pytest.approx(again.cost,
                                                                                 rel=1e-9)


def test_a_start_that_cannot_be_evaluated_is_a_failed_plan_not_an_exception(monkeypatch):
    """Where CasADi raises from the pipeline's evaluation (it did at t_f = 1e-7 s, before
    such periods were refused: the torso BVP's Newton steps overflowed at the perturbed
    multi-start, and `biped plan` printed a traceback), the start is a failed attempt."""
    def overflow(self, x, p):
        raise RuntimeError("Error in Function::call for 'pipeline': non-finite")
    monkeypatch.setattr(FourierTranscription, "evaluate", overflow)
    p = Planner().plan(GaitSpec(), use_last=False)
    assert not p.success and p.message.startswith("no converged plan"), p.message


def test_cli_bad_input_exits_2_with_one_line(tmp_path):
    for args, field in ((["--period", "-1"], "period_s"), (["--modes", "0"], "modes"),
                        (["--stride", "nan"], "stride_m"), (["--method", "x"], "method"),
                        (["--modes", str(MAX_MODES + 1)], f"modes: must be an integer <= "
                                                          f"{MAX_MODES}"),
                        (["--multi-start", "-1"], "multi_start: must be an integer >= 0")):
        r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "plan", *args],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2, r.stderr
        assert field in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "Traceback" not in r.stderr


def test_cli_plan_the_solver_fails_on_exits_1_without_a_traceback():
    """`biped plan --period 0.01`: a valid request (just above the joint-speed bound) the
    robot cannot walk: FAILED, exit 1, the reason on stdout, nothing of the solvers' own
    output (qpOASES printed its errors)."""
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "plan", "--period",
                        "0.01"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    assert r.stdout.startswith("FAILED: no converged plan"), r.stdout
    assert "ERROR" not in r.stdout and "qpOASES" not in r.stdout, r.stdout
    # at the file descriptors (what C code prints is there too): the verdict and two lines of
    # figures, nothing else (issue 10: hundreds of qpOASES lines for a failed plan)
    assert len((r.stdout + r.stderr).splitlines()) <= 3, r.stdout + r.stderr


def test_cli_plan_writes_json_and_plot(tmp_path):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "plan", "--json",
                        str(out), "--plot", str(png)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    d = json.loads(out.read_text())
    for key in ("success", "message", "cost", "cost_continuous", "cost_impulse", "solve_time_s",
                "build_time_s", "iterations", "constraint_violation", "stride_m", "period_s",
                "impulse_weight", "coefficients", "trajectory", "impulse_torques",
                "ground_impulse", "max_abs_ankle_torque", "min_normal_force_n",
                "com_height_range_m", "urdf"):
        assert key in d, key
    assert len(d["coefficients"]["alpha"]) == len(d["coefficients"]["beta"]) == 7
    traj = d["trajectory"]
    assert np.array(traj["positions"]).shape == (len(traj["time_s"]), 5)
    assert png.stat().st_size > 10_000


def _waist_velocity_jump(plan, dt=1e-6):
    """Waist velocity just after the switch minus just before it (m/s, x and z)."""
    tf = plan.period_s
    hip = plan.evaluate([0.0, dt, tf - dt, tf])["hip"]
    return (hip[1] - hip[0]) / dt - (hip[3] - hip[2]) / dt


def test_only_the_odd_sine_terms_kick(planner, plan):
    """Without the odd sine terms the waist velocity is continuous through the leg switch;
    with them, the optimum uses them to change it (the kick of the paper's impulse)."""
    smooth = planner.plan(GaitSpec(use_impulse=False))
    assert smooth.success, smooth.message
    # measured: 4e-6 m/s (the finite differences' own error) without them; a jump of
    # (0.92, 0.68) m/s in (x, z) with them
    assert np.max(np.abs(_waist_velocity_jump(smooth))) < 1.2e-5
    assert np.min(np.abs(_waist_velocity_jump(plan))) > 0.2


def test_impulse_weight_trend_of_the_com_height(planner):
    """The paper's claim: large W -> CoM height almost constant; small W -> vaulting. And what
    it costs in stability: the zero dynamics' step-map eigenvalue rises with W (measured 0.231,
    0.337, 0.969: the kick redirects the CoM downward into the new leg at the strike, and
    without it the strike keeps almost all the momentum)."""
    ranges, eigenvalues = {}, {}
    for W in (0.01, 1.0, 100.0):
        p = planner.plan(GaitSpec(impulse_weight=W), use_last=False)
        assert p.success, p.message
        ranges[W] = p.com_height_range_m
        eigenvalues[W] = p.zero_dynamics_eigenvalue()
    assert ranges[0.01] > ranges[1.0] > ranges[100.0]
    assert ranges[0.01] > 3 * ranges[100.0]
    assert eigenvalues[0.01] < eigenvalues[1.0] < 0.5 < 0.9 < eigenvalues[100.0] < 1.0


def test_swing_path_lands_moving_down_at_the_requested_speed():
    g = GaitSpec()
    sw = SwingPath.make(g.stride_m, g.period_s, g.swing_height_m, g.touchdown_speed_mps)
    s = np.linspace(0, g.period_s, 2001)
    (x, z), (xd, zd), _ = sw.evaluate(s)
    assert z.min() >= -1e-15 and z.max() == pytest.approx(g.swing_height_m, abs=1e-6)
    assert zd[-1] == pytest.approx(-g.touchdown_speed_mps) and xd[0] == xd[-1] == 0 and zd[0] == 0
    assert x[0] == pytest.approx(-g.stride_m) and x[-1] == pytest.approx(g.stride_m)


@pytest.mark.bench
@pytest.mark.slow
def test_bench_planner_prints_the_three_methods_side_by_side():
    """`biped bench planner`'s contract: cold and warm times and iterations of fourier-sqp,
    fourier-ipopt and the collocations, their ratios and the cost gap (times are benchmark
    figures; what is asserted here is what they are figures of)."""
    from biped_controller.app.bench.planner import bench_planner

    lines = []
    r = bench_planner(repeats=1, out=lines.append)
    text = "\n".join(lines)
    for method in ("fourier-sqp", "fourier-ipopt", "collocation", "collocation-path"):
        assert r[method]["success"], method
        assert r[method]["cold_ms"] > 0 and r[method]["warm_ms"] > 0
        assert any(line.startswith(method) for line in lines), method
    # same optimum
    assert r["fourier-ipopt"]["cost"] == pytest.approx(r["fourier-sqp"]["cost"], rel=1e-5)
    assert r["collocation"]["cost"] <= r["fourier-sqp"]["cost"] * (1 + 1e-3)   # a lower bound
    for key in ("collocation", "collocation-path"):
        gap = (r["fourier-sqp"]["cost"] - r[key]["cost"]) / r[key]["cost"]
        assert r[f"cost_gap_{key}"] == pytest.approx(gap)
        assert f"{100 * gap:+.2f} %" in text
        assert f"{r[f'ratio_{key}_over_sqp_cold']:.1f}x the fourier-sqp cold time" in text
    new = r["new_robot"]                          # a robot never seen before: nothing compiled
    assert new["success"] and new["cache_files_added"] == 0
    assert "a robot never seen before" in text
    assert "compiled functions added to the cache: 0" in text


def test_the_plans_joint_work_is_its_energy_change(plan):
    """Within a step the stance foot is pinned and the ankle passive: the net work of the
    actuated joints (actuated_work_j, the cost of transport's integral) is the chain's energy
    change from t = 0+ to t_f- (measured at 4 kHz: 1.317498 J against 1.317495 J, 2.6e-6
    relative: the trapezoid and the residual ankle torque); the positive work
    exceeds it, and the cost of transport is that work over m g S."""
    from biped_planner.model.dynamics import default_model
    from biped_planner.plan import actuated_work_j

    t = plan.sample_times(4000.0)
    ev = plan.evaluate(t)
    positive, net = actuated_work_j(t, ev["tau"], ev["qd"])
    m = default_model()
    change = (m.total_energy(ev["q"][-1], ev["qd"][-1])
              - m.total_energy(ev["q"][0], ev["qd"][0]))
    print(f"net work {net!r} J, energy change {change!r} J, positive work {positive!r} J")
    assert net == pytest.approx(change, rel=1e-5)
    assert positive > max(net, 0.0)
    cot = plan.cost_of_transport(4000.0)
    assert cot == pytest.approx(positive / (m.total_mass * m.gravity * plan.spec.stride_m))


def test_biped_figures_writes_the_paper_figures_and_the_w_table(tmp_path):
    """`biped figures` on three weights: Figs. 4-6 as PNGs, and the W table (md and csv) with
    the golden J at W = 10, J rising with W (as the optimum must: J = min J_L + W H) and the
    zero dynamics' eigenvalue rising with it (0.337, 0.518, 0.969 measured)."""
    import csv

    from biped_controller.app import cli

    out = tmp_path / "figs"
    assert cli.main(["figures", "--out", str(out), "--weights", "1,10,100"]) == 0
    for name in ("fig4_without_impulse.png", "fig5_with_impulse.png", "fig6_waist_vs_W.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    with open(out / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["W"]) for r in rows] == [1.0, 10.0, 100.0]
    assert all(r["success"] == "True" for r in rows)
    J = [float(r["J"]) for r in rows]
    eig = [float(r["zero_dynamics_eigenvalue"]) for r in rows]
    assert J[1] == pytest.approx(11.4238, abs=1e-4) and J[0] < J[1] < J[2]
    assert eig[0] < eig[1] < eig[2] < 1.0
    table = (out / "summary.md").read_text()
    assert "| 10 | yes | 11.4238 |" in table and "(σ⁺/σ⁻)²" in table
