"""Tests of the PyBullet arms plant against the Pinocchio reference plant and the DH chain."""

import numpy as np
import pinocchio as pin
import pybullet as p
import pytest

from coop_teleop_description import load_arm
from coop_teleop_sim.object_model import GraspObject
from coop_teleop_sim.pybullet_plant import PyBulletArmsPlant
from coop_teleop_sim.rigid_plant import RigidArmsPlant

DT = 1e-3
Q0 = [np.array([1.2, -0.8, -0.4]), np.array([-1.2, 0.8, 0.4])]
ZERO = [np.zeros(3), np.zeros(3)]


def two_arms(rpy=(0.0, 0.0, 0.0)):
    """Two planar3 arms facing each other (thesis 4.2.2); ``rpy`` tilts the whole set-up."""
    base = load_arm('planar3')
    R = np.array(pin.rpy.rpyToMatrix(*rpy))
    right = base.placed(R @ [-0.3, 0, 0], rpy, name='right')
    left = base.placed(R @ [0.3, 0, 0], pin.rpy.matrixToRpy(R @ pin.rpy.rpyToMatrix(0, 0, np.pi)),
                       name='left')
    return [right, left]


def grasp_for(arms, q0, squeeze=0.01, k=500.0, m=0.5):
    p_ee = np.array([a.ee_position(q) for a, q in zip(arms, q0)])
    d = p_ee[1] - p_ee[0]
    return GraspObject.grasping(p_ee, [d, -d], mass=m, stiffness=k, squeeze=squeeze)


def hold_torques(plant_ref, models, s, k):
    """PD hold of Q0 + gravity and contact compensation + a sinusoidal push (same for both plants)."""
    tau = []
    for i, (model, data) in enumerate(models):
        g = pin.computeGeneralizedGravity(model, data, s.q[i])
        J = plant_ref.jacobian(i, s.q[i])
        tau.append(-40.0 * (s.q[i] - Q0[i]) - 1.0 * s.dq[i] + g + J.T @ s.f_true[i]
                   + 0.5 * np.sin(6.0 * k * DT) * np.array([1.0, -0.5, 0.3]))
    return tau


def pin_models(arms, gravity):
    out = []
    for a in arms:
        m = pin.buildModelFromXML(a.urdf())
        m.gravity.linear = np.asarray(gravity, dtype=float)
        out.append((m, m.createData()))
    return out


def test_urdf_fk_in_pybullet_matches_description_dh_fk():
    """Measured 3e-8 m: PyBullet keeps some URDF numbers in single precision."""
    arms = two_arms(rpy=(0.3, -0.2, 0.5))
    rng = np.random.default_rng(0)
    with PyBulletArmsPlant(arms, None, DT) as plant:
        for _ in range(10):
            q = [rng.uniform(-3, 3, 3) for _ in arms]
            s = plant.reset(q)
            for i, arm in enumerate(arms):
                np.testing.assert_allclose(s.q[i], q[i], atol=1e-12)
                np.testing.assert_allclose(s.p_ee[i], arm.ee_position(q[i]), atol=1e-7)


@pytest.mark.parametrize('gravity', [(0, 0, 0), (0, 0, -9.81)])
def test_zero_torque_free_arms_keep_still_in_the_horizontal_plane(gravity):
    """Joint axes vertical: no gravity torque, and PyBullet adds no damping or drift."""
    with PyBulletArmsPlant(two_arms(), None, DT, gravity=gravity) as plant:
        plant.reset(Q0)
        for _ in range(300):
            s = plant.step(ZERO)
    for i in range(2):
        np.testing.assert_allclose(s.q[i], Q0[i], atol=1e-12)
        np.testing.assert_allclose(s.dq[i], 0.0, atol=1e-12)


def test_free_fall_in_vertical_plane_matches_pinocchio_aba():
    """Zero torque under gravity for 0.3 s: the arms swing 1.4 rad; PyBullet and the
    Pinocchio ABA plant (same semi-implicit Euler) agree to 4e-16 rad (tolerance 1e-10)."""
    arms = two_arms(rpy=(np.pi / 2, 0, 0))
    rigid = RigidArmsPlant(arms, None, DT, gravity=(0, 0, -9.81))
    with PyBulletArmsPlant(arms, None, DT, gravity=(0, 0, -9.81)) as bullet:
        rigid.reset(Q0)
        bullet.reset(Q0)
        for _ in range(300):
            a, b = rigid.step(ZERO), bullet.step(ZERO)
            for i in range(2):
                np.testing.assert_allclose(b.q[i], a.q[i], atol=1e-10)
                np.testing.assert_allclose(b.dq[i], a.dq[i], atol=1e-9)
    assert np.abs(a.q[0] - Q0[0]).max() > 0.5


def test_free_velocity_without_gravity_matches_pinocchio():
    arms = two_arms()
    dq0 = [np.array([1.0, -2.0, 3.0]), np.array([-0.5, 0.5, 1.5])]
    rigid = RigidArmsPlant(arms, None, DT, gravity=(0, 0, 0))
    with PyBulletArmsPlant(arms, None, DT, gravity=(0, 0, 0)) as bullet:
        rigid.reset(Q0, dq0)
        bullet.reset(Q0, dq0)
        for _ in range(300):
            a, b = rigid.step(ZERO), bullet.step(ZERO)
        for i in range(2):
            np.testing.assert_allclose(b.q[i], a.q[i], atol=1e-10)
            np.testing.assert_allclose(b.dq[i], a.dq[i], atol=1e-9)
        e = bullet.energy()
        assert e.arm_kinetic == pytest.approx(e.initial, rel=2e-3)     # no hidden damping


@pytest.mark.parametrize('gravity', [(0, 0, 0), (0, 0, -9.81)])
def test_pybullet_and_rigid_plant_agree_with_object_and_torques(gravity):
    """0.5 s of squeezing and pushing with the grasped object (vertical plane).

    Measured max deviation: 5e-8 rad in q, 1e-5 N in f, 5e-9 m in p_o (the ~1e-8 m
    single-precision FK offset of PyBullet's URDF import times k = 500 N/m).
    Tolerances: 1e-6 rad, 1e-4 N, 1e-7 m.
    """
    arms = two_arms(rpy=(np.pi / 2, 0, 0))
    rigid = RigidArmsPlant(arms, grasp_for(arms, Q0), DT, gravity=gravity)
    models = pin_models(arms, gravity)
    with PyBulletArmsPlant(arms, grasp_for(arms, Q0), DT, gravity=gravity) as bullet:
        a, b = rigid.reset(Q0), bullet.reset(Q0)
        for k in range(500):
            tau = hold_torques(rigid, models, a, k)
            a, b = rigid.step(tau), bullet.step(tau)
            assert a.released == b.released == [False, False]
            for i in range(2):
                np.testing.assert_allclose(b.q[i], a.q[i], atol=1e-6)
                np.testing.assert_allclose(b.f_true[i], a.f_true[i], atol=1e-4)
                np.testing.assert_allclose(b.deformation[i], a.deformation[i], atol=1e-7)
            np.testing.assert_allclose(b.p_o, a.p_o, atol=1e-7)
            np.testing.assert_allclose(b.v_o, a.v_o, atol=1e-6)
        assert np.linalg.norm(a.f_true[0]) > 4.0
        # the object keeps its orientation (3.2)
        _, orn = p.getBasePositionAndOrientation(bullet.object_body_id,
                                                 physicsClientId=bullet.physics_client)
        np.testing.assert_allclose(orn, [0, 0, 0, 1], atol=1e-12)
        # energy balance in PyBullet too (tolerance as for the rigid plant)
        assert abs(bullet.energy().residual) < 5e-4


def test_force_noise_is_seeded_and_reproducible():
    def run(seed):
        arms = two_arms()
        with PyBulletArmsPlant(arms, grasp_for(arms, Q0), DT, gravity=(0, 0, 0),
                               force_noise_std=0.1, seed=seed) as plant:
            plant.reset(Q0)
            return np.array([np.concatenate(s.f_meas + s.f_true + s.q)
                             for s in (plant.step(ZERO) for _ in range(100))])

    a, b, c = run(1), run(1), run(2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, :6], c[:, :6])
    np.testing.assert_array_equal(a[:, 6:], c[:, 6:])
    assert np.std(a[:, :6] - a[:, 6:12]) == pytest.approx(0.1, rel=0.2)


def test_render_returns_an_rgb_snapshot():
    arms = two_arms()
    with PyBulletArmsPlant(arms, grasp_for(arms, Q0), DT) as plant:
        plant.reset(Q0)
        img = plant.render(96, 64)
        assert img.shape == (64, 96, 3) and img.dtype == np.uint8
        assert img.std() > 5.0                              # something was drawn
        plant.reset([np.zeros(3), np.zeros(3)])
        assert not np.array_equal(plant.render(96, 64), img)
        with pytest.raises(ValueError):
            plant.render(0, 10)


def test_several_plants_coexist_and_close():
    arms = two_arms()
    a = PyBulletArmsPlant(arms, None, DT, gravity=(0, 0, 0))
    b = PyBulletArmsPlant(arms[:1], None, DT, gravity=(0, 0, 0))
    assert a.physics_client != b.physics_client
    a.reset(Q0)
    b.reset(Q0[:1])
    sa = a.step([np.array([1.0, 0, 0]), np.zeros(3)])
    sb = b.step([np.zeros(3)])
    assert sa.dq[0][0] != 0.0 and np.all(sb.dq[0] == 0.0)
    a.close()
    a.close()                                               # idempotent
    assert b.step([np.zeros(3)]).t == pytest.approx(2 * DT)
    b.close()


@pytest.mark.parametrize('tau', [[np.zeros(3)], [np.zeros(3), np.zeros(4)],
                                 [np.zeros(3), np.array([0, np.nan, 0])],
                                 [np.array([0, 0, -np.inf]), np.zeros(3)]])
def test_bad_torques_rejected_without_stepping(tau):
    arms = two_arms()
    with PyBulletArmsPlant(arms, grasp_for(arms, Q0), DT) as plant:
        before = plant.reset(Q0)
        with pytest.raises(ValueError):
            plant.step(tau)
        assert plant.state is before
        after = plant.step(ZERO)
        assert after.t == pytest.approx(DT)


def test_bad_constructor_arguments():
    arms = two_arms()
    obj = grasp_for(arms, Q0)
    for kwargs in (dict(dt=-1.0), dict(force_noise_std=float('nan')), dict(gravity=[0, 0]),
                   dict(object_half_extents=(0.1, -0.1, 0.1))):
        args = dict(arms=arms, grasp_object=obj, dt=DT)
        args.update(kwargs)
        with pytest.raises(ValueError):
            PyBulletArmsPlant(**args)
    with pytest.raises(ValueError):
        PyBulletArmsPlant(arms[:1], obj, DT)
