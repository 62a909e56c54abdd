#!/usr/bin/env python3
"""Cost of the slave control core per tick: Z/W/F/J, the Slotine–Li regressor Y and one
CooperativeArmController step, for the planar 3-joint arm and the 8-joint Motoman arm.

Baselines measured in the same run:
  * Y column by column (crba + computeCoriolisMatrix + computeGeneralizedGravity per parameter)
    against the three-call polarization method;
  * the reference forward kinematics (4x4 DH products, ArmDescription.ee_position) and a
    central-difference Jacobian built from it, against ArmKinematics.

Usage:  python tools/bench_slave.py [--quick] [--json out.json]
Figures are the minimum over repeats (best case, least disturbed by other load) and the median.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for pkg in ('coop_teleop_description', 'coop_teleop_slave'):
    p = str(ROOT / 'src' / pkg)
    if p not in sys.path:
        sys.path.insert(0, p)

import numpy as np  # noqa: E402

from coop_teleop_description import load_arm  # noqa: E402
from coop_teleop_slave.cooperative import CooperativeArmController, desired_contact_forces  # noqa: E402
from coop_teleop_slave.dynamics import ArmDynamics  # noqa: E402
from coop_teleop_slave.kinematics import ArmKinematics  # noqa: E402


def measure(fn, number, repeat):
    fn()
    times = [t / number * 1e6 for t in timeit.repeat(fn, number=number, repeat=repeat)]
    return min(times), statistics.median(times)


def fd_jacobian(arm, q, h=1e-6):
    return np.array([(arm.ee_position(q + h * e) - arm.ee_position(q - h * e)) / (2 * h) for e in np.eye(arm.n)]).T


def bench_arm(name, task_axes, quick):
    number, repeat = (200, 3) if quick else (1000, 7)
    arm = load_arm(name)
    n = arm.n
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, n)
    if name == 'planar3':
        q = np.array([0.2, 1.4, 0.9])
    qd, qr, ar = (rng.normal(size=n) * 0.1 for _ in range(3))
    f = np.array([3.0, -1.0, 0.5])
    kin = ArmKinematics(arm, task_axes)
    b = arm.kinematic_parameters()
    dyn = ArmDynamics(arm, gravity=(0, 0, 0) if name == 'planar3' else (0, 0, -9.81))
    res = {}
    t = kin.terms(q, qd)
    res['terms(q)'] = measure(lambda: kin.terms(q), number, repeat)
    res['terms(q, qdot)'] = measure(lambda: kin.terms(q, qd), number, repeat)
    res['Z alone (terms + Z b)'] = measure(lambda: kin.terms(q).position(b), number, repeat)
    res['W alone (terms + W)'] = measure(lambda: kin.terms(q, qd).W(), number, repeat)
    res['F alone (terms + F)'] = measure(lambda: kin.terms(q).F(f), number, repeat)
    res['J from terms'] = measure(lambda: t.jacobian(b), number, repeat)
    res['Jdot from terms'] = measure(lambda: t.jacobian_derivative(b), number, repeat)
    res['baseline: reference FK (4x4 DH products)'] = measure(lambda: arm.ee_position(q), number, repeat)
    res['baseline: FD Jacobian from reference FK'] = measure(lambda: fd_jacobian(arm, q), max(number // 10, 20), repeat)
    res['Y polarization (3 regressor calls)'] = measure(lambda: dyn.slotine_li_regressor(q, qd, qr, ar), number, repeat)
    res['baseline: Y column by column'] = measure(lambda: dyn.slotine_li_regressor_columnwise(q, qd, qr, ar),
                                                  max(number // 100, 3), repeat)
    p = arm.ee_position(q)
    m = len(task_axes) if task_axes else 3
    fd = desired_contact_forces([[1, 0, 0], [-1, 0, 0]], 5.0)[0]
    vd = np.zeros(m)
    vd[1] = 0.02
    for mode in ('velocity', 'torque'):
        c = CooperativeArmController(arm.scaled(1.1, 1.1), {}, mode=mode, dt=1e-3, task_axes=task_axes,
                                     gravity=(0, 0, 0) if name == 'planar3' else (0, 0, -9.81), regressor_arm=arm)
        res[f'controller step, {mode} mode'] = measure(lambda: c.step(q, qd, p, f, vd, fd), number, repeat)
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--quick', action='store_true', help='fewer repetitions')
    ap.add_argument('--json', help='also write the figures to this JSON file')
    args = ap.parse_args(argv)
    out = {'load_average': os.getloadavg() if hasattr(os, 'getloadavg') else None, 'arms': {}}
    for name, axes in (('planar3', [0, 1]), ('motoman_dia10_right', None)):
        res = bench_arm(name, axes, args.quick)
        out['arms'][name] = {k: {'min_us': v[0], 'median_us': v[1]} for k, v in res.items()}
        print(f'\n{name} (n = {load_arm(name).n}, task axes {axes or "xyz"})')
        print(f'  {"what":48s} {"min µs":>10s} {"median µs":>10s}')
        for k, (mn, med) in res.items():
            print(f'  {k:48s} {mn:10.1f} {med:10.1f}')
        ypol = res['Y polarization (3 regressor calls)'][0]
        ycol = res['baseline: Y column by column'][0]
        print(f'  Y: polarization is {ycol / ypol:.0f}x faster than column by column')
    if out['load_average']:
        print(f'\nload average during the run: {out["load_average"]}')
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
