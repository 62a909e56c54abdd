"""Unit quaternion algebra of appendix C (C.1)-(C.10), the orientation error of (4.15)/(4.28) and
Q̇ = ½ [0, ω] * Q: identities, the thesis's own formulas written out here, and Pinocchio."""

import math

import numpy as np
import pytest

from coop_teleop_slave import quaternion as qu

pin = pytest.importorskip('pinocchio')

RNG = np.random.default_rng(2152)
QS = qu.normalise(RNG.normal(size=(64, 4)))


def random_axes(n):
    r = RNG.normal(size=(n, 3))
    return r / np.linalg.norm(r, axis=1, keepdims=True)


def matrix_c1(r, th):
    """R(ϑ, r) of (C.1), element by element."""
    (x, y, z), s, c = r, math.sin(th), math.cos(th)
    m = 1.0 - c
    return np.array([[x * x * m + c, x * y * m - z * s, x * z * m + y * s],
                     [x * y * m + z * s, y * y * m + c, y * z * m - x * s],
                     [x * z * m - y * s, y * z * m + x * s, z * z * m + c]])


def quaternion_c10(R):
    """(C.10) as printed: well defined away from ϑ = π (there the signs of the off-diagonal differences vanish)."""
    sgn = lambda x: 1.0 if x >= 0 else -1.0
    t = np.trace(R)
    return 0.5 * np.array([math.sqrt(t + 1.0),
                           sgn(R[2, 1] - R[1, 2]) * math.sqrt(max(R[0, 0] - R[1, 1] - R[2, 2] + 1.0, 0.0)),
                           sgn(R[0, 2] - R[2, 0]) * math.sqrt(max(R[1, 1] - R[2, 2] - R[0, 0] + 1.0, 0.0)),
                           sgn(R[1, 0] - R[0, 1]) * math.sqrt(max(R[2, 2] - R[0, 0] - R[1, 1] + 1.0, 0.0))])


def to_pin(Q):
    return pin.Quaternion(np.array([Q[1], Q[2], Q[3], Q[0]]))      # Pinocchio's 4-vector order is x, y, z, w


def from_pin(q):
    x, y, z, w = q.coeffs()
    return np.array([w, x, y, z])


def same_rotation(Q1, Q2, atol=1e-12):
    """Q1 = ±Q2 (the double cover)."""
    return min(np.abs(Q1 - Q2).max(), np.abs(Q1 + Q2).max()) <= atol


# ---------------------------------------------------------------------------- algebra (C.6)
def test_product_is_associative_has_the_identity_and_conjugate_inverts():
    a, b, c = QS[:20], QS[20:40], QS[40:60]
    np.testing.assert_allclose(qu.product(qu.product(a, b), c), qu.product(a, qu.product(b, c)), atol=1e-15)
    np.testing.assert_allclose(qu.product(qu.IDENTITY, a), a, atol=0)
    np.testing.assert_allclose(qu.product(a, qu.IDENTITY), a, atol=0)
    np.testing.assert_allclose(qu.product(a, qu.conjugate(a)), np.broadcast_to(qu.IDENTITY, a.shape), atol=1e-15)
    np.testing.assert_allclose(qu.product(qu.conjugate(a), a), np.broadcast_to(qu.IDENTITY, a.shape), atol=1e-15)
    np.testing.assert_allclose(qu.conjugate(qu.product(a, b)), qu.product(qu.conjugate(b), qu.conjugate(a)), atol=1e-15)
    np.testing.assert_allclose(qu.norm(qu.product(2.0 * a, 3.0 * b)), 6.0, rtol=1e-14)


def test_the_product_composes_rotation_matrices_as_c6_says():
    a, b = QS[:32], QS[32:]
    np.testing.assert_allclose(qu.to_matrix(qu.product(a, b)), qu.to_matrix(a) @ qu.to_matrix(b), atol=1e-14)
    np.testing.assert_allclose(qu.to_matrix(qu.conjugate(a)), np.swapaxes(qu.to_matrix(a), 1, 2), atol=1e-15)


# ---------------------------------------------------------------------------- rotation matrices (C.1), (C.7)-(C.10)
def test_to_matrix_is_c1_of_the_axis_and_angle_of_c4():
    for r, th in zip(random_axes(10), RNG.uniform(-2 * math.pi, 2 * math.pi, 10)):
        Q = qu.from_axis_angle(r, th)
        np.testing.assert_allclose(qu.to_matrix(Q), matrix_c1(r, th), atol=1e-14)
        R = qu.to_matrix(Q)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


def test_from_matrix_round_trips_every_rotation_with_a_non_negative_scalar():
    np.testing.assert_allclose(qu.from_matrix(qu.to_matrix(QS)), qu.canonical(QS), atol=1e-14)
    assert np.all(qu.from_matrix(qu.to_matrix(QS))[:, 0] >= 0.0)
    for R in qu.to_matrix(QS[:10]):          # where (C.10) is well defined, it is the same quaternion
        np.testing.assert_allclose(qu.from_matrix(R), quaternion_c10(R), atol=1e-12)


@pytest.mark.parametrize('th', [math.pi, math.pi - 1e-9, math.pi - 1e-5, -math.pi + 1e-7, 1e-9, 0.0])
def test_from_matrix_near_and_at_180_degrees(th):
    axes = np.vstack([np.eye(3), -np.eye(3), random_axes(6), [[1, 1, 0], [0, -1, 1]] / np.sqrt(2)])
    for r in axes:
        Q = qu.from_axis_angle(r, th)
        back = qu.from_matrix(matrix_c1(r, th))
        assert same_rotation(back, Q, atol=1e-12), (r, th, back, Q)
        assert np.linalg.norm(back) == pytest.approx(1.0, abs=1e-15) and back[0] >= 0.0
        np.testing.assert_allclose(qu.to_matrix(back), matrix_c1(r, th), atol=1e-14)


def test_rotate_is_the_matrix_times_the_vector():
    v = RNG.normal(size=(64, 3))
    np.testing.assert_allclose(qu.rotate(QS, v), np.einsum('nij,nj->ni', qu.to_matrix(QS), v), atol=1e-14)


# ---------------------------------------------------------------------------- axis-angle (C.4), (1.14)
def test_rotations_about_one_axis_compose_by_adding_angles():
    for r, a, b in zip(random_axes(8), RNG.uniform(-4, 4, 8), RNG.uniform(-4, 4, 8)):
        np.testing.assert_allclose(qu.product(qu.from_axis_angle(r, a), qu.from_axis_angle(r, b)),
                                   qu.from_axis_angle(r, a + b), atol=1e-15)
        np.testing.assert_allclose(qu.from_axis_angle(-r, -a), qu.from_axis_angle(r, a), atol=0)   # (C.4) remark
    r = random_axes(1)[0]
    np.testing.assert_allclose(qu.from_axis_angle(r, 2 * math.pi), -qu.IDENTITY, atol=1e-15)    # same rotation as I
    np.testing.assert_allclose(qu.from_axis_angle(random_axes(5), np.zeros(5)), np.tile(qu.IDENTITY, (5, 1)), atol=0)


def test_axis_angle_and_power_invert_c4():
    r, th = qu.to_axis_angle(QS)
    np.testing.assert_allclose(qu.from_axis_angle(r, th), QS, atol=1e-15)
    assert np.all((th >= 0.0) & (th <= 2 * math.pi))
    half = qu.power(QS, 0.5)                                  # Q_r^{1/2} of (1.14)
    np.testing.assert_allclose(qu.product(half, half), QS, atol=1e-15)
    np.testing.assert_allclose(qu.power(QS, 1.0), QS, atol=1e-15)
    r0, th0 = qu.to_axis_angle(qu.IDENTITY)
    assert th0 == 0.0 and np.linalg.norm(r0) == 1.0


# ---------------------------------------------------------------------------- orientation error (4.15), (4.28)
def test_error_vector_is_sin_half_angle_times_the_world_axis_of_q_qd_inverse():
    Qd = QS[:16]
    r, th = random_axes(16), RNG.uniform(0.0, math.pi, 16)
    Q = qu.product(qu.from_axis_angle(r, th), Qd)             # Q = Q̃ * Q^d, Q̃ a world-frame rotation
    np.testing.assert_allclose(qu.error_vector(Q, Qd), np.sin(th / 2)[:, None] * r, atol=1e-14)
    np.testing.assert_allclose(qu.error_vector(-Q, Qd), np.sin(th / 2)[:, None] * r, atol=1e-14)   # sign-free
    np.testing.assert_allclose(qu.error_vector(Qd, -Qd), 0.0, atol=1e-15)
    R_err = qu.to_matrix(Q) @ np.swapaxes(qu.to_matrix(Qd), 1, 2)   # "the quaternion of R R^dT" (4.28)
    np.testing.assert_allclose(qu.error_vector(Q, Qd), qu.from_matrix(R_err)[:, 1:], atol=1e-13)


def test_omega_minus_k_error_drives_the_orientation_to_the_desired_one():
    """The orientation half of (4.28): ω = -K_o Q̃_v, integrated exactly per step, from a 170° error.
    |Q̃_v| = sin(θ̃/2) obeys θ̃' = -K_o sin(θ̃/2), so near zero it decays as exp(-K_o t/2): below 1e-4 by 3 s."""
    Qd = QS[0]
    Q = qu.product(qu.from_axis_angle(random_axes(1)[0], math.radians(170.0)), Qd)
    K, dt = 10.0, 1e-2
    e0 = np.linalg.norm(qu.error_vector(Q, Qd))
    for _ in range(300):
        w = -K * qu.error_vector(Q, Qd)
        n = np.linalg.norm(w)
        Q = qu.product(qu.from_axis_angle(w / n, n * dt), Q) if n > 0 else Q
    assert np.linalg.norm(qu.error_vector(Q, Qd)) < 1e-4 * e0


# ---------------------------------------------------------------------------- Q̇ = ½ [0, ω] * Q
def test_derivative_matches_the_finite_difference_of_a_constant_rate_rotation():
    Q0, h = QS[:8], 1e-6
    w = RNG.normal(size=(8, 3))
    n = np.linalg.norm(w, axis=1)
    Q_at = lambda t: qu.product(qu.from_axis_angle(w / n[:, None], n * t), Q0)     # world-frame ω
    fd = (Q_at(h) - Q_at(-h)) / (2 * h)
    np.testing.assert_allclose(qu.derivative(Q0, w), fd, atol=1e-9)
    # and back: ω = 2 vec(Q̇ * Q^{-1}); Q̇ keeps the norm (Qᵀ Q̇ = 0)
    np.testing.assert_allclose(2 * qu.product(qu.derivative(Q0, w), qu.conjugate(Q0))[:, 1:], w, atol=1e-14)
    np.testing.assert_allclose(np.sum(Q0 * qu.derivative(Q0, w), axis=1), 0.0, atol=1e-15)


# ---------------------------------------------------------------------------- Pinocchio
def test_agrees_with_pinocchio_quaternions_and_se3():
    for a, b in zip(QS[:16], QS[16:32]):
        pa, pb = to_pin(a), to_pin(b)
        np.testing.assert_allclose(from_pin(pa * pb), qu.product(a, b), atol=1e-15)
        np.testing.assert_allclose(pa.toRotationMatrix(), qu.to_matrix(a), atol=1e-15)
        np.testing.assert_allclose(from_pin(pa.conjugate()), qu.conjugate(a), atol=0)
        assert same_rotation(from_pin(pin.Quaternion(qu.to_matrix(a))), qu.from_matrix(qu.to_matrix(a)))
        v = RNG.normal(size=3)
        np.testing.assert_allclose(pin.SE3(pa, np.zeros(3)).act(v), qu.rotate(a, v), atol=1e-14)
        r, th = qu.to_axis_angle(qu.canonical(a))
        np.testing.assert_allclose(pin.log3(qu.to_matrix(a)), th * r, atol=1e-12)          # θ ∈ [0, π]
        np.testing.assert_allclose(pin.exp3(th * r), qu.to_matrix(qu.from_axis_angle(r, th)), atol=1e-14)


# ---------------------------------------------------------------------------- input checks
@pytest.mark.parametrize('call, match', [
    (lambda: qu.product(np.ones(3), qu.IDENTITY), r'Q1: expected shape \(\.\.\., 4\)'),
    (lambda: qu.product(qu.IDENTITY, [1.0, np.nan, 0, 0]), 'Q2: every entry must be finite'),
    (lambda: qu.to_matrix([1.0, 0.1, 0.0, 0.0]), r'unit quaternion \(C.5\)'),
    (lambda: qu.rotate([2.0, 0, 0, 0], [1.0, 0, 0]), 'unit quaternion'),
    (lambda: qu.rotate(qu.IDENTITY, [1.0, 0]), r'v: expected shape \(\.\.\., 3\)'),
    (lambda: qu.error_vector(qu.IDENTITY, [0.9, 0, 0, 0]), 'Qd: a rotation needs a unit quaternion'),
    (lambda: qu.normalise(np.zeros(4)), 'zero quaternion'),
    (lambda: qu.from_axis_angle([1.0, 1.0, 0.0], 0.3), 'unit vector'),
    (lambda: qu.from_axis_angle([1.0, 0.0, 0.0], np.inf), 'theta: must be finite'),
    (lambda: qu.from_matrix(np.diag([1.0, 1.0, -1.0])), 'not a rotation matrix'),
    (lambda: qu.from_matrix(2 * np.eye(3)), 'not a rotation matrix'),
    (lambda: qu.from_matrix(np.eye(4)), r'R: expected shape \(\.\.\., 3, 3\)'),
    (lambda: qu.derivative(qu.IDENTITY, [np.nan, 0, 0]), 'omega: every entry must be finite'),
    (lambda: qu.product('abcd', qu.IDENTITY), 'Q1: expected an array of numbers'),
    (lambda: qu.to_matrix(None), r'Q: expected shape \(\.\.\., 4\), got \(\)'),
])
def test_bad_input_is_a_clear_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_unit_means_within_the_stated_tolerance_and_normalise_projects():
    Q = np.array([1.0 + 0.5 * qu.UNIT_TOL, 0.0, 0.0, 0.0])
    qu.to_matrix(Q)                                           # accepted as unit
    Q = np.array([3.0, 4.0, 0.0, 0.0])
    np.testing.assert_allclose(qu.normalise(Q), [0.6, 0.8, 0.0, 0.0], atol=1e-16)
    np.testing.assert_allclose(qu.norm(qu.normalise(RNG.normal(size=(5, 4)))), 1.0, rtol=1e-15)
