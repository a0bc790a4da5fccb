"""The planar five-link biped, written once as a CasADi model.

Everything the planner, the plant and the controller need about the robot's mechanics is
generated here from one symbolic definition (see ``docs/model.md``):

* kinematics of the single-support chain rooted at the stance foot,
* the equations of motion ``M(q) q'' + h(q, q') = B u`` (u on the four actuated joints),
* energy, centre of mass, ground reaction force, angular momentum about a point,
* the heel-strike map with joint impulses (the paper's Delta u, Eqs. 9-14, 33-36).

Conventions (ROS): x forward, z up, gravity -z, every joint turns about +y. A positive
rotation about +y tilts a link that points up (+z) forward (+x).

``q`` are the five chain joint angles (rad), in :data:`CHAIN_JOINTS` order:
``stance_ankle`` (passive, stance shank relative to the ground), ``stance_knee`` (thigh
relative to shank), ``stance_hip`` (torso relative to stance thigh), ``swing_hip`` (swing
thigh relative to torso, measured from hanging straight down), ``swing_knee`` (swing shank
relative to swing thigh). All zero: stance leg and torso straight up, swing leg straight
down. Knee forward (the human knee) means ``stance_knee <= 0`` and ``swing_knee >= 0``.

``phi = A q`` are the absolute link pitches (rad about +y from the link's reference
direction: up for links 1-3, down for links 4-5), paper's links 1..5.
The extended coordinates ``qe = (p_x, p_z, q)`` add the stance-foot position; they are
used for the impact, where the stance foot is not pinned.

The robot's numbers are data, not constants: :func:`generic_functions` builds every function
once per process with a last input ``robot``, the :data:`N_ROBOT` numbers of
:func:`robot_vector` (per chain link length, mass, inertia, CoM position; gravity). Compiled
code made from those functions serves every robot and every mass mismatch.
:class:`BipedModel` binds one robot's numbers into the same functions (without that input)
for numerical use.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .joints import ACTUATED_JOINTS, CHAIN_JOINTS
from .params import RobotParams, load_params

__all__ = ["BipedModel", "ImpactResult", "CHAIN_JOINTS", "ACTUATED_JOINTS",
           "ABS_FROM_REL", "REL_FROM_ABS", "RELABEL", "ACTUATED_RELABEL", "default_model",
           "generic_functions", "robot_vector", "N_ROBOT"]

#: phi = ABS_FROM_REL @ q (absolute link pitches from relative joint angles).
ABS_FROM_REL = np.tril(np.ones((5, 5)))
#: q = REL_FROM_ABS @ phi.
REL_FROM_ABS = np.linalg.inv(ABS_FROM_REL)
#: Leg relabelling at heel strike: q_new = RELABEL @ q_old (the new stance leg is the old
#: swing leg). In absolute pitches it is the reversal phi' = (phi5, phi4, phi3, phi2, phi1).
RELABEL = REL_FROM_ABS @ np.eye(5)[::-1] @ ABS_FROM_REL
#: The four actuated chain torques (or joint impulses) after a heel strike, for the same
#: physical motors: u_new = ACTUATED_RELABEL @ u_old (generalised forces map with RELABEL^-T;
#: with no ankle torque it is a signed permutation of the actuated joints).
ACTUATED_RELABEL = np.linalg.inv(RELABEL).T[1:, 1:]
#: Actuation matrix: u (4, actuated joints) -> generalised forces on q (5).
B_ACT = np.vstack([np.zeros((1, 4)), np.eye(4)])

#: Names of the points returned by :meth:`BipedModel.points` (columns, x and z rows).
POINT_NAMES = ("stance_foot", "stance_knee", "hip", "head", "swing_knee", "swing_foot")

#: The robot vector (the generic functions' last input), chain links 1..5 in each block:
#: lengths (m), masses (kg), inertias about the CoM (kg m^2), the CoM's distance from the
#: link's chain-parent joint (m: stance ankle, stance knee, hip, hip, swing knee), gravity;
#: then the reflected rotor inertia of the four actuated chain joints (kg m^2, ACTUATED_JOINTS
#: order: knee, hip, hip, knee).
R_LENGTH, R_MASS, R_INERTIA, R_COM = (slice(5 * k, 5 * k + 5) for k in range(4))
R_GRAVITY = 20
R_ROTOR = slice(21, 25)
N_ROBOT = 25


def robot_vector(params: RobotParams) -> np.ndarray:
    """The :data:`N_ROBOT` numbers of ``params`` (mismatch factors applied) in the layout of
    the generic functions' ``robot`` input. A link's CoM is given from its joint nearer the
    hip (:attr:`~.params.Link.com_from_hip_side_m`); the stance shank's and thigh's chain-parent
    joints are the other ends (ankle, knee)."""
    links = params.chain_links()
    r = np.zeros(N_ROBOT)
    r[R_LENGTH] = [lk.length_m for lk in links]
    r[R_MASS] = [lk.mass_kg for lk in links]
    r[R_INERTIA] = [lk.inertia_kgm2 for lk in links]
    from_hip = [lk.com_from_hip_side_m for lk in links]
    r[R_COM] = [links[0].length_m - from_hip[0], links[1].length_m - from_hip[1], from_hip[2],
                from_hip[3], from_hip[4]]
    r[R_GRAVITY] = params.gravity_mps2
    hip, knee = params.rotor_inertia_kgm2
    r[R_ROTOR] = [knee, hip, hip, knee]
    return r


def _e(angle):
    """Unit vector (x, z) of a link pitched by ``angle`` from straight up."""
    return ca.vertcat(ca.sin(angle), ca.cos(angle))


@dataclass(frozen=True)
class ImpactResult:
    """Outcome of a heel strike.

    q, qd            state after the impact, already relabelled (new stance leg), pinned.
    ground_impulse   impulse of the ground on the new stance foot [x, z] (N s).
    trailing_foot_velocity  velocity of the old stance foot just after the impact [x, z] (m/s);
                     a z-component >= 0 means it leaves (or rests on) the ground.
    qde_plus         extended velocity (7) just after the impact, before relabelling.
    """

    q: np.ndarray
    qd: np.ndarray
    ground_impulse: np.ndarray
    trailing_foot_velocity: np.ndarray
    qde_plus: np.ndarray


def _kinematics(qe, qde, qdde, r):
    """Points, link CoMs and their accelerations for extended coordinates (SX), robot ``r``.

    Returns (points 2x6, coms [5 x (2,)], com_acc [5 x (2,)], prox, phi, phid, phidd).
    """
    L, c = r[R_LENGTH], r[R_COM]
    p, pdd = qe[0:2], qdde[0:2]        # base velocity enters only through the Jacobians
    phi = ca.mtimes(ABS_FROM_REL, qe[2:7])
    phid = ca.mtimes(ABS_FROM_REL, qde[2:7])
    phidd = ca.mtimes(ABS_FROM_REL, qdde[2:7])
    # d/dt e(phi) = phid e'(phi); d2/dt2 e = phidd e' - phid^2 e, e' = (cos, -sin)
    e = [_e(phi[i]) for i in range(5)]
    ep = [ca.vertcat(ca.cos(phi[i]), -ca.sin(phi[i])) for i in range(5)]
    edd = [phidd[i] * ep[i] - phid[i] ** 2 * e[i] for i in range(5)]
    sign = (1, 1, 1, -1, -1)       # links 4, 5 hang down from the hip
    # joint points: ankle(=p), knee, hip, [torso tip], swing knee, swing foot
    joint = [p]
    joint_acc = [pdd]
    for i in (0, 1):
        joint.append(joint[-1] + L[i] * e[i])
        joint_acc.append(joint_acc[-1] + L[i] * edd[i])
    hip, hip_acc = joint[2], joint_acc[2]
    head = hip + L[2] * e[2]
    swing_knee = hip - L[3] * e[3]
    swing_knee_acc = hip_acc - L[3] * edd[3]
    swing_foot = swing_knee - L[4] * e[4]
    # proximal (chain-parent side) joint of each link and its acceleration
    prox = [joint[0], joint[1], hip, hip, swing_knee]
    prox_acc = [joint_acc[0], joint_acc[1], hip_acc, hip_acc, swing_knee_acc]
    coms = [prox[i] + sign[i] * c[i] * e[i] for i in range(5)]
    com_acc = [prox_acc[i] + sign[i] * c[i] * edd[i] for i in range(5)]
    points = ca.horzcat(p, joint[1], hip, head, swing_knee, swing_foot)
    return points, coms, com_acc, prox, phi, phid, phidd


def _inverse_dynamics_ext(qe, qde, qdde, r):
    """Generalised forces of the free chain (Newton-Euler, d'Alembert form), robot ``r``.

    tau_e[0:2]: the external force on the base point (the stance foot) = sum m (a - g);
    tau_e[2+i]: the torque across joint i = moment about that joint of the effective
    forces of the links beyond it, sum_j>=i (c_j - r_i) x m_j (a_j - g) + I_j phidd_j, plus
    for an actuated joint its motor's reflected rotor inertia times the joint's own
    acceleration (the rotor's kinetic energy of its spin relative to the stator, as
    Pinocchio's ``armature``: the gyroscopic coupling of a geared rotor is neglected).
    """
    m, inertia, g, rotor = r[R_MASS], r[R_INERTIA], r[R_GRAVITY], r[R_ROTOR]
    points, coms, com_acc, prox, phi, phid, phidd = _kinematics(qe, qde, qdde, r)
    eff = [m[j] * (com_acc[j] + ca.vertcat(0, g)) for j in range(5)]  # m (a - g_vec)

    def cross(a, f):
        return a[1] * f[0] - a[0] * f[1]  # (a x f)_y

    force = sum(eff)
    tau = []
    for i in range(5):
        tau.append(sum(cross(coms[j] - prox[i], eff[j]) + inertia[j] * phidd[j]
                       for j in range(i, 5)) + (rotor[i - 1] * qdde[2 + i] if i else 0))
    return ca.vertcat(force, *tau)


@functools.lru_cache(maxsize=1)
def generic_functions() -> dict[str, ca.Function]:
    """Every function of the model, for any robot: name -> :class:`casadi.Function` (SX) whose
    last input is ``robot`` (:func:`robot_vector`). Built once per process; the inputs and
    outputs otherwise as listed in :class:`BipedModel`."""
    fns: dict[str, ca.Function] = {}
    r = ca.SX.sym("robot", N_ROBOT)

    def add(name, inputs, outputs, names_in=None, names_out=None):
        args = [name, [*inputs, r], list(outputs)]
        if names_in is not None:
            args += [[*names_in, "robot"], list(names_out)]
        fns[name] = ca.Function(*args)
        return fns[name]

    qe, qde, qdde = ca.SX.sym("qe", 7), ca.SX.sym("qde", 7), ca.SX.sym("qdde", 7)
    m, inertia, g = r[R_MASS], r[R_INERTIA], r[R_GRAVITY]
    total_mass = ca.sum1(m)
    points, coms, _, _, phi, phid, _ = _kinematics(qe, qde, qdde, r)
    tau_e = _inverse_dynamics_ext(qe, qde, qdde, r)
    Me = ca.jacobian(tau_e, qdde)            # tau_e is linear in qdde
    Me = 0.5 * (Me + Me.T)
    com = sum(m[i] * coms[i] for i in range(5)) / total_mass
    com_vel_e = ca.mtimes(ca.jacobian(com, qe), qde)
    kinetic = 0.5 * ca.mtimes([qde.T, Me, qde])
    potential = sum(m[i] * g * coms[i][1] for i in range(5))

    # Angular momentum about a point P (about +y): sum (r-P) x m v + I phi'
    P = ca.SX.sym("P", 2)
    sigma = 0
    for i in range(5):
        d = coms[i] - P
        v = ca.mtimes(ca.jacobian(coms[i], qe), qde)
        sigma += m[i] * (d[1] * v[0] - d[0] * v[1]) + inertia[i] * phid[i]
    add("angular_momentum", [qe, qde, P], [sigma], ["qe", "qde", "point"], ["sigma"])
    add("mass_matrix_ext", [qe], [Me], ["qe"], ["M"])
    jac_swing_ext = ca.jacobian(points[:, 5], qe)
    add("swing_foot_jacobian_ext", [qe], [jac_swing_ext])
    add("points_ext", [qe], [points])

    # Pinned single-support model: p = 0, p' = 0, p'' = 0
    qs, qds, qdds = ca.SX.sym("q", 5), ca.SX.sym("qd", 5), ca.SX.sym("qdd", 5)
    us = ca.SX.sym("u", 4)
    zero2 = ca.SX.zeros(2, 1)

    def sub(expr):
        return ca.substitute([expr], [qe, qde, qdde],
                             [ca.vertcat(zero2, qs), ca.vertcat(zero2, qds),
                              ca.vertcat(zero2, qdds)])[0]

    tau_pin = sub(tau_e)
    M = sub(Me[2:, 2:])
    h = ca.substitute(tau_pin[2:], qdds, ca.SX.zeros(5, 1))
    add("mass_matrix", [qs], [M], ["q"], ["M"])
    add("bias", [qs, qds], [h], ["q", "qd"], ["h"])
    add("inverse_dynamics", [qs, qds, qdds], [tau_pin[2:]], ["q", "qd", "qdd"], ["tau"])
    add("ground_reaction", [qs, qds, qdds], [tau_pin[0:2]], ["q", "qd", "qdd"], ["force"])
    qdd_fd = ca.solve(M, ca.mtimes(B_ACT, us) - h)
    forward = add("forward_dynamics", [qs, qds, us], [qdd_fd], ["q", "qd", "u"], ["qdd"])
    add("points", [qs], [sub(points)], ["q"], ["P"])
    add("com", [qs], [sub(com)], ["q"], ["com"])
    add("com_velocity", [qs, qds], [sub(com_vel_e)])
    add("energy", [qs, qds], [ca.vertcat(sub(kinetic), sub(potential))], ["q", "qd"],
        ["energy"])
    # the angular momentum about the stance foot (the pinned chain's origin)
    add("stance_angular_momentum", [qs, qds],
        [ca.substitute(sub(sigma), P, ca.SX.zeros(2))], ["q", "qd"], ["sigma"])
    swing_pos = sub(points[:, 5])
    add("swing_foot_velocity", [qs, qds], [ca.mtimes(ca.jacobian(swing_pos, qs), qds)])
    add("torso_com_jacobian", [qs], [ca.jacobian(sub(coms[2]), qs)])

    # Heel-strike map (impulse-momentum, Eqs. 9-13 with the joint impulses of Eqs. 33-36):
    #   Me (qde+ - qde-) = E2^T Lambda + Be du,   E2 qde+ = 0 (new stance foot at rest)
    du = ca.SX.sym("du", 4)
    Me_pin = sub(Me)
    E2 = sub(jac_swing_ext)
    Be = ca.vertcat(ca.SX.zeros(2, 4), ca.DM(B_ACT))
    qde_minus = ca.vertcat(0, 0, qds)
    kkt = ca.blockcat([[Me_pin, -E2.T], [E2, ca.SX.zeros(2, 2)]])
    rhs = ca.vertcat(ca.mtimes(Me_pin, qde_minus) + ca.mtimes(Be, du), ca.SX.zeros(2, 1))
    sol = ca.solve(kkt, rhs)
    qde_plus = sol[0:7]
    lam = sol[7:9]
    q_plus = ca.mtimes(ca.DM(RELABEL), qs)
    qd_plus = ca.mtimes(ca.DM(RELABEL), qde_plus[2:7])
    add("impact_map", [qs, qds, du], [q_plus, qd_plus, lam, qde_plus[0:2], qde_plus],
        ["q", "qd", "du"],
        ["q_plus", "qd_plus", "ground_impulse", "trailing_foot_velocity", "qde_plus"])

    # Double impact: if the old stance foot would be driven into the ground, it takes a
    # normal (frictionless) inelastic impulse too, which stops its vertical motion
    # (E1: the base point's z row); its horizontal velocity is left as it is.
    E1 = ca.horzcat(ca.SX.zeros(1, 1), ca.SX.ones(1, 1), ca.SX.zeros(1, 5))
    kkt2 = ca.blockcat([[Me_pin, -E2.T, -E1.T], [E2, ca.SX.zeros(2, 3)],
                        [E1, ca.SX.zeros(1, 3)]])
    rhs2 = ca.vertcat(ca.mtimes(Me_pin, qde_minus) + ca.mtimes(Be, du), ca.SX.zeros(3, 1))
    sol2 = ca.solve(kkt2, rhs2)
    add("impact_map_double", [qs, qds, du],
        [q_plus, ca.mtimes(ca.DM(RELABEL), sol2[2:7]), sol2[7:9], sol2[9], sol2[0:7]],
        ["q", "qd", "du"],
        ["q_plus", "qd_plus", "ground_impulse", "trailing_normal_impulse", "qde_plus"])

    # The same equations solved the other way (the planner's Eqs. 14, 33-36): given the
    # state before the strike and the velocities after it (new labels, pinned at the new
    # stance foot), the impulses that produce them. Rows 0-1 give Lambda, rows 3-6 give du;
    # row 2 (the old stance ankle, passive) is a consistency condition, equivalent to the
    # conservation of angular momentum about the new stance foot: it must vanish.
    qd_new = ca.SX.sym("qd_plus", 5)
    v_trailing = ca.mtimes(ca.jacobian(swing_pos, qs), qds)   # expression in (q, qd)
    q_new = ca.mtimes(ca.DM(RELABEL), qs)
    v_trailing_new = ca.substitute([v_trailing], [qs, qds], [q_new, qd_new])[0]
    qde_plus_req = ca.vertcat(v_trailing_new, ca.mtimes(ca.DM(RELABEL), qd_new))
    gen_impulse = ca.mtimes(Me_pin, qde_plus_req - qde_minus)
    lam_req = gen_impulse[0:2]
    du_req = gen_impulse[3:7] - ca.mtimes(E2[:, 3:7].T, lam_req)
    consistency = gen_impulse[2] - ca.mtimes(E2[:, 2].T, lam_req)
    add("switch_impulses", [qs, qds, qd_new], [lam_req, du_req, consistency, v_trailing_new],
        ["q_minus", "qd_minus", "qd_plus"],
        ["ground_impulse", "du", "momentum_residual", "trailing_foot_velocity"])

    # One classical Runge-Kutta step of the pinned dynamics (torques held)
    dt = ca.SX.sym("dt")

    def f(qq, vv):
        return forward(qq, vv, us, r)

    k1q, k1v = qds, f(qs, qds)
    k2q, k2v = qds + 0.5 * dt * k1v, f(qs + 0.5 * dt * k1q, qds + 0.5 * dt * k1v)
    k3q, k3v = qds + 0.5 * dt * k2v, f(qs + 0.5 * dt * k2q, qds + 0.5 * dt * k2v)
    k4q, k4v = qds + dt * k3v, f(qs + dt * k3q, qds + dt * k3v)
    q_next = qs + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
    qd_next = qds + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    add("rk4_step", [qs, qds, us, dt], [q_next, qd_next], ["q", "qd", "u", "dt"],
        ["q_next", "qd_next"])
    return fns


def _bind(fn: ca.Function, robot: np.ndarray) -> ca.Function:
    """``fn`` (a generic function) with its last input ``robot`` fixed to these numbers: an
    SX function of the other inputs, with the same names."""
    n = fn.n_in() - 1
    syms = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(n)]
    outs = fn.call([*syms, ca.DM(robot)])
    return ca.Function(fn.name(), syms, outs, [fn.name_in(i) for i in range(n)],
                       [fn.name_out(i) for i in range(fn.n_out())])


class BipedModel:
    """CasADi functions of the five-link biped for one parameter set.

    Each attribute below is a :class:`casadi.Function` (SX), usable numerically or inside a
    symbolic expression, :func:`generic_functions` with this robot's numbers bound:

    ``points(q) -> P (2x6)``, ``com(q) -> c (2)``, ``com_velocity(q, qd)``,
    ``mass_matrix(q) (5x5)``, ``bias(q, qd) = h (5)``, ``inverse_dynamics(q, qd, qdd) (5)``,
    ``forward_dynamics(q, qd, u) -> qdd``, ``energy(q, qd) -> [kinetic, potential]``,
    ``ground_reaction(q, qd, qdd) -> F (2)`` (force of the ground on the stance foot),
    ``angular_momentum(qe, qde, point) (1)``, ``stance_angular_momentum(q, qd) (1)`` (about
    the stance foot), ``mass_matrix_ext(qe) (7x7)``,
    ``swing_foot_jacobian_ext(qe) (2x7)``, ``impact_map(q, qd, du) -> (q+, qd+, Lambda,
    v_trailing, qde+)``, ``switch_impulses(q-, qd-, qd+) -> (Lambda, du, residual,
    v_trailing)`` (the impact map solved for the impulses), ``rk4_step(q, qd, u, dt)``.

    ``robot`` is this model's :func:`robot_vector` (the generic functions' last input).
    """

    def __init__(self, params: RobotParams | None = None):
        self.params = params if params is not None else load_params()
        links = self.params.chain_links()
        self.lengths = np.array([lk.length_m for lk in links])
        self.masses = np.array([lk.mass_kg for lk in links])
        self.inertias = np.array([lk.inertia_kgm2 for lk in links])
        self.gravity = self.params.gravity_mps2
        self.total_mass = float(self.masses.sum())
        self.r_over_kt2 = np.array(self.params.r_over_kt2)
        self.effort_limit = self.params.effort_limit_nm
        self.velocity_limit = self.params.velocity_limit_radps
        self.robot = robot_vector(self.params)
        for name, fn in generic_functions().items():
            setattr(self, name, _bind(fn, self.robot))

    # ------------------------------------------------------------------ numeric helpers
    def impact(self, q, qd, du=None) -> ImpactResult:
        """Heel strike at state (q, qd) with joint impulses du (4, N m s; None = passive)."""
        du = np.zeros(4) if du is None else np.asarray(du, float)
        qp, qdp, lam, vtr, qdep = self.impact_map(np.asarray(q, float), np.asarray(qd, float), du)
        return ImpactResult(q=_vec(qp), qd=_vec(qdp), ground_impulse=_vec(lam),
                            trailing_foot_velocity=_vec(vtr), qde_plus=_vec(qdep))

    def total_energy(self, q, qd) -> float:
        """Kinetic plus potential energy (J) of the pinned chain."""
        return float(np.sum(_vec(self.energy(q, qd))))

    def point(self, q, name: str) -> np.ndarray:
        """One named point (POINT_NAMES) of the chain, (x, z) relative to the stance foot (m)."""
        return _vec(self.points(q)[:, POINT_NAMES.index(name)])


def _vec(x) -> np.ndarray:
    return np.asarray(x, dtype=float).reshape(-1)


@functools.lru_cache(maxsize=4)
def default_model() -> BipedModel:
    """The nominal model of Table 1 (built once per process)."""
    return BipedModel()
