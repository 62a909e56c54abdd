#!/usr/bin/env python3
"""Wall time per tick of the in-process lockstep graph, next to a CPU calibration.

A benchmark, not a test: it prints figures. The calibration is the time of a fixed
pure-Python loop (1e7 iterations), so runs on machines of different speed (or one
machine under different load) can be compared; compare two versions of the graph in
the same invocation, or one after the other with the calibration printed by each.

Usage:
    python tools/bench_lockstep.py [--scenario transport_base] [--duration 1.0] [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import tempfile

from calibration import calibration_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--scenario', default='transport_base')
    ap.add_argument('--duration', type=float, default=1.0)
    ap.add_argument('--repeat', type=int, default=2)
    args = ap.parse_args()
    from coop_teleop_bringup.runner import run
    print(f'load average {os.getloadavg()[0]:.1f}; calibration (1e7-iteration loop) {calibration_s():.2f} s')
    for i in range(args.repeat):
        with tempfile.TemporaryDirectory() as out:
            s = run(args.scenario, out, [f'duration_s={args.duration}'], progress=False, plots=False, bag=False)
        ticks = s['plant']['ticks']
        print(f'run {i}: {ticks} ticks, {s["plant"]["wall_time_s"] / ticks * 1e3:.2f} ms per tick '
              f'(real-time factor {s["real_time_factor"]:.3f})')
    print(f'calibration after: {calibration_s():.2f} s')


if __name__ == '__main__':
    main()
