"""From a recording to time series, passivity figures and metrics (ROS-message level).

Input: ``{topic: [(t_ns, message), ...]}`` as :meth:`Recorder.messages` gives
(or as read back from a bag). Output: numpy series and the ``summary.json``
fields. The passivity figures follow the definitions of the README:

* ``energy_in_J``: initial tank energy + energy harvested by the level controller;
* ``energy_out_J``: work done on the world by the tank-metered commands (2.10)/(2.11);
* ``tanks_final_J``: sum of the tank levels at the end;
* ``channel_lost_J``: energy sent but not received (lost, or still in flight at the end);
* ``max_created_J``: max over the run of energy_out + sum max(E_j, 0) - energy_in:
  positive only if a command did work the tanks did not pay for (a tank went
  negative, a duplicated packet was accepted, or there is no tank at all).
"""

from __future__ import annotations

import numpy as np

from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import time_ns

F = {name: i for i, name in enumerate(topics.TANK_FIELDS)}


def array_series(rows) -> np.ndarray:
    """Stack Float64MultiArray messages (first value: stamp in s) into a 2-D array."""
    if not rows:
        return np.zeros((0, 0))
    return np.array([list(m.data) for _, m in rows], dtype=float)


def joint_series(rows):
    """(t [s], q, dq, effort) arrays from JointState messages."""
    t = np.array([time_ns(m.header.stamp) * 1e-9 for _, m in rows])
    q = np.array([list(m.position) for _, m in rows])
    dq = np.array([list(m.velocity) for _, m in rows])
    eff = np.array([list(m.effort) for _, m in rows])
    return t, q, dq, eff


def vector_series(rows, attr: str):
    """(t [s], (N,3)) from WrenchStamped (attr 'force'), PointStamped ('point') and the like."""
    t = np.array([time_ns(m.header.stamp) * 1e-9 for _, m in rows])

    def vec(m):
        if attr == 'force':
            v = m.wrench.force
        elif attr == 'point':
            v = m.point
        elif attr == 'position':
            v = m.pose.position
        else:
            v = m.twist.linear
        return [v.x, v.y, v.z]
    return t, np.array([vec(m) for _, m in rows]).reshape(-1, 3)


def _aligned(a: np.ndarray, b: np.ndarray):
    """Rows of two telemetry arrays that share a stamp (column 0)."""
    if a.size == 0 or b.size == 0:
        return a, b
    common = np.intersect1d(np.round(a[:, 0], 9), np.round(b[:, 0], 9))
    ia = np.isin(np.round(a[:, 0], 9), common)
    ib = np.isin(np.round(b[:, 0], 9), common)
    return a[ia], b[ib]


def passivity(master_tank: np.ndarray, slave_tank: np.ndarray) -> dict:
    """The passivity object of summary.json from the two tanks' telemetry."""
    m, s = _aligned(master_tank, slave_tank)
    if m.size == 0:
        raise ValueError('no tank telemetry recorded: cannot compute the energy balance')
    e_in = m[:, F['initial_J']] + s[:, F['initial_J']] + m[:, F['harvested_J']] + s[:, F['harvested_J']]
    e_out = m[:, F['metered_J']] + s[:, F['metered_J']]
    stored = np.maximum(m[:, F['level_J']], 0.0) + np.maximum(s[:, F['level_J']], 0.0)
    created = e_out + stored - e_in
    last_m, last_s = master_tank[-1], slave_tank[-1]
    lost = (last_m[F['sent_J']] - last_s[F['received_J']]) + (last_s[F['sent_J']] - last_m[F['received_J']])
    return {
        'energy_in_J': float(e_in[-1]),
        'energy_out_J': float(e_out[-1]),
        'tanks_final_J': float(last_m[F['level_J']] + last_s[F['level_J']]),
        'channel_lost_J': float(lost),
        'max_created_J': float(max(0.0, created.max())),
        'min_tank_level_J': {'master': float(master_tank[:, F['level_J']].min()),
                             'slave': float(slave_tank[:, F['level_J']].min())},
        'energy_sent_J': {'master': float(last_m[F['sent_J']]), 'slave': float(last_s[F['sent_J']])},
        'energy_received_J': {'master': float(last_m[F['received_J']]), 'slave': float(last_s[F['received_J']])},
        'saturated_fraction': {'master': float(master_tank[:, F['saturated']].mean()),
                               'slave': float(slave_tank[:, F['saturated']].mean())},
    }


def window_peak_to_peak(t: np.ndarray, x: np.ndarray, window_s: float) -> list[float]:
    """Peak-to-peak of x over successive windows of window_s seconds."""
    out = []
    start = 0.0
    end = t[-1] if t.size else 0.0
    while start < end - 1e-12:
        sel = (t >= start) & (t < start + window_s)
        if np.any(sel):
            out.append(float(np.ptp(x[sel])))
        start += window_s
    return out


def onedof_metrics(series: dict, scenario: dict) -> dict:
    t, q, dq, _ = series['slave_joints']
    tm = series['master_state'][:, 0]
    p_m = series['master_state'][:, 1]
    last5 = t >= t[-1] - 5.0
    windows = window_peak_to_peak(t, q[:, 0], 5.0)
    growing = len(windows) >= 3 and all(b > a for a, b in zip(windows[1:], windows[2:]))
    return {
        'slave_speed_max_last_5s': float(np.abs(dq[last5, 0]).max()),
        'settled': bool(np.abs(dq[last5, 0]).max() < 1e-3),
        'slave_position_final_m': float(q[-1, 0]),
        'master_position_final_m': float(p_m[-1]) if tm.size else None,
        'wall_position_m': float((scenario.get('plant') or {}).get('wall_position', 0.15)),
        'slave_p2p_5s_windows_m': windows,
        'p2p_growing': bool(growing),
        'slave_position_max_m': float(q[:, 0].max()),
        'slave_position_min_m': float(q[:, 0].min()),
    }
