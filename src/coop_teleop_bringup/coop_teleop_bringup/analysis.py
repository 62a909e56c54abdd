"""From a recording to time series, passivity figures and metrics (ROS-message level).

Input: ``{topic: [(t_ns, message), ...]}`` as :meth:`Recorder.messages` gives
(or as read back from a bag). Output: numpy series and the ``summary.json``
fields. The passivity figures (docs/results.md):

* ``energy_in_J``: initial tank energy + energy harvested by the level controller;
* ``energy_out_J``: work done on the world by the tank-metered commands (2.10)/(2.11);
* ``tanks_final_J``: sum of the tank levels at the end;
* ``channel_lost_J``: energy sent but not received (lost, or still in flight at the end);
* ``max_created_J``: max over the run of
  energy_out + sum_j max(E_j, 0) + sum_dir max(sent - received, 0) - energy_in.
  By the tanks' exact bookkeeping this equals sum_j max(-E_j, 0) +
  sum_dir max(received - sent, 0): the energy a tank spent below zero plus the
  energy a channel delivered beyond what was sent (an accepted duplicate). It
  is zero for a passive run, whatever the channel lost, and with no tanks it is
  the net work the controllers did.

The two tanks' samples are compared at equal stamps. In lockstep a tank at stamp t
has credited only packets its peer sent at stamps <= t; in real time across
processes it may serve an older tick after newer packets reached it, so at equal
stamps it has received more than its peer had sent. With the packets each tank
sent (:func:`sent_packets`), a direction whose receiver is ahead is bounded by the
sender's sent energy at the stamp of the newest packet the receiver had
acknowledged instead (:func:`_causal_stamps`): what the receiver credited, plus
what the sender booked back, can never exceed that.
"""

from __future__ import annotations

import numpy as np

from coop_teleop_description.scenario_model import Scenario, TransportScenario
from coop_teleop_msgs import energy_codec, topics
from coop_teleop_msgs.convert import time_ns

F = {name: i for i, name in enumerate(topics.TANK_FIELDS)}


def array_series(rows) -> np.ndarray:
    """Stack Float64MultiArray messages (first value: stamp in s) into a 2-D array."""
    if not rows:
        return np.zeros((0, 0))
    return np.array([list(m.data) for _, m in rows], dtype=float)


def _first_per_stamp(rows):
    """The rows with a header stamp not seen before: a repeat of a sample (the plant republishes
    a tick whose commands are late, a link model duplicates a packet) is not a new sample. The
    recording keeps them all."""
    seen, out = set(), []
    for r in rows:
        stamp = (r[1].header.stamp.sec, r[1].header.stamp.nanosec)
        if stamp not in seen:
            seen.add(stamp)
            out.append(r)
    return out


def joint_series(rows):
    """(t [s], q, dq, effort) arrays from JointState messages, one row per stamp.

    A recording keeps every message on a topic, bad ones too (the nodes reject
    them); messages whose sizes differ from the usual one are left out here so
    one malformed message cannot break the analysis of a run, and repeats of a
    stamp are dropped (:func:`_first_per_stamp`).
    """
    if rows:
        sizes = [(len(m.position), len(m.velocity), len(m.effort)) for _, m in rows]
        usual = max(set(sizes), key=sizes.count)
        rows = _first_per_stamp([r for r, size in zip(rows, sizes) if size == usual])
    t = np.array([time_ns(m.header.stamp) * 1e-9 for _, m in rows])
    q = np.array([list(m.position) for _, m in rows])
    dq = np.array([list(m.velocity) for _, m in rows])
    eff = np.array([list(m.effort) for _, m in rows])
    return t, q, dq, eff


def vector_series(rows, attr: str):
    """(t [s], (N,3)) from WrenchStamped (attr 'force'), PointStamped ('point') and the like,
    one row per stamp (repeats dropped, :func:`_first_per_stamp`)."""
    rows = _first_per_stamp(rows)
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


def _reclaimed(tank: np.ndarray) -> np.ndarray:
    """The reclaimed_J column (zeros for recordings made before tanks reported it)."""
    col = F['reclaimed_J']
    return tank[:, col] if tank.shape[1] > col else np.zeros(tank.shape[0])


def sent_packets(rows) -> np.ndarray:
    """(stamp ns, seq, acknowledged seq H or -1) of each energy packet a tank published on its
    TX topic (``[(t_ns, UInt8MultiArray), ...]``), in the order sent. Only the header is read
    (the analysis needs no key: these are the tank's own packets); what does not have the
    codec's magic and size is left out."""
    out = [h for h in (energy_codec.peek_header(bytes(msg.data)) for _, msg in rows) if h is not None]
    return np.array(out, dtype=np.int64).reshape(-1, 3)


def _ns(tank: np.ndarray) -> np.ndarray:
    return np.round(tank[:, 0] * 1e9).astype(np.int64)


def _causal_stamps(stamps_ns: np.ndarray, sender: np.ndarray, receiver: np.ndarray) -> np.ndarray:
    """Per stamp t (ns): a stamp by which the sender had sent every packet the receiver had
    credited by its sample t, at least t.

    The receiver's first packet stamped >= t acknowledges (seq H) everything it had accepted
    by then; the sender's packet H is stamped no earlier than any packet numbered below it
    (sequence numbers grow with the stamp). Without that evidence (no acknowledgement at or
    after t, or an H the sender never used: a packet it did not send was accepted) the bound
    is t itself."""
    acks = receiver[receiver[:, 2] >= 0]
    if not len(acks) or not len(sender):
        return stamps_ns
    i = np.searchsorted(acks[:, 0], stamps_ns, side='left')
    have = i < len(acks)
    h = acks[np.minimum(i, len(acks) - 1), 2]
    order = np.argsort(sender[:, 1], kind='stable')
    seqs, sent_at = sender[order, 1], sender[order, 0]
    j = np.minimum(np.searchsorted(seqs, h, side='left'), len(seqs) - 1)
    found = have & (seqs[j] == h)
    return np.where(found, np.maximum(stamps_ns, sent_at[j]), stamps_ns)


def _sent_at(tank: np.ndarray, stamps_ns: np.ndarray) -> np.ndarray:
    """The tank's sent_J at its first sample stamped >= each stamp (its last sample if none)."""
    k = np.minimum(np.searchsorted(_ns(tank), stamps_ns, side='left'), tank.shape[0] - 1)
    return tank[k, F['sent_J']]


def _in_flight(sender: np.ndarray, receiver: np.ndarray, sender_all: np.ndarray,
               sender_packets, receiver_packets) -> np.ndarray:
    """Energy of one direction lost or in flight at the aligned stamps, max(sent - received -
    reclaimed, 0). Where the packets show the receiver ahead of the stamp, the part below
    zero is the receiver's lead and not created: the unclipped amount closes the two tanks'
    balances and only what exceeds the sender's sent energy at the causal stamp counts."""
    x = sender[:, F['sent_J']] - receiver[:, F['received_J']] - _reclaimed(sender)
    gone = np.maximum(x, 0.0)
    if sender_packets is None or receiver_packets is None:
        return gone
    t = _ns(sender)
    tau = _causal_stamps(t, np.asarray(sender_packets), np.asarray(receiver_packets))
    ahead = (tau > t) & (x < 0.0)
    excess = receiver[:, F['received_J']] + _reclaimed(sender) - _sent_at(sender_all, tau)
    return np.where(ahead, x + np.maximum(excess, 0.0), gone)


def passivity(master_tank: np.ndarray, slave_tank: np.ndarray,
              master_packets: np.ndarray | None = None, slave_packets: np.ndarray | None = None) -> dict:
    """The passivity object of summary.json from the two tanks' telemetry, and the packets each
    sent (:func:`sent_packets`; without them the samples are taken to be in step)."""
    m, s = _aligned(master_tank, slave_tank)
    if m.size == 0:
        raise ValueError('no tank telemetry recorded: cannot compute the energy balance')
    e_in = m[:, F['initial_J']] + s[:, F['initial_J']] + m[:, F['harvested_J']] + s[:, F['harvested_J']]
    e_out = m[:, F['metered_J']] + s[:, F['metered_J']]
    stored = np.maximum(m[:, F['level_J']], 0.0) + np.maximum(s[:, F['level_J']], 0.0)
    # energy that left through the channel (lost or still in flight), per direction; what a
    # tank booked back from the peer's acknowledgements came back and is not gone
    gone = (_in_flight(m, s, master_tank, master_packets, slave_packets)
            + _in_flight(s, m, slave_tank, slave_packets, master_packets))
    created = e_out + stored + gone - e_in
    last_m, last_s = master_tank[-1], slave_tank[-1]
    back_m, back_s = _reclaimed(master_tank)[-1], _reclaimed(slave_tank)[-1]
    lost = ((last_m[F['sent_J']] - last_s[F['received_J']] - back_m)
            + (last_s[F['sent_J']] - last_m[F['received_J']] - back_s))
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
        'energy_reclaimed_J': {'master': float(back_m), 'slave': float(back_s)},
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


def onedof_metrics(series: dict, scenario: Scenario) -> dict:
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
        'wall_position_m': scenario.plant.wall_position,
        'slave_p2p_5s_windows_m': windows,
        'p2p_growing': bool(growing),
        'slave_position_max_m': float(q[:, 0].max()),
        'slave_position_min_m': float(q[:, 0].min()),
    }


def diagnostics_blocks(diag: np.ndarray, layout: list[tuple[str, int]]) -> dict[str, np.ndarray]:
    """Split an arm's diagnostics rows (stamp first) into named blocks (see transport_control)."""
    out = {'t': diag[:, 0]}
    col = 1
    for name, size in layout:
        out[name] = diag[:, col:col + size]
        col += size
    return out


def _windows(t: np.ndarray, first_s: float = 5.0, last_s: float = 20.0):
    return t <= t[0] + first_s, t >= t[-1] - last_s


def _rms(x: np.ndarray) -> float:
    """RMS over time of a scalar series (N,) or of the norm of a vector series (N, k)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return float('nan')
    sq = x ** 2 if x.ndim == 1 else np.sum(x ** 2, axis=1)
    return float(np.sqrt(np.mean(sq)))


def _received_series(rows):
    """(receive time [s], (N, 3) linear velocity) of recorded TwistStamped messages."""
    t = np.array([t_ns * 1e-9 for t_ns, _ in rows])
    return t, np.array([[m.twist.linear.x, m.twist.linear.y, m.twist.linear.z] for _, m in rows]).reshape(-1, 3)


def transport_series(messages, sc: TransportScenario, arms: list[str]) -> dict:
    """Everything the transport metrics and figures need, from recorded messages.

    ``messages(topic)`` returns [(t_ns, msg)] for a topic (a Recorder or a bag reader).
    """
    from coop_teleop_description import load_arm
    from coop_teleop_slave.transport_control import TransportArmController
    series = {'object': vector_series(messages(topics.OBJECT_POSE), 'position'),
              'object_velocity': vector_series(messages(topics.OBJECT_TWIST), 'linear'),
              # the master's desired object velocity as delivered to the slaves, by receive time
              'commanded_velocity': _received_series(messages(topics.channel_topic(topics.SLAVE_RX, 'twist'))),
              'tank_master': array_series(messages(topics.tank_topic('master'))),
              'tank_slave': array_series(messages(topics.tank_topic('slave'))),
              'master_state': array_series(messages(topics.MASTER_STATE)), 'arms': {}}
    for arm in arms:
        ctrl = TransportArmController.from_scenario(sc, arm)
        diag = array_series(messages(topics.arm_topic(arm, 'diagnostics')))
        series['arms'][arm] = {
            'diag': diagnostics_blocks(diag, ctrl.layout) if diag.size else None,
            'ee': vector_series(messages(topics.arm_topic(arm, 'ee_position')), 'point'),
            'force': vector_series(messages(topics.arm_topic(arm, 'wrench')), 'force'),
            'joints': joint_series(messages(topics.arm_topic(arm, 'joint_states'))),
            'normal': np.asarray(sc.arm(arm).grasp_normal, dtype=float),
            'task_axes': list(ctrl.ctrl.task_axes),
            'b_true': load_arm(sc.arm(arm).robot).kinematic_parameters(),
        }
    return series


def normal_deformation(series: dict, sc: TransportScenario, arm: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, delta_i . d_i) of one contact from the end-effector and object positions.

    The contact point moves with the object (3.1)-(3.2), so
    delta_i(t) = delta_i(0) + [p_i(t) - p_o(t)] - [p_i(0) - p_o(0)], and the
    initial normal deformation is the scenario's initial squeeze.
    """
    sq = sc.object.initial_squeeze_N
    squeeze0 = (sq[[a.name for a in sc.arms].index(arm)] if isinstance(sq, tuple) else sq) / sc.object.stiffness
    t_o, p_o = series['object']
    t_e, p_e = series['arms'][arm]['ee']
    n = min(len(t_o), len(t_e))
    rel = p_e[:n] - p_o[:n]
    d = series['arms'][arm]['normal']
    d = d / np.linalg.norm(d)
    return t_e[:n], squeeze0 + (rel - rel[0]) @ d


def _common_ticks(series: dict, arms: list[str]) -> dict:
    """Each arm's diagnostics blocks on the ticks every arm reported. In lockstep those are all
    of them (the blocks as recorded); in real time an arm's controller may skip a tick another
    one ran, and the worst arm at a tick is judged only where all of them are known."""
    diags = {}
    for arm in arms:
        if series['arms'][arm]['diag'] is None:
            raise ValueError(f'no diagnostics recorded for arm {arm}')
        diags[arm] = series['arms'][arm]['diag']
    t0 = diags[arms[0]]['t']
    if all(np.array_equal(d['t'], t0) for d in diags.values()):
        return diags
    common = t0
    for d in diags.values():
        common = np.intersect1d(common, d['t'])
    if not len(common):
        raise ValueError(f'the arms {arms} reported diagnostics on no common tick')
    out = {}
    for arm, d in diags.items():
        ticks, first = np.unique(d['t'], return_index=True)      # a tick reported twice counts once
        keep = first[np.isin(ticks, common)]
        out[arm] = {k: v[keep] for k, v in d.items()}
    return out


def transport_metrics(series: dict, scenario: Scenario) -> dict:
    """The headline metrics of the transport scenario (docs/results.md)."""
    arms = list(series['arms'])
    f_err, eps_max, min_def, released = [], [], [], False
    diags = _common_ticks(series, arms)
    for arm in arms:
        d = diags[arm]
        f_err.append(np.linalg.norm(d['f_tilde'], axis=1))
        eps_max.append(np.linalg.norm(d['eps'], axis=1))
        _, dn = normal_deformation(series, scenario, arm)
        min_def.append(float(dn.min()))
        released = released or bool(np.any(dn <= 0.0))
    # object velocity error: plant ground truth against the operator's desired object velocity
    # pdot_o^d as the channel delivered it to the slaves (times operator.velocity_scale), paired
    # by time: what the slaves make of it (the blend-in of the first command or after a lost
    # link, the bounds) counts as error. Before the first command arrives the desired velocity
    # is zero. (Diagnostics ticks; they start with the first controller step.)
    t_v, v_o = series['object_velocity']
    d0 = diags[arms[0]]
    axes = series['arms'][arms[0]]['task_axes']
    t = d0['t']
    idx = np.searchsorted(np.round(t_v, 9), np.round(t, 9))
    ok = (idx < len(t_v)) & (np.abs(t_v[np.minimum(idx, len(t_v) - 1)] - t) < 1e-9)
    t, idx = t[ok], idx[ok]
    t_c, v_c = series.get('commanded_velocity', (np.zeros(0), np.zeros((0, 3))))
    scale = scenario.operator.velocity_scale
    k = np.searchsorted(np.round(t_c, 9), np.round(t, 9), side='right') - 1
    v_ref = np.where((k >= 0)[:, None], scale * v_c[np.maximum(k, 0)] if len(t_c) else 0.0, 0.0)
    verr = v_o[idx][:, axes] - v_ref[:, axes]
    w_first, w_last = _windows(t)
    ferr = np.max(np.vstack([f[ok] for f in f_err]), axis=0)      # worst arm at each tick
    emax = np.max(np.vstack([e[ok] for e in eps_max]), axis=0)
    desired_speed = float(np.linalg.norm(d0['pdot_o_d'][w_last], axis=1).mean()) if np.any(w_last) else 0.0
    return {
        'object_velocity_error_rms': {'first_5s': _rms(verr[w_first]), 'last_20s': _rms(verr[w_last])},
        'grasp_force_error_rms': {'first_5s': _rms(ferr[w_first]), 'last_20s': _rms(ferr[w_last])},
        'prediction_error_max': {'first_5s': float(emax[w_first].max()), 'last_20s': float(emax[w_last].max())},
        'min_contact_deformation_m': float(min(min_def)),
        'contact_released': released,
        'desired_speed_mean_last_20s': desired_speed,
        'grasp_force_desired_N': float(np.linalg.norm(d0['f_d'][-1])),
        'manipulability': manipulability_stats(series, scenario),
    }


def manipulability_stats(series: dict, sc: TransportScenario, every_s: float = 0.01) -> dict:
    """Per arm: min / mean / max of w = sqrt(det(J_p J_pᵀ)) over the task axes (true model),
    from the recorded joint states every ``every_s`` (the thesis keeps the DIA10's in 0.1-0.2)."""
    from coop_teleop_description import load_arm
    out = {}
    for i, (arm, s) in enumerate(series['arms'].items()):
        spec = sc.arms[i]
        t, q = s['joints'][0], s['joints'][1]
        if not t.size:
            continue
        model = load_arm(spec.robot).placed(spec.base_xyz, spec.base_rpy)
        step = max(1, int(round(every_s / sc.dt_s)))
        # (a recording may hold rejected, non-finite joint states injected by a fault test: skip them)
        w = np.array([model.manipulability(qk, s['task_axes']) for qk in q[::step] if np.all(np.isfinite(qk))])
        if not w.size:
            continue
        out[arm] = {'min': float(w.min()), 'mean': float(w.mean()), 'max': float(w.max()),
                    'initial': float(w[0]), 'final': float(w[-1])}
    return out
