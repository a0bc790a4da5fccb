"""The simulated robot (biped_controller/plant.py): integration, heel strike, saturation, push,
falls, model mismatch, impulse spreading, compiled code."""

import numpy as np
import pytest

from biped_controller.sim import sensors
from biped_controller.sim.config import PlantConfig
from biped_controller.sim.exact_engine import ExactPlant
from biped_planner.model import default_model
from biped_planner.model.dynamics import ABS_FROM_REL
from biped_planner.model.dynamics import RELABEL as RELABEL_M
from biped_planner.model.joints import chain_to_physical

H = 2.5e-4          # the plant's default RK4 substep
PERIOD = 1e-3


@pytest.fixture(scope="module")
def plant():
    return ExactPlant()


def _rk4(model, q, qd, u, duration, h=H):
    """Reference integration with the model's rk4_step: full steps, the last one shortened."""
    n = max(1, int(np.ceil(duration / h - 1e-9)))
    for i in range(n):
        dt = h if i < n - 1 else duration - (n - 1) * h
        q, qd = model.rk4_step(q, qd, u, dt)
    return np.asarray(q, float).ravel(), np.asarray(qd, float).ravel()


def _from_pitches(phi):
    return np.linalg.solve(ABS_FROM_REL, np.asarray(phi, float))


def _prestrike_state(model, height=1e-3):
    """Stance leg leaning forward, torso upright, swing foot ahead at `height`, moving down."""
    def q_of(a):
        return _from_pitches([0.25, 0.15, 0.0, -0.3 + a, -0.2 + a])

    lo, hi = -0.3, 0.3      # swing-foot height is decreasing in a over this range
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if model.point(q_of(mid), "swing_foot")[1] > height:
            lo = mid
        else:
            hi = mid
    q = q_of(lo)
    qd = _from_pitches([1.0, 1.0, 0.0, 0.5, 0.5])
    return q, qd


def _swing_state():
    """Swing foot well above the ground, moderate velocities: nothing happens for 0.05 s."""
    return np.array([0.05, -0.2, 0.15, -0.2, 0.6]), np.array([0.3, -0.2, 0.1, 0.4, -0.3])


def test_passive_swing_conserves_energy_and_matches_rk4(plant):
    m = plant.model
    q0, qd0 = _swing_state()
    plant.reset(q0, qd0)
    e0 = plant.energy()
    worst = 0.0
    for _ in range(50):
        assert plant.advance(np.zeros(4), None, PERIOD) == []
        worst = max(worst, abs(plant.energy() - e0) / abs(e0))
    assert not plant.fallen and plant.step_index == 0
    assert plant.t == pytest.approx(0.05, abs=1e-12)
    assert np.max(np.abs(plant.q - q0)) > 0.01           # it really moved
    assert worst < 7e-13                                 # measured 2.2e-13 (RK4, 0.25 ms)
    # the plant's fused, compiled substeps are the model's rk4_step (measured 1.7e-16 rad,
    # 6.7e-15 rad/s apart: rounding)
    q_ref, qd_ref = _rk4(m, q0, qd0, np.zeros(4), 0.05)
    np.testing.assert_allclose(plant.q, q_ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(plant.qd, qd_ref, rtol=0, atol=2e-14)


def test_odd_duration_ends_exactly_with_a_shortened_substep(plant):
    m = plant.model
    q0, qd0 = _swing_state()
    u = np.array([1.0, -2.0, 0.5, 0.3])
    plant.reset(q0, qd0)
    plant.advance(u, None, 1.1e-3)                       # 4 full substeps + one of 0.1 ms
    assert plant.t == pytest.approx(1.1e-3, abs=1e-15)
    q_ref, qd_ref = _rk4(m, q0, qd0, u, 1.1e-3)
    np.testing.assert_allclose(plant.q, q_ref, atol=1e-12)
    np.testing.assert_allclose(plant.qd, qd_ref, atol=1e-11)


def test_heel_strike_is_located_and_applies_the_impact_map(plant):
    m = plant.model
    q0, qd0 = _prestrike_state(m)
    assert m.swing_foot_velocity(q0, qd0)[1] < 0
    assert m.ground_reaction(q0, qd0, m.forward_dynamics(q0, qd0, np.zeros(4)))[1] > 0
    du = np.array([-0.1, 0.2, 0.2, -0.1])
    plant.reset(q0, qd0, stance_leg="left")
    events, t_prev, q_prev, qd_prev = [], None, None, None
    for _ in range(50):
        t_prev, q_prev, qd_prev = plant.t, plant.q.copy(), plant.qd.copy()
        events = plant.advance(np.zeros(4), du, PERIOD)
        if events:
            break
    assert [e.kind for e in events] == ["heel_strike"], [(e.kind, e.reason) for e in events]
    ev = events[0]
    assert plant.stance_leg == "right" and ev.stance_leg == "right"
    assert plant.step_index == 1 and ev.step_index == 1
    assert not plant.fallen
    # the crossing: on the ground to 1e-9 m, reached by the model's RK4 from the period's start
    assert abs(m.point(ev.q_minus, "swing_foot")[1]) < 1e-9
    assert m.point(ev.q_minus, "swing_foot")[0] > 0
    q_ref, qd_ref = _rk4(m, q_prev, qd_prev, np.zeros(4), ev.time_s - t_prev)
    np.testing.assert_allclose(ev.q_minus, q_ref, atol=1e-9)
    np.testing.assert_allclose(ev.qd_minus, qd_ref, atol=1e-8)
    # the post-impact state is the model's impact map of the located pre-impact state
    res = m.impact(ev.q_minus, ev.qd_minus, du)
    np.testing.assert_allclose(ev.q_plus, res.q, atol=1e-12)
    np.testing.assert_allclose(ev.qd_plus, res.qd, atol=1e-12)
    np.testing.assert_allclose(ev.ground_impulse_ns, res.ground_impulse, atol=1e-12)
    np.testing.assert_allclose(ev.joint_impulse_nms, du)
    assert ev.ground_impulse_ns[1] > 0 and ev.trailing_foot_velocity_mps[1] >= -1e-6
    # angular momentum about the new stance foot is conserved by the strike
    foot = m.point(ev.q_minus, "swing_foot")
    sig_minus = float(m.angular_momentum(np.r_[0.0, 0.0, ev.q_minus], np.r_[0.0, 0.0, ev.qd_minus],
                                         foot))
    sig_plus = float(m.angular_momentum(np.r_[0.0, 0.0, ev.q_plus], np.r_[0.0, 0.0, ev.qd_plus],
                                        [0.0, 0.0]))
    assert sig_plus == pytest.approx(sig_minus, abs=1e-10)
    # the control period ends at the strike (stop_at_heel_strike, the default): the plant is in
    # the post-impact state at the strike time, for the controller to answer at once
    assert plant.t == ev.time_s and t_prev < plant.t < t_prev + PERIOD
    np.testing.assert_allclose(plant.q, ev.q_plus, atol=0)
    np.testing.assert_allclose(plant.qd, ev.qd_plus, atol=0)
    # the world advanced by one step; the physical joint angles are continuous across the strike
    assert plant.stance_foot_x == pytest.approx(foot[0], abs=1e-12)
    np.testing.assert_allclose(chain_to_physical(ev.q_minus, "left")[:5],
                               chain_to_physical(ev.q_plus, "right")[:5], atol=1e-12)
    names, pos, vel, eff = sensors.physical_joint_state(plant.sensor_state())
    np.testing.assert_allclose(pos, chain_to_physical(plant.q, "right"))


def test_joint_impulses_that_push_the_ground_impulse_out_of_the_cone_are_a_slip(plant):
    m = plant.model
    q0, qd0 = _prestrike_state(m)
    plant.reset(q0, qd0)
    events = []
    for _ in range(50):
        events = plant.advance(np.zeros(4), np.array([0.1, 0.1, -0.1, 0.1]), PERIOD)
        if events:
            break
    assert [(e.kind, e.reason) for e in events] == [("fall", "slip at heel strike")]
    lam = events[0].ground_impulse_ns
    assert not (lam[1] > 0 and abs(lam[0]) <= plant.config.mu * lam[1])   # out of the cone
    assert plant.fallen and plant.stance_leg == "left" and plant.step_index == 0
    np.testing.assert_allclose(plant.q, events[0].q_minus)             # stopped at the strike


def test_trailing_foot_driven_down_takes_a_normal_impulse(plant):
    """Joint impulses that would drive the old stance foot into the ground give a double
    impact: a normal impulse on it (pushing, never pulling) stops its vertical motion."""
    m = plant.model
    q0, qd0 = _prestrike_state(m)
    du = np.array([0.3, -0.2, 0.2, 0.1])
    plant.reset(q0, qd0)
    for _ in range(50):
        events = plant.advance(np.zeros(4), du, PERIOD)
        if events:
            break
    ev = events[0]
    assert ev.kind == "heel_strike" and not plant.fallen
    single = m.impact(ev.q_minus, ev.qd_minus, du)
    assert single.trailing_foot_velocity[1] < -1e-6             # the single impact would push it in
    assert (ev.trailing_impulse_ns[1] > 0
            and ev.trailing_foot_velocity_mps[1] == pytest.approx(0, abs=1e-12))
    # impulse-momentum with both impulses (extended coordinates)
    Me = np.asarray(m.mass_matrix_ext(np.r_[0, 0, ev.q_minus]))
    E2 = np.asarray(m.swing_foot_jacobian_ext(np.r_[0, 0, ev.q_minus]))
    qde_plus = np.r_[ev.trailing_foot_velocity_mps, np.linalg.inv(RELABEL_M) @ ev.qd_plus]
    lhs = Me @ (qde_plus - np.r_[0, 0, ev.qd_minus])
    rhs = E2.T @ ev.ground_impulse_ns + np.r_[0, ev.trailing_impulse_ns[1], 0, du]
    np.testing.assert_allclose(lhs, rhs, atol=1e-10)


def test_torques_saturate_at_the_effort_limit(plant):
    m = plant.model
    lim = m.effort_limit
    q0, qd0 = _swing_state()
    plant.reset(q0, qd0)
    u = np.array([1e3, -1e3, 1e3, -1e3])
    plant.advance(u, None, 2.5e-4)
    np.testing.assert_allclose(plant.u_applied, [lim, -lim, lim, -lim])
    _, _, _, eff = sensors.physical_joint_state(plant.sensor_state())
    assert np.max(np.abs(eff)) == pytest.approx(lim)
    q_ref, qd_ref = _rk4(m, q0, qd0, np.array([lim, -lim, lim, -lim]), 2.5e-4)
    np.testing.assert_allclose(plant.qd, qd_ref, atol=1e-12)
    q_big, qd_big = _rk4(m, q0, qd0, u, 2.5e-4)
    assert np.max(np.abs(plant.qd - qd_big)) > 0.1       # the unsaturated torque differs


def test_push_momentum_balance():
    P = 1.5
    plant = ExactPlant(PlantConfig(push_impulse_ns=P, push_time_s=5e-4))
    m = plant.model
    q0, qd0 = _swing_state()
    plant.reset(q0, qd0)
    events = plant.advance(np.zeros(4), None, PERIOD)
    assert [e.kind for e in events] == ["push"], [(e.kind, e.reason) for e in events]
    ev = events[0]
    assert ev.time_s == pytest.approx(5e-4, abs=1e-15) and not plant.fallen
    qe = np.r_[0.0, 0.0, ev.q_minus]
    dqe = np.r_[0.0, 0.0, ev.qd_plus - ev.qd_minus]
    # generalised impulse of the free chain: Me dqe = J_torso_e^T [P, 0] + E_base^T Lambda
    gen = np.asarray(m.mass_matrix_ext(qe), float) @ dqe
    lam = gen[0:2] - np.array([P, 0.0])                  # the torso CoM moves 1:1 with the base
    np.testing.assert_allclose(ev.ground_impulse_ns, lam, atol=1e-12)
    # total linear momentum change = P + ground impulse
    dp = m.total_mass * np.asarray(m.com_velocity(ev.q_minus, ev.qd_plus - ev.qd_minus),
                                   float).ravel()
    np.testing.assert_allclose(dp, np.array([P, 0.0]) + ev.ground_impulse_ns, atol=1e-12)
    # angular momentum about the stance foot changes by (r_torso x P)_y = r_z P
    torso_com = _torso_com(m, ev.q_minus)
    s0 = float(m.angular_momentum(qe, np.r_[0.0, 0.0, ev.qd_minus], [0.0, 0.0]))
    s1 = float(m.angular_momentum(qe, np.r_[0.0, 0.0, ev.qd_plus], [0.0, 0.0]))
    assert s1 - s0 == pytest.approx(torso_com[1] * P, abs=1e-12)
    # the torso CoM's horizontal velocity jumps forward by P / m_eff, 0 < 1/m_eff <= 1/m_torso
    J = np.asarray(m.torso_com_jacobian(ev.q_minus), float)
    dv = J @ (ev.qd_plus - ev.qd_minus)
    assert 0 < dv[0] / P <= 1 / m.masses[2] + 1e-12


def _torso_com(m, q):
    """Torso CoM from the points: mid-way between hip and head (the model's assumption)."""
    P = np.asarray(m.points(q), float)
    return 0.5 * (P[:, 2] + P[:, 3])


def test_fall_from_a_crouch_names_the_reason(plant):
    q = _from_pitches([0.2, -0.5, 0.0, 0.6, 0.2])       # knees bent, swing foot behind
    plant.reset(q, np.zeros(5))
    hip = sensors.points(plant.sensor_state())["hip"]
    assert hip[1] > plant.fall_thresholds["hip_min_height_m"]
    events = []
    for _ in range(2000):
        events = plant.advance(np.zeros(4), None, PERIOD)
        if plant.fallen:
            break
    assert plant.fallen and plant.fall_reason == "hip too low", plant.fall_reason
    # detected at the first substep past the threshold, not later: measured 3.6e-6 m below it
    hip_z = sensors.points(plant.sensor_state())["hip"][1]
    threshold = plant.fall_thresholds["hip_min_height_m"]
    assert threshold - 1.1e-5 < hip_z < threshold, hip_z
    assert events[-1].kind == "fall" and events[-1].reason == plant.fall_reason
    t_fall, q_fall = plant.t, plant.q.copy()
    assert plant.advance(np.zeros(4), None, PERIOD) == []    # fallen: nothing moves any more
    assert plant.t == t_fall and np.array_equal(plant.q, q_fall)


def test_huge_backward_push_is_a_named_fall():
    plant = ExactPlant(PlantConfig(push_impulse_ns=-60.0, push_time_s=0.0))
    q0, qd0 = _swing_state()
    plant.reset(q0, qd0)
    for _ in range(1000):
        plant.advance(np.zeros(4), None, PERIOD)
        if plant.fallen:
            break
    # the impulsive reaction is inside the cone (no slip at the push), but the backward lurch
    # pulls the stance foot up at the next substep
    assert plant.fallen and plant.fall_reason == "stance foot lifting", plant.fall_reason
    assert plant.t == pytest.approx(plant.config.internal_step_s, abs=1e-15)


def test_small_forward_push_is_not_a_fall():
    plant = ExactPlant(PlantConfig(push_impulse_ns=0.5, push_time_s=0.0))
    q0, qd0 = _swing_state()
    plant.reset(q0, qd0)
    plant.advance(np.zeros(4), None, 5 * PERIOD)
    assert not plant.fallen, plant.fall_reason


def test_stance_foot_lifting_is_detected(plant):
    # a huge knee-flexing torque from a crouch pulls the body down faster than gravity: the
    # pinned stance foot would have to pull on the ground (F_z < 0)
    q = np.array([0.2, -0.8, 0.6, -0.4, 0.4])
    plant.reset(q, np.zeros(5))
    plant.advance(np.array([-40.0, 40.0, 0.0, 0.0]), None, 0.05)
    assert plant.fallen
    assert plant.fall_reason == "stance foot lifting", plant.fall_reason


def test_mismatch_factors_scale_the_plant_not_the_nominal_model():
    nominal = default_model()
    plant = ExactPlant(PlantConfig(mass_factors=(1.1,) * 5, inertia_factors=(1.1,) * 5,
                                   compile=False))
    assert plant.model.total_mass == pytest.approx(13.2)
    assert nominal.total_mass == pytest.approx(12.0)
    q = np.array([0.1, -0.3, 0.2, -0.4, 0.5])
    np.testing.assert_allclose(np.asarray(plant.model.mass_matrix(q)),
                               1.1 * np.asarray(nominal.mass_matrix(q)), rtol=1e-12)
    torso_only = ExactPlant(PlantConfig(mass_factors=(1, 1, 2.0, 1, 1), compile=False))
    np.testing.assert_allclose(torso_only.model.masses, nominal.masses * [1, 1, 2, 1, 1])
    assert torso_only.model.total_mass == pytest.approx(17.0)
    with pytest.raises(ValueError, match="mass_factors"):
        ExactPlant(PlantConfig(mass_factors=(1.0, 1.0, -1.0, 1.0, 1.0)))


def test_spread_impulses_are_passive_at_the_strike_then_torque_pulses():
    T = 3e-3
    plant = ExactPlant(PlantConfig(impulse_spread_s=T, stop_at_heel_strike=False))
    m = plant.model
    q0, qd0 = _prestrike_state(m)
    du = np.array([0.3, -0.2, 0.05, 0.1])
    u = np.array([1.0, 2.0, -1.0, 0.5])
    plant.reset(q0, qd0)
    ev = None
    for _ in range(50):
        events = plant.advance(u, du, PERIOD)
        if events:
            ev = events[0]
            break
    assert ev is not None and ev.kind == "heel_strike"
    np.testing.assert_allclose(ev.joint_impulse_nms, 0.0)
    res = m.impact(ev.q_minus, ev.qd_minus)                      # passive
    np.testing.assert_allclose(ev.qd_plus, res.qd, atol=1e-12)
    # du (old labels) on the same motors in the new labels, stance_knee <-> swing_knee etc.
    du_new = np.array([-du[3], -du[2], -du[1], -du[0]])
    u_new = np.array([-u[3], -u[2], -u[1], -u[0]])
    lim = m.effort_limit
    pulse = np.clip(du_new / T, -lim, lim)
    np.testing.assert_allclose(ev.pulse_torque_nm, pulse)
    assert np.max(np.abs(du_new / T)) > lim                    # the cap is exercised
    assert ev.pulse_duration_s == T
    np.testing.assert_allclose(plant.u_applied, np.clip(u_new + pulse, -lim, lim))
    t_off = ev.time_s + T
    while plant.t < t_off + PERIOD and not plant.fallen:
        plant.advance(u_new, None, PERIOD)
    assert not plant.fallen, plant.fall_reason
    np.testing.assert_allclose(plant.u_applied, u_new)           # the pulse is over


def test_sensors():
    plant = ExactPlant()
    m = plant.model
    q0, qd0 = _swing_state()
    plant.reset(q0, qd0, stance_leg="right")
    plant.advance(np.array([0.5, -0.5, 1.0, 0.2]), None, PERIOD)
    imu = sensors.imu(plant.sensor_state())
    assert imu["pitch_rad"] == pytest.approx(plant.q[:3].sum())
    assert imu["pitch_rate_radps"] == pytest.approx(plant.qd[:3].sum())
    # torso CoM acceleration by finite differences of its velocity J(q) qd along the motion
    def v_torso(q, qd):
        return np.asarray(m.torso_com_jacobian(q), float) @ qd
    dt = 1e-6
    q1, qd1 = m.rk4_step(plant.q, plant.qd, plant.u_applied, dt)
    q1, qd1 = np.asarray(q1).ravel(), np.asarray(qd1).ravel()
    a_fd = (v_torso(q1, qd1) - v_torso(plant.q, plant.qd)) / dt
    np.testing.assert_allclose(imu["linear_acceleration_mps2"], a_fd, atol=1e-4)
    np.testing.assert_allclose(imu["specific_force_mps2"] - imu["linear_acceleration_mps2"],
                               [0, m.gravity])
    # in the torso frame: the torso axis e(pitch) = (sin, cos) has body coordinates (0, 1)
    f_w, f_b = imu["specific_force_mps2"], imu["specific_force_torso_mps2"]
    axis = np.array([np.sin(imu["pitch_rad"]), np.cos(imu["pitch_rad"])])
    assert (f_b[1] == pytest.approx(f_w @ axis)
            and np.linalg.norm(f_b) == pytest.approx(np.linalg.norm(f_w)))
    c = sensors.contact_state(plant.sensor_state())
    assert c["right"] and not c["left"] and c["ground_force_n"][1] > 0
    np.testing.assert_allclose(c["ground_force_n"], plant.ground_force, atol=1e-9)
    pts = sensors.points(plant.sensor_state())
    assert set(pts) == {"stance_foot", "stance_knee", "hip", "head", "swing_knee", "swing_foot"}
    np.testing.assert_allclose(pts["stance_foot"], [0.0, 0.0])
    names, pos, vel, eff = sensors.physical_joint_state(plant.sensor_state())
    assert names[0] == "left_hip" and len(pos) == len(vel) == len(eff) == 6
    np.testing.assert_allclose(pos, chain_to_physical(plant.q, "right"))
    np.testing.assert_allclose(vel, chain_to_physical(plant.qd, "right"))
    assert eff[3] == pytest.approx(-plant.u_applied[1])         # right (stance) hip = -u_stance_hip


def test_compiled_plant_agrees_with_the_casadi_virtual_machine(plant):
    """The C the plant compiles is the same function: 200 control periods with torques, both ways.
    (Its speed is a benchmark claim: ``biped bench loop``.)"""
    q0, qd0 = _swing_state()
    interpreted = ExactPlant(PlantConfig(compile=False))
    u = np.array([1.5, -2.0, 0.8, 0.4])
    for p in (plant, interpreted):
        p.reset(q0, qd0)
        for _ in range(200):
            p.advance(u, None, PERIOD)
    assert plant.compiled and not interpreted.compiled
    assert plant.t == pytest.approx(interpreted.t, abs=1e-12)
    np.testing.assert_allclose(plant.q, interpreted.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(plant.qd, interpreted.qd, rtol=0, atol=1e-9)
