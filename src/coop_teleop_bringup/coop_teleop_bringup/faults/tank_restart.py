"""d. A slave tank restart, on the ROS-free loop (``run_floor(tank_death=TANK_DEATH_S)``).

The tank dies, the plant brakes the arms, a new tank joins empty and brakes them until it is
filled, then blends its commands in. (Killing real node processes, with the detection times,
is ``test/faults/test_node_death.py``.)
"""

from __future__ import annotations

import numpy as np

from coop_teleop_description.scenario import load_scenario

from .. import analysis
from ..floor import TankDeath, run_floor
from .common import _max_step, _row

TANK_DEATH_S = TankDeath(0.6, 0.9)    # the slave tank dies, a new one joins the running loop [s]


def _object_series(fl: dict):
    o = fl['object']                         # run_floor(record_object=True): [t, p_o, pdot_o, deformations]
    return o[:, 0], o[:, 4:7], o[:, 7:]


def tank_restart_case(quick: bool = False) -> tuple[list[dict], dict]:
    """d. The slave tank dies and a new one joins (``run_floor(tank_death=TANK_DEATH_S)``).

    Twice: with transport_base as it is (the dead tank's energy is gone with it, the tanks
    settle below E_d, so the new tank keeps the arms braked) and with 10 J in the master tank
    (the new tank fills to E_d and blends its commands in). Checks: the new tank brings no
    energy in, the braked arms keep the object still and the grasp, no contact is released,
    the transport resumes and its restart is no sharper than the same run's start from rest.
    """
    dies, restarts = TANK_DEATH_S
    rows, details = [], {}
    settings = ['duration_s=5.0' if quick else 'duration_s=6.0', 'tanks.master.initial_J=10']
    clean = run_floor(load_scenario('transport_base', settings), record_object=True)
    _, vc, _ = _object_series(clean)
    cruise = float(np.linalg.norm(vc[-500:], axis=1).mean())     # the transport's speed, without the death
    starved = run_floor(load_scenario('transport_base', ['duration_s=2.0' if quick else 'duration_s=3.0']),
                        tank_death=TANK_DEATH_S, record_object=True)
    t, v, d = _object_series(starved)
    ts = starved['tank_slave']
    late = ts[ts[:, 0] >= restarts]
    F = analysis.F
    fault = f'slave tank dies ({dies:g} s) and restarts ({restarts:g} s), tanks below E_d, floor'
    init, low = float(np.abs(late[:, F['initial_J']]).max()), float(late[:, F['level_J']].min())
    metered = float(np.abs(late[:, F['metered_J']]).max())     # braking all along: the brake is outside the tank
    rows.append(_row(fault, f'restarted tank: initial_J {init:g} J, lowest level {low:.3f} J, '
                     f'metered while braking {metered:g} J', '0 J; >= 0; 0 J',
                     init == 0.0 and low >= 0.0 and metered == 0.0, [init, low, metered]))
    speed = float(np.linalg.norm(v[t > restarts], axis=1).max())
    rows.append(_row(fault, f'max object speed after the restart (arms braked) {speed * 1e3:.2f} mm/s',
                     f'< 0.5 x the transport\'s ({0.5 * cruise * 1e3:.1f} mm/s)', speed < 0.5 * cruise, speed))
    kept = float(d[t > dies].min() / d[t <= dies][-1].min())
    rows.append(_row(fault, f'grasp kept: min normal deformation after the death {kept:.3f} x the one before',
                     '>= 0.9 x', kept >= 0.9, kept))
    details['starved'] = {'final_levels_J': [float(starved['tank_master'][-1, F['level_J']]),
                                             float(ts[-1, F['level_J']])]}

    dead = run_floor(load_scenario('transport_base', settings), tank_death=TANK_DEATH_S, record_object=True)
    t, v, d = _object_series(dead)
    fault = f'slave tank dies ({dies:g} s) and restarts ({restarts:g} s), 10 J in the master tank, floor'
    start = _max_step(vc, np.ones(len(vc), bool))
    step = _max_step(v, t > restarts)
    rows.append(_row(fault, f'max tick step of object velocity after the restart {step:.3g} m/s '
                     f'(the same run\'s start from rest, without the death: {start:.3g})', '<= 2 x the start',
                     step <= 2.0 * start, [step, start]))
    end = float(np.linalg.norm(v[t > t[-1] - 0.5], axis=1).mean())
    # (above the speed without the death: the slaves follow the master's position too, and catch up)
    rows.append(_row(fault, f'object speed over the last 0.5 s {end * 1e3:.2f} mm/s (transport resumed)',
                     f'> 0.75 x without the death ({0.75 * cruise * 1e3:.1f} mm/s)', end > 0.75 * cruise, end))
    min_dn = float(d.min())
    rows.append(_row(fault, f'min normal deformation {min_dn * 1e3:.2f} mm', 'never released (> 0)', min_dn > 0.0,
                     min_dn))
    details['resumed'] = {'step': step, 'start_step': start, 'end_speed': end, 'speed_without_death': cruise}
    return rows, details
