"""Z, W, F regressors and Jacobians (3.8), (3.9), (3.34), (4.32)-(4.35)."""

import numpy as np
import pytest

from coop_teleop_description import load_arm
from coop_teleop_slave.kinematics import ArmKinematics, parse_task_axes

pin = pytest.importorskip('pinocchio')

ARMS = ['planar3', 'motoman_dia10_right', 'motoman_dia10_left']


def arm_at_some_base(name):
    return load_arm(name).placed([0.3, -0.5, 0.8], [0.4, -0.3, 1.1])


def fd_jacobian(arm, q, h=1e-6):
    return np.array([(arm.ee_position(q + h * e) - arm.ee_position(q - h * e)) / (2 * h)
                     for e in np.eye(arm.n)]).T


@pytest.mark.parametrize('name', ARMS)
def test_Z_b_W_b_F_b_reproduce_p_J_qdot_JT_f(name):
    arm = arm_at_some_base(name)
    kin = ArmKinematics(arm)
    b = arm.kinematic_parameters()
    model = pin.buildModelFromXML(arm.urdf())
    data = model.createData()
    fid = model.getFrameId(arm.ee_link_name)
    rng = np.random.default_rng(42)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, arm.n)
        qd = rng.normal(size=arm.n)
        f = rng.normal(size=3) * 10
        t = kin.terms(q, qd)
        J_pin = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        pin.framesForwardKinematics(model, data, q)
        p_pin = data.oMf[fid].translation
        np.testing.assert_allclose(t.Z @ b + t.p_known, p_pin, atol=1e-12)          # (3.8)
        np.testing.assert_allclose(t.p_known, arm.base[:3, 3], atol=1e-15)         # revolute: only the base
        np.testing.assert_allclose(t.jacobian(b), J_pin, atol=1e-12)
        np.testing.assert_allclose(t.W() @ b, J_pin @ qd, atol=1e-12)               # (3.9)
        np.testing.assert_allclose(t.F(f) @ b, J_pin.T @ f, atol=1e-12)             # (3.34)
        np.testing.assert_allclose(kin.regressor_W(q, qd), t.W(), atol=0)
        np.testing.assert_allclose(kin.regressor_F(q, f), t.F(f), atol=0)


@pytest.mark.parametrize('name', ARMS + ['onedof'])
def test_jacobian_matches_central_finite_differences_and_linear_in_b(name):
    arm = arm_at_some_base(name)
    kin = ArmKinematics(arm)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-2, 2, arm.n)
        np.testing.assert_allclose(kin.jacobian(q), fd_jacobian(arm, q), atol=1e-8)
        # other link lengths: same regressors, other b
        if kin.l:
            b2 = arm.kinematic_parameters() * rng.uniform(0.5, 1.5, kin.l)
            arm2 = arm.with_kinematic_parameters(b2)
            np.testing.assert_allclose(kin.position(q, b2), arm2.ee_position(q), atol=1e-12)
            np.testing.assert_allclose(kin.jacobian(q, b2), fd_jacobian(arm2, q), atol=1e-8)


@pytest.mark.parametrize('name', ARMS + ['onedof'])
def test_jacobian_derivative_matches_finite_differences_along_qdot(name):
    arm = arm_at_some_base(name)
    kin = ArmKinematics(arm)
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, arm.n), rng.normal(size=arm.n)
        fd = (kin.jacobian(q + h * qd) - kin.jacobian(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(kin.jacobian_derivative(q, qd), fd, atol=1e-7)


def test_D_tensor_is_dZ_dq():
    arm = arm_at_some_base('motoman_dia10_right')
    kin = ArmKinematics(arm)
    q = np.linspace(-1, 1, arm.n)
    h = 1e-6
    D = kin.terms(q).D
    for j in range(arm.n):
        e = np.zeros(arm.n)
        e[j] = h
        np.testing.assert_allclose(D[:, j, :], (kin.regressor_Z(q + e) - kin.regressor_Z(q - e)) / (2 * h), atol=1e-8)


def test_planar_regressors_are_4_32_to_4_35_literally():
    arm = load_arm('planar3').placed([0.25, -0.1, 0.0], [0, 0, 0])
    kin = ArmKinematics(arm, task_axes=[0, 1])
    b1, b2, b3 = 0.39, 0.33, 0.21
    B = np.array([0.25, -0.1])
    rng = np.random.default_rng(9)
    for _ in range(20):
        q1, q2, q3 = q = rng.uniform(-np.pi, np.pi, 3)
        qd = rng.normal(size=3)
        c1, s1 = np.cos(q1), np.sin(q1)
        c12, s12 = np.cos(q1 + q2), np.sin(q1 + q2)
        c123, s123 = np.cos(q1 + q2 + q3), np.sin(q1 + q2 + q3)
        Z = np.array([[c1, c12, c123], [s1, s12, s123]])                                        # (4.34)
        d1, d12, d123 = qd[0], qd[0] + qd[1], qd.sum()
        W = np.array([[-s1 * d1, -s12 * d12, -s123 * d123], [c1 * d1, c12 * d12, c123 * d123]])  # (4.35)
        J = np.array([[-b1 * s1 - b2 * s12 - b3 * s123, -b2 * s12 - b3 * s123, -b3 * s123],
                      [b1 * c1 + b2 * c12 + b3 * c123, b2 * c12 + b3 * c123, b3 * c123]])      # (4.33)
        p = np.array([b1 * c1 + b2 * c12 + b3 * c123, b1 * s1 + b2 * s12 + b3 * s123]) + B      # (4.32)
        t = kin.terms(q, qd)
        np.testing.assert_allclose(t.Z, Z, atol=1e-14)
        np.testing.assert_allclose(t.W(), W, atol=1e-14)
        np.testing.assert_allclose(t.jacobian([b1, b2, b3]), J, atol=1e-14)
        np.testing.assert_allclose(t.position([b1, b2, b3]), p, atol=1e-14)


def test_task_axes_select_rows_and_planar_z_row_is_zero():
    arm = load_arm('planar3')
    k3 = ArmKinematics(arm)
    k2 = ArmKinematics(arm, 'xy')
    q, qd, f = np.array([0.3, 0.5, -0.4]), np.array([0.1, -0.2, 0.3]), np.array([1.0, -2.0, 5.0])
    J3 = k3.jacobian(q)
    np.testing.assert_allclose(J3[2], 0, atol=1e-15)
    assert abs(np.linalg.det(J3 @ J3.T)) < 1e-15            # singular in 3-D, hence the task axes
    np.testing.assert_allclose(k2.jacobian(q), J3[:2])
    np.testing.assert_allclose(k2.regressor_Z(q), k3.regressor_Z(q)[:2])
    np.testing.assert_allclose(k2.regressor_W(q, qd), k3.regressor_W(q, qd)[:2])
    # F accepts world 3-vectors or task 2-vectors (z force does no work on a planar arm)
    np.testing.assert_allclose(k2.regressor_F(q, f), k3.regressor_F(q, f), atol=1e-15)
    np.testing.assert_allclose(k2.regressor_F(q, f[:2]), k3.regressor_F(q, f), atol=1e-15)
    assert parse_task_axes(None) == (0, 1, 2) and parse_task_axes('xz') == (0, 2)
    for bad in ([0, 0], [3], 'w', []):
        with pytest.raises(ValueError):
            parse_task_axes(bad)


def test_prismatic_arm_has_known_offset_and_empty_b():
    arm = load_arm('onedof').placed([0.1, 0.2, 0.3], [0, np.pi / 2, 0])
    kin = ArmKinematics(arm)
    t = kin.terms([0.4], [2.0])
    assert t.Z.shape == (3, 0) and kin.l == 0
    np.testing.assert_allclose(t.p_known, [0.5, 0.2, 0.3], atol=1e-15)
    np.testing.assert_allclose(t.jacobian(np.zeros(0)), [[1.0], [0.0], [0.0]], atol=1e-15)


def test_wrong_shapes_raise():
    kin = ArmKinematics(load_arm('planar3'))
    with pytest.raises(ValueError):
        kin.terms([0.1, 0.2])
    with pytest.raises(ValueError):
        kin.terms([0.1, 0.2, 0.3], qdot=[1.0])
    with pytest.raises(ValueError):
        kin.position([0.1, 0.2, 0.3], b=[1.0, 2.0])
    with pytest.raises(ValueError):
        kin.regressor_F([0.1, 0.2, 0.3], [1.0, 2.0, 3.0, 4.0])


# ---------------------------------------------------------------------------- random DH tables
hypothesis = pytest.importorskip('hypothesis')
from hypothesis import given, settings, strategies as st  # noqa: E402

from coop_teleop_description import ArmDescription, DHJoint, LinkInertia  # noqa: E402

_len = st.one_of(st.just(0.0), st.floats(-0.8, 0.8, allow_nan=False).filter(lambda x: abs(x) > 1e-3))
_ang = st.floats(-np.pi, np.pi, allow_nan=False)
_row = st.tuples(_len, _len, _ang, _ang, st.sampled_from(['revolute', 'revolute', 'prismatic']))


@settings(max_examples=40, deadline=None)
@given(rows=st.lists(_row, min_size=1, max_size=7), base=st.tuples(*[st.floats(-1, 1)] * 6),
       seed=st.integers(0, 2 ** 31 - 1))
def test_regressor_identities_hold_for_random_dh_tables(rows, base, seed):
    joints = tuple(DHJoint(d, a, al, th, kind) for d, a, al, th, kind in rows)
    links = tuple(LinkInertia(1.0, np.zeros(3), np.eye(3) * 1e-2) for _ in rows)
    arm = ArmDescription('random', joints, links).placed(base[:3], base[3:])
    kin = ArmKinematics(arm)
    b = arm.kinematic_parameters()
    rng = np.random.default_rng(seed)
    q, qd, f = rng.uniform(-2, 2, arm.n), rng.normal(size=arm.n), rng.normal(size=3)
    t = kin.terms(q, qd)
    model = pin.buildModelFromXML(arm.urdf())
    data = model.createData()
    fid = model.getFrameId(arm.ee_link_name)
    # (Pinocchio returns a 6 x 1 Jacobian as a vector)
    J_pin = np.reshape(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED), (6, arm.n))[:3]
    np.testing.assert_allclose(t.position(b), arm.ee_position(q), atol=1e-12)
    np.testing.assert_allclose(t.jacobian(b), J_pin, atol=1e-12)
    np.testing.assert_allclose(t.W() @ b + t.J_known @ qd, J_pin @ qd, atol=1e-12)
    np.testing.assert_allclose(t.F(f) @ b + t.J_known.T @ f, J_pin.T @ f, atol=1e-12)
