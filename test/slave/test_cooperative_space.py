"""Cooperative task space of two arms (1.13)-(1.16), its Jacobians (1.18)-(1.19) and the DIA10's J_M (D.3b):
the matrix forms of the thesis, central finite differences of the pose map, and Pinocchio frame Jacobians
(LOCAL_WORLD_ALIGNED) of the DIA10 URDF the project ships."""

import math

import numpy as np
import pytest

from coop_teleop_description import load_arm, load_tree
from coop_teleop_slave import cooperative_kinematic as ck
from coop_teleop_slave import cooperative_space as cs
from coop_teleop_slave import quaternion as qu

pin = pytest.importorskip('pinocchio')

RNG = np.random.default_rng(465)
TREE = load_tree('motoman_dia10')
ARMS = ('right', 'left')
QM = [RNG.uniform(-2.0, 2.0, 15) for _ in range(4)]


def rot(r, th):
    return qu.to_matrix(qu.from_axis_angle(r, th))


def random_hands(n):
    return RNG.normal(size=(n, 3)), qu.normalise(RNG.normal(size=(n, 4))), RNG.normal(size=(n, 3)), \
        qu.normalise(RNG.normal(size=(n, 4)))


def dia10_hands(q_M):
    T = TREE.ee_transforms(q_M)
    return cs.hand_pose(T['right']) + cs.hand_pose(T['left'])


def dia10_J_M(q_M):
    """The two row blocks of J_M (D.3b) from each chain's geometric Jacobian."""
    return [cs.joint_space_jacobian(cs.hand_jacobian(TREE.chain(b), q_M[TREE.branch_indices(b)]),
                                    TREE.branch_indices(b), TREE.n) for b in ARMS]


def fd_cooperative_jacobian(hands_at, q, h=1e-6):
    """[ṗ_a; ω_a; ṗ_r; ω_r] per joint by central differences of (1.13a)/(1.14); ω_a = 2 vec(Q̇_a * Q_a^{-1}),
    ω_r (world) = R_1 · 2 vec(Q̇_r * Q_r^{-1}) (Ṙ_r R_rᵀ = R_1ᵀ S(ω_2 - ω_1) R_1)."""
    c = cs.absolute_relative(*hands_at(q))
    cols = []
    for e in np.eye(q.size):
        cp, cm = cs.absolute_relative(*hands_at(q + h * e)), cs.absolute_relative(*hands_at(q - h * e))
        w_a = 2 * qu.product((cp.Q_a - cm.Q_a) / (2 * h), qu.conjugate(c.Q_a))[1:]
        w_r = qu.rotate(hands_at(q)[1], 2 * qu.product((cp.Q_r - cm.Q_r) / (2 * h), qu.conjugate(c.Q_r))[1:])
        cols.append(np.concatenate([(cp.p_a - cm.p_a) / (2 * h), w_a, (cp.p_r - cm.p_r) / (2 * h), w_r]))
    return np.array(cols).T


# ---------------------------------------------------------------------------- pose map (1.13)-(1.16)
def test_absolute_and_relative_pose_are_the_matrix_forms_of_1_13():
    p_1, Q_1, p_2, Q_2 = random_hands(16)
    c = cs.absolute_relative(p_1, Q_1, p_2, Q_2)
    np.testing.assert_allclose(c.p_a, (p_1 + p_2) / 2, atol=0)
    np.testing.assert_allclose(c.p_r, p_2 - p_1, atol=0)
    R_1, R_2 = qu.to_matrix(Q_1), qu.to_matrix(Q_2)
    R_r = np.swapaxes(R_1, 1, 2) @ R_2                                   # (1.13b)
    np.testing.assert_allclose(qu.to_matrix(c.Q_r), R_r, atol=1e-14)
    r, th = qu.to_axis_angle(c.Q_r)
    assert np.all(th <= math.pi + 1e-12)                                 # the shorter way, ϑ ∈ [0, π]
    for k in range(16):
        np.testing.assert_allclose(qu.to_matrix(c.Q_a[k]), R_1[k] @ rot(r[k], th[k] / 2), atol=1e-14)
        np.testing.assert_allclose(qu.to_matrix(c.Q_a[k]), R_2[k] @ rot(r[k], -th[k] / 2), atol=1e-14)   # halfway


def test_the_absolute_orientation_does_not_depend_on_the_hand_quaternion_signs():
    p_1, Q_1, p_2, Q_2 = random_hands(16)
    c = cs.absolute_relative(p_1, Q_1, p_2, Q_2)
    for s1, s2 in ((1, -1), (-1, 1), (-1, -1)):
        d = cs.absolute_relative(p_1, s1 * Q_1, p_2, s2 * Q_2)
        np.testing.assert_allclose(qu.to_matrix(d.Q_a), qu.to_matrix(c.Q_a), atol=1e-14)
        np.testing.assert_allclose(qu.to_matrix(d.Q_r), qu.to_matrix(c.Q_r), atol=1e-14)


def test_hand_poses_invert_the_map_as_1_15_and_1_16_say():
    p_1, Q_1, p_2, Q_2 = random_hands(16)
    h = cs.hand_poses(*cs.absolute_relative(p_1, Q_1, p_2, Q_2))
    np.testing.assert_allclose(h.p_1, p_1, atol=1e-14)
    np.testing.assert_allclose(h.p_2, p_2, atol=1e-14)
    np.testing.assert_allclose(qu.to_matrix(h.Q_1), qu.to_matrix(Q_1), atol=1e-14)
    np.testing.assert_allclose(qu.to_matrix(h.Q_2), qu.to_matrix(Q_2), atol=1e-14)
    # (1.15b) with matrices: R_1 = R_a Rᵀ(r, ϑ/2), R_2 = R_1 R_r, for a desired pose given directly
    Q_a, r, th = qu.normalise(RNG.normal(size=4)), np.array([0.0, 0.6, 0.8]), 2.5
    d = cs.hand_poses(np.zeros(3), Q_a, [0.3, 0.0, 0.0], qu.from_axis_angle(r, th))
    np.testing.assert_allclose(qu.to_matrix(d.Q_1), qu.to_matrix(Q_a) @ rot(r, th / 2).T, atol=1e-14)
    np.testing.assert_allclose(qu.to_matrix(d.Q_2), qu.to_matrix(d.Q_1) @ rot(r, th), atol=1e-14)
    np.testing.assert_allclose(d.p_2 - d.p_1, [0.3, 0.0, 0.0], atol=0)


# ---------------------------------------------------------------------------- Jacobians (1.18)-(1.19)
@pytest.mark.parametrize('k', range(len(QM)))
def test_dia10_cooperative_jacobian_is_the_derivative_of_the_pose_map(k):
    """Shared torso (D.3b): 12 x 15; the exact rows match central differences everywhere, (1.19)'s
    absolute angular rows only up to the w term (ϑ is far from 0 at random joint angles)."""
    q = QM[k]
    J_R, J_L = dia10_J_M(q)
    p_1, Q_1, p_2, Q_2 = dia10_hands(q)
    fd = fd_cooperative_jacobian(dia10_hands, q)
    J = cs.cooperative_jacobian(J_R, J_L, Q_1, Q_2)
    assert J.shape == (12, 15)
    np.testing.assert_allclose(J, fd, atol=1e-8)
    J_thesis = cs.cooperative_jacobian(J_R, J_L)
    np.testing.assert_allclose(np.delete(J_thesis, [3, 4, 5], axis=0), np.delete(fd, [3, 4, 5], axis=0), atol=1e-8)
    assert np.abs(J_thesis[3:6] - fd[3:6]).max() > 1e-2


def test_two_separate_arms_give_12_by_n1_plus_n2_and_1_19_is_exact_at_zero_relative_rotation():
    """(4.6)-style separate arms: the right and left DIA10 chains as two arms, J = [J_a; J_r] of (1.19)."""
    arms = [load_arm('motoman_dia10_right'), load_arm('motoman_dia10_left').placed([0.0, 1.0, 0.0])]
    n_1, n = arms[0].n, arms[0].n + arms[1].n
    cols = [range(n_1), range(n_1, n)]

    def hands(q):
        return cs.hand_pose(arms[0].frame_transforms(q[:n_1])[-1]) + cs.hand_pose(arms[1].frame_transforms(q[n_1:])[-1])
    q = RNG.uniform(-2.0, 2.0, n)
    J_1, J_2 = (cs.joint_space_jacobian(cs.hand_jacobian(a, q[c]), list(c), n) for a, c in zip(arms, cols))
    J = cs.cooperative_jacobian(J_1, J_2)
    assert J.shape == (12, n)
    np.testing.assert_allclose(J[:6], np.hstack([J_1[:, :n_1], J_2[:, n_1:]]) / 2, atol=0)   # J_a = [J_1/2  J_2/2]
    np.testing.assert_allclose(J[6:], np.hstack([-J_1[:, :n_1], J_2[:, n_1:]]), atol=0)     # J_r = [-J_1  J_2]
    np.testing.assert_allclose(cs.cooperative_jacobian(J_1, J_2, *hands(q)[1::2]), fd_cooperative_jacobian(hands, q),
                               atol=1e-8)
    # equal hand orientations (ϑ = 0): the exact absolute rows are (1.19)'s
    Q = hands(q)[1]
    np.testing.assert_allclose(cs.cooperative_jacobian(J_1, J_2, Q, -Q), J, atol=1e-15)


@pytest.mark.parametrize('k', range(2))
def test_hand_and_dia10_jacobians_match_pinocchio_frame_jacobians(k):
    q = QM[k]
    model = pin.buildModelFromXML(TREE.urdf())
    data = model.createData()
    q_pin = np.zeros(model.nq)
    v_cols = []
    for name, qi in zip(TREE.joint_names, q):
        joint = model.joints[model.getJointId(name)]
        q_pin[joint.idx_q] = qi
        v_cols.append(joint.idx_v)
    J_pin = [pin.computeFrameJacobian(model, data, q_pin, model.getFrameId(TREE.ee_link(b)),
                                      pin.LOCAL_WORLD_ALIGNED)[:, v_cols] for b in ARMS]
    J_R, J_L = dia10_J_M(q)
    np.testing.assert_allclose(np.vstack([J_R, J_L]), np.vstack(J_pin), atol=1e-12)             # J_M (D.3b)
    assert not J_R[:, 8:].any() and not J_L[:, 1:8].any() and J_R[:, 0].any() and J_L[:, 0].any()
    p_1, Q_1, p_2, Q_2 = dia10_hands(q)
    np.testing.assert_allclose(cs.cooperative_jacobian(J_R, J_L, Q_1, Q_2),
                               cs.cooperative_jacobian(*J_pin, Q_1, Q_2), atol=1e-12)


def test_hand_velocities_invert_the_cooperative_jacobian():
    q = QM[0]
    J_R, J_L = dia10_J_M(q)
    p_1, Q_1, p_2, Q_2 = dia10_hands(q)
    qdot = RNG.normal(size=15)
    v_1, v_2 = J_R @ qdot, J_L @ qdot
    for exact in (False, True):
        J = cs.cooperative_jacobian(J_R, J_L, *((Q_1, Q_2) if exact else ()))
        v = J @ qdot
        Q_w = qu.product(Q_2, qu.conjugate(Q_1)) if exact else None
        b_1, b_2 = cs.hand_velocities(v[:6], v[6:], Q_w)
        np.testing.assert_allclose(b_1, v_1, atol=1e-13)
        np.testing.assert_allclose(b_2, v_2, atol=1e-13)


def test_the_cooperative_space_law_1_17_takes_the_dia10_to_an_offset_absolute_and_relative_pose():
    """(1.17) on the 15-joint DIA10: q̇ = J† (−K x̃) with J = [J_a; J_r] (exact rows) and x̃ of
    cooperative_error, from a start 2 cm and 0.1 rad off in each of p_a, Q_a, p_r, Q_r; Euler at h = 4 ms
    over 1 s: the position errors decay as e^{-Kt}, the orientation errors as e^{-Kt/2} (Q̃_v = sin(θ̃/2) r̃)."""
    K, h, rng = 2.0, 4e-3, np.random.default_rng(117)
    q = rng.uniform(-1.0, 1.0, 15)
    x0 = cs.absolute_relative(*dia10_hands(q))
    turn = [qu.from_axis_angle(a / np.linalg.norm(a), 0.1) for a in rng.normal(size=(2, 3))]
    x_d = cs.CooperativePose(x0.p_a + [0.02, -0.015, 0.01], qu.product(turn[0], x0.Q_a),
                             x0.p_r + [-0.01, 0.02, 0.015], qu.product(x0.Q_r, turn[1]))
    errors = []
    for _ in range(int(round(1.0 / h)) + 1):
        hands = dia10_hands(q)
        e = cs.cooperative_error(cs.absolute_relative(*hands), x_d)
        errors.append(e)
        J = cs.cooperative_jacobian(*dia10_J_M(q), hands[1], hands[3])
        q = q + h * ck.joint_velocity(J, ck.task_command(np.zeros(12), e, K))
    e0, e1 = errors[0].reshape(4, 3), errors[-1].reshape(4, 3)
    assert np.linalg.norm(e0, axis=1).min() > 0.02
    for k, rate in enumerate((K, K / 2, K, K / 2)):                     # p_a, Q_a, p_r, Q_r
        assert abs(np.linalg.norm(e1[k]) / np.linalg.norm(e0[k]) - math.exp(-rate)) < 0.01, k
    # no error at the goal itself
    np.testing.assert_allclose(cs.cooperative_error(x_d, x_d), 0.0, atol=1e-15)


# ---------------------------------------------------------------------------- virtual sticks (4.10)-(4.14)
def test_a_virtual_stick_lies_along_the_rotated_z_axis_and_its_tip_at_the_hand_plus_the_stick():
    p, Q = RNG.normal(size=3), qu.normalise(RNG.normal(size=4))
    C = qu.from_axis_angle([1.0, 0.0, 0.0], math.pi / 2)                       # Q(π/2, x) of (4.11)
    s = cs.virtual_stick(p, Q, C, 0.4)
    R_v = qu.to_matrix(Q) @ rot([1.0, 0.0, 0.0], math.pi / 2)
    np.testing.assert_allclose(s.u, R_v[:, 2], atol=1e-15)                    # R_v z
    np.testing.assert_allclose(s.r, 0.4 * R_v[:, 2], atol=1e-15)              # (4.10)
    np.testing.assert_allclose(s.p_s, p + 0.4 * R_v[:, 2], atol=1e-15)        # (4.14)
    np.testing.assert_allclose(s.u, -qu.to_matrix(Q)[:, 1], atol=1e-15)       # z of R(x, π/2) is −y of the hand
    assert np.all(cs.virtual_stick(p, Q, C, 0.0).p_s == p)


@pytest.mark.parametrize('b', ARMS)
def test_the_stick_jacobian_is_the_derivative_of_the_dia10_tip(b):
    """[ṗ_s; ω] = [I −S(r); O I] J q̇ against central differences of the tip p_s(q) = p(q) + l R_v(q) z of a
    stick fixed in the hand, on each DIA10 chain at random joints."""
    chain, q = TREE.chain(b), QM[2][TREE.branch_indices(b)]
    C = qu.from_axis_angle([1.0, 0.0, 0.0], -math.pi / 2)

    def tip(q):
        return cs.virtual_stick(*cs.hand_pose(chain.frame_transforms(q)[-1]), C, 0.4).p_s
    r = cs.virtual_stick(*cs.hand_pose(chain.frame_transforms(q)[-1]), C, 0.4).r
    J_s, J = cs.stick_jacobian(cs.hand_jacobian(chain, q), r), cs.hand_jacobian(chain, q)
    fd = np.column_stack([(tip(q + 1e-6 * e) - tip(q - 1e-6 * e)) / 2e-6 for e in np.eye(q.size)])
    np.testing.assert_allclose(J_s[:3], fd, atol=1e-8)
    np.testing.assert_allclose(J_s[3:], J[3:], atol=0)                         # the stick turns with the hand
    assert np.abs(J_s[:3] - J[:3]).max() > 0.05                                # the tip is not the hand


# ---------------------------------------------------------------------------- input checks
P, Q = np.zeros(3), qu.IDENTITY


@pytest.mark.parametrize('call, match', [
    (lambda: cs.absolute_relative(np.zeros(2), Q, P, Q), r'p_1: expected shape \(\.\.\., 3\)'),
    (lambda: cs.absolute_relative(P, Q, [0.0, np.nan, 0.0], Q), 'p_2: every entry must be finite'),
    (lambda: cs.absolute_relative(P, [1.0, 0.2, 0.0, 0.0], P, Q), 'Q_1: a rotation needs a unit quaternion'),
    (lambda: cs.hand_poses(P, Q, P, [0.0, 0.0, 0.0, 0.0]), 'Q_r: a rotation needs a unit quaternion'),
    (lambda: cs.cooperative_jacobian(np.zeros((3, 7)), np.zeros((3, 7))), 'J_1: expected a 6 x n'),
    (lambda: cs.cooperative_jacobian(np.zeros((6, 7)), np.full((6, 7), np.inf)), 'J_2: every entry must be finite'),
    (lambda: cs.cooperative_jacobian(np.zeros((6, 7)), np.zeros((6, 8))), 'same joint vector'),
    (lambda: cs.cooperative_jacobian(np.zeros((6, 7)), np.zeros((6, 7)), Q), 'both hand quaternions'),
    (lambda: cs.hand_velocities(np.zeros(5), np.zeros(6)), r'v_a: expected shape \(\.\.\., 6\)'),
    (lambda: cs.joint_space_jacobian(np.zeros((6, 3)), [0, 1, 1], 5), 'distinct indices'),
    (lambda: cs.joint_space_jacobian(np.zeros((6, 3)), [0, 1, 5], 5), 'distinct indices'),
    (lambda: cs.joint_space_jacobian(np.zeros((6, 3)), [0, 1], 5), 'one column per entry'),
    (lambda: cs.hand_pose(np.diag([1.0, 1.0, -1.0, 1.0])), 'not a rotation matrix'),
    (lambda: cs.cooperative_error((P, Q, P, Q), (P, [0.0, 0.0, 0.0, 0.0], P, Q)), r'Q_a\^d: a rotation needs a unit'),
    (lambda: cs.cooperative_error((P, Q, P, Q), (P, Q, [np.nan] * 3, Q)), r'p_r\^d: every entry must be finite'),
    (lambda: cs.virtual_stick(P, Q, Q, -0.1), 'length: a stick length must be >= 0'),
    (lambda: cs.virtual_stick(P, Q, Q, np.nan), 'length: every entry must be finite'),
    (lambda: cs.virtual_stick(P, Q, [0.0, 1.0, 0.0, 1.0], 0.4), 'C: a rotation needs a unit quaternion'),
    (lambda: cs.stick_jacobian(np.zeros((3, 7)), P), 'J: expected a 6 x n'),
    (lambda: cs.stick_jacobian(np.zeros((6, 7)), np.zeros(2)), r'r: expected shape \(\.\.\., 3\)'),
])
def test_bad_input_is_a_clear_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()
