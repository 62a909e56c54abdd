"""The fault cases of ``coop-teleop faults`` in their quick form (coop_teleop_bringup.faults).

Each test asserts one row of the table (the very check the table prints).
Outage and bad network run on the ROS-free loop (equal to the graph bit for
bit), the numerical faults through the node graph with an injector node: the
subject there is the nodes' rejection of bad messages. Its quick run is 1 s, the
injector sending from the 200th tick on: ~114 non-finite joint states and wrenches,
~72 non-finite twists and grasp forces and ~61 absurd ones, each of which must be
rejected and counted (every check holds per message and per tick, so a longer run
proves no more). The bad network's quick run is 3 s: measured on it (and on 6 s), the
lowest tank levels are 3.05 J (3.04) and 1.69 J (1.69, at 0.42 s), 187 and 168 (374 and
354) duplicated or late energy packets are refused, nothing is created or released. The
tank-restart case is run by test_tank_rejoin.py, the intruder case by
test_unexpected_publisher.py.
"""

import json

import numpy as np
import pytest

from coop_teleop_bringup import faults


def rows_by_check(rows):
    """{short name: row}, the short name being the start of the 'measured' text."""
    out = {}
    for r in rows:
        m = r['measured']
        for key in ('object displacement', 'contact released', 'max contact force',
                    'max tick step of desired velocity', 'max tick step of object velocity', 'max_created_J',
                    'energy master->slave', 'energy slave->master', 'duplicated/late energy', 'lowest tank level',
                    'effort_command', 'applied torque', 'max desired velocity', 'max desired contact force',
                    'rejections counted'):
            if m.startswith(key):
                out[key] = r
    return out


@pytest.fixture(scope='module')
def outage():
    rows, det = faults.outage_case(quick=True)
    return rows_by_check(rows), det


@pytest.fixture(scope='module')
def bad_network():
    rows, det = faults.bad_network_case(quick=True)
    return rows_by_check(rows), det


@pytest.fixture(scope='module')
def numerical(tmp_path_factory):
    rows, det = faults.numerical_case(tmp_path_factory.mktemp('faults'), quick=True)
    return rows_by_check(rows), det


# ------------------------------------------------------------------ a. link outage
def test_outage_object_stays_put_once_the_slaves_stop(outage):
    assert outage[0]['object displacement']['passed'], outage[0]['object displacement']


def test_outage_never_releases_the_contact(outage):
    assert outage[0]['contact released']['passed'], outage[0]['contact released']


def test_outage_contact_force_below_twice_the_desired_grasp(outage):
    assert outage[0]['max contact force']['passed'], outage[0]['max contact force']


def test_outage_desired_velocity_does_not_jump_when_the_link_returns(outage):
    row = outage[0]['max tick step of desired velocity']
    assert row['passed'], row


def test_outage_object_velocity_does_not_jump_when_the_link_returns(outage):
    row = outage[0]['max tick step of object velocity']
    assert row['passed'], row


def test_outage_creates_no_energy(outage):
    assert outage[0]['max_created_J']['passed'], outage[0]['max_created_J']
    assert outage[1]['passivity']['max_created_J'] <= 1e-9


def test_outage_window_is_where_the_scenario_says():
    from coop_teleop_description.scenario import load_scenario
    sc = load_scenario('transport_outage')
    for d in ('master_to_slave', 'slave_to_master'):
        assert getattr(sc.channel, d).outages == ((8.0, 10.0),)
    assert sc.duration_s == 20.0


# ------------------------------------------------------------------ b. bad network
def test_bad_network_parameters_give_20_percent_bursty_loss():
    from coop_teleop_channel.link import Link
    from coop_teleop_channel.relay_node import links_from_scenario
    from coop_teleop_description.scenario import load_scenario
    links = links_from_scenario(load_scenario('transport_bad_network'))
    for link in links.values():
        c = link.config
        assert c.expected_loss_rate() == pytest.approx(0.20)
        assert (c.duplicate_p, c.reorder, c.delay_s, c.delay_max_s) == (0.1, True, 0.02, 0.2)
        probe = Link(c)                           # the realised loss and its bursts
        for k in range(20000):
            probe.send(k, k)
        s = probe.stats
        assert 0.17 < s.lost / s.sent < 0.23
        delivered = {p for p in probe.poll(10**12)}
        lost = np.array([k not in delivered for k in range(20000)])
        starts = np.flatnonzero(lost[1:] & ~lost[:-1])
        assert lost.sum() / max(len(starts), 1) > 10     # mean burst ~20 packets, not isolated losses


def test_bad_network_keeps_the_grasp(bad_network):
    assert bad_network[0]['contact released']['passed'], bad_network[0]['contact released']


def test_bad_network_creates_no_energy(bad_network):
    assert bad_network[0]['max_created_J']['passed'], bad_network[0]['max_created_J']


def test_bad_network_each_direction_receives_at_most_what_was_sent(bad_network):
    for key in ('energy master->slave', 'energy slave->master'):
        assert bad_network[0][key]['passed'], bad_network[0][key]


def test_bad_network_lost_energy_is_booked_back_and_the_tanks_do_not_starve(bad_network):
    assert bad_network[0]['lowest tank level']['passed'], bad_network[0]['lowest tank level']
    back = bad_network[1]['passivity']['energy_reclaimed_J']
    assert back['master'] > 0.0 and back['slave'] > 0.0


def test_bad_network_duplicates_reach_the_tanks_and_are_refused(bad_network):
    assert bad_network[0]['duplicated/late energy']['passed'], bad_network[0]['duplicated/late energy']


# ------------------------------------------------------------------ c. numerical faults (graph)
def test_numerical_faults_never_reach_an_effort_command(numerical):
    assert numerical[0]['effort_command']['passed'], numerical[0]['effort_command']
    assert numerical[0]['applied torque']['passed'], numerical[0]['applied torque']


def test_numerical_faults_commands_stay_within_the_bounds(numerical):
    assert numerical[0]['max desired velocity']['passed'], numerical[0]['max desired velocity']
    assert numerical[0]['max desired contact force']['passed'], numerical[0]['max desired contact force']


def test_numerical_faults_are_counted_per_node_and_reason(numerical):
    row = numerical[0]['rejections counted']
    assert row['passed'], row
    rej = numerical[1]['rejections']
    assert rej['slave_tank']['bad_joint_state'] > 0 and rej['arm_left'].get('bad_joint_state', 0) == 0


def test_faults_json_and_table(tmp_path, monkeypatch):
    fake = [faults._row('f', 'm', 'b', True, 1.0)]
    monkeypatch.setattr(faults.outage, 'outage_case', lambda quick: (list(fake), {'x': np.float64(1.0)}))
    rows = faults.run_faults(tmp_path, quick=True, cases=('outage',))
    data = json.loads((tmp_path / 'faults.json').read_text())
    assert data['quick'] and data['rows'][0]['passed'] and rows[0]['case'] == 'outage'
    table = faults.format_table(rows)
    assert 'pass/fail' in table and 'PASS' in table


def test_numerical_faults_keep_the_grasp_and_create_no_energy(numerical):
    # (absurd-but-bounded commands drove the slave tank ~0.08 J below zero while the budget guard
    # predicted the next sample's work from the velocity only; the nominal model now gives it
    # the acceleration too, coop_teleop_slave.step_model)
    row = [r for r in numerical[0].values() if r['measured'].startswith('max_created_J')]
    assert numerical[1]['passivity']['max_created_J'] <= 1e-9, row


def test_cli_faults_prints_the_table_and_fails_on_a_failed_row(tmp_path, monkeypatch, capsys):
    from coop_teleop_bringup import cli
    monkeypatch.setattr(faults, 'run_faults', lambda out, quick, progress: [
        faults._row('outage', 'measured x', 'bound y', quick), faults._row('net', 'm', 'b', True)])
    assert cli.main(['faults', '--quick', '--out', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert '| fault' in out and 'measured x' in out and 'PASS' in out
    assert cli.main(['faults', '--out', str(tmp_path)]) == 1
    assert 'FAIL' in capsys.readouterr().out
