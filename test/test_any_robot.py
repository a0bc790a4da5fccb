"""One compiled solver, one compiled plant, one compiled controller step for every robot
(issue 10, item 1): the robot's numbers are inputs of the compiled functions, not constants."""
import dataclasses
import json
import math
import warnings

import numpy as np
import pinocchio as pin
import pytest

from biped_controller.app.closed_loop import run_loop
from biped_controller.sim.config import PlantConfig
from biped_controller.sim.engines import make_plant
from biped_controller.sim.exact_engine import ExactPlant
from biped_planner.compiled import cached_functions
from biped_planner.gait import GaitSpec
from biped_planner.model.dynamics import BipedModel
from biped_planner.model.params import Link, drawn_params, load_params, shipped_robots
from biped_planner.model.urdf import chain_urdf
from biped_planner.planner import Planner

SEED = 20261218


@pytest.mark.slow
def test_a_robot_never_seen_before_compiles_nothing(plan):
    run_loop(plan, 1)                        # Table 1's solver, plant and controller step compiled
    before = cached_functions()
    params = drawn_params(SEED)
    print(f"robot drawn with seed {SEED}: {params}")
    model = BipedModel(params)
    new = Planner(model=model).plan(GaitSpec())
    assert new.success, new.message
    plant = ExactPlant(PlantConfig(mass_factors=(1.1, 0.9, 1.05, 0.95, 1.0)), params=params)
    r = run_loop(new, 2, plant=plant, model=model)
    assert plant.compiled and r.sim_time_s > 0
    assert cached_functions() == before          # not one new compiled function


def test_a_new_process_loads_the_compiled_solver_without_symbolic_work(plan, monkeypatch):
    """What makes a new process's first plan fast (< 1 s, `biped bench planner`): with the
    manifest the first build wrote, a transcription is made without generating C or taking a
    symbolic derivative, and solves to the same optimum as the session's planner."""
    import casadi as ca

    from biped_planner.fourier_nlp import FourierTranscription
    from biped_planner.gait import PlannerOptions

    def refused(*args, **kwargs):
        raise AssertionError("symbolic work or C generation on a manifest hit")

    for name in ("CodeGenerator", "hessian"):
        monkeypatch.setattr(ca, name, refused)
    tr = FourierTranscription(2, True, "exact", PlannerOptions())
    assert tr.compiled
    model = BipedModel()
    x0 = tr.initial_guess(GaitSpec(), 0.9 * model.params.leg_length_m)
    p = tr.parameters(GaitSpec(), plan.swing, plan.multipliers.objective_scale, model)
    out = tr.solve(x0, p)
    assert tr.converged(out), out.solver_status
    j_l, j_h = (tr.evaluate(out.x, p)[k].item() for k in ("J_L", "J_H"))
    print(f"J {j_l + j_h!r} vs the planner's {plan.cost!r}")
    assert j_l + j_h == pytest.approx(plan.cost, rel=1e-6)       # measured: equal to 1e-12


def test_a_manifest_is_a_shortcut_never_the_truth(tmp_path, monkeypatch):
    """A manifest whose shared object is gone, or that is not JSON, is no hit (the build
    falls back to generating and hashing the C); its key changes with every part."""
    from biped_planner import compiled

    monkeypatch.setenv("BIPED_CACHE_DIR", str(tmp_path))
    key = compiled.manifest_key("fourier", "a")
    assert key != compiled.manifest_key("fourier", "b")
    compiled.cache_dir().mkdir(parents=True)
    made = []

    def make_groups():
        made.append(1)
        return {}

    compiled._manifest_path(key).write_text('{"oracles": {"nlp_fg": "nlp_fg-gone.so"}}')
    assert compiled.cached_groups(key, make_groups) == {} and made == [1]
    assert json.loads(compiled._manifest_path(key).read_text()) == {}   # rewritten
    compiled._manifest_path(key).write_text("not json")
    assert compiled.cached_groups(key, make_groups) == {} and made == [1, 1]
    assert compiled.cached_groups(key, make_groups) == {} and made == [1, 1]   # a hit now


def test_the_plan_of_another_robot_is_that_robots_dynamics(planner):
    """The exported efforts of a drawn robot's plan are Pinocchio's RNEA on that robot's URDF
    (they would be Table 1's if any of its numbers stayed a constant of the solver)."""
    params = drawn_params(SEED)
    plan = Planner(model=BipedModel(params)).plan(GaitSpec())
    assert plan.success, plan.message
    traj = json.loads(plan.to_json())["trajectory"]
    model = pin.buildModelFromXML(chain_urdf(params))
    data = model.createData()
    q, qd, qdd, tau = (np.array(traj[k])
                       for k in ("positions", "velocities", "accelerations", "efforts"))
    for i in range(0, len(q), 25):
        np.testing.assert_allclose(pin.rnea(model, data, q[i], qd[i], qdd[i]), tau[i], atol=1e-9)
    table1 = planner.plan(GaitSpec())
    assert abs(plan.cost - table1.cost) > 1e-3 * table1.cost    # another robot, another optimum


def test_a_rabbit_sized_robot_plans_with_bounds_relative_to_its_legs():
    """Issue 10's report: legs 0.4 + 0.4 m, torso 0.625 m, 3.2/6.8/12 kg, 150 N m, stride 0.4 m
    in 0.7 s failed with a constraint violation of 2.3e12 (hip heights bounded at Table 1's
    0.24-0.396 m, the start at its 0.36 m). With bounds in leg lengths it converges (measured:
    11 iterations, J = 1610.78)."""
    base = load_params()
    params = dataclasses.replace(
        base, shank=Link(0.4, 3.2, 0.93), thigh=Link(0.4, 6.8, 1.08),
        torso=Link(0.625, 12.0, 2.22), effort_limit_nm=150.0)
    plan = Planner(model=BipedModel(params)).plan(GaitSpec(stride_m=0.4, period_s=0.7))
    assert plan.success, plan.message
    hip_z = plan.evaluate(plan.sample_times(1000.0))["hip"][:, 1]
    leg = params.leg_length_m
    assert 0.6 * leg - 1e-6 <= hip_z.min() and hip_z.max() <= 0.99 * leg + 1e-6
    assert plan.max_abs_ankle_torque < 1e-9       # at the nodes; measured 5e-14 N m


def test_twice_the_robot_has_the_optimum_scaled():
    """table1_x2 is Table 1 in units scaled by 2 in length, 8 in mass and sqrt(2) in time.
    Asked the scaled gait (stride x2, period x sqrt2, swing height x2, touchdown speed x sqrt2,
    W x 1/sqrt2), its optimum must be Table 1's scaled: J x 256 sqrt2, the same joint angles
    over normalised time. Any absolute constant left in the planner (a bound, a guess, a
    tolerance that matters) breaks this."""
    from biped_planner.model.params import shipped_robot_path

    r2 = math.sqrt(2.0)
    base = GaitSpec()
    one = Planner().plan(base)
    scaled = base.replace(stride_m=2 * base.stride_m, period_s=r2 * base.period_s,
                          impulse_weight=base.impulse_weight / r2,
                          swing_height_m=2 * base.swing_height_m,
                          touchdown_speed_mps=r2 * base.touchdown_speed_mps)
    two = Planner(model=BipedModel(load_params(shipped_robot_path("table1_x2")))).plan(scaled)
    assert one.success and two.success, (one.message, two.message)
    # measured: J equal to 2e-16 relative, angles to 2e-14 rad (the same solver path, scaled)
    assert two.cost == pytest.approx(256 * r2 * one.cost, rel=1e-9)
    s = np.linspace(0.0, 1.0, 201)
    q1 = one.evaluate(s * one.period_s)["q"]
    q2 = two.evaluate(s * two.period_s)["q"]
    assert np.max(np.abs(q2 - q1)) < 1e-9                     # rad


#: The shipped robots (each walked at its file's default gait: GaitSpec.for_robot).
SHIPPED = ("table1", "rabbit", "table1_x2", "heavy_torso")


def test_a_robot_files_default_gait_is_the_default_request():
    """rabbit's file gives 0.4 m in 0.8 s (the rest: Table 1's gait carried to its 0.8 m
    legs, x2 lengths and x sqrt 2 times), table1_x2's Table 1's gait scaled, Table 1's none."""
    from biped_planner.model.params import load_robot

    r2 = math.sqrt(2)
    assert GaitSpec.for_robot(load_robot("table1")) == GaitSpec()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)        # RABBIT's inertias warn (by design)
        rabbit = GaitSpec.for_robot(load_robot("rabbit"))
    assert (rabbit.stride_m, rabbit.period_s) == (0.4, 0.8)
    assert rabbit.swing_height_m == pytest.approx(0.08, rel=1e-12)
    assert rabbit.touchdown_speed_mps == pytest.approx(0.05 * r2, rel=1e-12)
    assert rabbit.impulse_weight == pytest.approx(10 / r2, rel=1e-12)
    x2 = GaitSpec.for_robot(load_robot("table1_x2"))
    assert x2.pulse_duration_s == pytest.approx(0.008 * r2, rel=1e-12)
    assert x2.replace(pulse_duration_s=0.0) == GaitSpec(
        stride_m=0.4, period_s=r2 * 0.6, impulse_weight=10 / r2, swing_height_m=0.08,
        touchdown_speed_mps=r2 * 0.05, pulse_duration_s=0.0)


@pytest.fixture(scope="module")
def shipped_plans():
    from biped_planner.model.params import shipped_robot_path

    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)        # RABBIT's inertias warn (by design)
        for name in SHIPPED:
            params = load_params(shipped_robot_path(name))
            model = BipedModel(params)
            out[name] = (params, model, Planner(model=model).plan(GaitSpec.for_robot(params)))
    return out


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_robot_plans_within_its_margins(shipped_plans, name):
    params, model, plan = shipped_plans[name]
    assert plan.success, plan.message
    ev = plan.evaluate(plan.sample_times(1000.0))
    weight_n = params.total_mass_kg * params.gravity_mps2
    ankle = np.max(np.abs(ev["tau"][:, 0]))
    assert ankle <= 1e-3 * weight_n * params.leg_length_m, ankle
    force = ev["force"]
    opt = Planner(model=model).options
    assert np.min(force[:, 1]) >= opt.normal_force_margin * weight_n * (1 - 1e-6)
    assert np.max(np.abs(force[:, 0]) / force[:, 1]) <= opt.mu + 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["exact", "mujoco"])
@pytest.mark.parametrize("factor", [1.0, 1.1, 0.9])
@pytest.mark.parametrize("name", ["rabbit", "table1_x2", "heavy_torso"])
def test_every_shipped_robot_walks_20_steps_without_ros(shipped_plans, name, factor, engine):
    """Table 1 walks in test_closed_loop.py; the others here, nominal and with every link's
    mass and inertia x1.1 and x0.9, with the gait adjustment as the controller node runs it
    (measured: 20 of 20 in each case and engine, no replan asked; rabbit x1.1 settles at
    0.979 s per step and, before the adjustment learned the robot's time ratio, fell at step
    16 chasing it)."""
    from biped_controller.control.gait_adjust import AdjustConfig, GaitAdjuster

    params, model, plan = shipped_plans[name]
    plant = make_plant(PlantConfig(engine=engine, mass_factors=(factor,) * 5,
                                   inertia_factors=(factor,) * 5), params=params)
    adjuster = GaitAdjuster(plan.spec.stride_m, plan.spec.period_s,
                            AdjustConfig.for_robot(params))
    planner = Planner(model=model)
    r = run_loop(plan, 20, plant=plant, model=model, adjuster=adjuster,
                 replan=lambda p, s, t: planner.plan(p.spec.replace(stride_m=s, period_s=t)))
    assert r.steps == 20 and not r.fell, (name, factor, r.fall_reason, r.replans)


def test_biped_plan_robot_takes_the_robots_gait_unless_given(capsys):
    from biped_controller.app.cli import main

    assert main(["plan", "--robot", "rabbit"]) == 0
    out = capsys.readouterr().out
    assert "J = 1447.4 " in out, out                        # 0.4 m in 0.8 s (docs/robots.md)
    assert main(["plan", "--robot", "rabbit", "--stride", "0.3"]) == 0
    assert "J = 1447.4 " not in capsys.readouterr().out


def test_knee_limits_bound_the_plans_knees(plan):
    """Table 1's optimal knees flex from 0.282 rad (stance and swing). With the knees limited
    to at least 0.45 rad the plan keeps them there at its nodes and, on the 1 kHz resampling,
    to 5e-3 rad (measured: 1.5e-3 below between nodes), at a cost (J 11.42 -> 17.47). The
    bounds on the leg spans are the knee triangle's, computed here from the geometry."""
    from biped_planner.fourier_nlp import FourierTranscription
    from biped_planner.gait import PlannerOptions

    q = plan.evaluate(plan.sample_times(1000.0))["q"]
    assert np.concatenate([-q[:, 1], q[:, 4]]).min() < 0.45         # the limit would bind
    params = dataclasses.replace(load_params(), knee_limits_rad=(0.45, math.pi))
    model = BipedModel(params)
    limited = Planner(model=model).plan(GaitSpec())
    assert limited.success, limited.message
    q = limited.evaluate(limited.sample_times(1000.0))["q"]
    assert np.concatenate([-q[:, 1], q[:, 4]]).min() >= 0.45 - 5e-3
    assert limited.cost > plan.cost * 1.2

    def span(kappa):           # shank up from the foot, thigh turned by the flexion kappa
        a, b = params.shank.length_m, params.thigh.length_m
        return math.hypot(a + b * math.cos(kappa), b * math.sin(kappa))

    tr = FourierTranscription(2, True, "exact", PlannerOptions())
    narrow = dataclasses.replace(params, knee_limits_rad=(0.45, 2.0))
    lbg, ubg = tr.bounds(tr.parameters(GaitSpec(), plan.swing, 1.0, BipedModel(narrow)))
    rows = [i for name, a0, b0 in tr.constraint_blocks if name.startswith("reach")
            for i in range(a0, b0)]
    leg = params.leg_length_m
    assert np.allclose(lbg[rows], max((0.5 * leg) ** 2, span(2.0) ** 2), rtol=1e-12)
    assert np.allclose(ubg[rows], min((0.99 * leg) ** 2, span(0.45) ** 2), rtol=1e-12)
    assert span(2.0) ** 2 > (0.5 * leg) ** 2 and span(0.45) ** 2 < (0.99 * leg) ** 2


def test_rotor_inertia_costs_torque(plan):
    """Reflected rotor inertia (0.01 kg m^2 on each motor) is felt by the plan: the same gait
    needs more torque, so J rises (measured: 11.42 -> 14.05)."""
    params = dataclasses.replace(load_params(), rotor_inertia_kgm2=(0.01, 0.01))
    heavy = Planner(model=BipedModel(params)).plan(GaitSpec())
    assert heavy.success, heavy.message
    assert heavy.cost > plan.cost * 1.1


@pytest.mark.parametrize("name", shipped_robots())
def test_biped_model_mjcf_is_the_mujoco_plants_model_of_every_robot(name, tmp_path, capsys):
    """``biped model --mjcf FILE`` writes the MJCF the MuJoCo plant builds for the robot: it
    loads in MuJoCo (from the file and from its text) with the planar base's 3 dofs and the
    4 leg hinges, and a motor on each hinge."""
    import mujoco

    from biped_controller.app.cli import main
    from biped_controller.sim.mujoco_engine import MujocoPlant

    path = tmp_path / "sub" / f"{name}.xml"                       # the folder is created
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                           # a robot file's own warnings
        assert main(["model", "--robot", name, "--mjcf", str(path)]) == 0
        plant_mjcf = MujocoPlant(PlantConfig(robot=name)).mjcf
    assert f"wrote {path}" in capsys.readouterr().out
    text = path.read_text()
    assert text == plant_mjcf
    for m in (mujoco.MjModel.from_xml_path(str(path)), mujoco.MjModel.from_xml_string(text)):
        assert (m.nq, m.nv, m.nu) == (7, 7, 4)
        names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)}
        assert names == {"left_hip", "left_knee", "right_hip", "right_knee"}
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]   # no temporary left
