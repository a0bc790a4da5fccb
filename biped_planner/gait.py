"""What is asked of the planner: the gait parameters of one request, validated.

:class:`GaitSpec` mirrors ``biped_msgs/GaitRequest`` (same names, units and defaults).
:meth:`GaitSpec.validated` raises :class:`GaitSpecError` whose message starts with the
offending field (``period_s: must be > 0, got -1.0``), so a CLI can print it as one line and a
node can answer the request with it and keep running.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

METHODS = ("fourier-sqp", "fourier-ipopt", "collocation")
TORSO_MODES = ("exact", "linear")


class GaitSpecError(ValueError):
    """An invalid gait request; the message starts with the field name."""


@dataclass(frozen=True)
class PlannerOptions:
    """Numerical and physical settings of the planner (parameters, not part of a request).

    Contact: ``mu`` is the planner's friction coefficient (below the plant's 0.8, a margin);
    ``normal_force_margin`` is the minimum stance normal force as a fraction of body weight,
    kept at every node up to the end of the step.
    """

    nodes: int = 48                       # Chebyshev-Lobatto intervals (K); K+1 nodes
    newton_steps: int = 4                 # torso BVP Newton steps after the linear solution
    mu: float = 0.6
    normal_force_margin: float = 0.2
    min_ground_impulse_ns: float = 0.02   # Lambda_z at the switch must exceed this (N s)
    reach_max: float = 0.99               # leg span / leg length, upper bound (knee bent)
    reach_min: float = 0.5
    hip_height_min_m: float = 0.24
    hip_height_max_m: float = 0.396
    torso_pitch_max_rad: float = 0.6
    max_iter: int = 100
    tol: float = 1e-4                     # KKT tolerance (stationarity; objective scaled to 1 at the start)
    constraint_tol: float = 1e-6          # a plan is converged only below this violation
    qpsol: str = "qpoases"
    hessian: str = "hybrid"               # "gauss-newton", "exact" (modelled, eigen-clipped) or
                                          # "hybrid": Gauss-Newton first, then exact
    gauss_newton_iterations: int = 6      # first-stage iterations of the hybrid
    hessian_newton_steps: int = 0         # torso Newton steps seen by the Hessian (0: linear torso)
    elastic_mode: bool = False            # sqpmethod elastic QP (seen to throw here: off)
    codegen: bool = True                  # compile the NLP's functions to C (cached on disk)
    multi_start: int = 1                  # extra perturbed starts when the first fails
    verbose: bool = False


@dataclass(frozen=True)
class GaitSpec:
    """One gait request (defaults: the issue's default gait)."""

    stride_m: float = 0.2
    period_s: float = 0.6
    impulse_weight: float = 10.0
    use_impulse: bool = True
    modes: int = 2
    swing_height_m: float = 0.04
    touchdown_speed_mps: float = 0.05
    method: str = "fourier-sqp"
    torso: str = "exact"
    request_id: str = ""

    def validated(self, leg_length_m: float = 0.4) -> "GaitSpec":
        """Check every field; raise GaitSpecError naming the first bad one."""
        for name in ("stride_m", "period_s", "impulse_weight", "swing_height_m", "touchdown_speed_mps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise GaitSpecError(f"{name}: must be a number, got {value!r}")
            if not math.isfinite(value):
                raise GaitSpecError(f"{name}: must be finite, got {value}")
        if self.period_s <= 0:
            raise GaitSpecError(f"period_s: must be > 0, got {self.period_s}")
        if self.stride_m <= 0:
            raise GaitSpecError(f"stride_m: must be > 0, got {self.stride_m}")
        if self.stride_m >= leg_length_m:
            raise GaitSpecError(f"stride_m: {self.stride_m} m is beyond the legs' reach "
                                f"(both feet on the ground need stride < {leg_length_m:.3g} m)")
        if self.impulse_weight < 0:
            raise GaitSpecError(f"impulse_weight: must be >= 0, got {self.impulse_weight}")
        if self.swing_height_m <= 0 or self.swing_height_m >= 0.5 * leg_length_m:
            raise GaitSpecError(f"swing_height_m: must be in (0, {0.5 * leg_length_m:.3g}) m, "
                                f"got {self.swing_height_m}")
        if self.touchdown_speed_mps < 0:
            raise GaitSpecError(f"touchdown_speed_mps: must be >= 0, got {self.touchdown_speed_mps}")
        if isinstance(self.modes, bool) or not isinstance(self.modes, int) or self.modes < 1:
            raise GaitSpecError(f"modes: must be an integer >= 1, got {self.modes!r}")
        if self.modes > 8:
            raise GaitSpecError(f"modes: at most 8 supported, got {self.modes}")
        if self.method not in METHODS:
            raise GaitSpecError(f"method: unknown {self.method!r} (one of {', '.join(METHODS)})")
        if self.torso not in TORSO_MODES:
            raise GaitSpecError(f"torso: unknown {self.torso!r} (one of {', '.join(TORSO_MODES)})")
        if not isinstance(self.use_impulse, bool):
            raise GaitSpecError(f"use_impulse: must be true or false, got {self.use_impulse!r}")
        return self

    def replace(self, **changes) -> "GaitSpec":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
