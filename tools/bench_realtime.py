#!/usr/bin/env python3
"""Which control rate the real-time graph holds, beside the lockstep real-time factor.

A benchmark, not a test: it prints figures. For one scenario and each rate of ``--rates``
(default 1000, 500, 250, 100 Hz; the scenario's ``dt_s`` is set to 1/rate, so the plant,
the controllers and the tanks all sample at that rate), in one invocation:

1. a lockstep run of ``--duration`` s of sim time: its real-time factor (sim time / the
   plant's wall window);
2. a real-time run (``run(..., real_time=True)``) of the same length: the fraction of
   deadlines missed and the plant's period p99 in periods (``summary['realtime']['plant']``).

Note that dt_s = 1/rate changes the discrete-time control too: gains tuned for 1 ms may not
hold at 10 ms (the transport's controllers give non-finite steps there); such a rate is
printed without figures.

A rate is *held* when at most 1 % of the deadlines were missed (coop_teleop_sim.realtime
.MAX_MISSED_FRACTION) and the period p99 is at most 1.5 periods. The highest rate held is
printed with the machine calibration (tools/calibration.py) and the load average before and
after: machines differ severalfold, and so does one machine under load.
``--burn``: the real-time runs go with one CPU burner (test/cpu_burners.py); the energy
balance (max_created_J) is printed beside.

Usage:
    python tools/bench_realtime.py [--scenario transport_base] [--duration 60] [--processes]
                                   [--rates 1000 500 250 100] [--burn] [--json out.json] [--set k=v ...]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tools'))
sys.path.insert(0, str(ROOT / 'test'))
from calibration import calibration_s  # noqa: E402

P99_LIMIT_PERIODS = 1.5


def loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def one_rate(scenario: str, rate: float, duration: float, processes: bool, burn: bool, overrides: list[str]) -> dict:
    from coop_teleop_bringup.runner import run
    from coop_teleop_sim.realtime import keeping_up
    sets = list(overrides) + [f'dt_s={1.0 / rate!r}', f'duration_s={duration!r}']
    kw = dict(progress=False, plots=False, bag=False, snapshots=False, processes=processes)
    with tempfile.TemporaryDirectory() as tmp:
        lock = run(scenario, Path(tmp) / 'lockstep', sets, **kw)
        if burn:
            from cpu_burners import burning
            burner = burning(duration * 50, n=1)
        else:
            burner = contextlib.nullcontext()
        with burner:
            rt = run(scenario, Path(tmp) / 'realtime', sets, real_time=True, **kw)
    stats = rt['realtime']['plant']
    missed = stats['missed_deadlines'] / max(stats['deadlines_passed'], 1)
    p99 = stats['period_p99_s'] / stats['period_s']
    return {'rate_hz': rate, 'lockstep_rtf': lock['real_time_factor'], 'realtime_rtf': rt['real_time_factor'],
            'missed_fraction': missed, 'period_p99_periods': p99, 'period_p50_periods': stats['period_p50_s'] / stats['period_s'],
            'held': keeping_up(stats['missed_deadlines'], stats['deadlines_passed']) and p99 <= P99_LIMIT_PERIODS,
            'max_created_J': rt['passivity']['max_created_J'] if rt.get('passivity') else None,
            'commands': {k: v for k, v in stats.items() if k.startswith('command_') and not k.endswith('_s')}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenario', default='transport_base')
    parser.add_argument('--duration', type=float, default=60.0, help='sim seconds per run (default 60)')
    parser.add_argument('--rates', type=float, nargs='+', default=[1000, 500, 250, 100])
    parser.add_argument('--processes', action='store_true', help='one process per node')
    parser.add_argument('--burn', action='store_true', help='one CPU burner during the real-time runs')
    parser.add_argument('--set', dest='overrides', action='append', default=[], metavar='KEY=VALUE')
    parser.add_argument('--json', help='write the figures here too')
    args = parser.parse_args()
    before = {'calibration_s': round(calibration_s(), 3), 'loadavg': loadavg()}
    rows = []
    for rate in sorted(args.rates, reverse=True):
        t = time.monotonic()
        try:
            rows.append(one_rate(args.scenario, rate, args.duration, args.processes, args.burn, args.overrides))
        except ValueError as exc:     # e.g. the controllers' gains do not hold at this dt_s (no figures)
            rows.append({'rate_hz': rate, 'error': str(exc), 'held': False})
        sys.stderr.write(f'[bench_realtime] {rate:g} Hz: {time.monotonic() - t:.0f} s\n')
    after = {'calibration_s': round(calibration_s(), 3), 'loadavg': loadavg()}
    held = [r['rate_hz'] for r in rows if r['held']]
    out = {'scenario': args.scenario, 'duration_s': args.duration, 'mode': 'processes' if args.processes else 'in_process',
           'burner': args.burn, 'before': before, 'after': after, 'rows': rows,
           'highest_rate_held_hz': max(held) if held else None}
    print(f'{args.scenario}, {out["mode"]}, {args.duration:g} s sim per run{", one CPU burner" if args.burn else ""}; '
          f'calibration {before["calibration_s"]} s -> {after["calibration_s"]} s, '
          f'load {before["loadavg"]} -> {after["loadavg"]}')
    print(f'{"rate Hz":>8} {"lockstep RTF":>13} {"missed %":>9} {"p50/period":>11} {"p99/period":>11} {"held":>5} '
          f'{"max_created_J":>14}')
    for r in rows:
        if 'error' in r:
            print(f'{r["rate_hz"]:>8g}  no figures: {r["error"]}')
            continue
        created = '-' if r['max_created_J'] is None else f'{r["max_created_J"]:.1e}'
        print(f'{r["rate_hz"]:>8g} {r["lockstep_rtf"]:>13.3f} {100 * r["missed_fraction"]:>9.2f} '
              f'{r["period_p50_periods"]:>11.2f} {r["period_p99_periods"]:>11.2f} {"yes" if r["held"] else "no":>5} '
              f'{created:>14}')
    print(f'highest rate held: {out["highest_rate_held_hz"] or "none"}'
          + ('' if out['highest_rate_held_hz'] else f' of {", ".join(f"{r:g}" for r in args.rates)} Hz'))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
