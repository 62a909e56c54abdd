"""The compiled kernels of the slave controller (coop_teleop_slave.kernels): where their cache goes,
that a second process loads them from it instead of compiling, and that the compiled maths agrees
with the reference DH kinematics and the thesis identities."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from coop_teleop_description import load_arm
from coop_teleop_slave import kernels
from coop_teleop_slave.cooperative import ContactForces
from coop_teleop_slave.kinematics import ArmKinematics

SLAVE_SRC = Path(kernels.__file__).resolve().parents[1]


def _can_write_under(*roots):
    roots = [str(r) for r in roots]
    return lambda path, mode: any(str(path).startswith(r) for r in roots)


def test_cache_stays_in_numbas_places_when_one_can_be_written(tmp_path):
    here, user = tmp_path / 'pkg', tmp_path / 'home' / '.cache'
    here.mkdir()
    user.mkdir(parents=True)
    assert kernels.fallback_cache_dir(str(here), str(user), _can_write_under(here)) is None
    assert kernels.fallback_cache_dir(str(here), str(user), _can_write_under(user)) is None
    # the user cache does not exist yet: its nearest existing parent decides
    assert kernels.fallback_cache_dir(str(here), str(tmp_path / 'nohome' / '.cache'),
                                      _can_write_under(tmp_path / 'nohome', tmp_path)) is None


def test_cache_falls_back_to_the_temporary_directory_for_a_read_only_install(tmp_path):
    here, user = tmp_path / 'site-packages' / 'coop_teleop_slave', tmp_path / 'home' / '.cache'
    here.mkdir(parents=True)
    user.mkdir(parents=True)
    chosen = kernels.fallback_cache_dir(str(here), str(user), lambda path, mode: False)
    assert chosen is not None and Path(chosen).parent == Path(tempfile.gettempdir())


_CHILD = """
import json, numpy as np
from coop_teleop_slave import kernels as k
inv, status, rel = k.inverse_spd_small(np.array([[2.0, 0.5], [0.5, 1.0]]))
d = k.inverse_spd_small
print(json.dumps({'inv': inv.tolist(), 'status': status, 'hits': sum(d.stats.cache_hits.values()),
                  'misses': sum(d.stats.cache_misses.values())}))
"""


def _child(env):
    r = subprocess.run([sys.executable, '-c', _CHILD], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_second_process_loads_the_compiled_kernel_from_the_cache(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / 'cache'),
               PYTHONPATH=os.pathsep.join([str(SLAVE_SRC), os.environ.get('PYTHONPATH', '')]))
    first = _child(env)
    assert first['misses'] == 1 and first['hits'] == 0          # compiled, written to NUMBA_CACHE_DIR
    assert any((tmp_path / 'cache').rglob('*.nbi'))
    second = _child(env)
    assert second['hits'] == 1 and second['misses'] == 0        # loaded, not compiled
    assert second['inv'] == first['inv']
    np.testing.assert_allclose(first['inv'], np.linalg.inv([[2.0, 0.5], [0.5, 1.0]]), rtol=1e-15)


# ---------------------------------------------------------------------------- the maths, against numpy
@pytest.mark.parametrize('name', ['planar3', 'motoman_dia10_right'])
def test_compiled_rotations_equal_the_reference_dh_products(name):
    arm = load_arm(name)
    kin = ArmKinematics(arm)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-2, 2, arm.n)
        np.testing.assert_allclose(kin.rotations(q), arm.frame_transforms(q)[:, :3, :3], atol=1e-13)


def test_jacobian_derivative_is_the_time_derivative_of_the_jacobian():
    arm = load_arm('motoman_dia10_right')
    kin = ArmKinematics(arm)
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-1, 1, arm.n), rng.normal(size=arm.n)
    b = arm.kinematic_parameters()
    h = 1e-6
    fd = (kin.jacobian(q + h * qd, b) - kin.jacobian(q - h * qd, b)) / (2 * h)
    np.testing.assert_allclose(kin.jacobian_derivative(q, qd, b), fd, atol=1e-7)
    # W b = J q̇ (3.9) and F b = Jᵀ f (3.34) for a revolute arm
    f = rng.normal(size=3)
    np.testing.assert_allclose(kin.regressor_W(q, qd) @ b, kin.jacobian(q, b) @ qd, atol=1e-13)
    np.testing.assert_allclose(kin.regressor_F(q, f) @ b, kin.jacobian(q, b).T @ f, atol=1e-13)


def test_contact_forces_keep_the_dynamic_constraint():
    normals = [[1.0, 0.2, 0.0], [-1.0, 0.0, 0.1], [0.0, -1.0, 0.0]]
    cf = ContactForces(normals, 2.0, (0.0, 0.0, -9.81), shares=[1.0, 2.0, 1.0])
    for grasp in (4.0, np.array([1.0, 3.0, 2.0])):
        f = cf(grasp)
        np.testing.assert_allclose(f.sum(axis=0), 2.0 * np.array([0.0, 0.0, 9.81]), atol=1e-12)   # (3.21)
        g = np.broadcast_to(grasp, (3,))
        d = np.asarray(normals) / np.linalg.norm(normals, axis=1)[:, None]
        internal = g[:, None] * d
        np.testing.assert_allclose(f, internal - internal.mean(axis=0) + cf._still, atol=1e-14)
    with pytest.raises(ValueError, match='finite'):
        cf(float('nan'))


@pytest.mark.parametrize('m', [1, 2, 3])
def test_closed_form_inverse_equals_numpys_and_reports_singular_matrices(m):
    rng = np.random.default_rng(5 + m)
    for _ in range(20):
        B = rng.normal(size=(m, m + 2))
        A = B @ B.T + 1e-3 * np.eye(m)
        inv, status, rel = kernels.inverse_spd_small(A)
        assert status == kernels.SINGULAR_NONE and rel > 0
        np.testing.assert_allclose(inv, np.linalg.inv(A), rtol=1e-9, atol=1e-12)
    if m > 1:
        v = rng.normal(size=m)
        inv, status, rel = kernels.inverse_spd_small(np.outer(v, v))          # rank one
        assert status == kernels.SINGULAR_DET and abs(rel) < 1e-12 and not inv.any()
    for bad in (np.zeros((m, m)), np.full((m, m), np.nan)):
        inv, status, _ = kernels.inverse_spd_small(bad)
        assert status == kernels.SINGULAR_SCALE and not inv.any()


def test_adaptation_rate_of_each_law_is_its_formula():
    rng = np.random.default_rng(6)
    l, m = 4, 2
    G = rng.normal(size=(l, l))
    Gamma_k = G @ G.T
    Z, eps, force_term, Wt_f = rng.normal(size=(m, l)), rng.normal(size=m), rng.normal(size=l), rng.normal(size=l)
    gamma_eps = 0.7
    expected = {'none': np.zeros(l), 'gradient': Gamma_k @ force_term,
                'composite': Gamma_k @ (gamma_eps * Z.T @ eps + force_term),
                'combined': Gamma_k @ (gamma_eps * Z.T @ eps + force_term + Wt_f)}
    for law, want in expected.items():
        got = kernels.adaptation_rate(kernels.LAW_CODES[law], Gamma_k, gamma_eps, Z, eps, force_term, Wt_f)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13, err_msg=law)
