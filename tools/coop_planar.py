"""The planar cooperative experiment of thesis 4.1.1 (coop_teleop_slave.coop_planar): metrics and figures.

Runs (4.1)-(4.7) on the DIA10's planar arms for --duration s (40 s, the thesis's) with gain --gain (1) at
each integration step of --steps (0.1 s, the thesis's, and 1 ms), prints per step the metrics over the run
and over its last 20 s (position_error_max m, orientation_error_max rad, joint_speed_max rad/s, each arm's
manipulability min/mean/max), writes them to OUT/coop_planar.json and draws, per step, the manner of
Fig. 4.1 (absolute/relative position and orientation errors) and Fig. 4.2 (joint velocities and positions,
with each arm's manipulability) as PNGs in OUT::

    nice -n 10 python tools/coop_planar.py --out runs/coop_planar
    nice -n 10 python tools/coop_planar.py --out runs/coop_planar --steps 0.1 --duration 16
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
from matplotlib import pyplot as plt  # noqa: E402

from coop_teleop_slave import coop_planar as cp  # noqa: E402


def figure_errors(r: cp.PlanarRun, h: float, path: Path) -> None:
    fig, ax = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for col, (e, name) in enumerate(((r.e_a, 'a'), (r.e_r, 'r'))):
        ax[0, col].plot(r.t, e[:, 0] * 1e3, label=f'x̃ p_{name},x')
        ax[0, col].plot(r.t, e[:, 1] * 1e3, label=f'x̃ p_{name},y')
        ax[0, col].set_ylabel('position error [mm]')
        ax[1, col].plot(r.t, e[:, 2] * 1e3, label=f'φ̃_{name}')
        ax[1, col].set_ylabel('orientation error [mrad]')
        ax[1, col].set_xlabel('t [s]')
        ax[0, col].set_title('absolute' if name == 'a' else 'relative')
        for a in ax[:, col]:
            a.grid(True)
            a.legend(loc='upper right')
    fig.suptitle(f'4.1.1 planar cooperative control: pose errors (h = {h:g} s)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_joints(r: cp.PlanarRun, h: float, path: Path) -> None:
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    names = [f'q{k}' for b in cp.HANDS for k in cp.ACTIVE[b]]
    for i, n in enumerate(names):
        ax[0].plot(r.t, r.qdot[:, i], label=n)
        ax[1].plot(r.t, r.q[:, i], label=n)
    for i, b in enumerate(cp.HANDS):
        ax[2].plot(r.t, r.manipulability[:, i], label=f'{b} arm (hand {i + 1})')
    for a, y in zip(ax, ('joint velocity [rad/s]', 'joint position [rad]', 'manipulability')):
        a.set_ylabel(y)
        a.grid(True)
        a.legend(loc='upper right', ncol=2)
    ax[2].set_xlabel('t [s]')
    fig.suptitle(f'4.1.1 planar cooperative control: joints (h = {h:g} s)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--out', required=True, type=Path, help='folder for coop_planar.json and the PNGs')
    ap.add_argument('--steps', default='0.1,0.001', help='integration steps h in s, comma separated')
    ap.add_argument('--duration', type=float, default=40.0)
    ap.add_argument('--gain', type=float, default=1.0)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    arms = cp.planar_arms()
    summary = {}
    for h in (float(s) for s in args.steps.split(',')):
        r = cp.run(h, duration=args.duration, K=args.gain, arms=arms)
        m = {'run': cp.metrics(r), 'last_20s': cp.metrics(r, since=max(0.0, args.duration - 20.0))}
        summary[f'{h:g}'] = m
        tag = f'{h:g}'.replace('.', 'p')
        figure_errors(r, h, args.out / f'coop_planar_errors_h{tag}.png')
        figure_joints(r, h, args.out / f'coop_planar_joints_h{tag}.png')
        for span, v in m.items():
            print(f'h = {h:g} s, {span}: {cp.metrics_text(v)}')
    (args.out / 'coop_planar.json').write_text(json.dumps(summary, indent=2) + '\n')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
