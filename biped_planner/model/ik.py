"""Inverse kinematics of the legs (knee forward), with exact time derivatives.

The paper's Eqs. 24-25: the leg links follow from the waist (hip) trajectory z_b and the
swing-foot trajectory z_c. Each leg is a two-link chain between a foot point and the hip;
the knee is put on the forward side of the foot-hip line (the human knee).

Stance leg: links 1 (shank, foot -> knee) and 2 (thigh, knee -> hip), absolute pitches
phi1, phi2 with the link directions e(phi) = (sin phi, cos phi).
Swing leg: links 4 (thigh, hip -> knee) and 5 (shank, knee -> foot), hanging: directions
-e(phi4), -e(phi5).

Reachability is never a NaN: the cosine of the knee triangle is clamped to [-1+eps, 1-eps]
and the leg length ratio ``d / (L_shank + L_thigh)`` is returned so that a planner can keep it
below 1 - margin as a constraint.
"""
from __future__ import annotations

import casadi as ca

_EPS = 1e-9


def _two_link(d_vec_x, d_vec_z, l_a, l_b):
    """Angles of a two-link chain spanning the vector (x, z) from its first joint.

    Returns (psi, delta_a, delta_b, d): psi = pitch of the span from straight up,
    delta_a = angle at the first joint between span and link a, delta_b = angle at the end
    between span and link b (both >= 0), d = span length.
    """
    d = ca.sqrt(d_vec_x ** 2 + d_vec_z ** 2)
    psi = ca.atan2(d_vec_x, d_vec_z)

    def clamp(c):
        return ca.fmin(ca.fmax(c, -1 + _EPS), 1 - _EPS)

    delta_a = ca.acos(clamp((l_a ** 2 + d ** 2 - l_b ** 2) / (2 * l_a * d)))
    delta_b = ca.acos(clamp((l_b ** 2 + d ** 2 - l_a ** 2) / (2 * l_b * d)))
    return psi, delta_a, delta_b, d


def leg_angles(hip, foot_swing, lengths):
    """Absolute leg pitches (phi1, phi2, phi4, phi5) for a hip and swing-foot position.

    ``hip`` and ``foot_swing`` are (x, z) relative to the stance foot; ``lengths`` are the
    five chain link lengths (numbers or symbols). Returns (phi (4,), reach (2,)) where
    reach = span / leg length for the stance and swing legs.
    """
    L1, L2, L4, L5 = (lengths[i] for i in (0, 1, 3, 4))
    # stance: span foot -> hip, pitch psi; knee at foot + L1 e(psi + delta_foot)
    psi, d_foot, d_hip, d = _two_link(hip[0], hip[1], L1, L2)
    phi1 = psi + d_foot
    phi2 = psi - d_hip
    # swing: span hip -> foot = -d e(psi_s); thigh -e(psi_s - delta_hip),
    # shank -e(psi_s + delta_foot)
    sx, sz = foot_swing[0] - hip[0], foot_swing[1] - hip[1]
    psi_s, ds_hip, ds_foot, d_s = _two_link(-sx, -sz, L4, L5)
    phi4 = psi_s - ds_hip
    phi5 = psi_s + ds_foot
    reach = ca.vertcat(d / (L1 + L2), d_s / (L4 + L5))
    return ca.vertcat(phi1, phi2, phi4, phi5), reach


def leg_ik_function() -> ca.Function:
    """``ik(hip, hip_d, hip_dd, foot, foot_d, foot_dd, lengths) -> (phi, phi_d, phi_dd,
    reach)``, for any robot (``lengths``: the five chain link lengths, m).

    All inputs (x, z); phi = (phi1, phi2, phi4, phi5) absolute pitches of the leg links and
    their first and second time derivatives (chain rule, exact).
    """
    hip, hip_d, hip_dd = ca.SX.sym("hip", 2), ca.SX.sym("hip_d", 2), ca.SX.sym("hip_dd", 2)
    foot, foot_d, foot_dd = ca.SX.sym("foot", 2), ca.SX.sym("foot_d", 2), ca.SX.sym("foot_dd", 2)
    lengths = ca.SX.sym("lengths", 5)
    phi, reach = leg_angles(hip, foot, lengths)
    x = ca.vertcat(hip, foot)
    xd = ca.vertcat(hip_d, foot_d)
    xdd = ca.vertcat(hip_dd, foot_dd)
    jac = ca.jacobian(phi, x)
    phi_d = ca.mtimes(jac, xd)
    phi_dd = ca.mtimes(jac, xdd) + ca.mtimes(ca.jacobian(phi_d, x), xd)
    return ca.Function("leg_ik", [hip, hip_d, hip_dd, foot, foot_d, foot_dd, lengths],
                       [phi, phi_d, phi_dd, reach],
                       ["hip", "hip_d", "hip_dd", "foot", "foot_d", "foot_dd", "lengths"],
                       ["phi", "phi_d", "phi_dd", "reach"])
