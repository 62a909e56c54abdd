#!/usr/bin/env python3
"""How the cost of the node graph grows with the number of slave arms.

A benchmark, not a test.  For N = 2, 4, 8 planar 3R arms evenly around the object
(``transport_4arms`` with ``--set arm_ring.n=N``, coop_teleop_description/formations.py;
1 kHz control, lockstep, one slave tank for all arms) it measures, with the machinery
of ``tools/bench_graph.py`` (imported, not copied):

* the real-time factor (sim time / wall time) of the in-process graph (every node in
  one rclpy context, EventsExecutor) and of the ROS-free floor loop (same cores);
* the in-process graph's cost per tick split by node: each node's ROS-free core and
  all its Python callbacks (core + message conversion + publish), the arm controllers
  summed, and the rest ("executor + messaging": dispatch, DDS delivery, recorder);

then fits wall time per tick = c_0 + c_1 N (least squares over the N measured) and
prints the fit's worst relative residual and the ratio of the slopes
[(t_8 - t_4)/4] / [(t_4 - t_2)/2] (1 for linear growth, 2 for t ~ N^2).  Each
configuration is run ``--repeat`` times and the fastest run is kept (the machine is
shared: the minimum is the least disturbed measurement).
``--dia10 SCENARIO`` adds one more run of that scenario (e.g. the DIA10 transport).
Each configuration's ``"rtf"`` (floor and in-process graph) comes from runs without
instrumentation, next to its callbacks and messages per tick; ``--baseline DIR|REV``
adds ``"baseline_rtf"`` and ``"speedup"`` as in bench_graph.

The machine is shared: the load average is printed with the figures.

Usage:
    python tools/bench_scaling.py [--arms 2 4 8] [--duration 3] [--repeat 1] [--scenario transport_4arms]
                                  [--dia10 transport_dia10] [--json out.json] [--set key=value ...]
                                  [--baseline DIR|REV]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_graph as bg      # noqa: E402  (also puts the src packages on sys.path)


def measure(scenario: str, overrides: list[str], work: Path, overhead_us: float) -> dict:
    """One floor run and one instrumented in-process graph run of ``scenario``."""
    from coop_teleop_description.scenario import load_scenario
    from coop_teleop_slave.reflection import slave_arms
    sc = load_scenario(scenario, overrides)
    arms = [a for a, _ in slave_arms(sc)]
    bg.log(f'{scenario} {overrides}: floor ...')
    floor = bg.run_floor(scenario, overrides, instrumented=False)
    bg.log(f'{scenario} {overrides}: in-process graph (uninstrumented) ...')
    plain = bg.run_graph_plain(scenario, overrides, work / f'{sc.scenario}-{len(arms)}-plain')
    bg.log(f'{scenario} {overrides}: in-process graph (timed) ...')
    graph = bg.run_graph_in_process(scenario, overrides, work / f'{sc.scenario}-{len(arms)}')
    b = bg.breakdown(graph, floor, None, arms, overhead_us)
    rows = {r['node']: r for r in b['rows']}
    return {'scenario': sc.scenario, 'n_arms': len(arms), 'joints': sum(n for _, n in slave_arms(sc)),
            'duration_s': sc.duration_s, 'dt_s': sc.dt_s,
            'rtf_graph': graph['real_time_factor'], 'rtf_floor': floor['real_time_factor'],
            'graph_us_per_tick': b['graph_wall_per_tick_us'], 'floor_us_per_tick': b['floor_wall_per_tick_us'],
            'missed_ticks': graph['missed_ticks'],
            'rtf': bg.rtf_of({'floor': floor, 'in_process': plain}),
            'callbacks_per_tick': b['callbacks_per_tick'], 'messages_per_tick': plain['messages_per_tick'],
            'nodes': {n: {'core_us': r['core_us'], 'callbacks_us': r['callbacks_us']}
                      for n, r in rows.items() if not n.startswith('arm_controller_')},
            'arms_all': {'core_us': b['arms_subtotal']['core_us'],
                         'callbacks_us': b['arms_subtotal']['callbacks_us']},
            'executor_and_messaging_us': b['executor_and_messaging_per_tick_us'],
            'recorder_us': b['recorder_and_runner_callbacks_per_tick_us'],
            'loadavg': [graph['loadavg_before'], graph['loadavg_after']]}


def linear_fit(ns, ys) -> dict:
    """Least-squares y = c0 + c1 N, worst relative residual, increment ratio."""
    import numpy as np
    n, y = np.asarray(ns, float), np.asarray(ys, float)
    A = np.column_stack([np.ones_like(n), n])
    (c0, c1), *_ = np.linalg.lstsq(A, y, rcond=None)
    res = {'c0_us': float(c0), 'c1_us_per_arm': float(c1),
           'worst_relative_residual': float(np.max(np.abs(A @ [c0, c1] - y) / y))}
    if len(n) >= 3:
        order = np.argsort(n)
        (n1, n2, n3), (y1, y2, y3) = n[order][-3:], y[order][-3:]
        res['increment_ratio'] = float(((y3 - y2) / (n3 - n2)) / ((y2 - y1) / (n2 - n1)))
    return res


def print_report(res: dict) -> None:
    p = print
    m = res['meta']
    p(f'bench_scaling: in-process graph vs number of arms, {m["duration_s"]:g} s of sim time per run, '
      f'dt = {m["dt_s"] * 1e3:g} ms (1 kHz)')
    p(bg.machine_line(m))
    p('')
    p('1. Real-time factor and wall time per tick')
    p(f'   {"scenario":<22}{"arms":>5}{"joints":>7}{"RTF graph":>10}{"µs/tick":>9}{"RTF floor":>10}'
      f'{"µs/tick":>9}{"graph/floor":>12}   load avg')
    for r in res['runs']:
        p(f'   {r["scenario"]:<22}{r["n_arms"]:>5}{r["joints"]:>7}{r["rtf_graph"]:>10.3f}'
          f'{r["graph_us_per_tick"]:>9.0f}{r["rtf_floor"]:>10.3f}{r["floor_us_per_tick"]:>9.0f}'
          f'{r["graph_us_per_tick"] / r["floor_us_per_tick"]:>12.1f}   '
          f'{r["loadavg"][0][0] if r["loadavg"][0] else "?"} -> {r["loadavg"][1][0] if r["loadavg"][1] else "?"}')
    p('')
    p('2. Cost per tick by node, in-process graph (µs per tick; core = ROS-free core, cb = all its callbacks)')
    nodes = bg.NODE_ORDER
    head = ''.join(f'{n + " core/cb":>20}' for n in nodes)
    p(f'   {"scenario":<16}{"arms":>5}{head}{"arms core/cb":>20}{"exec+msg":>10}{"recorder":>10}')
    for r in res['runs']:
        cells = ''.join(f'{r["nodes"][n]["core_us"]:>10.0f}/{r["nodes"][n]["callbacks_us"]:<9.0f}' for n in nodes)
        a = r['arms_all']
        p(f'   {r["scenario"][:16]:<16}{r["n_arms"]:>5}{cells}{a["core_us"]:>10.0f}/{a["callbacks_us"]:<9.0f}'
          f'{r["executor_and_messaging_us"]:>10.0f}{r["recorder_us"]:>10.0f}')
    f = res.get('fit')
    if f:
        p('')
        p('3. Growth with N (planar runs): wall µs/tick = c0 + c1 N')
        p(f'   c0 = {f["c0_us"]:.0f} µs, c1 = {f["c1_us_per_arm"]:.0f} µs per arm; worst relative residual '
          f'{100 * f["worst_relative_residual"]:.1f} %')
        if 'increment_ratio' in f:
            p(f'   slope ratio [(t_8 - t_4)/4] / [(t_4 - t_2)/2] = {f["increment_ratio"]:.2f} '
              '(1 = linear, 2 = quadratic in N)')
        for key in ('arms_core', 'exec_msg', 'plant_core', 'tank_core'):
            g = res['fits_by_part'].get(key)
            if g:
                p(f'   {key:<10}: c0 = {g["c0_us"]:7.0f} µs, c1 = {g["c1_us_per_arm"]:6.0f} µs/arm, '
                  f'worst residual {100 * g["worst_relative_residual"]:.1f} %')
        p(f'   verdict: {res["verdict"]}')
    p('')
    p('4. Real-time factor of uninstrumented runs' + (f' against the baseline {m["baseline"]}'
                                                       if m.get('baseline') else ''))
    p(f'   {"scenario":<22}{"arms":>5}{"RTF floor":>10}{"graph":>8}{"baseline":>10}{"speedup":>9}'
      f'{"cb/tick":>9}{"msg/tick":>9}')
    for r in res['runs']:
        rtf, base, up = r['rtf'], r.get('baseline_rtf') or {}, r.get('speedup') or {}
        p(f'   {r["scenario"]:<22}{r["n_arms"]:>5}{bg.fmt(rtf["floor"], 10, 3)}{bg.fmt(rtf["in_process"], 8, 3)}'
          f'{bg.fmt(base.get("in_process"), 10, 3)}{bg.fmt(up.get("in_process"), 9, 2)}'
          f'{r["callbacks_per_tick"]:>9.1f}{r["messages_per_tick"]:>9.1f}')
    cal, load = res['calibration_s'], res['load']
    p(f'   calibration (tools/calibration.py) {cal["start"]:.2f} s at start, {cal["end"]:.2f} s at end; '
      f'load average {load["start"]} -> {load["end"]}')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--scenario', default='transport_4arms', help='ring scenario (default: %(default)s)')
    ap.add_argument('--arms', type=int, nargs='+', default=[2, 4, 8], help='numbers of arms (default: 2 4 8)')
    ap.add_argument('--duration', type=float, default=3.0, help='seconds of sim time per run (default: %(default)s)')
    ap.add_argument('--repeat', type=int, default=1, help='runs per configuration, the fastest kept (default 1)')
    ap.add_argument('--dia10', metavar='SCENARIO', help='also measure this scenario (e.g. transport_dia10)')
    ap.add_argument('--set', dest='overrides', action='append', default=[], metavar='KEY=VALUE')
    ap.add_argument('--json', metavar='PATH', help='also write the figures as JSON')
    ap.add_argument('--baseline', metavar='DIR|REV',
                    help='also measure the real-time factors of this checkout (a directory) or git revision')
    args = ap.parse_args(argv)

    base = list(args.overrides) + [f'duration_s={args.duration!r}']
    work = Path(tempfile.mkdtemp(prefix='bench_scaling-'))
    res = {'meta': {'scenario': args.scenario, 'duration_s': args.duration, 'dt_s': None,
                    'cpus': os.cpu_count(), 'python': platform.python_version(),
                    'loadavg_start': bg.loadavg(), 'overrides': base, 'baseline': args.baseline}, 'runs': []}
    cal0 = bg.calibration_s()
    configs = [(args.scenario, [f'arm_ring.n={n}']) for n in args.arms] + ([(args.dia10, [])] if args.dia10 else [])
    try:
        with contextlib.ExitStack() as stack:
            overhead = bg.wrapper_overhead_us()
            tree = bg.baseline_checkout(args.baseline, stack) if args.baseline else None
            for scenario, extra in configs:
                runs = [measure(scenario, base + extra, work, overhead) for _ in range(max(1, args.repeat))]
                r = min(runs, key=lambda r: r['graph_us_per_tick'])
                if tree is not None:
                    r['baseline_rtf'] = bg.rtf_of(bg.baseline_runs(tree, scenario, args.duration,
                                                                   list(args.overrides) + extra, processes=False))
                    r['speedup'] = bg.speedup(r['rtf'], r['baseline_rtf'])
                res['runs'].append(r)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    res['meta']['loadavg_end'] = bg.loadavg()
    res['load'] = {'start': res['meta']['loadavg_start'], 'end': res['meta']['loadavg_end']}
    res['calibration_s'] = {'start': cal0, 'end': bg.calibration_s()}
    res['meta']['dt_s'] = res['runs'][0]['dt_s']
    ring = [r for r in res['runs'] if r['scenario'] == res['runs'][0]['scenario']]
    if len(ring) >= 2:
        ns = [r['n_arms'] for r in ring]
        res['fit'] = linear_fit(ns, [r['graph_us_per_tick'] for r in ring])
        res['fits_by_part'] = {
            'arms_core': linear_fit(ns, [r['arms_all']['core_us'] for r in ring]),
            'exec_msg': linear_fit(ns, [r['executor_and_messaging_us'] for r in ring]),
            'plant_core': linear_fit(ns, [r['nodes']['plant']['core_us'] for r in ring]),
            'tank_core': linear_fit(ns, [r['nodes']['slave_tank']['core_us'] for r in ring])}
        f = res['fit']
        linear = f['worst_relative_residual'] < 0.1 and 0.6 < f.get('increment_ratio', 1.0) < 1.5
        four = next((r for r in ring if r['n_arms'] == 4), None)
        res['verdict'] = ((f'linear in N (c1 = {f["c1_us_per_arm"]:.0f} µs/arm)' if linear
                           else 'NOT clearly linear in N (see residual and increment ratio)')
                          + (f'; 4 arms at RTF {four["rtf_graph"]:.2f} in-process: '
                             + ('faster' if four['rtf_graph'] >= 1 else 'SLOWER') + ' than real time'
                             if four else ''))
    print_report(res)
    if args.json:
        Path(args.json).write_text(json.dumps(bg.to_jsonable(res), indent=2, default=float) + '\n')
        bg.log(f'wrote {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
