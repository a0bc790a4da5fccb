"""One compiled solver, one compiled plant, one compiled controller step for every robot
(issue 10, item 1): the robot's numbers are inputs of the compiled functions, not constants."""
import json

import numpy as np
import pinocchio as pin
import pytest

from biped_controller.app.closed_loop import run_loop
from biped_controller.sim.plant import Plant, PlantConfig
from biped_planner.compiled import cache_dir
from biped_planner.gait import GaitSpec
from biped_planner.model.dynamics import BipedModel
from biped_planner.model.params import drawn_params
from biped_planner.model.urdf import chain_urdf
from biped_planner.planner import Planner

SEED = 20261218


def _cache_files():
    return sorted(p.name for p in cache_dir().glob("*.so")) if cache_dir().exists() else []


@pytest.mark.slow
def test_a_robot_never_seen_before_compiles_nothing(plan):
    run_loop(plan, 1)                        # Table 1's solver, plant and controller step compiled
    before = _cache_files()
    params = drawn_params(SEED)
    print(f"robot drawn with seed {SEED}: {params}")
    model = BipedModel(params)
    new = Planner(model=model).plan(GaitSpec())
    assert new.success, new.message
    plant = Plant(PlantConfig(mass_factors=(1.1, 0.9, 1.05, 0.95, 1.0)), params=params)
    r = run_loop(new, 2, plant=plant, model=model)
    assert plant.compiled and r.sim_time_s > 0
    assert _cache_files() == before          # not one new compiled function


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
