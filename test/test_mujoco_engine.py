"""The MuJoCo engine against the exact model: the same robot (mass matrix, bias, energy at random
states, every shipped robot), the same heel strike (angular momentum about the new stance foot),
the same walk (steps, stance legs), and walks with model mismatch. MuJoCo is an independent
rigid-body code: agreement here checks the MJCF generator and the project's model alike."""
import casadi as ca
import mujoco
import numpy as np
import pytest

from biped_controller.app.closed_loop import run_loop
from biped_controller.sim.config import PlantConfig
from biped_controller.sim.engines import make_plant
from biped_controller.sim.mjcf import mjcf_xml
from biped_controller.sim.mujoco_engine import chain_map
from biped_planner.model.dynamics import BipedModel
from biped_planner.model.params import load_robot, shipped_robots


def _chain_jacobians(model: BipedModel):
    """J(q) (7 x 5): MuJoCo's qvel from the chain's qd (stance foot pinned, left stance), and
    Jdot(q, qd) qd (7): the hip's velocity rows are the model's kinematics, the angle rows the
    constant chain_map."""
    q, qd = ca.SX.sym("q", 5), ca.SX.sym("qd", 5)
    hip = model.points(q)[:, 2]
    J_hip = ca.jacobian(hip, q)
    jdot_qd = ca.mtimes(ca.jacobian(ca.mtimes(J_hip, qd), q), qd)
    return ca.Function("J", [q], [J_hip]), ca.Function("Jdqd", [q, qd], [jdot_qd])


@pytest.mark.parametrize("robot", shipped_robots())
@pytest.mark.filterwarnings("ignore:links.shank.inertia_kgm2")
def test_mujoco_and_the_model_are_the_same_robot(robot, rng):
    """At 100 random states (both stance legs): M_model = J^T M_mj J, h_model = J^T (h_mj +
    M_mj Jdot qd), kinetic and potential energy equal, to 1e-9 relative (measured 2e-15 at worst,
    2026-12-24: see the prints)."""
    params = load_robot(robot)
    mj = mujoco.MjModel.from_xml_string(mjcf_xml(params))
    mj.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT   # the free robot's dynamics
    data = mujoco.MjData(mj)
    model = BipedModel(params)
    J_hip, Jdot_qd = _chain_jacobians(model)
    torso = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "torso")
    M_mj = np.zeros((7, 7))
    worst = {"M": 0.0, "h": 0.0, "energy": 0.0}
    for _ in range(100):
        q, qd = rng.uniform(-1.0, 1.0, 5), rng.uniform(-3.0, 3.0, 5)
        for leg in ("left", "right"):
            G = chain_map(leg)
            J = np.vstack([np.asarray(J_hip(q), float), G])
            jd = np.concatenate([np.asarray(Jdot_qd(q, qd), float).ravel(), np.zeros(5)])
            hip = np.asarray(model.points(q), float)[:, 2]
            # root_x/root_z move the torso body from its standing pose (hip at leg length)
            data.qpos[:] = [hip[0], hip[1] - mj.body_pos[torso][2], *(G @ q)]
            data.qvel[:] = J @ qd
            mujoco.mj_forward(mj, data)
            mujoco.mj_fullM(mj, data, M_mj)
            M = np.asarray(model.mass_matrix(q), float)
            h = np.asarray(model.bias(q, qd), float).ravel()
            worst["M"] = max(worst["M"], np.abs(J.T @ M_mj @ J - M).max() / np.abs(M).max())
            h_mj = J.T @ (data.qfrc_bias + M_mj @ jd)
            worst["h"] = max(worst["h"], np.abs(h_mj - h).max() / np.abs(h).max())
            mujoco.mj_energyPos(mj, data)
            mujoco.mj_energyVel(mj, data)
            kinetic, potential = np.asarray(model.energy(q, qd), float).ravel()
            worst["energy"] = max(worst["energy"],
                                  abs(data.energy[1] - kinetic) / abs(kinetic),
                                  abs(data.energy[0] - potential) / abs(potential))
    print(robot, worst)
    assert max(worst.values()) < 1e-9, worst


@pytest.fixture(scope="module")
def walks(plan):
    """20 steps of the default plan in each engine, with the plants (their events)."""
    out = {}
    for engine in ("exact", "mujoco"):
        plant = make_plant(PlantConfig(engine=engine))
        out[engine] = (run_loop(plan, 20, plant=plant), plant)
    return out


def _strikes(plant):
    return [e for e in plant.events if e.kind == "heel_strike"]


def test_mujoco_walks_the_exact_plants_step_sequence(walks):
    """Over 20 steps both engines walk every step, with the same stance legs in the same order;
    MuJoCo's steps are shorter (measured 0.575 s against 0.598 s: its contact gives the
    still-loaded trailing foot a normal impulse at each strike, which the rigid model does not)."""
    (exact, ex_plant), (mj, mj_plant) = walks["exact"], walks["mujoco"]
    assert not exact.fell and not mj.fell, (exact.fall_reason, mj.fall_reason)
    assert exact.steps == mj.steps == 20
    assert ([e.stance_leg for e in _strikes(ex_plant)]
            == [e.stance_leg for e in _strikes(mj_plant)])
    period_exact = np.diff(exact.step_times)[-5:].mean()
    period_mj = np.diff(mj.step_times)[-5:].mean()
    print("settled step period (s): exact", period_exact, "mujoco", period_mj)
    assert 0.90 < period_mj / period_exact < 1.0          # measured 0.961
    # the trailing foot's normal impulse at a MuJoCo strike (measured 0.05-0.06 N s)
    trailing = [e.trailing_impulse_ns[1] for e in _strikes(mj_plant)[3:]]
    assert 0.0 < min(trailing) and max(trailing) < 0.2, trailing


def _mujoco_angular_momentum(plant, point) -> float:
    """Angular momentum (about +y) of the whole robot about a world point, from MuJoCo's own
    subtree quantities (not the chain coordinates): L_com + (c - P) x m v_c."""
    m, d = plant.mj, plant.data
    mujoco.mj_subtreeVel(m, d)
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso")
    r = d.subtree_com[root] - point
    v = d.subtree_linvel[root]
    return float(d.subtree_angmom[root][1]
                 + m.body_subtreemass[root] * (r[2] * v[0] - r[0] * v[2]))


def test_a_heel_strike_conserves_what_the_impact_map_says(plan):
    """The 4th strike: the exact impact map from MuJoCo's pre-impact state (the new foot's
    first contact) conserves the angular momentum about the new stance foot; MuJoCo's, once
    its contact has settled, is within 2 % of it (measured +0.48 %, and S P_z / L = +0.49 %:
    the still-loaded trailing foot, a stride S behind, takes a normal impulse P_z ~ 0.055 N s
    that the rigid model does not)."""
    plant = make_plant(PlantConfig(engine="mujoco"))
    r = run_loop(plan, 4, plant=plant)               # ends at the 4th strike's report
    assert r.steps == 4 and not r.fell
    ev = _strikes(plant)[-1]
    model = plant.model
    impact = model.impact(ev.q_minus, ev.qd_minus, ev.joint_impulse_nms)
    exact = float(model.angular_momentum(np.r_[0.0, 0.0, impact.q], np.r_[0.0, 0.0, impact.qd],
                                         np.zeros(2)))
    site = mujoco.mj_name2id(plant.mj, mujoco.mjtObj.mjOBJ_SITE, f"{plant.stance_leg}_foot")
    foot = plant.data.site_xpos[site]
    ratio = _mujoco_angular_momentum(plant, foot) / exact - 1.0
    stride = plant.stance_foot_x - r.footholds_m[-2]
    print("MuJoCo / exact angular momentum after the strike - 1:", ratio,
          "S P_z / L:", stride * ev.trailing_impulse_ns[1] / exact)
    assert abs(ratio) < 0.02, ratio
    assert ratio > 0                  # the trailing foot's normal impulse adds, never takes


@pytest.mark.parametrize("factor", [1.1, 0.9])
def test_mujoco_walks_20_steps_with_every_link_off_by(plan, factor):
    r = run_loop(plan, 20, PlantConfig(engine="mujoco", mass_factors=(factor,) * 5,
                                       inertia_factors=(factor,) * 5))
    assert not r.fell and r.steps == 20, r.fall_reason


def test_the_fast_path_walks_the_same_walk_to_the_bit(plan, monkeypatch):
    """A quiet control period in one mj_step call, or one timestep at a time: the same 6 steps
    (step times and footholds equal as floats; measured so, 2026-12-24, and 1.9x faster)."""
    from biped_controller.sim.mujoco_engine import MujocoPlant

    walks = {}
    for fast in (False, True):
        monkeypatch.setattr(MujocoPlant, "fast_path", fast)
        walks[fast] = run_loop(plan, 6, PlantConfig(engine="mujoco"))
    assert walks[True].steps == walks[False].steps == 6
    assert walks[True].step_times == walks[False].step_times
    assert walks[True].footholds_m == walks[False].footholds_m


def test_both_engines_sense_the_same_robot(plan):
    """20 ms from the plan's start with the controller's first command held: the sensors of both
    engines (free functions of their SensorState) agree. Measured 2026-12-24: ground force
    within 0.006 N, specific force 1e-3 m/s^2, points 1e-5 m, energy 1e-5 relative."""
    from biped_controller.app.closed_loop import start_state
    from biped_controller.control.law import WalkingController
    from biped_controller.sim import sensors

    q0, qd0 = start_state(plan)
    ctl = WalkingController(plan.evaluator().model, plan)
    ctl.start_step(0.0, q0, qd0, 0)
    out = ctl.compute(0.0, q0, qd0)
    seen = {}
    for engine in ("exact", "mujoco"):
        plant = make_plant(PlantConfig(engine=engine))
        plant.reset(q0, qd0, "left")
        for _ in range(20):
            assert plant.advance(out.u, out.du_switch, 1e-3) == []
        s = plant.sensor_state()
        seen[engine] = (sensors.contact_state(s), sensors.imu(s), sensors.points(s),
                        plant.energy(), sensors.physical_joint_state(s))
    (c_ex, i_ex, p_ex, e_ex, j_ex), (c_mj, i_mj, p_mj, e_mj, j_mj) = seen["exact"], seen["mujoco"]
    np.testing.assert_allclose(c_mj["ground_force_n"], c_ex["ground_force_n"], atol=0.02)
    assert (c_mj["left"], c_mj["right"]) == (c_ex["left"], c_ex["right"]) == (True, False)
    np.testing.assert_allclose(i_mj["specific_force_mps2"], i_ex["specific_force_mps2"],
                               atol=3e-3)
    assert i_mj["pitch_rad"] == pytest.approx(i_ex["pitch_rad"], abs=3e-4)
    for name, xz in p_ex.items():
        np.testing.assert_allclose(p_mj[name], xz, atol=5e-5, err_msg=name)
    assert e_mj == pytest.approx(e_ex, rel=5e-5)
    np.testing.assert_allclose(j_mj[3], j_ex[3], atol=1e-12)       # the same applied torques


def test_mujoco_falls_are_named(plan):
    """A fall is one of FALL_REASONS: the robot started leaning far forward with its swing leg
    back falls, and the plant stops there."""
    from biped_controller.sim.protocol import FALL_REASONS

    plant = make_plant(PlantConfig(engine="mujoco"))
    plant.reset(np.array([0.6, 0.0, 0.0, -0.3, 0.0]), np.zeros(5), "left")
    events = []
    for _ in range(3000):
        events += plant.advance(np.zeros(4), None, 1e-3)
        if plant.fallen:
            break
    assert plant.fallen and plant.fall_reason in FALL_REASONS, plant.fall_reason
    assert events[-1].kind == "fall" and events[-1].reason == plant.fall_reason
    t = plant.t
    assert plant.advance(np.zeros(4), None, 1e-3) == [] and plant.t == t


def test_mujoco_spread_impulses_stay_within_the_effort_limit(plan):
    """With impulse_spread_s the joint impulses go out as torque pulses du / T clipped to the
    limit (no unlimited 2-timestep pulse): the strike says so."""
    plant = make_plant(PlantConfig(engine="mujoco", impulse_spread_s=0.004))
    run_loop(plan, 2, plant=plant)
    ev = _strikes(plant)[0]
    assert ev.pulse_duration_s == pytest.approx(0.004)
    assert np.all(ev.joint_impulse_nms == 0.0)
    assert np.any(ev.commanded_joint_impulse_nms != 0.0)
    assert np.all(np.abs(ev.pulse_torque_nm) > 0)
