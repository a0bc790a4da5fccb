"""Chain joints (stance/swing) <-> physical joints (left/right).

The model works in the stance-foot-rooted chain (``stance_ankle, stance_knee, stance_hip,
swing_hip, swing_knee``); the robot has ``left_*`` / ``right_*`` hips, knees and passive
ankles (the joints of ``biped.urdf``). Which physical leg is the stance leg is a separate
piece of state (``stance_leg``: ``"left"`` or ``"right"``).

Physical conventions (both legs alike): hip = thigh pitch relative to the torso, from
hanging straight down; knee = shank relative to thigh, positive = knee forward (flexion);
ankle = foot relative to shank, zero when the foot is perpendicular to a straight leg.
With the chain's absolute pitches phi = ABS_FROM_REL @ q:

    stance hip   = -q3      swing hip   = q4
    stance knee  = -q2      swing knee  = q5
    stance ankle = -q1      swing ankle = -(q1+..+q5)   (keeps the point foot level)

The map is linear; velocities map with the same matrix. Efforts map with the inverse
transpose (the same matrix here, since it is a signed permutation on the actuated joints).
"""
from __future__ import annotations

import numpy as np

from .. import checks

#: Chain joint names, root (stance foot) to tip (swing foot). Used by the chain URDF,
#: the planner's trajectories and the controller.
CHAIN_JOINTS = ("stance_ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee")
#: The four actuated chain joints (the ankle is passive), in the order of the planner's
#: impulses and the controller's outputs.
ACTUATED_JOINTS = CHAIN_JOINTS[1:]
LEGS = ("left", "right")
#: The physical joints (``biped.urdf``, ``/joint_states``).
PHYSICAL_JOINTS = ("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle")
#: The four actuated physical joints, in the order of ``biped_msgs/JointCommand``.
ACTUATED_PHYSICAL = ("left_hip", "left_knee", "right_hip", "right_knee")
_ACTUATED_INDEX = [PHYSICAL_JOINTS.index(name) for name in ACTUATED_PHYSICAL]


def other_leg(leg: str) -> str:
    """The other leg of ``leg`` (ValueError naming stance_leg if it is no leg)."""
    checks.one_of("stance_leg", leg, LEGS)
    return LEGS[1 - LEGS.index(leg)]


def _stance_swing_matrix() -> np.ndarray:
    """Rows: [st_hip, st_knee, st_ankle, sw_hip, sw_knee, sw_ankle] from chain q (5)."""
    T = np.zeros((6, 5))
    T[0, 2] = -1.0
    T[1, 1] = -1.0
    T[2, 0] = -1.0
    T[3, 3] = 1.0
    T[4, 4] = 1.0
    T[5, :] = -1.0
    return T


_T = _stance_swing_matrix()


def physical_matrix(stance_leg: str) -> np.ndarray:
    """6x5 matrix mapping chain angles (or rates) to PHYSICAL_JOINTS for a stance leg."""
    other_leg(stance_leg)  # validates
    if stance_leg == "left":
        return _T.copy()
    return np.vstack([_T[3:], _T[:3]])


def chain_to_physical(q_chain, stance_leg: str) -> np.ndarray:
    """Physical joint values (PHYSICAL_JOINTS order) from chain values (CHAIN_JOINTS order)."""
    return physical_matrix(stance_leg) @ np.asarray(q_chain, float)


def physical_to_chain(q_phys, stance_leg: str) -> np.ndarray:
    """Chain joint values from physical ones (PHYSICAL_JOINTS order); the swing ankle is
    not a chain coordinate and is ignored."""
    v = np.asarray(q_phys, float)
    st, sw = (v[:3], v[3:]) if stance_leg == "left" else (v[3:], v[:3])
    other_leg(stance_leg)
    # st = (hip, knee, ankle) = (-q3, -q2, -q1); sw = (hip, knee) = (q4, q5)
    return np.array([-st[2], -st[1], -st[0], sw[0], sw[1]])


def chain_effort_to_physical(u_chain, stance_leg: str) -> np.ndarray:
    """Physical joint efforts from chain efforts (5, ankle first; power-consistent).

    Power is tau_phys . qd_phys = tau_chain . qd_chain for the actuated joints, so the
    actuated efforts map with the signs of the angle map; the swing ankle carries none.
    """
    tau = np.asarray(u_chain, float)
    T = _stance_swing_matrix().copy()
    T[5, :] = 0.0                      # the swing (point) foot carries no torque
    out = T @ tau
    return out if stance_leg == "left" else np.concatenate([out[3:], out[:3]])


def actuated_to_physical(values4, stance_leg: str) -> np.ndarray:
    """ACTUATED_PHYSICAL values from the four actuated chain values (ACTUATED_JOINTS order).

    On the actuated joints the map is a signed permutation, the same for angles, rates,
    efforts and impulses (power-consistent, see :func:`chain_effort_to_physical`)."""
    full = np.concatenate([[0.0], np.asarray(values4, float).reshape(4)])
    return chain_effort_to_physical(full, stance_leg)[_ACTUATED_INDEX]


def actuated_to_chain(values4, stance_leg: str) -> np.ndarray:
    """The four actuated chain values from ACTUATED_PHYSICAL values (the inverse map)."""
    full = np.zeros(6)
    full[_ACTUATED_INDEX] = np.asarray(values4, float).reshape(4)
    return physical_to_chain(full, stance_leg)[1:5]


__all__ = ["LEGS", "PHYSICAL_JOINTS", "CHAIN_JOINTS", "ACTUATED_JOINTS", "ACTUATED_PHYSICAL",
           "other_leg", "physical_matrix", "chain_to_physical", "physical_to_chain",
           "chain_effort_to_physical", "actuated_to_physical", "actuated_to_chain"]
