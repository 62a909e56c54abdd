"""The generated URDF loads in PyBullet and Pinocchio and both see the DH arm and its inertias."""

import os
import tempfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from coop_teleop_description import load_arm

pin = pytest.importorskip('pinocchio')

ROBOTS = ['planar3', 'motoman_dia10_right', 'motoman_dia10_left', 'onedof']
BASE = ([0.4, -0.3, 0.2], [0.3, -0.2, 0.7])


def placed(name):
    return load_arm(name).placed(*BASE)


def expected_body_inertia(arm, i):
    """LinkInertia i (DH frame i) expressed in the URDF frame of joint i: frame i-1 moved by q_i,
    from which DH frame i is the constant T = Rz(θ)Tz(d)Tx(a)Rx(α)."""
    T = arm.joints[i].fixed_transform()
    link = arm.links[i]
    return link.mass, T[:3, :3] @ link.com + T[:3, 3], T[:3, :3] @ link.inertia @ T[:3, :3].T


@pytest.mark.parametrize('name', ROBOTS)
def test_urdf_structure(name):
    arm = placed(name)
    root = ET.fromstring(arm.urdf())
    joints = root.findall('joint')
    movable = [j for j in joints if j.get('type') != 'fixed']
    assert [j.get('name') for j in movable] == list(arm.joint_names)
    assert all(j.find('dynamics').get('damping') == '0' and j.find('dynamics').get('friction') == '0' for j in movable)
    assert all(j.find('axis').get('xyz') == '0 0 1' for j in movable)
    masses = [float(l.find('inertial/mass').get('value')) for l in root.findall('link') if l.find('inertial') is not None]
    assert sum(masses) == pytest.approx(arm.total_mass, rel=1e-12)
    assert root.findall('link/collision') == []
    assert all(l.find('visual') is not None for l in root.findall('link') if l.get('name') != 'world')
    names = {l.get('name') for l in root.findall('link')}
    assert arm.ee_link_name in names
    # prefixing renames every link and joint
    rp = ET.fromstring(arm.urdf(prefix='r_'))
    assert all(l.get('name').startswith('r_') for l in rp.findall('link'))


@pytest.mark.parametrize('name', ROBOTS)
def test_pinocchio_kinematics_and_inertias_match_the_description(name):
    arm = placed(name)
    model = pin.buildModelFromXML(arm.urdf())
    data = model.createData()
    assert model.nq == model.nv == arm.n
    fid = model.getFrameId(arm.ee_link_name)
    rng = np.random.default_rng(11)
    for q in rng.uniform(-2.5, 2.5, (10, arm.n)):
        pin.framesForwardKinematics(model, data, q)
        T = arm.frame_transforms(q)[-1]
        np.testing.assert_allclose(data.oMf[fid].translation, T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(data.oMf[fid].rotation, T[:3, :3], atol=1e-12)
    for i in range(arm.n):
        m, c, I = expected_body_inertia(arm, i)
        Y = model.inertias[i + 1]
        assert Y.mass == pytest.approx(m, rel=1e-12)
        np.testing.assert_allclose(Y.lever, c, atol=1e-12)
        np.testing.assert_allclose(Y.inertia, I, atol=1e-12)
    assert sum(model.inertias[j].mass for j in range(model.njoints)) == pytest.approx(arm.total_mass)


def _pybullet_body(p, cid, arm):
    with tempfile.NamedTemporaryFile('w', suffix='.urdf', delete=False) as f:
        f.write(arm.urdf())
        path = f.name
    try:
        body = p.loadURDF(path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    finally:
        os.unlink(path)
    return body


@pytest.mark.parametrize('name', ROBOTS)
def test_pybullet_loads_it_with_the_same_kinematics_and_masses(name):
    p = pytest.importorskip('pybullet')
    arm = placed(name)
    cid = p.connect(p.DIRECT)
    try:
        body = _pybullet_body(p, cid, arm)
        nj = p.getNumJoints(body, physicsClientId=cid)
        info = [p.getJointInfo(body, j, physicsClientId=cid) for j in range(nj)]
        movable = [j for j in range(nj) if info[j][2] != p.JOINT_FIXED]
        assert [info[j][1].decode() for j in movable] == list(arm.joint_names)
        kinds = {p.JOINT_REVOLUTE: 'revolute', p.JOINT_PRISMATIC: 'prismatic'}
        assert [kinds[info[j][2]] for j in movable] == [jt.kind for jt in arm.joints]
        ee = [j for j in range(nj) if info[j][12].decode() == arm.ee_link_name][0]
        total = sum(p.getDynamicsInfo(body, j, physicsClientId=cid)[0] for j in range(-1, nj))
        assert total == pytest.approx(arm.total_mass, rel=1e-9)
        rng = np.random.default_rng(5)
        for q in rng.uniform(-2.0, 2.0, (5, arm.n)):
            for k, j in enumerate(movable):
                p.resetJointState(body, j, q[k], physicsClientId=cid)
            ls = p.getLinkState(body, ee, computeForwardKinematics=True, physicsClientId=cid)
            np.testing.assert_allclose(ls[4], arm.ee_position(q), atol=1e-6)
        # principal moments and centre of mass of each moving link as described
        for i, j in enumerate(movable):
            di = p.getDynamicsInfo(body, j, physicsClientId=cid)
            m, c, I = expected_body_inertia(arm, i)
            assert di[0] == pytest.approx(m, rel=1e-9)
            np.testing.assert_allclose(sorted(di[2]), np.linalg.eigvalsh(I), atol=1e-7)
            np.testing.assert_allclose(di[3], c, atol=1e-7)    # local inertial position in the link frame
    finally:
        p.disconnect(cid)
