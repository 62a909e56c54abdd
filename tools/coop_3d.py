"""The 3-D cooperative experiment of thesis 4.2.1 (coop_teleop_slave.coop_3d): metrics and figures.

Runs (4.22)-(4.29) on the 15-joint DIA10 for --case (1, 2, 3 or all) for --duration s (40 s, the thesis's)
at each integration step of --steps (1 ms), with K_p = K_o = 10 and the damping μ of J_M† (--mu), prints the
metrics over the run, after the first 2 s and over the last 20 s (position_error_max m, orientation_error_max
rad, joint_speed_max rad/s, each arm's manipulability min/mean/max), writes them to OUT/coop_3d.json and draws,
per case and step, the manner of Fig. 4.15/4.17/4.19 (absolute/relative position and orientation errors and
manipulability) and Fig. 4.16/4.18/4.20 (joint velocities and positions) as PNGs in OUT::

    nice -n 10 python tools/coop_3d.py --case all --out runs/coop_3d
    nice -n 10 python tools/coop_3d.py --case 2 --out runs/coop_3d --steps 0.001,0.002 --duration 10
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
from matplotlib import pyplot as plt  # noqa: E402

from coop_teleop_slave import coop_3d as c3  # noqa: E402
from coop_teleop_bringup.plots import joint_traces_figure  # noqa: E402
from coop_teleop_slave.coop_planar import metrics_text  # noqa: E402

SPANS = {'run': 0.0, 'after_2s': 2.0}        # plus 'last_20s', from the duration


def _tag(case: int, h: float) -> str:
    return f'case{case}_h{h:g}'.replace('.', 'p')


def figure_errors(r: c3.Run3D, case: int, h: float, path: Path) -> None:
    fig, ax = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    for col, name in enumerate(('a', 'r')):
        for i, axis in enumerate('xyz'):
            ax[0, col].plot(r.t, r.e_p[:, col, i] * 1e3, label=f'p̃_{name},{axis}')
            ax[1, col].plot(r.t, r.e_o[:, col, i] * 1e3, label=f'Q̃_v{name},{axis}')
        ax[0, col].set_title('absolute' if name == 'a' else 'relative')
        ax[0, col].set_ylabel('position error [mm]')
        ax[1, col].set_ylabel('orientation error Q̃_v [1e-3]')
    for i, b in enumerate(c3.HANDS):
        ax[2, 0].plot(r.t, r.manipulability[:, i], label=f'{b} arm (hand {i + 1})')
    ax[2, 0].set_ylabel('manipulability')
    ax[2, 1].plot(r.t, c3.angle(r.e_o[:, 0]) * 1e3, label='absolute')
    ax[2, 1].plot(r.t, c3.angle(r.e_o[:, 1]) * 1e3, label='relative')
    ax[2, 1].set_ylabel('orientation error angle [mrad]')
    for a in ax.flat:
        a.grid(True)
        a.legend(loc='upper right', fontsize='small')
    for a in ax[2]:
        a.set_xlabel('t [s]')
    fig.suptitle(f'4.2.1 case {case} ({c3.CASES[case].label}): pose errors and manipulability (h = {h:g} s)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_joints(r: c3.Run3D, case: int, h: float, path: Path) -> None:
    joint_traces_figure(r.t, r.q, r.qdot, f'4.2.1 case {case} ({c3.CASES[case].label}): joints (h = {h:g} s)',
                        path)



def _number(text: str, positive: bool) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
    if not (v > 0.0 if positive else v >= 0.0) or not math.isfinite(v):
        raise argparse.ArgumentTypeError(f'expected a finite number {">" if positive else ">="} 0, got {text!r}')
    return v


def _positive(text: str) -> float:
    return _number(text, True)


def _non_negative(text: str) -> float:
    return _number(text, False)


def _steps(text: str) -> list:
    return [_positive(s) for s in text.split(',')]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--case', default='all', choices=[*map(str, c3.CASES), 'all'])
    ap.add_argument('--out', required=True, type=Path, help='folder for coop_3d.json and the PNGs')
    ap.add_argument('--steps', default='0.001', type=_steps, help='integration steps h in s, comma separated')
    ap.add_argument('--duration', type=_positive, default=40.0)
    ap.add_argument('--mu', type=_non_negative, default=c3.MU, help='damping of J_M† (m, rad)')
    args = ap.parse_args(argv)
    cases = list(c3.CASES) if args.case == 'all' else [int(args.case)]
    spans = dict(SPANS, last_20s=max(0.0, args.duration - 20.0))
    args.out.mkdir(parents=True, exist_ok=True)
    robot = c3.Dia10Hands()
    summary = {}
    for case in cases:
        for h in args.steps:
            r = c3.run(case, h=h, duration=args.duration, mu=args.mu, robot=robot)
            m = {span: c3.metrics(r, since=s) for span, s in spans.items() if s <= args.duration}
            summary.setdefault(f'case{case}', {})[f'{h:g}'] = m
            figure_errors(r, case, h, args.out / f'coop_3d_{_tag(case, h)}_errors.png')
            figure_joints(r, case, h, args.out / f'coop_3d_{_tag(case, h)}_joints.png')
            for span, v in m.items():
                print(f'case {case}, h = {h:g} s, {span}: {metrics_text(v)}')
    (args.out / 'coop_3d.json').write_text(json.dumps(summary, indent=2) + '\n')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
