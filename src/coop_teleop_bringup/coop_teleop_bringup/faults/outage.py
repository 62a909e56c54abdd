"""a. Link outage (``transport_outage``: both directions down for 2 s mid-transport).

Closed-loop behaviour only, so it runs on the ROS-free loop
(:func:`coop_teleop_bringup.floor.run_floor`, bit-for-bit equal to the graph), with a
:class:`~coop_teleop_bringup.faults.common.FloorRecorder` recording the plant's ground truth
and the controllers' diagnostics. Checks: the object stays put once the slaves stop; no
contact is released; the contact force stays below twice the desired grasp force; when the
link returns, neither the desired velocity the slaves apply nor the object velocity jumps
more from one tick to the next than in normal operation; no energy is created.
"""

from __future__ import annotations

import numpy as np

from coop_teleop_description.scenario import load_scenario

from .. import analysis
from .common import CASES, _max_step, _row, recorded_floor


# Tolerance of "no larger step than in normal operation": the largest tick-to-tick
# step in the recovery window may exceed the normal one by this factor. Normal
# steps of the desired velocity are the operator's smooth hand motion (~1e-5 m/s
# per tick) and those of the object velocity are set by the 0.1 N force-sensor
# noise acting through the force loop, both random: 10 % covers the spread of a
# maximum over a few seconds of samples, while a real jump (the ~2e-2 m/s of
# switching the commanded velocity on at once) is a factor ~1000 larger.
STEP_TOLERANCE = 1.10
OUTAGE_SETTLE_S = 0.5       # after outage start + command_timeout_s: the slaves have stopped
RECOVERY_WINDOW_S = 1.0     # "when the link returns": [outage end, outage end + this]
STARTUP_S = 1.0             # the first second (grasp 2 N -> 10 N, first command) is not "normal"


def outage_case(quick: bool = False) -> tuple[list[dict], dict]:
    name, full, short = CASES['outage']
    sc = load_scenario(name, short if quick else full)
    outages = list(sc.channel.master_to_slave.outages)
    if len(outages) != 1 or outages != list(sc.channel.slave_to_master.outages):
        raise ValueError(f'{name}: expected one outage window, the same in both directions')
    t0, t1 = outages[0]
    timeout = sc.controller.command_timeout_s
    fl = recorded_floor(sc)
    tr = fl['truth']
    t = tr['t']
    fault = f'link outage {t1 - t0:g} s ({t0:g}-{t1:g} s), floor'
    rows = []
    # the slaves have stopped: object displacement over [t0 + timeout + settle, t1]
    held = (t >= t0 + timeout + OUTAGE_SETTLE_S) & (t <= t1)
    p = tr['p_o'][held]
    disp = float(np.linalg.norm(p - p[0], axis=1).max())
    rows.append(_row(fault, f'object displacement {t0 + timeout + OUTAGE_SETTLE_S:g}-{t1:g} s: '
                     f'{disp * 100:.3f} cm', '< 1 cm', disp < 0.01, disp))
    min_dn = float(tr['dn'].min())
    rows.append(_row(fault, f'contact released: {tr["released"]} (min normal deformation {min_dn * 1e3:.2f} mm)',
                     'never released', (not tr['released']) and min_dn > 0.0, min_dn))
    f_d = sc.master.operator.grasp_force_N * sc.operator.grasp_scale
    f_max = float(tr['f'].max())
    rows.append(_row(fault, f'max contact force (plant, true) {f_max:.2f} N', f'< 2 x {f_d:g} N = {2 * f_d:g} N',
                     f_max < 2 * f_d, f_max))
    # steps on the return of the link against normal operation (same run)
    # normal operation: the same run before the outage (after the start-up transient); the
    # time after the outage is no reference, since whatever the outage did (e.g. a lost
    # grasp) would inflate it and hide a jump on the return of the link
    rec_o = (t >= t1) & (t <= t1 + RECOVERY_WINDOW_S)
    norm_o = (t >= STARTUP_S) & (t < t0)
    s_rec = s_norm = 0.0
    for d in fl['diag'].values():       # each arm on its own ticks (a held tick has no diagnostics)
        td = d['t']
        rec_d = (td >= t1) & (td <= t1 + RECOVERY_WINDOW_S)
        norm_d = (td >= STARTUP_S) & (td < t0)
        s_rec = max(s_rec, _max_step(d['pdot_o_d'], rec_d))
        s_norm = max(s_norm, _max_step(d['pdot_o_d'], norm_d))
    steps = [('desired velocity the slaves apply', s_rec, s_norm),
             ('object velocity', _max_step(tr['v_o'], rec_o), _max_step(tr['v_o'], norm_o))]
    for label, s_rec, s_norm in steps:
        rows.append(_row(fault, f'max tick step of {label} on return {s_rec:.3g} m/s (normal {s_norm:.3g})',
                         f'<= {STEP_TOLERANCE:g} x normal', s_rec <= STEP_TOLERANCE * s_norm, [s_rec, s_norm]))
    p_ = analysis.passivity(fl['tank_master'], fl['tank_slave'])
    rows.append(_row(fault, f'max_created_J {p_["max_created_J"]:.3g}', '<= 1e-9', p_['max_created_J'] <= 1e-9,
                     p_['max_created_J']))
    return rows, {'passivity': p_, 'outage_s': [t0, t1], 'duration_s': sc.duration_s,
                  'rejections': fl['rejections']}

