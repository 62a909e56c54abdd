"""The teleoperated transport with the Robot Raconteur bridge and the test robot in place of
the plant, in real time (wall clock, no /clock), force by (4.30) as in thesis 4.2.2.

One 16 s run: the grasp-force error must settle within 5 s of the first master command to
about 1 N (thesis 4.2.2: "achieves the desired force in a time of 5 s with errors of around
1 N"); the service is stopped at 9 s and restarted 1.5 s later, and the run must survive it:
reported, held, resumed without a jump, and settled again. The figures (bridge rate, period
jitter p50/p99, missed cycles, reconnection) are printed (pytest -s) and kept in
figures.json of the test's tmp dir. Repeat by hand: python test/bridge/rr_graph.py --duration 16 --restart-at 9

The assertions count against what the loop and the graph did in this run (cycles, samples),
never per wall-clock interval; the rate the loop reaches is a figure of tools/bench_bridge.py.
"""

import json

import numpy as np
import pytest

from rr_graph import figures, run_rr_graph

DURATION, STOP_AT, OUTAGE = 16.0, 9.0, 1.5


@pytest.fixture(scope='module')
def rr_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('rr_graph')
    r = run_rr_graph(DURATION, STOP_AT, OUTAGE, state_dir=str(out))
    fig = figures(r)
    (out / 'figures.json').write_text(json.dumps(fig, indent=1))
    print('\nbridge transport figures:', json.dumps(fig, indent=1))
    return r, fig


def test_grasp_force_error_settles_within_5_s_to_about_1_N(rr_run):
    r, fig = rr_run
    for arm in ('right', 'left'):
        f = fig[arm]
        assert f['first_command_s'] < 3.0                                   # the graph came up
        assert f['settle_time_s (|f~| <= 1 N from then on, before any outage)'] <= 5.0
        assert f['f_tilde_rms_after_5s_N'] <= 1.0                            # "errors of around 1 N"
        assert f['f_tilde_max_after_5s_N'] <= 2.0
        d = r['diag'][arm]
        assert np.linalg.norm(d[:, 6:8], axis=1)[:5].max() > 5.0           # it started 8 N off (2 N of 10 N)
    assert fig['tank_min_J']['slave'] >= 0.0 and fig['tank_min_J']['master'] >= 0.0
    for name, counts in r['rejections'].items():     # nothing malformed on the wire (late commands are counted apart)
        assert not {k: v for k, v in counts.items() if k not in ('arm_disconnected', 'missed_command')}, (name, counts)


def writes_add_up(arm: dict, cycles: int) -> bool:
    """References reached the robot, at most one per cycle (the others skipped while one was in flight)."""
    return arm['writes'] > 0 and arm['writes'] + arm['write_overruns'] <= cycles + 2


def test_bridge_accounts_for_every_deadline_and_never_runs_fast(rr_run):
    _, fig = rr_run
    b = fig['bridge']
    period = 1.0 / b['rate_hz_nominal']
    # every deadline of the run either had its cycle or is counted as missed (absolute deadlines)
    elapsed = (b['cycles'] - 1) / b['rate_hz_achieved']
    assert abs((b['cycles'] + b['missed_cycles']) * period - elapsed) < max(0.5, 0.05 * elapsed)
    assert b['period_ms_p50'] >= 0.9 * period * 1e3                        # it never runs ahead of its deadlines
    for arm in b['arms'].values():
        assert writes_add_up(arm, b['cycles'])
        assert arm['max_reference_step_rad'] <= 1.0 / 500 + 1e-12           # max_reference_speed 1 rad/s at 500 Hz


def test_service_stop_and_restart_is_survived_without_a_jump(rr_run):
    r, fig = rr_run
    b = fig['bridge']
    assert b['samples_skipped'] > 0                                         # the outage was seen by the node
    stopped, restarted = r['events']['stopped_at'], r['events']['restarted_at']   # restarted: service is up
    for name, arm in b['arms'].items():
        # one outage from the stop; under heavy load a stall of the readings beyond stale_timeout_s can add
        # another (it must be survived the same way)
        assert arm['connected'] and arm['disconnects'] >= 1 and arm['reconnects'] == arm['disconnects'], (name, arm)
        # back soon after the service is up again: one back-off period (max 1 s), plus up to two attempts
        # against the half-started service that time out (connect_timeout_s 2 s each), plus 1 s of slack
        assert OUTAGE <= max(arm['outages_s']) < (restarted - stopped) + 1.0 + 2 * 2.0 + 1.0
        assert max(arm['resume_step_rad']) < 0.01         # first reference after it = measured q, near the held one
        assert max(arm['resume_q_jump_rad']) < 0.01       # the robot held its position
    for arm in ('right', 'left'):
        js = r['joints'][arm]
        t, q = js[:, 0], js[:, 1:]
        gap = np.diff(t)
        assert gap.max() > OUTAGE                                           # no joint states while it was away
        steps = np.abs(np.diff(q, axis=0)).max(axis=1)
        # q continuous, across the outage too: never faster than the reference rate limit (1 rad/s) over the
        # time between the readings, which is the time between the samples (they may come late on a loaded
        # machine) give or take how old a reading was when it was published; plus 2 mrad of slack
        age = r['stats']['max_reading_age_s']
        assert np.all(steps <= 1.0 * (gap + age) + 0.002), (steps.max(), gap[np.argmax(steps)], age)
        cmd = r['command'][arm]
        assert np.all(np.isfinite(cmd))
        after = cmd[cmd[:, 0] > restarted]
        samples_after = int(np.sum(t > restarted))
        # commands flowed again: one per sensor sample the bridge published since (half of them, for slack)
        assert samples_after > 0 and after.shape[0] >= 0.5 * samples_after, (after.shape[0], samples_after)
        # the slave side settles again after the outage
        d = r['diag'][arm]
        late = d[:, 0] >= d[-1, 0] - 2.0
        assert np.sqrt(np.mean(np.linalg.norm(d[late, 6:8], axis=1) ** 2)) <= 1.0
        assert d[late, 0].min() > stopped


def test_motoman_arms_over_the_standard_robot_type_hold_the_grasp(tmp_path):
    """Table D.1 arms (8 joints each, task x, y, z) through com.robotraconteur.robotics.robot.Robot wires."""
    r = run_rr_graph(10.0, scenario_name='transport_rr_motoman', state_dir=str(tmp_path))
    fig = figures(r)
    print('\nmotoman figures:', json.dumps(fig, indent=1))
    for arm in ('right', 'left'):
        assert fig[arm]['settle_time_s (|f~| <= 1 N from then on, before any outage)'] <= 5.0
        assert fig[arm]['f_tilde_rms_after_5s_N'] <= 1.0
        assert writes_add_up(fig['bridge']['arms'][arm], fig['bridge']['cycles'])
        b = fig['bridge']['arms'][arm]
        assert b['connected'] and b['reconnects'] == b['disconnects']   # (0 unless the load stalled it)
    assert fig['tank_min_J']['slave'] >= 0.0
