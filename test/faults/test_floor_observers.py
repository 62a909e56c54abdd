"""The ROS-free loop's observers (floor.FloorObserver): what run_floor tells them, and that
they change no number.

One short run of transport_bad_network (duplicated packets, so energy packets are rejected)
with a slave tank death and restart, once without observers and once with a no-op
observer, an event counter and the fault cases' recorder (faults.FloorRecorder).
"""

import numpy as np
import pytest

from coop_teleop_bringup.faults import FloorRecorder
from coop_teleop_bringup.floor import FloorObserver, TankDeath, run_floor
from coop_teleop_description.scenario import load_scenario

DEATH = TankDeath(0.4, 0.7)
OVERRIDES = ['duration_s=1.0']


class Events(FloorObserver):
    """Every event, as it comes."""

    def __init__(self) -> None:
        self.sensors, self.control, self.steps = [], {}, []
        self.rejections, self.deaths, self.rejoins = {}, [], []
        self.sent, self.delivered = [], []

    def after_sensors(self, t_ns, world, readings):
        self.sensors.append((t_ns, sorted(readings)))

    def after_control(self, t_ns, arm, result):
        self.control.setdefault(arm, []).append(t_ns)

    def after_plant_step(self, t_ns, world):
        self.steps.append(t_ns)

    def on_send(self, t_ns, direction, name, value):
        self.sent.append((t_ns, direction, name))

    def on_delivery(self, t_ns, direction, name, value, stamp_ns):
        self.delivered.append((t_ns, direction, name, stamp_ns))

    def on_rejection(self, who, reason):
        self.rejections.setdefault(who, {}).setdefault(reason, 0)
        self.rejections[who][reason] += 1

    def on_tank_death(self, t_ns):
        self.deaths.append(t_ns)

    def on_tank_rejoin(self, t_ns):
        self.rejoins.append(t_ns)


@pytest.fixture(scope='module')
def runs():
    sc = load_scenario('transport_bad_network', OVERRIDES)
    plain = run_floor(sc, tank_death=DEATH, record_object=True)
    events, recorder = Events(), FloorRecorder()
    observed = run_floor(load_scenario('transport_bad_network', OVERRIDES), tank_death=DEATH, record_object=True,
                         observers=(FloorObserver(), events, recorder))
    return sc, plain, observed, events, recorder


def _arrays(fl):
    """Every recorded array of a floor run, by name."""
    out = {k: fl[k] for k in ('tank_master', 'tank_slave', 'master_state', 'object')}
    for group in ('joints', 'commands'):
        out.update({f'{group}.{a}': v for a, v in fl[group].items()})
    return out


def test_observers_change_no_number_bit_for_bit(runs):
    _, plain, observed, _, _ = runs
    a, b = _arrays(plain), _arrays(observed)
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].shape == b[name].shape and a[name].size > 0, name
        assert a[name].dtype == b[name].dtype and a[name].tobytes() == b[name].tobytes(), name
    assert plain['rejected'] == observed['rejected']


def test_the_tank_death_and_rejoin_come_at_the_configured_ticks(runs):
    sc, plain, _, events, _ = runs
    dt_ns = int(round(sc.dt_s * 1e9))
    assert events.deaths == [int(round(DEATH.dies_s / sc.dt_s)) * dt_ns] == [400_000_000]
    assert events.rejoins == [int(round(DEATH.restarts_s / sc.dt_s)) * dt_ns] == [700_000_000]
    dead_ticks = (events.rejoins[0] - events.deaths[0]) // dt_ns
    assert len(plain['tank_slave']) == plain['ticks'] - dead_ticks      # no tank, no tank telemetry


def test_every_tick_reports_sensors_control_and_plant_step(runs):
    sc, plain, _, events, _ = runs
    dt_ns = int(round(sc.dt_s * 1e9))
    ticks = [k * dt_ns for k in range(plain['ticks'])]
    arms = sorted(plain['joints'])
    assert [t for t, _ in events.sensors] == ticks and all(r == arms for _, r in events.sensors)
    assert events.control == {a: ticks for a in plain['joints']}
    assert events.steps == ticks


def test_the_rejections_observed_are_the_floors(runs):
    _, plain, _, events, recorder = runs
    assert sum(plain['rejected'].values()) > 0                  # duplicates arrive and are refused
    merged = {}
    for counts in events.rejections.values():
        for reason, n in counts.items():
            merged[reason] = merged.get(reason, 0) + n
    assert merged == plain['rejected']
    assert set(events.rejections) <= {'master', 'slave_tank'}
    assert {w: c for w, c in recorder.rejections.items() if c} == events.rejections


def test_the_recorder_has_one_truth_row_per_tick_and_the_diagnostics_of_each_computed_step(runs):
    sc, plain, _, events, recorder = runs
    assert len(recorder.truth) == plain['ticks']
    assert [r['t'] for r in recorder.truth] == pytest.approx([t * 1e-9 for t, _ in events.sensors], abs=1e-12)
    assert sorted(recorder.diag) == sorted(plain['joints'])
    ticks = np.arange(plain['ticks']) * sc.dt_s
    dead = (ticks >= DEATH.dies_s - 1e-9) & (ticks < DEATH.restarts_s - 1e-9)
    for arm, rows in recorder.diag.items():
        t = np.array([r[0] for r in rows])
        assert np.all(np.diff(t) > 0) and len(t) < plain['ticks']      # none before the first command
        assert np.all(np.isin(np.round(ticks[dead], 9), np.round(t, 9)))   # the controllers run on, tank dead


def test_every_delivery_is_of_a_payload_sent_at_its_stamp_and_arrives_no_earlier(runs):
    """The links of transport_bad_network delay, drop and duplicate: every delivery names a
    send of the same payload at its stamp; the master's four streams go out on every tick,
    the slave tank's reflected force on every tick it lives."""
    sc, plain, _, events, _ = runs
    sent = {(t, d, n) for t, d, n in events.sent}
    assert events.delivered and all((stamp, d, n) in sent and t >= stamp for t, d, n, stamp in events.delivered)
    per_name = {}
    for _, d, n in events.sent:
        per_name[d, n] = per_name.get((d, n), 0) + 1
    assert per_name[('master_to_slave', 'twist')] == per_name[('master_to_slave', 'pose')] == plain['ticks']
    assert per_name[('slave_to_master', 'reflected_force')] == len(plain['tank_slave'])
    arrived = {(stamp, d, n) for _, d, n, stamp in events.delivered}
    assert 0 < len(arrived) < len(events.delivered)              # duplicates arrive


def test_a_tank_death_that_does_not_end_before_it_starts_is_refused():
    sc = load_scenario('transport_base', ['duration_s=0.1'])
    with pytest.raises(ValueError, match='dies_s < restarts_s'):
        run_floor(sc, tank_death=(0.5, 0.5))


def test_the_plain_loop_refuses_a_position_mode_scenario():
    """Position mode drives real arms through the bridge; the plain loop has no servo to model it."""
    with pytest.raises(ValueError, match='position mode'):
        run_floor(load_scenario('transport_rr_planar', ['duration_s=0.01']))
