"""The palette experiment of thesis 4.1.2 (coop_teleop_slave.coop_palette): metrics and figures.

Runs the symmetric formulation (4.8)-(4.17) on the 15-joint DIA10 for --duration s (40 s) at the integration
step --step (1 ms), K_p = K_o = 10, twice: with the right stick's length rate fed forward (the default law)
and as (4.17) is printed (a rigid stick). Prints the metrics over the run, after the first 2 s and over the
last 20 s (position_error_max: the larger tip error, m; orientation_error_max rad; joint_speed_max rad/s;
each arm's manipulability; tip_gap_max: the distance between the two tips, m), writes them to
OUT/coop_palette.json and draws, per law, the manner of Fig. 4.5 (errors and manipulability) and Fig. 4.6
(joint velocities and positions) as PNGs in OUT::

    nice -n 10 python tools/coop_palette.py --out runs/coop_palette
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
from matplotlib import pyplot as plt  # noqa: E402

from coop_teleop_slave import coop_palette as cp  # noqa: E402
from coop_teleop_bringup.plots import joint_traces_figure  # noqa: E402
from coop_teleop_slave.coop_planar import metrics_text  # noqa: E402

LAWS = {'feedforward': True, 'printed': False}


def figure_errors(r: cp.RunPalette, law: str, h: float, path: Path) -> None:
    fig, ax = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    for col, arm in enumerate(('left', 'right')):
        for i, axis in enumerate('xyz'):
            ax[0, col].plot(r.t, r.e_tip[:, col, i] * 1e3, label=f'p̃_s,{axis}')
            ax[1, col].plot(r.t, r.e_o[:, col, i] * 1e3, label=f'Q̃_v,{axis}')
        ax[0, col].set_title(f'{arm} arm')
        ax[0, col].set_ylabel('tip position error [mm]')
        ax[1, col].set_ylabel('orientation error Q̃_v [1e-3]')
        ax[2, 0].plot(r.t, r.manipulability[:, col], label=f'{arm} arm')
    ax[2, 0].set_ylabel('manipulability')
    ax[2, 1].plot(r.t, r.tip_gap * 1e3, label='|p_sR − p_sL|')
    ax[2, 1].set_ylabel('distance between the tips [mm]')
    for a in ax.flat:
        a.grid(True)
        a.legend(loc='upper right', fontsize='small')
    for a in ax[2]:
        a.set_xlabel('t [s]')
    fig.suptitle(f'4.1.2 palette ({law} law): errors and manipulability (h = {h:g} s)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_joints(r: cp.RunPalette, law: str, h: float, path: Path) -> None:
    joint_traces_figure(r.t, r.q, r.qdot, f'4.1.2 palette ({law} law): joints (h = {h:g} s)', path)



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--out', required=True, type=Path, help='folder for coop_palette.json and the PNGs')
    ap.add_argument('--step', type=float, default=1e-3, help='integration step h, s')
    ap.add_argument('--duration', type=float, default=40.0)
    ap.add_argument('--laws', default=','.join(LAWS), help=f'comma separated, of {", ".join(LAWS)}')
    args = ap.parse_args(argv)
    laws = [s for s in args.laws.split(',') if s]
    bad = [s for s in laws if s not in LAWS]
    if bad or not laws:
        ap.error(f'--laws: expected some of {", ".join(LAWS)}, got {args.laws!r}')
    for name in ('step', 'duration'):
        if not 0.0 < getattr(args, name) < math.inf:
            ap.error(f'--{name}: expected a finite number > 0, got {getattr(args, name)!r}')
    spans = {'run': 0.0, 'after_2s': 2.0, 'last_20s': max(0.0, args.duration - 20.0)}
    args.out.mkdir(parents=True, exist_ok=True)
    robot = cp.palette_robot()
    summary = {}
    for law in laws:
        r = cp.run(h=args.step, duration=args.duration, length_feedforward=LAWS[law], robot=robot)
        summary[law] = m = {span: cp.metrics(r, since=s) for span, s in spans.items() if s <= args.duration}
        figure_errors(r, law, args.step, args.out / f'coop_palette_{law}_errors.png')
        figure_joints(r, law, args.step, args.out / f'coop_palette_{law}_joints.png')
        for span, v in m.items():
            print(f'{law}, {span}: {metrics_text(v)}, tip_gap_max {v["tip_gap_max"]:.3e} m')
    (args.out / 'coop_palette.json').write_text(json.dumps(summary, indent=2) + '\n')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
