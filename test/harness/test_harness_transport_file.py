"""The ROS-free harness reads the node graph's transport scenario files (kind: transport) and
reports the graph's summary metrics (analysis.transport_metrics names)."""

import math

import pytest

pytest.importorskip('pinocchio')
from coop_teleop_bringup.harness import HarnessError, load_harness_scenario, run_harness  # noqa: E402
from coop_teleop_description.scenario import load_scenario  # noqa: E402

METRIC_WINDOWS = ('object_velocity_error_rms', 'grasp_force_error_rms', 'prediction_error_max')


def test_transport_file_is_read_with_the_graphs_meaning():
    scn = load_harness_scenario(load_scenario('transport_base'))
    assert scn['duration_s'] == 80.0 and scn['dt_s'] == 0.001 and scn['seed'] == 7
    assert scn['controller']['regressor_geometry'] == 'nominal'      # the graph never reads true parameters
    assert scn['controller']['mode'] == 'torque'
    v = scn['desired']['velocity']                                    # 4.1.4: (0.1 pi/16)[-sin, cos](pi t/16)
    assert v['type'] == 'circle' and v['radius'] * 2 * math.pi / v['period'] == pytest.approx(0.1 * math.pi / 16)
    assert v['period'] == pytest.approx(32.0)
    assert scn['desired']['grasp_force_N'] == 10.0
    assert scn['object']['initial_squeeze_N'] == 2.0
    assert set(scn['_transport']['ignored_sections']) == {'channel', 'tanks'}
    # scales of the operator section, and a graph-only key that is still checked by name
    s2 = load_harness_scenario(load_scenario('transport_base', ['operator.velocity_scale=2.0',
                                                                 'operator.grasp_scale=0.5']))
    v2 = s2['desired']['velocity']
    assert v2['radius'] * 2 * math.pi / v2['period'] == pytest.approx(0.2 * math.pi / 16)
    assert s2['desired']['grasp_force_N'] == 5.0
    bad = load_scenario('transport_base').mapping()              # a mapping edited by hand is validated
    bad['controller']['max_velocty'] = 0.1
    with pytest.raises(HarnessError, match='max_velocty'):
        load_harness_scenario(bad)


def test_transport_base_runs_in_the_harness_and_reports_the_graph_metrics(tmp_path):
    s = run_harness(load_scenario('transport_base', ['duration_s=1']), tmp_path)
    assert (tmp_path / 'summary.json').is_file()
    assert s['mode'] == 'torque' and s['regressor_geometry'] == 'nominal' and s['steps'] == 1000
    m = s['metrics']
    assert set(m) == {*METRIC_WINDOWS, 'min_contact_deformation_m', 'contact_released'}
    for name in METRIC_WINDOWS:
        assert set(m[name]) == {'first_5s', 'last_20s'}
        assert all(math.isfinite(x) and x >= 0 for x in m[name].values())
    # 1 s run: both windows clip to the whole run, the prediction error starts at the 10 % model error
    assert m['prediction_error_max']['first_5s'] == m['prediction_error_max']['last_20s'] > 0.01
    assert m['grasp_force_error_rms']['first_5s'] < 8.0 + 1.0       # 2 N squeeze, 10 N wanted: starts at 8 N
    assert 0.0 < m['min_contact_deformation_m'] <= 2.0 / 500.0 + 1e-12
    assert m['contact_released'] is False and s['contact_released'] is False


def test_harness_scenarios_also_get_the_metrics():
    s = run_harness(load_harness_scenario('harness_kinematic') | {'duration_s': 0.5})
    assert set(s['metrics']['object_velocity_error_rms']) == {'first_5s', 'last_20s'}
    assert math.isfinite(s['metrics']['grasp_force_error_rms']['first_5s'])
