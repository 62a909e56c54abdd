"""How a transport run settles, window by window: the long-run figures behind the short graph
tests' bounds (test/integration/test_transport_graph.py, test_more_arms.py).

Runs SCENARIO through the node graph in one process for --duration s (or reads the run folder
--from-run), then prints per --window s and per arm: the RMS of the grasp-force error |f~|, the
largest |eps|, and the RMS of the object velocity error (plant truth - the slaves' desired
pdot_o^d), with the machine calibration beside the wall time.

    python tools/transport_settling.py transport_3arms --duration 15
    python tools/transport_settling.py transport_base --from-run /tmp/run --window 1
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from calibration import calibration_s
from coop_teleop_bringup.analysis import diagnostics_blocks
from coop_teleop_bringup.runner import run
from coop_teleop_description.scenario import load_scenario
from coop_teleop_slave.arm_control import build_arm_controller


def csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)


def settling(out: Path, scenario, window_s: float) -> list[str]:
    obj = csv(out / 'timeseries/object.csv')
    lines = []
    for spec in scenario.arms:
        arm = spec.name
        b = diagnostics_blocks(csv(out / f'timeseries/arm_{arm}_diagnostics.csv'),
                               build_arm_controller(scenario, arm).layout)
        t = b['t']
        rows = np.searchsorted(np.round(obj[:, 0], 9), np.round(t, 9))
        m = b['pdot_o_d'].shape[1]
        v_err = np.linalg.norm(obj[rows][:, 4:4 + m] - b['pdot_o_d'], axis=1)
        f_err, eps = np.linalg.norm(b['f_tilde'], axis=1), np.linalg.norm(b['eps'], axis=1)
        lines.append(f'arm {arm}:   from s   |f~| RMS N   |eps| max mm   v error RMS mm/s')
        for a in np.arange(0.0, t[-1], window_s):
            w = (t >= a) & (t < a + window_s)
            if w.any():
                lines.append(f'        {a:8.2f}   {np.sqrt(np.mean(f_err[w] ** 2)):10.3f}   '
                             f'{1e3 * eps[w].max():12.3f}   {1e3 * np.sqrt(np.mean(v_err[w] ** 2)):16.3f}')
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('scenario')
    ap.add_argument('--duration', type=float, default=15.0)
    ap.add_argument('--window', type=float, default=0.5)
    ap.add_argument('--from-run', type=Path, help='a run folder of SCENARIO to read instead of running it')
    args = ap.parse_args()
    overrides = [] if args.from_run else [f'duration_s={args.duration:g}']
    scenario = load_scenario(args.scenario, overrides)
    out = args.from_run
    if out is None:
        out = Path(tempfile.mkdtemp(prefix='transport_settling_'))
        c0, t0 = calibration_s(), time.perf_counter()
        run(args.scenario, out, overrides, progress=False, plots=False, bag=False, snapshots=False)
        print(f'{args.scenario} {args.duration:g} s: {time.perf_counter() - t0:.1f} s wall '
              f'(calibration {c0:.2f} s / {calibration_s():.2f} s), run folder {out}')
    print('\n'.join(settling(out, scenario, args.window)))


if __name__ == '__main__':
    main()
