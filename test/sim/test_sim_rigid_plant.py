"""Tests of the Pinocchio reference plant: arms (3.32) + grasped object (3.1)-(3.7)."""

import numpy as np
import pinocchio as pin
import pytest

from coop_teleop_description import load_arm
from coop_teleop_sim.object_model import GraspObject
from coop_teleop_sim.rigid_plant import RigidArmsPlant

DT = 1e-3
Q0 = [np.array([1.2, -0.8, -0.4]), np.array([-1.2, 0.8, 0.4])]


def two_arms(rpy=(0.0, 0.0, 0.0)):
    """Two planar3 arms facing each other across x = 0 (thesis 4.2.2 layout)."""
    base = load_arm('planar3')
    R = np.array(pin.rpy.rpyToMatrix(*rpy))
    right = base.placed(R @ [-0.3, 0, 0], rpy, name='right')
    left = base.placed(R @ [0.3, 0, 0], pin.rpy.matrixToRpy(R @ pin.rpy.rpyToMatrix(0, 0, np.pi)),
                       name='left')
    return [right, left]


def grasp_for(arms, q0, squeeze=0.01, k=500.0, m=0.5, normals=None):
    p_ee = np.array([a.ee_position(q) for a, q in zip(arms, q0)])
    if normals is None:
        d = p_ee[1] - p_ee[0]
        normals = [d, -d]
    return GraspObject.grasping(p_ee, normals, mass=m, stiffness=k, squeeze=squeeze)


def fd_jacobian(arm, q, h=1e-6):
    J = np.zeros((3, arm.n))
    for j in range(arm.n):
        e = np.zeros(arm.n)
        e[j] = h
        J[:, j] = (arm.ee_position(q + e) - arm.ee_position(q - e)) / (2 * h)
    return J


def test_fk_and_jacobian_match_the_description_dh_chain():
    arms = two_arms()
    plant = RigidArmsPlant(arms, None, DT)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = [rng.uniform(-3, 3, 3) for _ in arms]
        s = plant.reset(q)
        for i, arm in enumerate(arms):
            np.testing.assert_allclose(s.p_ee[i], arm.ee_position(q[i]), atol=1e-12)
            np.testing.assert_allclose(plant.jacobian(i, q[i]), fd_jacobian(arm, q[i]), atol=1e-8)


def test_free_arms_without_gravity_torque_keep_still():
    plant = RigidArmsPlant(two_arms(), None, DT, gravity=(0, 0, -9.81))  # joint axes vertical
    plant.reset(Q0)
    for _ in range(200):
        s = plant.step([np.zeros(3), np.zeros(3)])
    for i in range(2):
        np.testing.assert_allclose(s.q[i], Q0[i], atol=1e-14)
        np.testing.assert_allclose(s.dq[i], 0.0, atol=1e-14)
    assert s.p_o is None and s.released == [True, True]
    assert s.t == pytest.approx(0.2, abs=1e-12)


def test_one_step_is_eq_3_32_with_contact_force_and_gravity():
    """q̈ = M⁻¹(τ - C q̇ - g - Jᵀ f): checked with crba/nle and a finite-difference J."""
    arms = two_arms(rpy=(np.pi / 2, 0, 0))           # vertical plane: gravity loads the joints
    obj = grasp_for(arms, Q0, squeeze=0.01)
    plant = RigidArmsPlant(arms, obj, DT, gravity=(0, 0, -9.81))
    dq0 = [np.array([0.3, -0.2, 0.1]), np.array([-0.1, 0.2, 0.4])]
    s0 = plant.reset(Q0, dq0)
    assert not any(s0.released)
    assert np.linalg.norm(s0.f_true[0]) == pytest.approx(500.0 * 0.01)
    tau = [np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.2, -0.1])]
    s1 = plant.step(tau)
    for i, arm in enumerate(arms):
        model = pin.buildModelFromXML(arm.urdf())
        data = model.createData()
        M = pin.crba(model, data, Q0[i])
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(model, data, Q0[i], dq0[i])
        J = fd_jacobian(arm, Q0[i])
        ddq = np.linalg.solve(M, tau[i] - nle - J.T @ s0.f_true[i])
        np.testing.assert_allclose((s1.dq[i] - dq0[i]) / DT, ddq, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(s1.q[i], Q0[i] + DT * s1.dq[i], atol=1e-15)   # semi-implicit
    # the object moved with (3.7): semi-implicit Euler with the same forces
    acc = (s0.f_true[0] + s0.f_true[1]) / obj.mass + np.array([0, 0, -9.81])
    np.testing.assert_allclose(s1.v_o, s0.v_o + DT * acc, atol=1e-14)
    np.testing.assert_allclose(s1.p_o, s0.p_o + DT * s1.v_o, atol=1e-15)


def test_holding_torque_gravity_plus_jt_f_gives_zero_acceleration():
    arms = two_arms(rpy=(np.pi / 2, 0, 0))
    plant = RigidArmsPlant(arms, grasp_for(arms, Q0), DT, gravity=(0, 0, -9.81))
    s0 = plant.reset(Q0)
    tau = []
    for i, arm in enumerate(arms):
        model = pin.buildModelFromXML(arm.urdf())
        g = pin.computeGeneralizedGravity(model, model.createData(), Q0[i])
        assert np.abs(g).max() > 1.0
        tau.append(g + fd_jacobian(arm, Q0[i]).T @ s0.f_true[i])
    s1 = plant.step(tau)
    for i in range(2):
        np.testing.assert_allclose(s1.dq[i], 0.0, atol=1e-9)


def squeeze_run(plant, arms, n, amp=0.5):
    """PD hold of q0 + gravity compensation + contact compensation + a sinusoidal push.

    Returns the last state and the largest |energy residual| seen along the way."""
    s = plant.state
    models = [pin.buildModelFromXML(a.urdf()) for a in arms]
    for m in models:
        m.gravity.linear = plant.gravity
    datas = [m.createData() for m in models]
    worst = 0.0
    for k in range(n):
        tau = []
        for i in range(len(arms)):
            J = plant.jacobian(i, s.q[i])
            g = pin.computeGeneralizedGravity(models[i], datas[i], s.q[i])
            tau.append(-40.0 * (s.q[i] - Q0[i]) - 1.0 * s.dq[i] + g + J.T @ s.f_true[i]
                       + amp * np.sin(6.0 * k * plant.dt) * np.array([1.0, -0.5, 0.3]))
        s = plant.step(tau)
        assert not any(s.released)
        worst = max(worst, abs(plant.energy().residual))
    return s, worst


@pytest.mark.parametrize('gravity', [(0, 0, 0), (0, 0, -9.81)])
def test_energy_balance_to_integrator_tolerance(gravity):
    """work_in (Σ τᵀΔq) = Δ(arm KE + arm PE + object KE + object PE + Σ P(δ_i)).

    Vertical-plane arms (gravity loads the joints), 0.5 s at dt = 1e-3, semi-implicit
    Euler.  Measured max |residual| along the run: 1.1e-4 J (g = 0; 0.06 J through
    the actuators) and 3.7e-4 J (g on; 0.47 J through the actuators), ten times less
    at dt = 1e-4 (first order).  Tolerance 5e-4 J.
    """
    arms = two_arms(rpy=(np.pi / 2, 0, 0))
    plant = RigidArmsPlant(arms, grasp_for(arms, Q0), DT, gravity=gravity)
    plant.reset(Q0)
    _, worst = squeeze_run(plant, arms, 500)
    e = plant.energy()
    assert e.contact_potential > 0.01 and e.arm_kinetic > 0
    assert (abs(e.arm_gravity) > 1.0) == (gravity[2] != 0)      # the joints carry the weight
    assert worst < 5e-4


def test_object_momentum_balance_eq_3_7():
    arms = two_arms()
    obj = grasp_for(arms, Q0, squeeze=0.01)
    plant = RigidArmsPlant(arms, obj, DT, gravity=(0, 0, 0))
    s = plant.reset(Q0)
    impulse = np.zeros(3)
    for k in range(300):
        f_prev = s.f_true
        tau = [plant.jacobian(0, s.q[0]).T @ s.f_true[0] + np.array([0.2, 0, 0]),
               plant.jacobian(1, s.q[1]).T @ s.f_true[1]]
        s = plant.step(tau)
        impulse += DT * (f_prev[0] + f_prev[1])
    np.testing.assert_allclose(obj.mass * s.v_o, impulse, atol=1e-12)
    assert np.linalg.norm(impulse) > 1e-4


def test_force_noise_is_seeded_and_does_not_change_the_motion():
    def run(seed, std=0.2):
        arms = two_arms()
        plant = RigidArmsPlant(arms, grasp_for(arms, Q0), DT, gravity=(0, 0, 0),
                               force_noise_std=std, seed=seed)
        plant.reset(Q0)
        out = []
        for _ in range(100):
            s = plant.step([np.array([0.1, 0, 0]), np.zeros(3)])
            out.append(np.concatenate(s.f_meas + s.f_true + s.q))
        return np.array(out)

    a, b, c = run(7), run(7), run(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, :6], c[:, :6])
    np.testing.assert_array_equal(a[:, 6:], c[:, 6:])
    noise = a[:, :6] - a[:, 6:12]
    assert np.std(noise) == pytest.approx(0.2, rel=0.2)


def test_release_is_reported_and_gives_zero_force():
    arms = two_arms()
    plant = RigidArmsPlant(arms, grasp_for(arms, Q0, squeeze=-0.002), DT, gravity=(0, 0, 0))
    s = plant.reset(Q0)
    assert s.released == [True, True]
    assert all(np.all(f == 0) for f in s.f_true)
    assert s.deformation[0] @ (np.array(s.p_o) - s.p_ee[0]) < 0   # 2 mm gap, not pressed


def test_reset_restores_object_and_time():
    arms = two_arms()
    obj = grasp_for(arms, Q0)
    plant = RigidArmsPlant(arms, obj, DT, gravity=(0, 0, 0))
    s0 = plant.reset(Q0)
    for _ in range(50):
        plant.step([np.array([1.0, 0, 0]), np.zeros(3)])
    s1 = plant.reset(Q0)
    assert s1.t == 0.0
    np.testing.assert_array_equal(s1.p_o, s0.p_o)
    np.testing.assert_array_equal(s1.v_o, 0.0)
    for a, b in zip(s0.f_true, s1.f_true):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize('tau', [
    [np.zeros(3)],                                  # one arm missing
    [np.zeros(3), np.zeros(2)],                     # wrong size
    [np.zeros(3), np.array([0, np.nan, 0])],        # NaN
    [np.array([np.inf, 0, 0]), np.zeros(3)],        # inf
    [np.zeros(3), 'abc'],
    None,
])
def test_bad_torques_rejected_without_integrating(tau):
    arms = two_arms()
    plant = RigidArmsPlant(arms, grasp_for(arms, Q0), DT)
    before = plant.reset(Q0)
    with pytest.raises(ValueError):
        plant.step(tau)
    assert plant.state is before and plant.state.t == 0.0


def test_bad_constructor_and_reset_arguments():
    arms = two_arms()
    obj = grasp_for(arms, Q0)
    with pytest.raises(ValueError):
        RigidArmsPlant([], None, DT)
    with pytest.raises(ValueError):
        RigidArmsPlant('planar3', None, DT)
    with pytest.raises(ValueError):
        RigidArmsPlant([object()], None, DT)
    with pytest.raises(ValueError):
        RigidArmsPlant(arms[:1], obj, DT)                 # 2 contacts, 1 arm
    with pytest.raises(ValueError):
        RigidArmsPlant(arms, obj, 0.0)
    with pytest.raises(ValueError):
        RigidArmsPlant(arms, obj, DT, force_noise_std=-1)
    with pytest.raises(ValueError):
        RigidArmsPlant(arms, obj, DT, gravity=(0, 0))
    with pytest.raises(ValueError):
        RigidArmsPlant(arms, 'box', DT)
    plant = RigidArmsPlant(arms, obj, DT)
    with pytest.raises(ValueError):
        plant.reset([np.zeros(3)])
    with pytest.raises(ValueError):
        plant.reset(Q0, [np.zeros(3), np.full(3, np.nan)])
