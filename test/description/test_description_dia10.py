"""The 15-joint Motoman DIA10 (thesis Appendix D, Table D.1): one URDF for PyBullet and Pinocchio.

Both engines load the same file (``RobotTree.urdf()`` from config/robots/motoman_dia10.yaml)
and must give the end-effector poses of the DH product of Table D.1 (right arm
q1, q2..q8; left arm q1, q9..q15) at random joint angles.
"""

import math

import numpy as np
import pinocchio as pin
import pybullet as p
import pytest

from coop_teleop_description import load_arm, load_tree

RNG = np.random.default_rng(1510)
QS = [np.zeros(15)] + [RNG.uniform(-math.pi, math.pi, 15) for _ in range(6)]


@pytest.fixture(scope='module')
def tree():
    return load_tree('motoman_dia10')


def table_d1(q_M):
    """The DH product of Table D.1 written out here (independent of the robot files)."""
    h = math.pi / 2
    right = [(1.337, -h), (0.380, -h), (0.0, -h), (-0.390, -h), (0.0, -h), (0.330, h), (0.0, -h), (0.210, 0.0)]
    left = [(1.337, -h), (-0.380, h), (0.0, -h), (-0.390, -h), (0.0, -h), (0.330, h), (0.0, -h), (0.210, 0.0)]

    def fk(rows, q):
        T = np.eye(4)
        for (d, al), qi in zip(rows, q):
            c, s, ca, sa = math.cos(qi), math.sin(qi), math.cos(al), math.sin(al)
            T = T @ np.array([[c, -s * ca, s * sa, 0.0], [s, c * ca, -c * sa, 0.0], [0, sa, ca, d], [0, 0, 0, 1]])
        return T
    return {'right': fk(right, q_M[:8]), 'left': fk(left, np.concatenate([q_M[:1], q_M[8:]]))}


def test_tree_has_15_joints_in_the_order_of_d3a(tree):
    assert tree.n == 15
    assert tree.joint_names == [f'joint_{i}' for i in range(1, 16)]
    assert tree.branch_indices('right') == list(range(8))
    assert tree.branch_indices('left') == [0] + list(range(8, 15))
    assert tree.total_mass == pytest.approx(40.0 + 2 * 26.0)
    # each chain is exactly its arm file (what a per-arm controller uses)
    for b in ('right', 'left'):
        arm = load_arm(f'motoman_dia10_{b}')
        assert tree.chain(b).joints == arm.joints and tree.chain(b).joint_names == arm.joint_names


def test_urdf_has_every_joint_once(tree):
    urdf = tree.urdf()
    for i in range(1, 16):
        assert urdf.count(f'<joint name="joint_{i}" ') == 1
    assert urdf.count('type="revolute"') == 15


@pytest.mark.parametrize('k', range(len(QS)))
def test_pybullet_and_pinocchio_match_the_dh_tables(tree, k, tmp_path_factory):
    q = QS[k]
    ref = table_d1(q)
    # the robot files give the same DH product
    for b, T in tree.ee_transforms(q).items():
        np.testing.assert_allclose(T, ref[b], atol=1e-12)
    urdf = tree.urdf()
    # Pinocchio
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    assert model.nq == 15
    q_pin = np.zeros(model.nq)
    for name, qi in zip(tree.joint_names, q):
        q_pin[model.joints[model.getJointId(name)].idx_q] = qi
    pin.framesForwardKinematics(model, data, q_pin)
    for b in ('right', 'left'):
        M = data.oMf[model.getFrameId(tree.ee_link(b))]
        np.testing.assert_allclose(M.translation, ref[b][:3, 3], atol=1e-12)
        np.testing.assert_allclose(M.rotation, ref[b][:3, :3], atol=1e-12)
    # PyBullet (DIRECT; link frames in single precision)
    path = tmp_path_factory.mktemp('dia10') / 'dia10.urdf'
    path.write_text(urdf)
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        joints = {p.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
                  for j in range(p.getNumJoints(body, physicsClientId=cid))}
        links = {p.getJointInfo(body, j, physicsClientId=cid)[12].decode(): j for j in joints.values()}
        assert sum(p.getJointInfo(body, j, physicsClientId=cid)[2] == p.JOINT_REVOLUTE
                   for j in joints.values()) == 15
        for name, qi in zip(tree.joint_names, q):
            p.resetJointState(body, joints[name], float(qi), physicsClientId=cid)
        for b in ('right', 'left'):
            ls = p.getLinkState(body, links[tree.ee_link(b)], computeForwardKinematics=True, physicsClientId=cid)
            np.testing.assert_allclose(ls[4], ref[b][:3, 3], atol=1e-6)
            R = np.array(p.getMatrixFromQuaternion(ls[5])).reshape(3, 3)
            np.testing.assert_allclose(R, ref[b][:3, :3], atol=1e-6)
    finally:
        p.disconnect(cid)


def test_branch_dynamics_equal_the_arm_file(tree):
    """With the torso held, each arm of the tree is its own chain: the tree's mass matrix
    block and gravity of joints 2-8 (9-15) equal those of the arm file alone; the torso
    row sees both arms (its inertia is larger than in either file)."""
    model = pin.buildModelFromXML(tree.urdf())
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data = model.createData()
    q = QS[3]
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(model, data, q)
    for b in ('right', 'left'):
        idx = tree.branch_indices(b)
        arm_model = pin.buildModelFromXML(tree.chain(b).urdf())
        arm_model.gravity.linear = np.array([0.0, 0.0, -9.81])
        ad = arm_model.createData()
        Ma = pin.crba(arm_model, ad, q[idx])
        Ma = np.triu(Ma) + np.triu(Ma, 1).T
        ga = pin.computeGeneralizedGravity(arm_model, ad, q[idx])
        np.testing.assert_allclose(M[np.ix_(idx[1:], idx[1:])], Ma[1:, 1:], atol=1e-10)
        np.testing.assert_allclose(g[idx[1:]], ga[1:], atol=1e-10)
        assert M[0, 0] > Ma[0, 0] + 1e-3


def test_bad_trees_are_rejected(tmp_path):
    from coop_teleop_description.tree import tree_from_dict
    with pytest.raises(ValueError, match='robot tree'):
        load_arm('motoman_dia10')
    with pytest.raises(ValueError, match='shared row 1 .* differs'):
        tree_from_dict({'branches': {'a': 'motoman_dia10_right', 'b': 'planar3'}})
    with pytest.raises(ValueError, match='at least two'):
        tree_from_dict({'branches': {'a': 'motoman_dia10_right'}})
    with pytest.raises(ValueError, match='unknown key'):
        tree_from_dict({'branches': {}, 'torso': 1})
