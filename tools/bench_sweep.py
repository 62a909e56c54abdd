#!/usr/bin/env python3
"""Sweep throughput: points per minute of ``coop-teleop sweep`` on this machine.

A benchmark, not a test. It runs the same sweep (``--points`` configurations of a
``--duration`` s transport_base through the floor engine, ``tanks.master.beta`` varied, no
conditions) three times: with 1 and 2 local workers and on a 2-worker Dask cluster on
loopback (a scheduler and two ``dask worker`` processes, sweep/cluster.py), each into a new
folder, and prints points per minute, the speed-ups over 1 local worker, the machine's
calibration (tools/calibration.py) before and after, and the load average before and after
each run. The machine may be shared: the figures are the machine's at that time.
The three tables are also checked to be equal (but wall times).

Usage:
    python tools/bench_sweep.py [--points 4] [--duration 10] [--json out.json]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from calibration import calibration_s  # noqa: E402


def sweep_file(folder: Path, points: int, duration: float) -> Path:
    import numpy as np
    import yaml
    spec = {'base': 'transport_base', 'overrides': [f'duration_s={duration}'],
            'parameters': {'tanks.master.beta': {'values': [float(v) for v in np.linspace(0.005, 0.05, points)]}},
            'objectives': [{'path': 'metrics.object_velocity_error_rms.last_20s'}]}
    path = folder / 'bench.yaml'
    path.write_text(yaml.safe_dump(spec))
    return path


def timed(label: str, path: Path, out: Path, **pool) -> dict:
    from coop_teleop_bringup.sweep import load_sweep, run_sweep
    load0 = os.getloadavg()[0]
    t0 = time.monotonic()
    outcome = run_sweep(load_sweep(path), out, progress=False, **pool)
    wall = time.monotonic() - t0
    with (out / 'results.csv').open(newline='') as f:
        rows = [{k: v for k, v in r.items() if k != 'wall_time_s'} for r in csv.DictReader(f)]
    res = {'label': label, 'points': outcome.ran, 'failed': outcome.failed, 'wall_s': wall,
           'points_per_min': 60.0 * outcome.ran / wall, 'loadavg': [load0, os.getloadavg()[0]]}
    print(f'{label:>16}: {outcome.ran} points in {wall:6.1f} s = {res["points_per_min"]:5.2f} points/min '
          f'(load {load0:.2f} -> {res["loadavg"][1]:.2f})', flush=True)
    return res | {'_rows': rows}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--points', type=int, default=4)
    ap.add_argument('--duration', type=float, default=10.0, help='sim seconds of each transport point')
    ap.add_argument('--json', help='write the figures here')
    args = ap.parse_args()
    from coop_teleop_bringup.sweep.cluster import loopback_cluster
    work = Path(tempfile.mkdtemp(prefix='bench-sweep-'))
    try:
        path = sweep_file(work, args.points, args.duration)
        cal0 = calibration_s()
        runs = [timed('1 local worker', path, work / 'local1', workers=1),
                timed('2 local workers', path, work / 'local2', workers=2)]
        with loopback_cluster(2) as (address, _):
            runs.append(timed('2 Dask workers', path, work / 'dask2', scheduler=address))
        cal1 = calibration_s()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    same = all(r['_rows'] == runs[0]['_rows'] for r in runs)
    base = runs[0]['points_per_min']
    res = {'points': args.points, 'duration_s': args.duration, 'cpus': os.cpu_count(),
           'runs': [{k: v for k, v in r.items() if k != '_rows'} for r in runs],
           'speedup_2_local': runs[1]['points_per_min'] / base, 'speedup_2_dask': runs[2]['points_per_min'] / base,
           'tables_equal': same, 'calibration_s': {'start': cal0, 'end': cal1}}
    print(f'speed-up over 1 local worker: 2 local {res["speedup_2_local"]:.2f}x, 2 Dask '
          f'{res["speedup_2_dask"]:.2f}x (target >= 1.7x on an idle 2-core machine); tables equal: {same}')
    print(f'calibration (tools/calibration.py) {cal0:.2f} s at start, {cal1:.2f} s at end; {os.cpu_count()} CPUs')
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
