"""Closed-loop harness: Theorem 2 (kinematic control) and Theorem 4 + cascade (dynamic control)
with estimates 10 % off, and bounded errors with force-sensor noise.

The runs are shortened versions of config/scenarios/harness_*.yaml (the full runs and their
figures are in the harness summary); tolerances are stated next to each assertion.
"""

import copy
import json

import numpy as np
import pytest
import yaml

pytest.importorskip('pinocchio')
from coop_teleop_bringup.harness import HarnessError, load_harness_scenario, run_harness  # noqa: E402
from coop_teleop_description import config_dir  # noqa: E402


def scenario(name, **dotted):
    data = yaml.safe_load((config_dir() / 'scenarios' / f'{name}.yaml').read_text())
    for path, value in dotted.items():
        node = data
        keys = path.split('__')
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = value
    return data


def test_theorem_2_kinematic_control_converges_and_V_k_does_not_increase():
    s = run_harness(scenario('harness_kinematic', duration_s=8.0, dt_s=0.002))
    assert s['mode'] == 'velocity' and not s['contact_released']
    assert s['initial']['f_tilde_norm'] == pytest.approx([8.0, 8.0])      # 2 N squeeze, 10 N wanted
    assert s['initial']['b_rel_error'] == pytest.approx([0.1, 0.1])
    fin = s['final']
    assert fin['f_tilde_max'] < 0.02                  # N, from 8 N   (f̃ -> 0)
    assert fin['delta_tilde_max'] < 4e-5              # m             (δ̃ -> 0)
    assert fin['eps_max'] < 1e-3                      # m, from 0.061 (ε -> 0)
    assert fin['velocity_error_max'] < 2e-3           # m/s           (ṗ̃_o -> 0)
    Vk = s['storage']['V_k']
    # (3.30) V̇_k <= 0; sampled at dt = 2 ms the increments are O(dt²): their sum stays < 0.1 % of V_k(0)
    assert Vk['sum_increases_rel'] < 1e-3
    assert Vk['V_end'] < 0.01 * Vk['V0']


def test_too_large_kinematic_adaptation_gain_is_caught_by_the_storage_check():
    """Table 4.2's Γ_k = 100 with the Wᵀf̃ term of (3.15) makes b̂ run away here: the harness must say so."""
    s = run_harness(scenario('harness_kinematic', duration_s=2.0, dt_s=0.002,
                             controller__gains__Gamma_k=100.0))
    assert not s['passed']
    assert not s['checks']['storage_non_increasing']['pass']
    assert s['storage']['V_k']['sum_increases_rel'] > 0.1


def test_theorem_4_cascade_dynamic_control_converges_and_V_d_does_not_increase():
    """3 s: the maxima are over the final window (checks.final_window_s, 2 s), measured at 3 s
    (at 4 s): σ 1.4e-5 (7.8e-6), ε 2.1e-5 (1.3e-5), f̃ 0.020 (0.012), ṗ̃_o 1.7e-3 (1.1e-3)."""
    s = run_harness(scenario('harness_dynamic', duration_s=3.0))
    assert s['mode'] == 'torque' and not s['contact_released']
    assert s['initial']['a_rel_error'] == pytest.approx([0.1, 0.1])
    fin = s['final']
    assert fin['sigma_max'] < 1e-4                    # rad/s        (σ -> 0)
    assert fin['eps_max'] < 1e-4                      # m            (ε -> 0)
    assert fin['f_tilde_max'] < 0.05                  # N, from 8 N  (f̃ -> 0)
    assert fin['velocity_error_max'] < 3e-3           # m/s          (ṗ̃_o -> 0)
    Vd = s['storage']['V_d']
    # (3.46) V̇_d = -σᵀK_dσ - |ε|² <= 0: sampled at 1 ms, increases (if any) stay below 1e-9 V_d(0)
    assert Vd['sum_increases_rel'] < 1e-9
    assert Vd['V_end'] < Vd['V0']


def test_sensor_noise_gives_bounded_small_errors():
    """3 s: RMS over the second half, measured f̃ 0.015 N, ṗ̃_o 1.2e-3 m/s, σ 1.1e-3 rad/s,
    b̂ 0.6 % off (the same at 4 s)."""
    s = run_harness(scenario('harness_dynamic', duration_s=3.0, plant__force_noise_std=0.1))
    assert not s['contact_released']
    rms = s['second_half_rms']
    assert rms['f_tilde'] < 0.1                       # N   (noise: 0.1 N per axis)
    assert rms['velocity_error'] < 5e-3               # m/s
    assert rms['sigma'] < 5e-3                        # rad/s
    assert max(s['final']['b_rel_error']) < 0.05      # b̂ stays near b despite the noise


def test_summary_and_timeseries_are_written_and_runs_are_reproducible(tmp_path):
    scn = scenario('harness_circle_noise', duration_s=0.3, dt_s=0.002)
    s1 = run_harness(scn, out_dir=tmp_path)
    s2 = run_harness(copy.deepcopy(scn))
    on_disk = json.loads((tmp_path / 'summary.json').read_text())
    assert on_disk['final'] == s1['final']            # JSON floats round-trip exactly
    assert s1['final'] == s2['final']                 # same seed, same noise
    ts = np.load(tmp_path / 'timeseries.npz')
    assert ts['V_k'].shape == (s1['steps'] + 1,)
    assert ts['f_tilde'].shape[1:] == (2, 3)
    assert np.all(np.isfinite(ts['V_d']))


def test_initial_pose_by_inverse_kinematics():
    scn = scenario('harness_kinematic', duration_s=0.05)
    for arm, p0, guess in zip(scn['arms'], ([0.1, 0.5, 0.0], [-0.1, 0.5, 0.0]),
                              ([1.1, 1.5, 0.5], [2.0, -1.5, -0.5])):
        arm.pop('q0')
        arm['p0'] = p0
        arm['q_guess'] = guess
    s = run_harness(scn)
    assert s['initial']['f_tilde_norm'] == pytest.approx([8.0, 8.0])


@pytest.mark.parametrize('mutate,match', [
    (lambda d: d.update(colour=1), 'unknown key'),
    (lambda d: d['controller'].update(mode='position'), 'mode'),
    (lambda d: d['arms'][0].update(p0=[0, 0, 0]), 'exactly one of q0 or p0'),
    (lambda d: d['object'].update(mass=-1.0), 'object.mass'),
    (lambda d: d['desired']['velocity'].update(type='square'), 'type'),
    (lambda d: d['arms'][1].update(name='right'), 'distinct'),
    (lambda d: d.update(kind='transport'), 'kind'),
    (lambda d: d['arms'][0].update(q0=[0.1, 0.2]), 'q0'),
    (lambda d: d['checks'].update(storage='V_x'), 'storage'),
    (lambda d: d['controller']['gains'].update(K_v=-1.0), 'K_v'),
])
def test_bad_scenarios_raise_clear_errors(mutate, match):
    d = scenario('harness_kinematic', duration_s=0.01)
    mutate(d)
    with pytest.raises(HarnessError, match=match):
        run_harness(d)


def test_the_shipped_scenarios_validate():
    for name in ('harness_kinematic', 'harness_dynamic', 'harness_circle_noise'):
        d = load_harness_scenario(name)
        assert d['kind'] == 'harness' and len(d['arms']) == 2
