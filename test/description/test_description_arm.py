"""Robot descriptions: YAML loading, validation, variants (DH tables of 4.2.2, Table D.1, 4.1.3)."""

import math

import numpy as np
import pytest
import yaml

from coop_teleop_description import (ArmDescription, DHJoint, LinkInertia, config_dir, load_arm,
                                     matrix_to_rpy, rpy_to_matrix)
from coop_teleop_description.arm import available_arms

ROBOTS = ['planar3', 'motoman_dia10_right', 'motoman_dia10_left', 'onedof']


def dh_matrix(d, a, alpha, theta):
    """Independent textbook DH matrix Rz(θ) Tz(d) Tx(a) Rx(α)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0, sa, ca, d],
                     [0, 0, 0, 1.0]])


def test_config_dir_has_robots_and_all_files_load():
    assert (config_dir() / 'robots').is_dir()
    assert set(ROBOTS) <= set(available_arms())
    for name in ROBOTS:
        arm = load_arm(name)
        assert arm.name == name
        assert len(arm.joints) == len(arm.links) == len(arm.joint_names) == arm.n


def test_planar3_is_the_arm_of_4_2_2():
    arm = load_arm('planar3')
    assert arm.n == 3
    np.testing.assert_allclose(arm.kinematic_parameters(), [0.39, 0.33, 0.21])
    assert arm.kinematic_parameter_names == [(0, 'a'), (1, 'a'), (2, 'a')]
    assert arm.kinematic_parameter_labels == ['a1', 'a2', 'a3']
    assert all(j.kind == 'revolute' and j.alpha == 0 and j.d == 0 for j in arm.joints)
    # horizontal plane: the end-effector height never changes, and the reach is Σ b
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, (20, 3)):
        assert abs(arm.ee_position(q)[2]) < 1e-15
    np.testing.assert_allclose(arm.ee_position([0, 0, 0]), [0.93, 0, 0], atol=1e-15)
    assert arm.total_mass == pytest.approx(6.5)


@pytest.mark.parametrize('side,d2,alpha2', [('right', 0.380, -math.pi / 2), ('left', -0.380, math.pi / 2)])
def test_motoman_tables_match_table_d1(side, d2, alpha2):
    arm = load_arm(f'motoman_dia10_{side}')
    assert arm.n == 8
    d = [1.337, d2, 0, -0.390, 0, 0.330, 0, 0.210]
    alpha = [-math.pi / 2, alpha2, -math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, -math.pi / 2, 0]
    np.testing.assert_allclose([j.d for j in arm.joints], d)
    np.testing.assert_allclose([j.a for j in arm.joints], 0)
    np.testing.assert_allclose([j.alpha for j in arm.joints], alpha)
    np.testing.assert_allclose(arm.kinematic_parameters(), [1.337, d2, -0.390, 0.330, 0.210])
    assert arm.kinematic_parameter_labels == ['d1', 'd2', 'd4', 'd6', 'd8']
    assert arm.joint_names[0] == 'joint_1'          # shared torso joint, same name in both files
    assert all(l.mass > 0 for l in arm.links)


def test_onedof_is_a_1kg_slider_along_world_x_with_no_kinematic_parameters():
    arm = load_arm('onedof')
    assert arm.n == 1 and arm.joints[0].kind == 'prismatic'
    assert arm.kinematic_parameters().shape == (0,)
    assert arm.total_mass == pytest.approx(1.0)
    np.testing.assert_allclose(arm.ee_position([0.25]), [0.25, 0, 0], atol=1e-15)


@pytest.mark.parametrize('name', ROBOTS)
def test_frame_transforms_are_the_product_of_textbook_dh_matrices(name):
    arm = load_arm(name).placed([0.5, -0.2, 0.1], [0.1, 0.2, -0.3])
    rng = np.random.default_rng(7)
    q = rng.uniform(-2, 2, arm.n)
    T = arm.base.copy()
    for j, qi in zip(arm.joints, q):
        if j.kind == 'revolute':
            T = T @ dh_matrix(j.d, j.a, j.alpha, j.theta + qi)
        else:
            T = T @ dh_matrix(j.d + qi, j.a, j.alpha, j.theta)
    np.testing.assert_allclose(arm.frame_transforms(q)[-1], T, atol=1e-13)
    np.testing.assert_allclose(arm.ee_position(q), T[:3, 3], atol=1e-13)


def test_placed_moves_the_base_only():
    arm = load_arm('planar3')
    moved = arm.placed([1.0, 2.0, 0.5], [0, 0, math.pi / 2], name='right')
    assert moved.name == 'right' and arm.name == 'planar3'
    q = [0.3, -0.2, 0.4]
    p0 = arm.ee_position(q)
    np.testing.assert_allclose(moved.ee_position(q), [1.0 - p0[1], 2.0 + p0[0], 0.5], atol=1e-14)
    np.testing.assert_allclose(arm.base, np.eye(4))


def test_with_kinematic_parameters_and_scaled():
    arm = load_arm('motoman_dia10_right')
    b = arm.kinematic_parameters()
    b2 = b * np.array([1.0, 2.0, 0.5, 1.5, 1.0])
    arm2 = arm.with_kinematic_parameters(b2)
    np.testing.assert_allclose(arm2.kinematic_parameters(), b2)
    assert arm2.joints[1].d == pytest.approx(b[1] * 2.0) and arm2.joints[2].d == 0.0
    # the structure is kept even if a parameter is set to zero
    b3 = b.copy()
    b3[0] = 0.0
    assert len(arm.with_kinematic_parameters(b3).kinematic_parameters()) == len(b)
    with pytest.raises(ValueError):
        arm.with_kinematic_parameters(b[:3])
    with pytest.raises(ValueError):
        arm.with_kinematic_parameters(np.full_like(b, np.nan))
    nom = arm.scaled(1.1, 1.2)
    np.testing.assert_allclose(nom.kinematic_parameters(), 1.1 * b)
    for l0, l1 in zip(arm.links, nom.links):
        assert l1.mass == pytest.approx(1.2 * l0.mass)
        np.testing.assert_allclose(l1.inertia, 1.2 * l0.inertia)
        np.testing.assert_allclose(l1.com, l0.com)
    assert [j.alpha for j in nom.joints] == [j.alpha for j in arm.joints]
    with pytest.raises(ValueError):
        arm.scaled(0.0, 1.0)
    with pytest.raises(ValueError):
        arm.scaled(1.0, -1.0)


def test_rpy_round_trip_including_gimbal_lock():
    rng = np.random.default_rng(0)
    for rpy in list(rng.uniform(-3, 3, (50, 3))) + [[0.3, math.pi / 2, 0.0], [0.2, -math.pi / 2, 0.0],
                                                   [0.4, math.pi / 2, 0.7]]:
        R = rpy_to_matrix(rpy)
        np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(R)), R, atol=1e-12)


def test_rod_link_inertia_is_a_uniform_cylinder_between_the_joints():
    arm = load_arm('planar3')
    l1 = arm.links[0]      # 3 kg rod of length 0.39, radius 0.025 along x of frame 1, ending at its origin
    np.testing.assert_allclose(l1.com, [-0.195, 0, 0], atol=1e-15)
    np.testing.assert_allclose(np.diag(l1.inertia),
                               [0.5 * 3 * 0.025 ** 2] + [3 * (3 * 0.025 ** 2 + 0.39 ** 2) / 12] * 2, rtol=1e-12)
    l3 = arm.links[2]      # 1 kg rod + 0.5 kg point mass at the tip (frame 3 origin)
    assert l3.mass == pytest.approx(1.5)
    np.testing.assert_allclose(l3.com, [(-0.105 * 1.0) / 1.5, 0, 0], atol=1e-15)


# ---------------------------------------------------------------------------- validation
def _write(tmp_path, spec, name='robot.yaml'):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(spec))
    return p


def _good_spec():
    return {'name': 'two', 'joints': [
        {'d': 0.0, 'a': 0.3, 'alpha': 0.0, 'link': {'rod': {'mass': 1.0, 'radius': 0.02}}},
        {'d': 0.1, 'a': 0.2, 'alpha': 0.5, 'link': {'mass': 1.0, 'com': [0, 0, 0], 'inertia': [0.01, 0.01, 0.01]}}]}


def test_loading_from_a_path_works(tmp_path):
    arm = load_arm(_write(tmp_path, _good_spec()))
    assert arm.n == 2 and arm.name == 'two'
    np.testing.assert_allclose(arm.kinematic_parameters(), [0.3, 0.1, 0.2])
    assert arm.kinematic_parameter_labels == ['a1', 'd2', 'a2']


@pytest.mark.parametrize('mutate,match', [
    (lambda s: s.update(colour='red'), 'unknown key'),
    (lambda s: s['joints'][0].update(offset=1.0), 'unknown key'),
    (lambda s: s['joints'][1]['link'].update(com=[0, 0]), 'com'),
    (lambda s: s['joints'][1]['link'].update(mass=-1.0), '>= 0'),
    (lambda s: s['joints'][0]['link']['rod'].update(mass=-2.0), '>= 0'),
    (lambda s: s['joints'][1]['link'].update(inertia=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]), 'positive semi-definite'),
    (lambda s: s['joints'][1]['link'].update(inertia=[1.0, 1.0, 5.0]), 'triangle'),
    (lambda s: s['joints'][1]['link'].update(inertia=[1.0, 2.0]), 'inertia'),
    (lambda s: s['joints'][0].update(kind='helical'), 'kind'),
    (lambda s: s['joints'][0].pop('alpha'), 'missing'),
    (lambda s: s['joints'][0].update(d='abc'), 'number'),
    (lambda s: [j.update(name='j') for j in s['joints']], 'distinct'),
    (lambda s: s.update(joints=[]), 'non-empty'),
    (lambda s: s.update(base={'xyz': [0, 0]}), 'base.xyz'),
    (lambda s: s['joints'][1]['link'].pop('com'), 'missing'),
])
def test_bad_files_raise_clear_value_errors(tmp_path, mutate, match):
    spec = _good_spec()
    mutate(spec)
    with pytest.raises(ValueError, match=match):
        load_arm(_write(tmp_path, spec))


def test_unknown_robot_name_lists_the_available_ones():
    with pytest.raises(ValueError, match='planar3'):
        load_arm('no_such_robot')


def test_direct_construction_validates():
    j = DHJoint(0.0, 0.3, 0.0)
    li = LinkInertia(1.0, np.zeros(3), np.eye(3) * 0.01)
    with pytest.raises(ValueError):
        ArmDescription('x', (j, j), (li,))
    with pytest.raises(ValueError):
        ArmDescription('x', (j,), (li,), base=np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(ValueError):
        DHJoint(0.0, float('nan'), 0.0)
    with pytest.raises(ValueError):
        LinkInertia(-1.0, np.zeros(3), np.eye(3))


def test_config_dir_environment_override(tmp_path, monkeypatch):
    (tmp_path / 'robots').mkdir()
    (tmp_path / 'robots' / 'mine.yaml').write_text(yaml.safe_dump(_good_spec()))
    monkeypatch.setenv('COOP_TELEOP_CONFIG', str(tmp_path))
    assert config_dir() == tmp_path.resolve()
    assert load_arm('mine').n == 2
    monkeypatch.setenv('COOP_TELEOP_CONFIG', str(tmp_path / 'missing'))
    with pytest.raises(FileNotFoundError):
        config_dir()
