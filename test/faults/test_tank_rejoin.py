"""A slave tank that dies and is restarted, without ROS (faults.tank_restart_case, the
'tank_restart' rows of ``coop-teleop faults``; floor.run_floor(tank_death=...)).

While the tank is gone the plant brakes every arm (TransportWorld.hold_command); the new
tank starts empty (a restart brings no energy in), brakes the arms where they are with the
torque they had until SETP has filled it to its desired level, and then blends the approved
commands in (SlaveTankSide.rejoin). Measured (seed 7, transport_base): with the scenario's
energy the tanks stay below E_d = 2 J after the restart, so the arms stay braked (still,
grasp kept); with 10 J in the master tank the new tank reaches E_d 0.76 s after the restart and
the transport resumes, its largest velocity step per tick 1.6 times that of the same run's
start from rest.
"""

import pytest

from coop_teleop_bringup import faults


@pytest.fixture(scope='module')
def case():
    rows, details = faults.tank_restart_case(quick=True)
    print(faults.format_table(rows))
    return rows, details


def test_every_check_of_the_tank_restart_passes(case):
    rows, _ = case
    assert len(rows) == 6
    assert all(r['passed'] for r in rows), [r for r in rows if not r['passed']]


def test_the_starved_tanks_stay_below_the_desired_level(case):
    """The premise of the first half: without new energy the new tank never reaches E_d, so
    what keeps the object still is the brake, not the commands."""
    _, details = case
    assert max(details['starved']['final_levels_J']) < 2.0


def test_the_resumed_transport_really_moved_and_restarted_from_a_standstill(case):
    _, details = case
    r = details['resumed']
    assert r['start_step'] > 0 and r['step'] > 0.5 * r['start_step']    # there was a restart to measure
    assert r['end_speed'] < 2.0 * r['speed_without_death']               # catching up, not running away


def test_without_the_rejoin_brake_the_object_sloshes(monkeypatch):
    """The check can fail: a new tank that only starts empty (k_s = 0: gravity torque only,
    Remark 4) lets the squeezed contacts' energy slosh undamped."""
    import numpy as np

    from coop_teleop_bringup.floor import run_floor
    from coop_teleop_description.scenario import load_scenario
    from coop_teleop_slave.slave_side import SlaveTankSide
    monkeypatch.setattr(SlaveTankSide, 'rejoin', lambda self, t_ns: self.port.start_empty())
    fl = run_floor(load_scenario('transport_base', ['duration_s=2.0']), tank_death=faults.TANK_DEATH_S,
                   record_object=True)
    t, v, _ = faults._object_series(fl)
    assert np.linalg.norm(v[t > faults.TANK_DEATH_S[1]], axis=1).max() > 0.05   # measured 0.20 m/s
