"""Slotine–Li regressor (3.39) by polarization, and the properties (P2), (P3) of (3.32)."""

import numpy as np
import pytest

from coop_teleop_description import load_arm

pin = pytest.importorskip('pinocchio')
from coop_teleop_slave.dynamics import ArmDynamics, dynamic_parameters  # noqa: E402

ARMS = ['planar3', 'motoman_dia10_right', 'onedof']


def placed(name):
    return load_arm(name).placed([0.2, 0.1, 0.3], [0.2, -0.4, 0.3])


def independent_model(arm, gravity):
    model = pin.buildModelFromXML(arm.urdf())
    model.gravity.linear = np.asarray(gravity, float)
    return model, model.createData()


@pytest.mark.parametrize('name', ARMS)
def test_Y_a_equals_M_qddr_plus_C_qdr_plus_g(name):
    arm = placed(name)
    g = [0.3, -1.0, -9.81]
    dyn = ArmDynamics(arm, gravity=g)
    model, data = independent_model(arm, g)
    a = dynamic_parameters(arm)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, qd, qr, ar = (rng.normal(size=arm.n) for _ in range(4))
        Y = dyn.slotine_li_regressor(q, qd, qr, ar)
        assert Y.shape == (arm.n, 10 * arm.n)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, q, qd)
        gq = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(Y @ a, M @ ar + C @ qr + gq, atol=1e-11)
        # with q̇_r = q̇ it is plain inverse dynamics
        np.testing.assert_allclose(dyn.slotine_li_regressor(q, qd, qd, ar) @ a, pin.rnea(model, data, q, qd, ar),
                                   atol=1e-11)


def test_polarization_equals_the_column_by_column_baseline():
    arm = placed('motoman_dia10_right')
    dyn = ArmDynamics(arm)
    rng = np.random.default_rng(1)
    q, qd, qr, ar = (rng.normal(size=arm.n) for _ in range(4))
    a_before = dyn.parameters()
    Yc = dyn.slotine_li_regressor_columnwise(q, qd, qr, ar)
    np.testing.assert_allclose(dyn.parameters(), a_before)           # the baseline restores the model
    np.testing.assert_allclose(dyn.slotine_li_regressor(q, qd, qr, ar), Yc, atol=1e-9)


def test_true_parameters_match_the_link_inertias():
    """a_j = [m, m c, I about the joint-frame origin] (Pinocchio order xx, xy, yy, xz, yz, zz)."""
    arm = load_arm('motoman_dia10_left')
    a = dynamic_parameters(arm)
    for i, (j, link) in enumerate(zip(arm.joints, arm.links)):
        T = j.fixed_transform()
        c = T[:3, :3] @ link.com + T[:3, 3]
        Ic = T[:3, :3] @ link.inertia @ T[:3, :3].T
        Io = Ic + link.mass * (c @ c * np.eye(3) - np.outer(c, c))
        expect = [link.mass, *(link.mass * c), Io[0, 0], Io[0, 1], Io[1, 1], Io[0, 2], Io[1, 2], Io[2, 2]]
        np.testing.assert_allclose(a[10 * i:10 * i + 10], expect, atol=1e-12)
    # scaling the masses and inertias scales a
    np.testing.assert_allclose(dynamic_parameters(arm.scaled(1.0, 1.1)), 1.1 * a, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize('name', ['planar3', 'motoman_dia10_right'])
def test_skew_symmetry_P3_and_positive_mass_matrix_P2(name):
    arm = placed(name)
    dyn = ArmDynamics(arm)
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(5):
        q, qd, xi = (rng.normal(size=arm.n) for _ in range(3))
        M = dyn.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, atol=0)
        assert np.linalg.eigvalsh(M).min() > 0
        Mdot = (dyn.mass_matrix(q + h * qd) - dyn.mass_matrix(q - h * qd)) / (2 * h)
        C = dyn.coriolis_matrix(q, qd)
        N = Mdot - 2 * C
        assert abs(xi @ N @ xi) < 1e-7 * (1 + np.abs(Mdot).max())
        np.testing.assert_allclose(N + N.T, 0, atol=1e-7)
        np.testing.assert_allclose(dyn.mass_matrix_derivative(q, qd), Mdot, atol=1e-7)


def test_gravity_configurable_and_absent_for_the_horizontal_planar_arm():
    planar = load_arm('planar3')
    q = np.array([0.4, -0.7, 1.2])
    np.testing.assert_allclose(ArmDynamics(planar).gravity_torque(q), 0, atol=1e-12)
    moto = load_arm('motoman_dia10_right')
    qm = np.linspace(-0.5, 0.7, 8)
    assert np.abs(ArmDynamics(moto).gravity_torque(qm)).max() > 1.0
    np.testing.assert_allclose(ArmDynamics(moto, gravity=(0, 0, 0)).gravity_torque(qm), 0, atol=1e-12)
    with pytest.raises(ValueError):
        ArmDynamics(moto, gravity=(0, 0))


def test_wrong_shapes_raise_value_errors():
    dyn = ArmDynamics(load_arm('planar3'))
    z = np.zeros(3)
    with pytest.raises(ValueError, match='qdot_r'):
        dyn.slotine_li_regressor(z, z, np.zeros(2), z)
    with pytest.raises(ValueError, match='q '):
        dyn.mass_matrix(np.zeros(4))
    with pytest.raises(ValueError):
        dyn.set_parameters(np.zeros(29))
