"""The closed loop without ROS: plant + controller stepped in one Python loop (pure).

Used for the step-to-step (Poincare) map's eigenvalue, for ``biped bench loop`` (the same loop
with and without ROS) and for tests of the control law. The ROS nodes run the same cores.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from biped_controller.control.accounting import DemandAccount
from biped_controller.control.config import CONTROL_PERIOD_S, ControllerConfig
from biped_controller.control.gait_adjust import GaitAdjuster
from biped_controller.control.law import WalkingController
from biped_controller.sim.config import PlantConfig
from biped_controller.sim.engines import make_plant
from biped_controller.sim.protocol import PlantEngine
from biped_planner.model.dynamics import BipedModel
from biped_planner.plan import Plan
from biped_planner.stats import RunningRms


@dataclass
class LoopResult:
    """What one closed-loop run did (sim time in s, angles in rad, world x in m)."""
    steps: int
    fell: bool
    fall_reason: str
    sim_time_s: float
    wall_time_s: float
    tracking: RunningRms                    # the output errors (4, rad): RMS, max |error|
    post_impact_states: list = field(default_factory=list)   # (q, qd) after each strike
    step_times: list = field(default_factory=list)
    footholds_m: list = field(default_factory=list)            # world x of each new stance foot
    replans: list = field(default_factory=list)   # (step, stride_m, period_s) the adjustment asked
    #: per step walked: the controller's peak |demanded torque| before the clip (N m), its
    #: control periods with a demand beyond the effort limit, the plant's saturated substeps
    peak_demand_nm: list = field(default_factory=list)
    saturated_periods: list = field(default_factory=list)
    saturated_substeps: list = field(default_factory=list)

    @property
    def rms_error_rad(self) -> np.ndarray:
        """RMS of each actuated joint's output error over the run (rad, 4)."""
        return self.tracking.rms()


def start_state(plan: Plan):
    """The plan's state at t = 0: (q, qd) of the chain (the loop's default start)."""
    ev = plan.evaluate([0.0])
    return ev["q"][0].copy(), ev["qd"][0].copy()


def run_loop(plan: Plan, steps: int, plant_config: PlantConfig | None = None,
             controller_config: ControllerConfig | None = None, model: BipedModel | None = None,
             control_period_s: float = CONTROL_PERIOD_S, q0=None, qd0=None,
             max_time_s: float | None = None,
             plant: PlantEngine | None = None, new_plan: tuple[int, Plan] | None = None,
             adjuster: GaitAdjuster | None = None,
             replan: Callable[[Plan, float, float], Plan] | None = None) -> LoopResult:
    """Walk ``steps`` steps (or until a fall / max_time_s) from the plan's start (or q0, qd0).

    ``new_plan = (k, plan)`` hands the controller a new plan when step k starts (it is taken at
    the next step boundary, as the controller node does with one from the planner).
    ``adjuster`` with ``replan(plan_in_use, stride_m, period_s) -> Plan`` is the gait adjustment
    as the controller node runs it: at each touch-down the adjuster sees the step just walked;
    a replan it asks for is solved at once and taken at the next step boundary (over ROS the
    planner's answer arrives during the step: the same boundary when it solves within a step)."""
    model = model or plan.evaluator().model
    # the default plant is the plan's robot (the controller's model), nominal
    plant = plant or make_plant(plant_config or PlantConfig(),
                                params=None if plant_config else model.params)
    ctl = WalkingController(model, plan, controller_config)
    if q0 is None:
        q0, qd0 = start_state(plan)
    plant.reset(q0, qd0, "left")
    ctl.start_step(0.0, plant.q, plant.qd, 0)
    max_time_s = max_time_s if max_time_s is not None else 3.0 * plan.period_s * (steps + 1)
    tracking = RunningRms(4)                # bounded: nothing is kept per tick
    posts, times, footholds, replans = [], [], [], []
    last_touchdown = (0.0, plant.stance_foot_x)
    account, sat = DemandAccount(ctl.model.effort_limit), []
    wall0 = time.perf_counter()
    while plant.step_index < steps and not plant.fallen and plant.t < max_time_s:
        out = ctl.compute(plant.t, plant.q, plant.qd)
        tracking.add(out.error)
        account.add(out.demand)
        events = plant.advance(out.u, out.du_switch, control_period_s)
        for ev in events:
            if ev.kind == "heel_strike":
                account.close_step()
                sat.append(ev.saturated_substeps)
            if ev.kind == "heel_strike" and not plant.fallen:
                posts.append((plant.q.copy(), plant.qd.copy()))
                times.append(ev.time_s)
                footholds.append(plant.stance_foot_x)
                if new_plan is not None and plant.step_index == new_plan[0]:
                    ctl.set_plan(new_plan[1])
                if (ctl.start_step(plant.t, plant.q, plant.qd, plant.step_index)
                        and adjuster is not None):
                    adjuster.set_plan(ctl.plan.spec.stride_m, ctl.plan.spec.period_s)
                if adjuster is not None:
                    t0, x0 = last_touchdown
                    wanted = adjuster.on_touchdown(ev.time_s - t0, plant.stance_foot_x - x0)
                    last_touchdown = (ev.time_s, plant.stance_foot_x)
                    if wanted is not None:
                        replans.append((plant.step_index, *wanted))
                        new = replan(ctl.plan, *wanted)
                        if new.success:
                            ctl.set_plan(new)
    return LoopResult(steps=plant.step_index, fell=plant.fallen, fall_reason=plant.fall_reason,
                      sim_time_s=plant.t, wall_time_s=time.perf_counter() - wall0,
                      tracking=tracking, post_impact_states=posts, step_times=times,
                      footholds_m=footholds, replans=replans,
                      peak_demand_nm=account.peak_demand_nm,
                      saturated_periods=account.saturated_periods, saturated_substeps=sat)


def step_map_eigenvalue(plan: Plan, controller_config: ControllerConfig | None = None,
                        plant_config: PlantConfig | None = None, warmup_steps: int = 6,
                        eps: float = 1e-6, control_period_s: float = CONTROL_PERIOD_S
                        ) -> tuple[float, np.ndarray]:
    """Dominant eigenvalue of the step-to-step map of the nominal closed loop.

    The Poincare section is just after the heel strike. The loop first walks ``warmup_steps``
    steps to settle on its periodic orbit x*, then the map P (post-impact state -> next
    post-impact state) is differentiated by central finite differences along each of the 10
    state directions, the loop closed every ``control_period_s`` (s). Returns
    (|lambda|_max, eigenvalues).
    """
    plant = make_plant(plant_config or PlantConfig())
    settle = run_loop(plan, warmup_steps, controller_config=controller_config, plant=plant,
                      control_period_s=control_period_s)
    if settle.fell or not settle.post_impact_states:
        raise RuntimeError(f"the nominal loop fell while settling: {settle.fall_reason}")
    q_star, qd_star = settle.post_impact_states[-1]
    x_star = np.concatenate([q_star, qd_star])

    def P(x):
        r = run_loop(plan, 1, controller_config=controller_config, plant=plant, q0=x[:5],
                     qd0=x[5:], control_period_s=control_period_s)
        if r.fell or not r.post_impact_states:
            raise RuntimeError(f"a perturbed step fell: {r.fall_reason}")
        q, qd = r.post_impact_states[0]
        return np.concatenate([q, qd])

    J = np.zeros((10, 10))
    for i in range(10):
        e = np.zeros(10)
        e[i] = eps
        J[:, i] = (P(x_star + e) - P(x_star - e)) / (2 * eps)
    lam = np.linalg.eigvals(J)
    return float(np.max(np.abs(lam))), lam
