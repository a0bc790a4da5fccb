"""A bound on the zero dynamics' step-map eigenvalue (GaitSpec.max_zero_dynamics_eigenvalue):
the planner keeps (sigma+/sigma-)^2 within it, and the pulse gait, which without it lands with
the CoM nearly level (0.967: it drifts and falls under +-10 % of mass, docs/paper-reproduction.md),
walks the robustness set in both engines with it."""
import pytest

from biped_controller.app.bench.impulses import ROBUST_BOUND as BOUND
from biped_controller.app.closed_loop import run_loop
from biped_controller.app.demo import mass_factors_for
from biped_controller.sim.config import PlantConfig
from biped_planner.gait import GaitSpec, GaitSpecError
from biped_planner.model.params import load_robot
from biped_planner.planner import Planner


@pytest.fixture(scope="module")
def planner():
    return Planner()


@pytest.fixture(scope="module")
def bounded(planner):
    plan = planner.plan(GaitSpec(impulse_model="pulse", max_zero_dynamics_eigenvalue=BOUND))
    assert plan.success, plan.message
    return plan


def test_the_bound_holds_and_costs(bounded, planner):
    """The bound binds (unbounded: 0.967) and holds on the plan's exact evaluation; it costs
    J 19.347 against 13.624: about the no-impulse gait's 19.383, which is not robust. A loose
    bound (0.99) leaves the unbounded optimum."""
    assert BOUND - 1e-3 < bounded.zero_dynamics_eigenvalue() <= BOUND + 1e-6
    assert bounded.cost == pytest.approx(19.3467, abs=1e-3)              # measured 19.3467
    loose = planner.plan(GaitSpec(impulse_model="pulse", max_zero_dynamics_eigenvalue=0.99))
    assert loose.success, loose.message
    assert loose.cost == pytest.approx(13.6239, abs=1e-4)                 # the unbounded J
    assert loose.zero_dynamics_eigenvalue() == pytest.approx(0.967, abs=3e-3)


@pytest.mark.parametrize("engine", ("exact", "mujoco"))
@pytest.mark.parametrize("factors", [(1.1,) * 5, (0.9,) * 5] + [
    mass_factors_for(seed=k) for k in range(5)],
    ids=["x1.1", "x0.9"] + [f"seed{k}" for k in range(5)])
def test_the_bounded_pulse_gait_walks_with_a_model_error(bounded, engine, factors):
    """test_closed_loop's robustness set: 20 of 20 steps with every link's mass and inertia
    x1.1, x0.9 and five seeded per-link draws, within the effort limit (no saturated substep),
    where the unbounded pulse gait falls (exact x1.1: at step 2, x0.9: at step 9)."""
    r = run_loop(bounded, 20, PlantConfig(engine=engine, mass_factors=factors,
                                          inertia_factors=factors))
    assert not r.fell and r.steps == 20, r.fall_reason
    assert sum(r.saturated_substeps) == 0


@pytest.mark.parametrize("changes", [dict(max_zero_dynamics_eigenvalue=-0.1),
                                     dict(max_zero_dynamics_eigenvalue=float("nan")),
                                     dict(max_zero_dynamics_eigenvalue=0.6,
                                          method="collocation")])
def test_a_bad_bound_names_its_field(changes):
    with pytest.raises(GaitSpecError, match="^max_zero_dynamics_eigenvalue:"):
        GaitSpec(**changes).validated(load_robot("table1"))


def test_the_bound_crosses_the_wire_both_ways(bounded):
    from biped_msgs.msg import GaitPlan, GaitRequest

    from biped_planner.ros.messages import (
        plan_from_msg,
        plan_to_msg,
        request_from_spec,
        spec_from_request,
    )

    assert spec_from_request(GaitRequest(), GaitSpec()).max_zero_dynamics_eigenvalue == 0.0
    spec = GaitSpec(max_zero_dynamics_eigenvalue=0.5)
    assert spec_from_request(request_from_spec(spec), GaitSpec()) == spec
    back = plan_from_msg(plan_to_msg(bounded))
    assert back.spec.max_zero_dynamics_eigenvalue == BOUND
    assert back.zero_dynamics_eigenvalue() == pytest.approx(bounded.zero_dynamics_eigenvalue(),
                                                           abs=1e-9)
    assert GaitPlan().max_zero_dynamics_eigenvalue == 0.0     # a plan recorded before: none


def test_a_marginal_plan_says_so_and_names_the_remedy(bounded, planner):
    """Plan.stability_note: a line for the unbounded pulse gait (0.967), none for the ideal
    gait (0.518) or the bounded one (0.6); `biped plan` prints it."""
    import subprocess
    import sys

    pulse = planner.plan(GaitSpec(impulse_model="pulse"))
    assert "0.967" in pulse.stability_note()
    assert "max_zero_dynamics_eigenvalue" in pulse.stability_note()
    assert planner.plan(GaitSpec()).stability_note() == "" == bounded.stability_note()
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "plan",
                        "--impulse-model", "pulse"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "  note: zero dynamics' eigenvalue 0.967" in r.stdout


def test_the_planner_node_answers_a_bounded_request_over_the_topic(ros):
    """A GaitRequest with the bound, published to the planner node: the answer keeps it
    (through the wire's plan: the eigenvalue evaluated from the GaitPlan itself) and echoes it;
    the start-up plan, unbounded, does not, and the node warns of it on /rosout."""
    import rclpy
    from biped_msgs.msg import GaitPlan, GaitRequest
    from rcl_interfaces.msg import Log
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from biped_planner.nodes.planner_node import PlannerNode
    from biped_planner.ros.messages import plan_from_msg
    from biped_planner.ros.qos import REQUEST_QOS

    probe = ros.add(rclpy.create_node("probe", context=ros.context))
    warnings = []
    probe.create_subscription(
        Log, "/rosout", lambda m: warnings.append(m.msg) if m.level == Log.WARN else None,
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL))
    ros.add(PlannerNode(context=ros.context, parameter_overrides=[
        Parameter("impulse_model", value="pulse")]))
    answers = {}
    probe.create_subscription(GaitPlan, "/biped/gait_response",
                              lambda m: answers.__setitem__(m.request_id, m), REQUEST_QOS)
    pub = probe.create_publisher(GaitRequest, "/biped/gait_request", REQUEST_QOS)
    assert ros.spin_until(lambda: "startup" in answers and pub.get_subscription_count() >= 1)
    pub.publish(GaitRequest(request_id="bounded", impulse_model="pulse",
                            max_zero_dynamics_eigenvalue=BOUND))
    assert ros.spin_until(lambda: "bounded" in answers, timeout_s=120.0)
    msg = answers["bounded"]
    assert msg.success, msg.message
    assert msg.max_zero_dynamics_eigenvalue == BOUND
    assert plan_from_msg(msg).zero_dynamics_eigenvalue() <= BOUND + 1e-6
    startup = answers["startup"]
    assert startup.max_zero_dynamics_eigenvalue == 0.0
    assert plan_from_msg(startup).zero_dynamics_eigenvalue() > 0.9          # 0.967
    assert ros.spin_until(lambda: any(w.startswith("plan 'startup': zero dynamics' eigenvalue")
                                      for w in warnings)), warnings
    assert not any(w.startswith("plan 'bounded'") for w in warnings), warnings
