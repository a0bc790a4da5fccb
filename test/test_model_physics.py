"""Physics of the model: energy conservation of the passive dynamics, the heel-strike map."""
import numpy as np
import pinocchio as pin
import pytest

from biped_planner.model import RELABEL, default_model
from biped_planner.model.joints import chain_to_physical
from biped_planner.model.urdf import shipped_urdf_path


def _energy_drift(dt, duration=2.0):
    """Max relative deviation of the total energy along a passive (u = 0) RK4 run."""
    m = default_model()
    q = np.array([0.15, -0.4, 0.3, -0.3, 0.5])
    qd = np.array([0.8, -1.0, 0.6, 1.2, -0.9])
    e0 = m.total_energy(q, qd)
    u = np.zeros(4)
    step = m.rk4_step
    worst = 0.0
    for _ in range(int(round(duration / dt))):
        q, qd = step(q, qd, u, dt)
        worst = max(worst, abs(m.total_energy(q, qd) - e0))
    q = np.asarray(q).ravel()
    return worst / abs(e0), q


def test_passive_dynamics_conserve_energy_at_fourth_order():
    drift, q_end = _energy_drift(2.5e-4)
    drift_half, _ = _energy_drift(1.25e-4)
    # the chain really moved (it falls through a large motion), so the test is not trivial
    assert np.max(np.abs(q_end - np.array([0.15, -0.4, 0.3, -0.3, 0.5]))) > 0.5
    assert drift < 2.1e-6                    # measured 6.95e-7 over 2 s at 0.25 ms
    ratio = drift / drift_half
    assert 11.0 < ratio < 22.0, f"energy drift ratio {ratio:.2f} for a halved step (4th order: ~16)"


def _pin_ext():
    root = pin.JointModelComposite(2)
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    model = pin.buildModelFromUrdf(str(shipped_urdf_path()), root)
    return model, model.createData()


def _random_prestrike_state(rng):
    """A configuration with the swing foot ahead on the ground level and a generic velocity."""
    while True:
        q = np.array([rng.uniform(0.05, 0.4), rng.uniform(-0.8, -0.05), rng.uniform(-0.3, 0.5),
                      rng.uniform(-0.9, -0.2), rng.uniform(0.05, 0.8)])
        if default_model().point(q, "swing_foot")[0] > 0.05:
            break
    return q, rng.uniform(-2, 2, 5)


@pytest.mark.parametrize("trial", range(10))
def test_impact_conserves_angular_momentum_about_new_stance_foot(trial, rng):
    m = default_model()
    q, qd = _random_prestrike_state(rng)
    du = rng.uniform(-1.0, 1.0, 4)
    res = m.impact(q, qd, du)
    foot = m.point(q, "swing_foot")
    qe = np.concatenate([[0.0, 0.0], q])
    sigma_minus = float(m.angular_momentum(qe, np.concatenate([[0.0, 0.0], qd]), foot))
    sigma_plus = float(m.angular_momentum(qe, res.qde_plus, foot))
    assert sigma_plus == pytest.approx(sigma_minus, abs=1e-12)
    # after relabelling, the same momentum about the new root (the new stance foot at the origin)
    sigma_new = float(m.angular_momentum(np.concatenate([[0.0, 0.0], res.q]),
                                         np.concatenate([[0.0, 0.0], res.qd]), [0.0, 0.0]))
    assert sigma_new == pytest.approx(sigma_minus, abs=1e-12)


def test_impact_obeys_impulse_momentum_equations_from_pinocchio(rng):
    m = default_model()
    model, data = _pin_ext()
    foot = model.getFrameId("swing_foot")
    for _ in range(10):
        q, qd = _random_prestrike_state(rng)
        du = rng.uniform(-1.0, 1.0, 4)
        res = m.impact(q, qd, du)
        qe = np.concatenate([[0.0, 0.0], q])
        M = pin.crba(model, data, qe)
        M = np.triu(M) + np.triu(M, 1).T
        pin.computeJointJacobians(model, data, qe)
        pin.framesForwardKinematics(model, data, qe)
        E2 = pin.getFrameJacobian(model, data, foot,
                                  pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[[0, 2], :]
        Be = np.vstack([np.zeros((3, 4)), np.eye(4)])
        dv = res.qde_plus - np.concatenate([[0.0, 0.0], qd])
        np.testing.assert_allclose(M @ dv, E2.T @ res.ground_impulse + Be @ du, atol=1e-11)
        # the new stance foot is at rest after the impact
        np.testing.assert_allclose(E2 @ res.qde_plus, 0.0, atol=1e-12)
        # the old stance foot (the extended base) moves with the reported velocity
        np.testing.assert_allclose(res.trailing_foot_velocity, res.qde_plus[:2], atol=0)


def test_passive_impact_dissipates_and_joint_impulses_superpose(rng):
    m = default_model()
    for _ in range(10):
        q, qd = _random_prestrike_state(rng)
        passive = m.impact(q, qd)
        ke_minus = (0.5 * np.concatenate([[0, 0], qd])
                    @ np.asarray(m.mass_matrix_ext(np.r_[0, 0, q])) @ np.concatenate([[0, 0], qd]))
        ke_plus = (0.5 * passive.qde_plus @ np.asarray(m.mass_matrix_ext(np.r_[0, 0, q]))
                   @ passive.qde_plus)
        assert ke_plus <= ke_minus + 1e-12
        a, b = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
        ra, rb, rab = m.impact(q, qd, a), m.impact(q, qd, b), m.impact(q, qd, a + b)
        np.testing.assert_allclose(rab.qde_plus - passive.qde_plus,
                                   (ra.qde_plus - passive.qde_plus)
                                   + (rb.qde_plus - passive.qde_plus),
                                   atol=1e-11)


def test_relabelling_keeps_physical_joints_continuous(rng):
    m = default_model()
    q, qd = _random_prestrike_state(rng)
    res = m.impact(q, qd)
    before = chain_to_physical(q, "left")
    after = chain_to_physical(res.q, "right")
    np.testing.assert_allclose(after, before, atol=1e-12)
    np.testing.assert_allclose(RELABEL @ RELABEL, np.eye(5), atol=0)
    # the new stance foot is where the old swing foot was; the old stance foot is the new swing foot
    np.testing.assert_allclose(m.point(res.q, "swing_foot"), -m.point(q, "swing_foot"), atol=1e-12)


def test_switch_impulses_invert_the_impact_map(rng):
    """Solving the impact equations for the impulses (planner side) inverts the plant's map."""
    m = default_model()
    for _ in range(10):
        q, qd = _random_prestrike_state(rng)
        du = rng.uniform(-1.0, 1.0, 4)
        res = m.impact(q, qd, du)
        lam, du_back, residual, v_trailing = m.switch_impulses(q, qd, res.qd)
        np.testing.assert_allclose(np.asarray(du_back).ravel(), du, atol=1e-10)
        np.testing.assert_allclose(np.asarray(lam).ravel(), res.ground_impulse, atol=1e-10)
        np.testing.assert_allclose(np.asarray(v_trailing).ravel(), res.trailing_foot_velocity,
                                   atol=1e-10)
        assert abs(float(residual)) < 1e-10
