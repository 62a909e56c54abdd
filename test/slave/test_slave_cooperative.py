"""Cooperative controller: force filter (3.20), desired forces (3.21), adaptation laws (3.15), (3.42),
(3.43), Slotine–Li + cascade (3.38)-(3.49), robustness."""

import math

import numpy as np
import pytest

from coop_teleop_description import load_arm
from coop_teleop_slave.cooperative import (CooperativeArmController, CooperativeGains, damped_pseudo_inverse,
                                           desired_contact_forces, force_filter_step)
from coop_teleop_slave.onedof import OneDofSlaveController, onedof_slave_force

Q_PLANAR = np.array([0.2, 1.4, 0.9])     # a comfortable planar pose (far from the stretched singularity)


def planar(kind='velocity', factor=1.1, gains=None, dt=1e-3, **kw):
    arm = load_arm('planar3')
    g = dict(K_v=0.01, lambda_k=1.0, Gamma_k=100.0, K_d=20.0, Gamma_d=100.0)
    g.update(gains or {})
    return arm, CooperativeArmController(arm.scaled(factor, factor), g, mode=kind, dt=dt, task_axes=[0, 1],
                                         gravity=(0, 0, 0), regressor_arm=arm if kind == 'torque' else None, **kw)


# ---------------------------------------------------------------------------- (3.20)
@pytest.mark.parametrize('dt', [1e-3, 0.05, 0.5])
def test_force_filter_discretisation_is_exact_for_constant_input(dt):
    lam, f_in, f0 = 2.0, np.array([3.0, -1.0]), np.array([-0.5, 4.0])
    x = f0.copy()
    for k in range(1, 40):
        x = force_filter_step(x, f_in, lam, dt)
        np.testing.assert_allclose(x, f_in + (f0 - f_in) * math.exp(-lam * k * dt), rtol=1e-12, atol=1e-12)


def test_controller_filter_state_follows_the_continuous_solution():
    arm, c = planar(gains={'lambda_k': 3.0}, dt=0.02)
    q = Q_PLANAR
    p = arm.ee_position(q)
    f_meas, f_d = np.array([4.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    for k in range(30):
        out = c.step(q, None, p, f_meas, [0, 0], f_d)
        expected = (f_meas - f_d)[:2] * (1 - math.exp(-3.0 * k * 0.02))
        np.testing.assert_allclose(out.f_tilde_f, expected, atol=1e-12)
        np.testing.assert_allclose(out.f_tilde, (f_meas - f_d)[:2])


# ---------------------------------------------------------------------------- (3.21)
def test_desired_forces_satisfy_the_dynamic_constraint_3_21():
    rng = np.random.default_rng(4)
    for n in (2, 3, 5):
        for _ in range(10):
            d = rng.normal(size=(n, 3))
            m_o, acc, g = rng.uniform(0.1, 3), rng.normal(size=3), rng.normal(size=3)
            fd = desired_contact_forces(d, rng.uniform(1, 20, n), m_o, acc, g, shares=rng.uniform(0.1, 1, n))
            np.testing.assert_allclose(fd.sum(axis=0), m_o * (acc - g), atol=1e-12)
    # opposed normals, no acceleration, no gravity: pure squeeze f_g d_i
    fd = desired_contact_forces([[1, 0, 0], [-2, 0, 0]], 10.0, 0.5)
    np.testing.assert_allclose(fd, [[10, 0, 0], [-10, 0, 0]], atol=1e-15)
    # each arm carries its share of the weight (g along -z) and of m_o p̈_o^d
    fd = desired_contact_forces([[1, 0, 0], [-1, 0, 0]], 10.0, 2.0, [0.1, 0, 0], [0, 0, -9.81])
    np.testing.assert_allclose(fd, [[10.1, 0, 9.81], [-9.9, 0, 9.81]], atol=1e-12)
    with pytest.raises(ValueError):
        desired_contact_forces([[0, 0, 0], [1, 0, 0]], 1.0)


# ---------------------------------------------------------------------------- pseudo-inverse
def test_pseudo_inverse_is_exact_minimum_norm_and_damped_version_is_bounded():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(3, 8))
    Jp = damped_pseudo_inverse(J)
    np.testing.assert_allclose(J @ Jp, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(Jp, np.linalg.pinv(J), atol=1e-12)
    Js = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]])           # rank 1
    with pytest.raises(ValueError, match='singular'):
        damped_pseudo_inverse(Js)
    Jd = damped_pseudo_inverse(Js, damping=0.1)
    assert np.all(np.isfinite(Jd)) and np.abs(Jd).max() < 10


def test_velocity_command_realises_v_under_the_estimated_jacobian():
    arm, c = planar()
    q = Q_PLANAR
    out = c.step(q, None, arm.ee_position(q), [2.0, 0, 0], [0.01, -0.02], [1.0, 0, 0], w=[0.003, 0.001])
    J_hat = c.kin.jacobian(q, out.b_hat)
    np.testing.assert_allclose(J_hat @ out.qdot_ref, out.v + [0.003, 0.001], atol=1e-14)   # (3.16)
    np.testing.assert_allclose(out.v, np.array([0.01, -0.02]) - 0.01 * np.array([0.0, 0.0]))  # f̃_f(0) = 0
    np.testing.assert_allclose(out.q_ref, q + c.dt * out.qdot_ref)


def test_singular_configuration_raises_unless_damped():
    arm, c = planar()
    q = np.zeros(3)             # stretched arm: J Jᵀ singular in the plane
    with pytest.raises(ValueError, match='singular'):
        c.step(q, None, arm.ee_position(q), [0, 0, 0], [0.0, 0.01], [0, 0, 0])
    assert c.steps == 0
    arm, c = planar(gains={'damping': 0.05})
    out = c.step(q, None, arm.ee_position(q), [0, 0, 0], [0.0, 0.01], [0, 0, 0])
    assert np.all(np.isfinite(out.qdot_ref))


# ---------------------------------------------------------------------------- adaptation direction
@pytest.mark.parametrize('mode', ['velocity', 'torque'])
def test_composite_adaptation_drives_the_prediction_error_to_zero(mode):
    """At rest with f = f^d and ṗ_o^d = 0 only the Zᵀε term acts: |ε| must fall monotonically."""
    arm, c = planar(mode, factor=1.1)
    q = Q_PLANAR
    p = arm.ee_position(q)
    norms = []
    for _ in range(300):
        out = c.step(q, np.zeros(3), p, [5.0, 0, 0], [0, 0], [5.0, 0, 0])
        norms.append(np.linalg.norm(out.eps))
    norms = np.array(norms)
    assert norms[0] > 0.05
    assert np.all(np.diff(norms)[norms[1:] > 1e-12] < 0)
    assert norms[-1] < 1e-3 * norms[0]
    # only the prediction error is removed: b̂ moves within the span of Zᵀ, it need not reach b
    np.testing.assert_allclose(c.kin.regressor_Z(q) @ c.b_hat, c.kin.regressor_Z(q) @ arm.kinematic_parameters(),
                               atol=1e-3 * norms[0])


@pytest.mark.parametrize('law', ['composite', 'gradient'])
def test_kinematic_loop_against_a_fixed_spring_wall_has_non_increasing_storage(law):
    """One planar arm presses a fixed wall (normal +x, k = 500 N/m); u = q̇ is imposed (3.10).
    With ṗ_o = 0, V = ½ k |δ̃|² + ½ f̃_fᵀ λ_l f̃_f + ½ b̃ᵀ Γ_k⁻¹ b̃ obeys (3.30): V̇ = -K_v|f̃_f|² - |ε|² <= 0
    (composite law (3.15)), or (3.31) V̇ = -K_v|f̃_f|² (force-only law (3.13)).  A wrong sign of the
    Wᵀf̃ term makes V grow (checked by flipping it by hand)."""
    k, dt = 500.0, 1e-3
    # (the force-only law needs a small Γ_k: nothing stops it from driving b̂ towards a singular Ĵ)
    gk = 20.0 if law == 'composite' else 1.0
    arm, c = planar(gains={'K_v': 0.01, 'lambda_k': 1.0, 'Gamma_k': gk, 'kinematic_law': law}, dt=dt)
    b = arm.kinematic_parameters()
    q = Q_PLANAR.copy()
    wall_x = arm.ee_position(q)[0]            # contact at the start, no preload
    f_d = np.array([5.0, 0.0, 0.0])
    V = []
    for _ in range(8000):
        p = arm.ee_position(q)
        delta = np.array([p[0] - wall_x, 0.0, 0.0])
        f = k * delta if delta[0] > 0 else np.zeros(3)
        st = c.parameter_storage(b_true=b)
        out = c.step(q, None, p, f, [0, 0], f_d)
        dt_d = delta - f_d / k
        V.append(0.5 * k * dt_d @ dt_d + out.filter_storage + st['kinematic'])
        q = q + dt * out.qdot_ref
    V = np.array(V)
    # sampled V may rise by O(dt²) per step (the filter state is one sample ahead of δ): ~1.3e-7 here
    assert np.max(np.diff(V)) < 1e-5 * V[0]
    assert V[-1] < 0.1 * V[0]
    assert abs(out.f_tilde[0]) < 0.05 * 5.0
    if law == 'composite':
        assert np.linalg.norm(out.eps) < 2e-3


# ---------------------------------------------------------------------------- dynamic control
def test_static_torque_balances_gravity_and_contact_force_with_true_estimates():
    """q̇ = 0, v = 0 => σ = 0, q̈_r = 0, τ = g(q) + Jᵀ f, i.e. the true dynamics (3.32) give q̈ = 0."""
    arm = load_arm('motoman_dia10_right')
    c = CooperativeArmController(arm, {'K_v': 0.01}, mode='torque', dt=1e-3)
    from coop_teleop_slave.dynamics import ArmDynamics
    dyn = ArmDynamics(arm)
    q = np.array([0.1, -0.4, 0.3, 0.8, -0.2, 0.6, 0.3, 0.1])
    f = np.array([3.0, -2.0, 1.0])
    out = c.step(q, np.zeros(8), arm.ee_position(q), f, [0, 0, 0], f)
    np.testing.assert_allclose(out.sigma, 0, atol=1e-15)
    J = c.kin.jacobian(q)
    np.testing.assert_allclose(out.tau, dyn.gravity_torque(q) + J.T @ f, atol=1e-10)
    np.testing.assert_allclose(dyn.forward_dynamics(q, np.zeros(8), out.tau - J.T @ f), 0, atol=1e-9)


def _free_motion_run(T=1.5, dt=1e-3, law='composite', eps_out=None, **gains):
    """Planar arm, no contact, desired end-effector velocity, 10 % wrong estimates, true plant by ABA
    (semi-implicit Euler).  Returns arrays of V_d (3.44), σ, q̇_r, q̈_r (and appends |ε| to eps_out)."""
    from coop_teleop_slave.dynamics import ArmDynamics, dynamic_parameters
    g = {'kinematic_law': law, 'Gamma_d': 5.0, 'K_d': 5.0, 'Gamma_k': 20.0}
    g.update(gains)
    arm, c = planar('torque', gains=g, dt=dt)
    plant = ArmDynamics(arm, gravity=(0, 0, 0))
    a, b = dynamic_parameters(arm), arm.kinematic_parameters()
    q, qd = Q_PLANAR.copy(), np.zeros(3)
    Vd, sig, qdr, qddr = [], [], [], []
    vel = np.array([0.0, 0.05])
    for _ in range(int(T / dt)):
        st = c.parameter_storage(b_true=b, a_true=a)
        out = c.step(q, qd, arm.ee_position(q), [0, 0, 0], vel, [0, 0, 0])
        M = plant.mass_matrix(q)
        Vd.append(0.5 * out.sigma @ M @ out.sigma + st['kinematic'] + st['dynamic'])
        sig.append(np.linalg.norm(out.sigma))
        qdr.append(out.qdot_ref)
        qddr.append(out.qddot_r)
        if eps_out is not None:
            eps_out.append(np.linalg.norm(out.eps))
        qdd = plant.forward_dynamics(q, qd, out.tau)
        qd = qd + dt * qdd
        q = q + dt * qd
    return np.array(Vd), np.array(sig), np.array(qdr), np.array(qddr)


def test_slotine_li_cascade_V_d_non_increasing_and_sigma_vanishes():
    Vd, sig, qdr, qddr = _free_motion_run()
    assert sig[0] > 0.01
    assert sig[-1] < 0.05 * sig[0]
    # (3.46): V̇_d = -σᵀK_dσ - |ε|² <= 0; discrete increments may only be O(dt²)
    assert np.max(np.diff(Vd)) < 1e-6 * Vd[0]
    assert Vd[-1] < Vd[0]


def test_prediction_weight_speeds_up_eps_and_keeps_V_d_non_increasing():
    """Γ_k small, γ_ε large (b̂̇ = Γ_k(γ_ε Zᵀε - Fᵀσ)): the storage (3.44) with the same Γ_k⁻¹ still
    decreases (V̇_d = -σᵀK_dσ - γ_ε|ε|²), and ε decays faster than with γ_ε = 1 at the same Γ_k."""
    slow, fast = [], []
    _free_motion_run(T=1.0, eps_out=slow, Gamma_k=0.5)
    Vd, sig, _, _ = _free_motion_run(T=1.0, eps_out=fast, Gamma_k=0.5, Gamma_eps=400.0)
    assert np.max(np.diff(Vd)) < 1e-6 * Vd[0]
    assert Vd[-1] < Vd[0]
    assert fast[0] == pytest.approx(slow[0])          # the same initial 10 % error
    assert fast[-1] < 0.05 * fast[0]
    assert slow[-1] > 0.5 * slow[0]                   # Γ_k = 0.5 alone hardly moves b̂ in 1 s
    with pytest.raises(ValueError, match='Gamma_eps'):
        planar('torque', gains={'Gamma_eps': 0.0})


def test_qddot_r_is_the_time_derivative_of_qdot_r():
    """The analytic q̈_r (no force derivative) equals the numerical derivative of the q̇_r sequence."""
    dt = 1e-3
    _, _, qdr, qddr = _free_motion_run(T=0.6, dt=dt)
    fd = (qdr[2:] - qdr[:-2]) / (2 * dt)
    err = np.abs(fd[50:] - qddr[1:-1][50:]).max()
    assert err < 2e-2 * np.abs(qddr[50:]).max()


# ---------------------------------------------------------------------------- robustness
@pytest.mark.parametrize('mode', ['velocity', 'torque'])
def test_non_finite_or_missized_inputs_raise_and_leave_the_state_unchanged(mode):
    arm, c = planar(mode)
    q = Q_PLANAR
    p = arm.ee_position(q)
    c.step(q, np.zeros(3), p, [1, 0, 0], [0, 0.01], [2, 0, 0])
    b_hat, ff, steps = c.b_hat.copy(), c.f_tilde_f.copy(), c.steps
    bad_calls = [
        dict(q=[np.nan, 0, 0]),
        dict(f_meas=[np.inf, 0, 0]),
        dict(p_meas=[0, np.nan, 0]),
        dict(pdot_o_d=[np.nan, 0]),
        dict(f_d=[1, 2, 3, 4]),
        dict(q=[0.1, 0.2]),
        dict(pddot_o_d=[0, np.nan]),
    ]
    if mode == 'torque':
        bad_calls.append(dict(qdot=[0, np.nan, 0]))
    for bad in bad_calls:
        args = dict(q=q, qdot=np.zeros(3), p_meas=p, f_meas=[1, 0, 0], pdot_o_d=[0, 0.01], f_d=[2, 0, 0])
        args.update(bad)
        with pytest.raises(ValueError):
            c.step(**args)
    np.testing.assert_array_equal(c.b_hat, b_hat)
    np.testing.assert_array_equal(c.f_tilde_f, ff)
    assert c.steps == steps


def test_gains_are_validated():
    arm = load_arm('planar3')
    with pytest.raises(ValueError, match='positive definite'):
        CooperativeArmController(arm, {'K_v': -1.0}, mode='velocity', task_axes=[0, 1])
    with pytest.raises(ValueError, match='unknown'):
        CooperativeArmController(arm, {'Kv': 1.0}, mode='velocity', task_axes=[0, 1])
    with pytest.raises(ValueError, match='combined'):
        CooperativeArmController(arm, {'kinematic_law': 'combined'}, mode='velocity', task_axes=[0, 1])
    with pytest.raises(ValueError):
        CooperativeArmController(arm, {}, mode='position', task_axes=[0, 1])
    with pytest.raises(ValueError):
        CooperativeArmController(arm, {'Gamma_k': [1.0, 2.0]}, mode='velocity', task_axes=[0, 1])
    g = CooperativeGains.from_dict({'K_v': [0.01, 0.02]})
    c = CooperativeArmController(arm, g, mode='velocity', task_axes=[0, 1])
    np.testing.assert_allclose(c.K_v, np.diag([0.01, 0.02]))


# ---------------------------------------------------------------------------- 1-DOF (4.19b)
def test_onedof_slave_force_4_19b():
    assert onedof_slave_force(0.10, 0.5, 0.20, k_p=1.0, k_v=10.0) == pytest.approx(-(1.0 * -0.10) - 10.0 * 0.5)
    ctl = OneDofSlaveController()          # Table 4.1 gains
    assert ctl.force(0.15, 0.0, 0.15) == 0.0
    assert ctl(0.0, -0.1, 0.0) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        ctl.force(float('nan'), 0.0, 0.0)
    with pytest.raises(ValueError):
        OneDofSlaveController(k_p=-1.0)


def test_a_gain_changed_at_run_time_takes_its_derived_constants_along():
    """set_gain: lambda_k (3.20) moves the filter's ZOH decay and lambda_l of (3.27) with it, so a
    controller changed at run time steps exactly as one built with the new gain; K_d exists only
    in torque mode; a bad value is refused and changes nothing."""
    (_, changed), (_, built) = planar('torque'), planar('torque', gains={'lambda_k': 7.0})
    changed.set_gain('lambda_k', 7.0)
    assert changed.model.filter_decay == built.model.filter_decay
    np.testing.assert_array_equal(changed.Lambda_l, built.Lambda_l)
    with pytest.raises(ValueError, match='lambda_k'):
        changed.set_gain('lambda_k', -1.0)
    assert changed.lambda_k == 7.0
    with pytest.raises(ValueError, match='not a run-time gain'):
        planar('velocity')[1].set_gain('K_d', 5.0)
    with pytest.raises(ValueError, match='not a run-time gain'):
        changed.set_gain('Gamma_k', 1.0)
