"""`biped bench engines`: both engines walk the default gait; the table has every row, the
figure is written; the work and momentum helpers it prints are checked against the exact
engine's impact map (where they are exact)."""
import math

import numpy as np
import pytest

from biped_controller.app.bench import engines as bench

#: Every row of the table, by the start of its label.
ROWS = ("steps walked", "step period (s)", "stride (m)", "speed (m/s)",
        "cost of transport: motors' positive work", "cost of transport: + joint impulses",
        "cost of transport: |work|", "RMS tracking error, stance_knee",
        "RMS tracking error, stance_hip", "RMS tracking error, swing_hip",
        "RMS tracking error, swing_knee", "minimum stance normal force (N)",
        "  of those periods, ending with the stance foot off the floor",
        "  the stance foot's highest then", "peak |torque| (N m)", "L about the new foot",
        "  the same, with the new foot's velocity", "new stance foot's vertical velocity",
        "wall time of the walk (s)", "real-time factor")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    lines = []
    png = tmp_path_factory.mktemp("engines") / "engines.png"
    result = bench.bench_engines(steps=4, out=lines.append, plot=png)
    return result, lines, png


@pytest.mark.bench
def test_bench_engines_prints_every_row_and_draws_the_figure(run):
    result, lines, png = run
    text = "\n".join(lines)
    print(text)
    for label in ROWS:
        assert any(line.startswith(label) for line in lines), label
    header = next(line for line in lines if line.split() == ["exact", "mujoco", "plan"])
    assert header
    assert "cores" in lines[1] and "mujoco" in lines[1]           # the date / machine line
    momentum = next(line for line in lines if line.startswith("L about the new foot"))
    assert momentum[bench._LABEL:].split()[0] == "-"           # exact: 0 by construction
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for engine in bench.ENGINES:
        fig = result[engine]
        assert fig["steps"] == 4 and not fig["fell"], (engine, fig["fall_reason"])
        assert fig["same_walk"], engine             # the sampling did not change the walk
        assert fig["settled_steps"] == 1
        for key in ("period_s", "stride_m", "speed_mps", "cot_motor", "cot_positive",
                    "cot_absolute", "peak_torque_nm", "wall_time_s"):
            assert math.isfinite(fig[key]) and fig[key] > 0, (engine, key)
        assert fig["cot_motor"] < fig["cot_positive"] < fig["cot_absolute"], engine
    assert len(result["mujoco"]["momentum_mismatch"]) == 4
    assert len(result["mujoco"]["momentum_mismatch_moving_foot"]) == 4
    assert result["mujoco"]["strike_foot_velocity_mps"].shape == (4, 2)
    assert np.all(result["exact"]["strike_foot_velocity_mps"] == 0)       # pinned
    assert len(result["exact"]["momentum_mismatch"]) == 0
    plan, exact = result["plan"], result["exact"]
    # the exact engine walks the plan: measured 0.28 % shorter steps, CoT 0.3 % above the plan's
    assert exact["period_s"] == pytest.approx(plan["period_s"], rel=0.01)
    assert exact["cot_motor"] == pytest.approx(plan["cot_motor"], rel=0.01)
    assert exact["min_normal_force_n"] > 0                   # measured 34.7 N (plan 33.6 N)
    # MuJoCo's angular momentum after the strikes: measured -0.72 % to -1.13 % of the map's
    assert np.all(np.abs(result["mujoco"]["momentum_mismatch"]) < 0.035)


def test_impulse_work_closes_the_impacts_energy_balance(run):
    """In the exact engine's rigid impact, the kinetic energy change is the joint impulses'
    work (the signed sum of :func:`impulse_work`) plus the ground impulse's on the incoming
    foot (Lambda . v_swing_minus / 2: that foot ends at rest)."""
    walk = run[0]["walks"]["exact"]
    model = walk.model
    assert walk.strikes
    for ev in walk.strikes:
        signed, positive, absolute = bench.impulse_work(ev.joint_impulse_nms, ev.qd_minus,
                                                        ev.qd_plus)
        assert 0 <= positive <= absolute and abs(signed) <= absolute + 1e-15
        ke_minus = float(np.asarray(model.energy(ev.q_minus, ev.qd_minus)).ravel()[0])
        ke_plus = float(np.asarray(model.energy(ev.q_plus, ev.qd_plus)).ravel()[0])
        v_swing = np.asarray(model.swing_foot_velocity(ev.q_minus, ev.qd_minus), float).ravel()
        ground = 0.5 * float(np.dot(ev.ground_impulse_ns, v_swing))
        assert ke_plus - ke_minus == pytest.approx(signed + ground, abs=1e-9)


def test_momentum_mismatch_of_the_exact_engine_is_zero(run):
    """The exact engine's post-impact states are the impact map's: no mismatch (single impacts
    on this walk)."""
    walk = run[0]["walks"]["exact"]
    assert all(ev.trailing_impulse_ns is None for ev in walk.strikes)
    for ev in walk.strikes:
        assert abs(bench.momentum_mismatch(walk.model, ev)) < 1e-12


@pytest.mark.parametrize("a, b", [(1.0, 3.0), (-2.0, -0.5), (-1.0, 2.0), (3.0, -1.0),
                                  (0.0, 0.0), (0.0, -2.0), (2.5, 2.5)])
def test_linear_integrals_against_quadrature(a, b):
    s = np.linspace(0.0, 1.0, 200001)
    p = a + (b - a) * s
    positive, absolute = bench._linear_integrals(np.array([a]), np.array([b]))
    assert positive[0] == pytest.approx(np.trapezoid(np.maximum(p, 0.0), s), abs=1e-9)
    assert absolute[0] == pytest.approx(np.trapezoid(np.abs(p), s), abs=1e-9)
