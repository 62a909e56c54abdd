"""Tests of the grasped deformable object model, thesis eqs. (3.1)-(3.7)."""

import numpy as np
import pytest

from coop_teleop_sim.object_model import GraspObject


def two_finger(k=500.0, kt=None, m=0.5, half=0.1, p_o=(0.0, 0.5, 0.0)):
    """Object of length 2*half grasped from -x (arm 0, normal +x) and +x (arm 1, normal -x)."""
    return GraspObject(mass=m, stiffness=k, tangential_stiffness=kt,
                       contact_offsets=[[-half, 0, 0], [half, 0, 0]],
                       normals=[[1, 0, 0], [-1, 0, 0]], position=p_o)


def test_contact_points_and_deformation_eqs_3_1_to_3_3():
    obj = two_finger()
    np.testing.assert_allclose(obj.contact_points(), [[-0.1, 0.5, 0], [0.1, 0.5, 0]])
    p_ee = np.array([[-0.09, 0.51, 0.0], [0.12, 0.5, 0.0]])
    np.testing.assert_allclose(obj.deformations(p_ee), [[0.01, 0.01, 0], [0.02, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(obj.normal_deformations(p_ee), [0.01, -0.02], atol=1e-15)
    assert list(obj.in_contact(p_ee)) == [True, False]


def test_squeezing_pushes_object_inward_and_isotropic_force_is_k_delta():
    obj = two_finger(k=500.0)
    p_ee = np.array([[-0.09, 0.5, 0.0], [0.095, 0.5, 0.0]])   # 10 mm and 5 mm squeeze
    f = obj.contact_forces(p_ee)
    np.testing.assert_allclose(f, [[5.0, 0, 0], [-2.5, 0, 0]], atol=1e-12)
    assert not obj.released.any()
    # isotropic default: f = K δ with K = k I, also tangentially
    p_ee[0, 1] += 0.004
    np.testing.assert_allclose(obj.contact_forces(p_ee)[0], 500.0 * np.array([0.01, 0.004, 0]))


@pytest.mark.parametrize('kt', [None, 50.0, 0.0])
def test_force_is_gradient_of_potential_finite_differences_eq_3_4(kt):
    rng = np.random.default_rng(1)
    r = rng.normal(size=(3, 3)) * 0.1
    d = rng.normal(size=(3, 3))
    obj = GraspObject(mass=1.0, stiffness=300.0, tangential_stiffness=kt, contact_offsets=r,
                      normals=d, position=[0.1, 0.2, 0.3])
    dn = obj.d
    p_ee = obj.contact_points() + 0.01 * dn + 0.003 * rng.normal(size=(3, 3))
    assert obj.in_contact(p_ee).all()
    f = obj.contact_forces(p_ee)
    h = 1e-6
    for i in range(3):
        for a in range(3):
            dp = np.zeros((3, 3))
            dp[i, a] = h
            fd = (obj.potential_energy(p_ee + dp) - obj.potential_energy(p_ee - dp)) / (2 * h)
            assert fd == pytest.approx(f[i, a], rel=1e-6, abs=1e-9)
    # moving the object instead: -∂ΣP/∂p_o = Σ f_i (what drives (3.7))
    grad_o = np.zeros(3)
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        obj.reset(obj.p + e)
        up = obj.potential_energy(p_ee)
        obj.reset(obj.p - 2 * e)
        dn_ = obj.potential_energy(p_ee)
        obj.reset(obj.p + e)
        grad_o[a] = (up - dn_) / (2 * h)
    np.testing.assert_allclose(-grad_o, f.sum(axis=0), rtol=1e-6, atol=1e-9)
    # potential is positive definite in contact (3.5)-(3.6) and K is the Hessian
    assert (obj.potentials(p_ee) > 0).all()
    for Ki, di in zip(obj.K, dn):
        np.testing.assert_allclose(Ki @ di, 300.0 * di, atol=1e-12)


def test_released_contacts_exert_no_force_and_store_no_energy():
    obj = two_finger()
    p_ee = np.array([[-0.09, 0.5, 0.0], [0.11, 0.5, 0.0]])    # arm 1 pulled away
    f = obj.contact_forces(p_ee)
    assert list(obj.released) == [False, True]
    np.testing.assert_array_equal(f[1], 0.0)
    assert obj.potentials(p_ee)[1] == 0.0
    # exactly at the surface counts as released too (δ·d <= 0)
    p_ee[1, 0] = 0.1
    f = obj.contact_forces(p_ee)
    assert obj.released[1] and np.all(f[1] == 0.0)
    # re-contact: current flag clears, the latched record stays
    p_ee[1, 0] = 0.099
    f = obj.contact_forces(p_ee)
    assert not obj.released[1] and obj.ever_released[1]
    assert f[1, 0] == pytest.approx(-0.5)
    # record=False leaves the record alone
    obj.contact_forces(np.array([[-0.2, 0.5, 0], [0.2, 0.5, 0]]), record=False)
    assert not obj.released.any()


def test_momentum_balance_eq_3_7_semi_implicit_euler():
    obj = two_finger(m=0.7)
    dt, g = 1e-3, np.array([0.0, 0.0, -9.81])
    p_ee = np.array([[-0.09, 0.5, 0.0], [0.097, 0.5, 0.0]])
    impulse = np.zeros(3)
    p_prev, v_prev = obj.position, obj.velocity
    for k in range(500):
        p_ee[:, 1] += 1e-5                                   # end-effectors drag it along y
        f = obj.contact_forces(p_ee)
        obj.step(dt, f, g)
        impulse += dt * (f.sum(axis=0) + obj.mass * g)
        # the scheme: v+ = v + dt a, p+ = p + dt v+
        np.testing.assert_allclose(obj.v, v_prev + dt * (f.sum(axis=0) / obj.mass + g), atol=1e-15)
        np.testing.assert_allclose(obj.p, p_prev + dt * obj.v, atol=1e-15)
        p_prev, v_prev = obj.position, obj.velocity
    np.testing.assert_allclose(obj.momentum(), impulse, atol=1e-12)
    assert impulse[1] > 0                                    # dragged along +y by the fingers


def test_two_point_mass_fingers_squeezing_conserve_momentum_and_balance_energy():
    """Fingers feel -f_i (3.32), object feels +f_i (3.7): with a zero-sum external squeeze
    the total momentum is constant, and energy changes only by the squeeze's work."""
    obj = two_finger(k=500.0, m=0.5)
    m_f, dt = 0.2, 1e-4
    x = np.array([[-0.09, 0.5, 0.0], [0.09, 0.5, 0.0]])    # 10 mm squeeze each side
    v = np.array([[0.05, 0.01, 0.0], [0.02, -0.01, 0.0]])
    f_ext = np.array([[6.0, 0, 0], [-6.0, 0, 0]])          # holds the grasp closed
    P0 = obj.momentum() + m_f * v.sum(axis=0)
    E0 = obj.kinetic_energy() + 0.5 * m_f * np.sum(v * v) + obj.potential_energy(x)
    work = 0.0
    for _ in range(3000):
        f = obj.contact_forces(x)
        v = v + dt * (f_ext - f) / m_f
        x_new = x + dt * v
        work += float(np.sum(f_ext * (x_new - x)))
        x = x_new
        obj.step(dt, f)
        assert not obj.released.any()
    np.testing.assert_allclose(obj.momentum() + m_f * v.sum(axis=0), P0, atol=1e-12)
    E1 = obj.kinetic_energy() + 0.5 * m_f * np.sum(v * v) + obj.potential_energy(x)
    assert E1 - E0 == pytest.approx(work, abs=1e-3 * E0)   # measured 1.4e-4 E0


def test_release_with_tangential_deformation_drops_the_potential():
    """Documented discontinuity: at δ·d = 0 the tangential energy ½ k_t |δ_t|² vanishes."""
    obj = two_finger(k=500.0)
    p_ee = np.array([[-0.1 + 1e-9, 0.51, 0.0], [0.09, 0.5, 0.0]])
    before = obj.potentials(p_ee)[0]
    assert before == pytest.approx(0.5 * 500.0 * 0.01**2, rel=1e-5)
    p_ee[0, 0] -= 2e-9
    assert obj.potentials(p_ee)[0] == 0.0


@pytest.mark.parametrize('kwargs', [
    dict(mass=0), dict(mass=-1), dict(stiffness=0), dict(stiffness=-5),
    dict(tangential_stiffness=-1), dict(normals=[[0, 0, 0], [1, 0, 0]]),
    dict(normals=[[1, 0, 0]]), dict(contact_offsets=[[0, 0]]), dict(position=[0, 0]),
    dict(position=[0, np.nan, 0]), dict(velocity=[np.inf, 0, 0]), dict(mass=float('nan'))])
def test_bad_arguments_raise(kwargs):
    args = dict(mass=1.0, stiffness=100.0, contact_offsets=[[-0.1, 0, 0], [0.1, 0, 0]],
                normals=[[1, 0, 0], [-1, 0, 0]], position=[0, 0, 0])
    args.update(kwargs)
    with pytest.raises(ValueError):
        GraspObject(**args)


def test_bad_step_and_query_arguments_raise_and_leave_state():
    obj = two_finger()
    p0 = obj.position
    with pytest.raises(ValueError):
        obj.contact_forces(np.zeros((3, 3)))
    with pytest.raises(ValueError):
        obj.step(1e-3, [[np.nan, 0, 0], [0, 0, 0]])
    with pytest.raises(ValueError):
        obj.step(-1e-3, np.zeros((2, 3)))
    with pytest.raises(ValueError):
        obj.step(1e-3, np.zeros((2, 3)), gravity=[0, 0])
    np.testing.assert_array_equal(obj.position, p0)
    np.testing.assert_array_equal(obj.velocity, 0.0)


def test_grasping_constructor_sets_the_preload():
    p_ee = np.array([[-0.1, 0.5, 0.0], [0.12, 0.5, 0.0]])
    obj = GraspObject.grasping(p_ee, [[2, 0, 0], [-1, 0, 0]], mass=0.4, stiffness=500.0,
                               squeeze=[0.01, 0.004])
    np.testing.assert_allclose(obj.position, [0.01, 0.5, 0.0])         # centroid
    np.testing.assert_allclose(obj.deformations(p_ee), [[0.01, 0, 0], [-0.004, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(obj.contact_forces(p_ee), [[5.0, 0, 0], [-2.0, 0, 0]], atol=1e-12)
    with pytest.raises(ValueError):
        GraspObject.grasping(p_ee, [[1, 0, 0]], mass=1.0, stiffness=1.0)
