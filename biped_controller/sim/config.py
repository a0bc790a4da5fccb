"""The simulated robot's parameters, for both engines (:mod:`.plant`: exact, :mod:`.mujoco`:
MuJoCo). One dataclass: the plant node declares it as its parameters, ``biped demo`` and the
launch file pass it on."""
from __future__ import annotations

from dataclasses import dataclass

from biped_planner.checks import FieldError
from biped_planner.model.params import DEFAULT_ROBOT
from biped_planner.settings import check_fields, setting

__all__ = ["PlantConfig", "ENGINES", "mujoco_timesteps"]

#: The plant's engines (``engine``).
ENGINES = ("exact", "mujoco")


@dataclass
class PlantConfig:
    """Every parameter of the plant, both engines (SI units in the names). The ``mujoco_*``
    fields are the MuJoCo engine's alone; ``internal_step_s``, ``guard_*``, ``block_substeps``,
    ``compile`` and ``trailing_foot_tolerance_mps`` the exact engine's alone."""

    engine: str = setting("exact", "exact: the project's rigid hybrid model (RK4, impact map); "
                                   "mujoco: MuJoCo's mj_step with stiff point-foot contacts",
                          choices=ENGINES)

    internal_step_s: float = setting(
        2.5e-4, "RK4 substep (s); the last substep of an advance is shortened to hit its "
                "duration", gt=0)
    mu: float = setting(0.8, "Coulomb friction coefficient of the ground (stance foot and "
                             "heel strike)", gt=0)
    #: Model mismatch: factors on each chain link's mass / inertia (paper's links 1..5).
    mass_factors: tuple = setting((1.0,) * 5, "model mismatch: factor on each chain link's "
                                              "mass (the paper's links 1-5)", gt=0, length=5)
    inertia_factors: tuple = setting((1.0,) * 5, "model mismatch: factor on each chain link's "
                                                 "inertia", gt=0, length=5)
    push_impulse_ns: float = setting(0.0, "horizontal impulse on the torso CoM (N s, +x "
                                          "forward) at push_time_s")
    push_time_s: float = setting(-1.0, "sim time of the push (s); < 0: no push")
    #: The push's friction-cone check uses the impulsive base reaction of the pinned chain plus
    #: the stance ground force at the push times this window (s); 0: the purely impulsive
    #: check. Note: the impulsive reaction is linear in P, so with 0 the verdict does not
    #: depend on the push's size, only on its sign and the configuration; its normal part is
    #: small (a few % of |P|) and negative for a backward push in most configurations.
    push_contact_window_s: float = setting(
        0.05, "the push's friction check: the stance force over this window (s) plus the "
              "impulsive reaction; 0: impulsive only", ge=0)
    #: 0: the commanded joint impulses du act inside the impact map (ideal impulsive motors).
    #: > 0: the impact is passive, and du is delivered afterwards as torque pulses du/T during
    #: T = impulse_spread_s seconds, added to the commanded torques and capped by the effort
    #: limit ("what finite motors do").
    impulse_spread_s: float = setting(
        0.0, "0: joint impulses act inside the impact map; > 0: delivered afterwards as "
             "torque pulses over this long (s), capped by the effort limit", ge=0)
    #: Fall thresholds in the robot's leg lengths (Table 1: 0.2, 0.05 and 0 m).
    hip_min_height_legs: float = setting(0.5, "fall: hip below this height, in leg lengths")
    head_min_height_legs: float = setting(0.125, "fall: torso tip below this height, in leg "
                                                 "lengths")
    knee_min_height_legs: float = setting(0.0, "fall: a knee below this height, in leg "
                                               "lengths")
    max_joint_rate_limits: float = setting(
        5.0, "divergence: any |qd| above this many joint speed limits (or a non-finite "
             "state)", gt=0)
    guard_tolerance_m: float = setting(1e-10, "heel strike located to |z_swing| below this (m)",
                                       gt=0)
    guard_max_iterations: int = setting(100, "heel strike location: iterations at most", ge=1)
    strike_min_ahead_m: float = setting(0.0, "the swing foot strikes only this far ahead of "
                                             "the stance foot (m)")
    #: End the control period at a heel strike, so that the controller answers the post-impact
    #: state at once. False: the period runs on with the pre-impact torques, relabelled, on the
    #: same motors (measured: with the default plan those torques leave ~1.5 N of normal force
    #: just after the strike, and the robot slips within 5 steps).
    stop_at_heel_strike: bool = setting(True, "end the control period at a heel strike, so "
                                              "that the controller answers it at once")
    trailing_foot_tolerance_mps: float = setting(
        1e-6, "after an impact the trailing foot's vertical velocity must be >= -this (m/s)",
        gt=0)
    block_substeps: int = setting(4, "substeps per fused CasADi call (4: one 1 ms control "
                                     "period at the default substep)", ge=1)
    compile: bool = setting(True, "compile the fused functions to C (disk-cached; else the "
                                  "CasADi VM)")
    robot: str = setting(DEFAULT_ROBOT, "the true robot, before the mismatch factors: a "
                                        "shipped robot's name, a robot YAML or a URDF")

    # ---- the MuJoCo engine (docs/control.md, "The MuJoCo engine": why these defaults)
    mujoco_timestep_s: float = setting(1e-4, "MuJoCo: the timestep of mj_step (s)", gt=0)
    mujoco_solref: tuple = setting((2e-4, 2.0), "MuJoCo: contact solref (time constant s, "
                                                "damping ratio; MuJoCo raises the time "
                                                "constant to 2 timesteps)", gt=0, length=2)
    mujoco_solimp: tuple = setting((0.9, 0.95, 1e-3, 0.5, 2.0),
                                   "MuJoCo: contact solimp (dmin, dmax, width m, midpoint, "
                                   "power)", gt=0, length=5)
    mujoco_cone: str = setting("elliptic", "MuJoCo: friction cone", choices=("elliptic",
                                                                            "pyramidal"))
    mujoco_impratio: float = setting(10.0, "MuJoCo: frictional-to-normal constraint impedance "
                                           "ratio (> 1: less slip)", ge=1)
    mujoco_foot_radius_m: float = setting(1e-4, "MuJoCo: radius of the point feet' (and "
                                                "knees') contact spheres (m)", gt=0)
    mujoco_impulse_steps: int = setting(2, "MuJoCo: the joint impulses act as a torque pulse "
                                           "du / (n timestep) over the first n timesteps of "
                                           "the new foot's contact (unlimited)", ge=1)
    mujoco_strike_settle_mps: float = setting(
        1e-3, "MuJoCo: a heel strike is reported once the new foot's normal velocity is >= "
              "-this (m/s), or 5 solref time constants after first contact", gt=0)
    mujoco_slip_tolerance_m: float = setting(
        2e-3, "MuJoCo fall 'stance foot slipping': the stance foot moved this far along the "
              "ground since its touchdown (m)", gt=0)
    mujoco_lift_tolerance_m: float = setting(
        2e-3, "MuJoCo fall 'stance foot lifting': the stance foot rose this far above the "
              "ground (m)", gt=0)

    def __post_init__(self):
        self.mass_factors = tuple(self.mass_factors)
        self.inertia_factors = tuple(self.inertia_factors)
        self.mujoco_solref = tuple(self.mujoco_solref)
        self.mujoco_solimp = tuple(self.mujoco_solimp)
        check_fields(self)
        self.mass_factors = tuple(float(x) for x in self.mass_factors)
        self.inertia_factors = tuple(float(x) for x in self.inertia_factors)
        self.mujoco_solref = tuple(float(x) for x in self.mujoco_solref)
        self.mujoco_solimp = tuple(float(x) for x in self.mujoco_solimp)
        if self.mujoco_solimp[0] >= 1 or self.mujoco_solimp[1] >= 1:
            raise FieldError(f"mujoco_solimp: dmin and dmax must be < 1, got "
                             f"{self.mujoco_solimp[:2]}")


def mujoco_timesteps(config: PlantConfig, duration_s: float, name: str = "duration_s") -> int:
    """How many MuJoCo timesteps make ``duration_s`` (FieldError naming ``name`` when the
    timestep does not divide it: the MuJoCo clock only moves in whole timesteps)."""
    h = config.mujoco_timestep_s
    n = round(duration_s / h)
    if abs(n * h - duration_s) > 1e-9 * max(1.0, duration_s):
        raise FieldError(f"{name}: {duration_s:g} s is not a whole number of "
                         f"mujoco_timestep_s ({h:g} s)")
    return int(n)
