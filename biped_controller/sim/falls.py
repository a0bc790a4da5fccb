"""Fall classification, both engines: the thresholds in SI for a robot, and the reason a state
is a fall. The exact engine evaluates the same conditions inside its fused integration block
(a flag per substep) and names the reason here; MuJoCo checks here each timestep, with the
ground force replaced by what its contact does (the stance foot rises or slides)."""
from __future__ import annotations

import numpy as np

from biped_planner.model.params import RobotParams

from .config import PlantConfig

__all__ = ["fall_thresholds", "fall_reason"]


def fall_thresholds(config: PlantConfig, params: RobotParams) -> dict:
    """The fall thresholds in SI for this robot (nominal leg length and speed limit): hip,
    head, knee heights (m) and the joint rate (rad/s)."""
    leg = params.leg_length_m
    return {"hip_min_height_m": config.hip_min_height_legs * leg,
            "head_min_height_m": config.head_min_height_legs * leg,
            "knee_min_height_m": config.knee_min_height_legs * leg,
            "max_joint_rate_radps": config.max_joint_rate_limits * params.velocity_limit_radps}


def fall_reason(thresholds: dict, qd, hip_z: float, head_z: float, knee_z: tuple,
                force=None, mu: float = 0.0) -> str:
    """The fall reason of a state ('' if none), in the order of precedence: a non-finite or
    too fast state, then (given the stance ground force [x, z] of a pinned foot) lifting and
    slipping, then the hip, the torso tip and the knees too low."""
    qd = np.asarray(qd, float)
    values = [*qd, hip_z, head_z, *knee_z] + ([] if force is None else list(force))
    if not np.isfinite(values).all() or np.any(np.abs(qd) > thresholds["max_joint_rate_radps"]):
        return "solver divergence"
    if force is not None:
        if force[1] <= 0:
            return "stance foot lifting"
        if abs(force[0]) > mu * force[1]:
            return "stance foot slipping"
    if hip_z < thresholds["hip_min_height_m"]:
        return "hip too low"
    if head_z < thresholds["head_min_height_m"]:
        return "torso on the ground"
    if min(knee_z) < thresholds["knee_min_height_m"]:
        return "knee on the ground"
    return ""
