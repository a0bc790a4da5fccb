"""What is asked of the planner: the gait parameters of one request, validated.

:class:`GaitSpec` is the one source of the gait defaults: the command line, the demo, the
launch file and the planner node's parameters take theirs from it. It mirrors
``biped_msgs/GaitRequest`` (same names and units; the .msg defaults are the wire contract: the
robot-dependent fields' are sentinels for "the planner's default", the others GaitSpec's, and
a test keeps ``spec_from_request(GaitRequest(), defaults=GaitSpec()) == GaitSpec()``).
:meth:`GaitSpec.validated` raises :class:`GaitSpecError` whose message starts with the
offending field (``period_s: must be > 0, got -1.0``), so a CLI can print it as one line and a
node can answer the request with it and keep running.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from . import checks
from .model import scales
from .model.params import RobotParams
from .settings import check_fields, setting

METHODS = ("fourier-sqp", "fourier-ipopt", "collocation")
#: How the switch impulses act: in zero time (the paper's ideal impulses), or as torque
#: pulses du / pulse_duration_s at the start of the step, within the effort limit at every
#: instant (what a real motor can deliver; docs/planner.md, "Impulses real motors deliver").
IMPULSE_MODELS = ("ideal", "pulse")
TORSO_MODES = ("exact", "linear")
#: The most Fourier modes a request may ask for. Each new (modes, impulse, torso, method)
#: structure is built and compiled to C once: measured here (2 cores, shared) 111-135 s for
#: modes 1 and 4 with an empty cache, 4.4 s for modes 3 from the cache; modes 1-4 converge
#: (test_planner.py plans each). A request for 8 (issue 9: compiled for 120 s, then failed)
#: is refused at validation, as is anything above 4.
MAX_MODES = 4
#: The longest pulse, as a fraction of the step (impulse_model pulse): the pulse is a kick at
#: the step's start, not a second phase of the step.
MAX_PULSE_FRACTION = 0.1
#: The fewest Chebyshev-Lobatto intervals of the torso BVP.
MIN_NODES = 8
#: The SQP's Hessian: Gauss-Newton, the modelled exact one, or Gauss-Newton first then exact.
HESSIANS = ("gauss-newton", "exact", "hybrid")


class GaitSpecError(checks.FieldError):
    """An invalid gait request; the message starts with the field name."""


@dataclass(frozen=True)
class PlannerOptions:
    """Numerical and physical settings of the planner (parameters, not part of a request).

    Contact: ``mu`` is the planner's friction coefficient (below the plant's 0.8, a margin);
    ``normal_force_margin`` is the minimum stance normal force as a fraction of body weight,
    kept at every node up to the end of the step.

    Every bound is relative to the robot, so that one set of options serves any robot: hip
    heights and reaches in leg lengths l (shank + thigh), forces in body weights m g, the
    ground impulse in m sqrt(g l) (:func:`~.model.params.impulse_scale`). For Table 1
    (l = 0.4 m, m = 12 kg) the hip stays in [0.24, 0.396] m and Lambda_z >= 0.0238 N s.
    """

    nodes: int = setting(48, "Chebyshev-Lobatto intervals K of the torso BVP (K + 1 nodes)",
                         ge=MIN_NODES)
    newton_steps: int = setting(4, "torso BVP Newton steps after the linear solution", ge=0)
    mu: float = setting(0.6, "friction coefficient the plan keeps to (below the plant's 0.8: "
                             "a margin)", gt=0)
    normal_force_margin: float = setting(
        0.2, "least stance normal force over the step, in body weights m g", ge=0)
    min_ground_impulse: float = setting(
        1e-3, "least vertical ground impulse at the switch, in m sqrt(g l)", ge=0)
    reach_max: float = setting(0.99, "leg span / leg length, upper bound (knee bent)",
                               gt=0, le=1)
    reach_min: float = setting(0.5, "leg span / leg length, lower bound", gt=0)
    hip_height_min: float = setting(0.6, "least hip height over the stance foot, in leg "
                                         "lengths", gt=0)
    hip_height_max: float = setting(0.99, "greatest hip height over the stance foot, in leg "
                                          "lengths", gt=0, le=1)
    start_hip_height: float = setting(0.9, "the initial guess's mean hip height, in leg "
                                           "lengths", gt=0, le=1)
    multi_start_hip_step: float = setting(
        0.05, "each further start this much lower, in leg lengths", ge=0, lt=1)
    torso_pitch_max_rad: float = setting(0.6, "greatest torso pitch from upright (rad)", gt=0)
    max_iter: int = setting(100, "SQP iterations at most", ge=0)
    tol: float = setting(1e-4, "KKT tolerance (stationarity; the objective scaled to 1 at "
                               "the start)", gt=0)
    constraint_tol: float = setting(1e-6, "a plan is converged only below this constraint "
                                          "violation", gt=0)
    qpsol: str = setting("qpoases", "the SQP's QP solver (a CasADi conic plugin)")
    hessian: str = setting("hybrid", "the SQP's Hessian: Gauss-Newton, the modelled exact one "
                                     "(eigen-clipped), or Gauss-Newton first then exact",
                           choices=HESSIANS)
    gauss_newton_iterations: int = setting(6, "first-stage iterations of the hybrid Hessian",
                                           ge=0)
    hessian_newton_steps: int = setting(0, "torso Newton steps seen by the Hessian (0: the "
                                           "linear torso)", ge=0)
    elastic_mode: bool = setting(False, "sqpmethod's elastic QP (seen to throw here: off)")
    codegen: bool = setting(True, "compile the NLP's functions to C (cached on disk)")
    multi_start: int = setting(1, "extra perturbed starts when the first fails", ge=0)
    verbose: bool = setting(False, "let the solvers print their iterations")

    def validated(self) -> "PlannerOptions":
        """Check every field; raise FieldError naming the first bad one. Returns self."""
        check_fields(self)
        checks.number("reach_min", self.reach_min, lt=self.reach_max)
        checks.number("hip_height_max", self.hip_height_max, gt=self.hip_height_min)
        return self


@dataclass(frozen=True)
class GaitSpec:
    """One gait request (defaults: the issue's default gait)."""

    stride_m: float = setting(0.2, "step length, stance foot to next stance foot (m)", gt=0)
    period_s: float = setting(0.6, "duration of one step, touch-down to touch-down (s)", gt=0)
    impulse_weight: float = setting(10.0, "W: the weight of the impulses in J = J_L + W J_H",
                                    ge=0)
    use_impulse: bool = setting(True, "kick at the leg switch (the odd sine modes); false: "
                                      "no impulse")
    modes: int = setting(2, "Fourier modes of the waist trajectory", ge=1, le=MAX_MODES)
    swing_height_m: float = setting(0.04, "the swing foot's highest point over the ground (m)",
                                    gt=0)
    touchdown_speed_mps: float = setting(0.05, "the swing foot's downward speed at touch-down "
                                               "(m/s)", ge=0)
    method: str = setting("fourier-sqp", "the optimiser: the paper's Fourier series by SQP or "
                                         "by IPOPT, or direct collocation", choices=METHODS)
    torso: str = setting("exact", "the torso's ankle dynamics: exact (Newton on the BVP) or "
                                  "linearised", choices=TORSO_MODES)
    impulse_model: str = setting("ideal", "the switch impulses: ideal (zero time, the paper's) "
                                          "or pulse (torque pulses du / pulse_duration_s at the "
                                          "step's start, within the effort limit)",
                                 choices=IMPULSE_MODELS)
    pulse_duration_s: float = setting(0.008, "pulse: the switch impulses' duration (s)", gt=0)
    max_zero_dynamics_eigenvalue: float = setting(
        0.0, "bound on the step-map eigenvalue of the zero dynamics, (sigma+/sigma-)^2 (a "
             "stability margin: smaller forgets disturbances faster); 0: no bound", ge=0)
    request_id: str = ""

    def validated(self, robot: RobotParams) -> "GaitSpec":
        """Check every field for ``robot`` (its legs' reach and joint speed limit bound the
        stride and the period); raise GaitSpecError naming the first bad one. Returns the
        spec itself."""
        check_fields(self, GaitSpecError)
        leg_length_m = robot.leg_length_m
        if self.stride_m >= leg_length_m:
            raise GaitSpecError(f"stride_m: {self.stride_m} m is beyond the legs' reach "
                                f"(both feet on the ground need stride < {leg_length_m:.3g} m)")
        shortest_s = 2 * self.stride_m / robot.max_swing_foot_speed_mps
        if self.period_s < shortest_s:
            raise GaitSpecError(
                f"period_s: a {self.stride_m:g} m step in {self.period_s:g} s needs the swing "
                f"foot faster than the joint speed limit "
                f"({robot.velocity_limit_radps:g} rad/s) allows: period_s >= {shortest_s:.3g} s")
        checks.number("swing_height_m", self.swing_height_m, lt=0.5 * leg_length_m,
                      error=GaitSpecError)
        if self.impulse_model == "pulse":
            if not self.use_impulse:
                raise GaitSpecError("impulse_model: pulse shapes the switch impulses, and "
                                    "use_impulse is false (no impulses): use ideal")
            if self.method == "collocation":
                raise GaitSpecError("impulse_model: pulse is planned by the Fourier methods "
                                    "(fourier-sqp, fourier-ipopt), not by collocation")
            checks.number("pulse_duration_s", self.pulse_duration_s,
                          le=MAX_PULSE_FRACTION * self.period_s, error=GaitSpecError)
        if self.max_zero_dynamics_eigenvalue > 0 and self.method == "collocation":
            raise GaitSpecError("max_zero_dynamics_eigenvalue: a bound is planned by the "
                                "Fourier methods (fourier-sqp, fourier-ipopt), not by "
                                "collocation")
        return self

    #: The dimensions of the robot-dependent fields (:mod:`.model.scales`).
    ROBOT_SCALED = {"stride_m": scales.LENGTH, "period_s": scales.TIME,
                    "impulse_weight": scales.RATE, "swing_height_m": scales.LENGTH,
                    "touchdown_speed_mps": scales.SPEED, "pulse_duration_s": scales.TIME}

    @classmethod
    def for_robot(cls, robot: RobotParams) -> "GaitSpec":
        """The default request for ``robot``: its file's default gait where it gives one;
        elsewhere these defaults (the paper's gait for its robot) carried to ``robot`` by
        dynamic similarity (exactly ``GaitSpec()`` for Table 1)."""
        return scales.for_robot(cls, robot, **dict(robot.default_gait))

    def replace(self, **changes) -> "GaitSpec":
        """A copy with the given fields changed (not validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as a dict (the JSON ``request``)."""
        return dataclasses.asdict(self)
