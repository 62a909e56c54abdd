"""A slave tank that dies and is restarted, without ROS (floor.run_floor(tank_death=...)).

While the tank is gone the plant brakes every arm (TransportWorld.hold_command); the new
tank starts empty (a restart brings no energy in), brakes the arms where they are with the
torque they had until SETP has filled it to its desired level, and then blends the approved
commands in (SlaveTankSide.rejoin). Measured here (seed 7, transport_base): with the
scenario's energy the two tanks settle at ~1.44 J each, below E_d = 2 J, so the arms stay
braked (still, grasp kept); with 10 J in the master tank the new tank reaches E_d ~1.3 s
after the restart and the transport resumes, its largest velocity step per tick 1.6 times
the largest of the same run without the death.
"""

import numpy as np
import pytest

from coop_teleop_bringup.analysis import F
from coop_teleop_bringup.floor import run_floor
from coop_teleop_description.scenario import load_scenario

DIES, RESTARTS = 0.6, 0.9


def _object(out):
    o = out['object']                  # [t, p_o, pdot_o, normal deformation per arm]
    return o[:, 0], o[:, 4:7], o[:, 7:]


@pytest.fixture(scope='module')
def starved():
    return run_floor(load_scenario('transport_base', ['duration_s=3.0']), tank_death=(DIES, RESTARTS),
                     record_object=True)


def test_the_restarted_tank_brings_no_energy_in(starved):
    ts = starved['tank_slave']
    late = ts[ts[:, 0] >= RESTARTS]
    assert late.size and np.all(late[:, F['initial_J']] == 0.0)
    assert np.all(late[:, F['level_J']] >= 0.0)
    # nothing is metered while braking: the brake is passive on its own and needs no tank
    assert np.all(late[:, F['metered_J']] == 0.0)


def test_without_energy_to_work_with_the_arms_stay_braked_and_keep_the_grasp(starved):
    t, v, d = _object(starved)
    d0 = d[t <= DIES][-1]
    after = t > RESTARTS
    assert np.linalg.norm(v[after], axis=1).max() < 0.01          # still; desired 0.02 m/s
    assert d[t > DIES].min() >= 0.9 * d0.min()                    # the squeeze is kept (~17 mm)


def test_with_energy_the_transport_resumes_without_a_jump():
    settings = ['duration_s=6.0', 'tanks.master.initial_J=10']
    clean = run_floor(load_scenario('transport_base', settings), record_object=True)
    dead = run_floor(load_scenario('transport_base', settings), tank_death=(DIES, RESTARTS), record_object=True)
    _, vc, _ = _object(clean)
    t, v, d = _object(dead)
    step_clean = np.linalg.norm(np.diff(vc, axis=0), axis=1).max()
    step = np.linalg.norm(np.diff(v, axis=0), axis=1)[t[1:] > RESTARTS].max()
    print(f'largest velocity step per tick after the restart {step:.3g} m/s, clean run {step_clean:.3g} m/s')
    assert step <= 2.0 * step_clean
    assert np.linalg.norm(v[-500:], axis=1).mean() > 0.015       # moving again (desired 0.02 m/s)
    assert np.linalg.norm(v, axis=1).max() < 0.05
    assert d.min() >= 0.9 * d[0].min()                            # never loosened below the start
    ts = dead['tank_slave']
    k = ts[ts[:, 0] > RESTARTS]
    assert k[-1, F['level_J']] >= 2.0
