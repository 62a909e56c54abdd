"""Table 4.2's gains as printed (transport_thesis_gains, dt 0.5 ms), shortened: the plain loop
keeps the grasp and its errors fall, the graph equals the plain loop on the same ticks, and
the runner warns about the sampled damper at 1 ms and not at 0.5 ms.

The 80 s criteria at 0 / 50 / 200 ms and the step study are in docs/deviations.md
(``python tools/thesis_gains.py``). Bounds here, from the measured 3 s floor run (windows of
0.5 s, worst arm): object velocity error RMS 18.4 mm/s over 0-0.5 s and 0.32 mm/s over
2-2.5 s, grasp force error RMS 6.6 N and 0.86 N, max ‖ε‖ 61 mm and 3.0 mm, the contacts'
smallest deformation 4.0 mm (the initial 2 N squeeze on 500 N/m). The force loop's
λ_k = 1 rad/s rings (1.4 N over 2.5-3 s), so the force bound is a fall, not the 80 s one.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from coop_teleop_bringup import analysis
from coop_teleop_bringup.faults.common import recorded_floor
from coop_teleop_bringup.runner import run
from coop_teleop_description.scenario import load_scenario
from coop_teleop_slave.sampling import sampling_margin, sampling_warnings

DESIRED_SPEED = 0.1 * np.pi / 16
FLOOR_S, GRAPH_S = 2.5, 0.6

_spec = importlib.util.spec_from_file_location(
    'thesis_gains', Path(__file__).resolve().parents[2] / 'tools' / 'thesis_gains.py')
thesis_gains = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(thesis_gains)


def csv(path):
    return np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)


@pytest.fixture(scope='module')
def floor():
    sc = load_scenario('transport_thesis_gains', [f'duration_s={FLOOR_S}'])
    return sc, recorded_floor(sc)


def _errors(sc, out):
    """(t, velocity error norm, t_diag, force error norm, ‖ε‖), worst arm, as tools/thesis_gains.py."""
    tr = out['truth']
    v_ref = thesis_gains.reference_velocity(out, sc, tr['t'])
    verr = np.linalg.norm(tr['v_o'][:, :2] - v_ref[:, :2], axis=1)
    d = out['diag']
    ferr = np.max([np.linalg.norm(d[a]['f_tilde'], axis=1) for a in d], axis=0)
    eps = np.max([np.linalg.norm(d[a]['eps'], axis=1) for a in d], axis=0)
    return tr['t'], verr, d['right']['t'], ferr, eps


def test_printed_gains_keep_the_grasp_and_the_errors_fall_in_the_plain_loop(floor):
    sc, out = floor
    assert sc.dt_s == 0.0005 and sc.controller.gains.K_d == 20.0
    assert sc.controller.gains.lambda_k == 1.0 and sc.controller.gains.Gamma_k == 100.0
    tr = out['truth']
    assert not tr['released'] and tr['dn'].min() > 3e-3          # 4.0 mm measured: the initial squeeze
    t, verr, td, ferr, eps = _errors(sc, out)

    def rms(x, tt, a, b):
        s = (tt >= a) & (tt < b)
        return float(np.sqrt(np.mean(x[s] ** 2)))
    v0, v1 = rms(verr, t, 0.0, 0.5), rms(verr, t, 2.0, 2.5)
    assert v1 < 0.1 * DESIRED_SPEED and v1 < v0 / 5               # 0.32 vs 1.96 mm/s and 18.4 / 5
    f0, f1 = rms(ferr, td, 0.0, 0.5), rms(ferr, td, 2.0, 2.5)
    assert f1 < f0 / 4                                            # 0.86 N from 6.6 N
    late = td >= 2.0
    assert eps[late].max() < eps[td < 0.5].max() / 10             # 3.0 mm from 61 mm
    assert np.linalg.norm(tr['v_o'][:, :2], axis=1).max() < 1.2 * DESIRED_SPEED   # no fling: 19.9 mm/s
    assert analysis.passivity(out['tank_master'], out['tank_slave'])['max_created_J'] <= 1e-9


def test_graph_equals_the_plain_loop_and_does_not_warn_at_the_chosen_step(floor, tmp_path, capfd):
    sc, out = floor
    s = run('transport_thesis_gains', tmp_path, [f'duration_s={GRAPH_S}'], progress=False, plots=False,
            bag=False, snapshots=False)
    assert 'dt·K_d' not in capfd.readouterr().err
    n = s['plant']['ticks']
    assert n == int(round(GRAPH_S / 0.0005))
    for side in ('master', 'slave'):                       # the plain loop is causal: its first n ticks
        np.testing.assert_array_equal(csv(tmp_path / f'timeseries/tank_{side}.csv'), out[f'tank_{side}'][:n])
    for arm in ('right', 'left'):
        np.testing.assert_array_equal(csv(tmp_path / f'timeseries/arm_{arm}_joints.csv'), out['joints'][arm][:n])
    m = s['metrics']
    assert not m['contact_released'] and m['min_contact_deformation_m'] > 3e-3
    assert s['passivity']['max_created_J'] <= 1e-9
    # the tool's plain-loop velocity error is the graph's metric (same reference, same ticks)
    # (over the controllers' ticks: their diagnostics start with the first command, at 50 ms)
    t, verr, td, _, _ = _errors(sc, out)
    mine = float(np.sqrt(np.mean(verr[(t >= td[0]) & (t < GRAPH_S - 1e-9)] ** 2)))
    assert mine == pytest.approx(m['object_velocity_error_rms']['first_5s'], rel=1e-6)


def test_the_runner_warns_once_about_the_sampled_damper_at_1_ms(tmp_path, capfd):
    run('transport_thesis_gains', tmp_path, ['dt_s=0.001', 'duration_s=0.06'], progress=False, plots=False,
        bag=False, snapshots=False)
    err = capfd.readouterr().err
    assert err.count('dt·K_d/min eig M(q0) = 1.98 at dt_s = 0.001') == 1, err


def test_sampling_margin_is_dt_K_d_over_the_smallest_inertia_eigenvalue():
    from coop_teleop_description import load_arm
    from coop_teleop_slave.dynamics import ArmDynamics
    sc = load_scenario('transport_thesis_gains', ['dt_s=0.001'])
    M = ArmDynamics(load_arm('planar3'), gravity=[0.0, 0.0, 0.0]).mass_matrix(np.array(sc.arms[0].q0))
    expected = 0.001 * 20.0 / np.linalg.eigvalsh(M).min()
    assert [m.value for m in sampling_margin(sc)] == pytest.approx([expected, expected])
    assert 1.9 < expected < 2.0                                     # at the limit: the warning's case
    assert len(sampling_warnings(sc)) == 1                          # one message for both arms
    assert sampling_warnings(load_scenario('transport_thesis_gains')) == []       # 0.99 at 0.5 ms
    assert sampling_warnings(load_scenario('transport_base')) == []              # K_d 5: 0.49
    assert sampling_warnings(load_scenario('onedof_case1')) == []                # no K_d
    # a per-joint K_d: the largest eigenvalue of M⁻¹ K_d counts (the wrist roll: 2 on ~0.0011 kg m²)
    dia = load_scenario('transport_dia10', ['controller.gains.K_d=[20, 20, 10, 5, 2, 1, 2]'])
    assert [m.value > 1.5 for m in sampling_margin(dia)] == [True, True]
