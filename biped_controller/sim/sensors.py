"""The plant's sensors, free functions of a :class:`~.protocol.SensorState` (either engine):
joint states, IMU, contact, named points. What the plant node publishes and the closed loop's
tools read."""
from __future__ import annotations

import math

import numpy as np

from biped_planner.model.dynamics import POINT_NAMES
from biped_planner.model.joints import (
    PHYSICAL_JOINTS,
    chain_effort_to_physical,
    chain_to_physical,
)

from .protocol import SensorState

__all__ = ["physical_joint_state", "imu", "contact_state", "points"]


def physical_joint_state(s: SensorState):
    """(names, positions, velocities, efforts) of the six physical joints (PHYSICAL_JOINTS
    order) for the current stance leg; efforts are the applied (saturated) torques."""
    pos = chain_to_physical(s.q, s.stance_leg)
    vel = chain_to_physical(s.qd, s.stance_leg)
    eff = chain_effort_to_physical(np.concatenate([[0.0], s.u_applied]), s.stance_leg)
    return list(PHYSICAL_JOINTS), pos, vel, eff


def imu(s: SensorState) -> dict:
    """Torso pitch phi3 = q1+q2+q3 (rad about +y, positive = leaning forward), its rate, and
    the torso CoM's linear acceleration in world x/z; ``specific_force_mps2`` = acceleration -
    gravity, what an accelerometer reads (world x/z), ``specific_force_torso_mps2`` the same in
    the torso frame (rotated by the pitch)."""
    acc = np.asarray(s.torso_acceleration_mps2, float)
    pitch = float(s.q[:3].sum())
    f = acc + np.array([0.0, s.gravity_mps2])
    c, sn = math.cos(pitch), math.sin(pitch)
    return {"pitch_rad": pitch, "pitch_rate_radps": float(s.qd[:3].sum()),
            "linear_acceleration_mps2": acc, "specific_force_mps2": f,
            # the same specific force in the torso frame (x forward, z along the torso)
            "specific_force_torso_mps2": np.array([c * f[0] - sn * f[1], sn * f[0] + c * f[1]])}


def contact_state(s: SensorState) -> dict:
    """Contact flags per leg, the stance ground force, its friction ratio and the swing foot's
    height and velocity."""
    F = s.ground_force_n
    return {"stance_leg": s.stance_leg, "left": bool(s.in_contact["left"]),
            "right": bool(s.in_contact["right"]), "ground_force_n": F,
            "friction_ratio": float(abs(F[0]) / F[1]) if F[1] > 0 else math.inf,
            "swing_foot_height_m": float(s.points[1, 5]),
            "swing_foot_velocity_mps": s.swing_foot_velocity_mps}


def points(s: SensorState, world: bool = True) -> dict:
    """Named points (x, z) of the robot; in the world frame (stance foot at stance_foot_x)
    or, with world=False, relative to the stance foot."""
    off = np.array([s.stance_foot_x if world else 0.0, 0.0])
    return {name: s.points[:, i] + off for i, name in enumerate(POINT_NAMES)}
