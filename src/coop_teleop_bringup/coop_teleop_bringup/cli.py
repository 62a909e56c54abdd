"""``coop-teleop``: run scenarios, the ROS-free harness, and redraw plots."""

from __future__ import annotations

import argparse
import json
import sys


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='coop-teleop', description=__doc__)
    sub = parser.add_subparsers(dest='command', required=True)

    p_run = sub.add_parser('run', help='run a scenario through the ROS 2 node graph (or the ROS-free loop)')
    p_run.add_argument('scenario', help='scenario YAML (path or name under config/scenarios)')
    p_run.add_argument('--out', help='results folder (default runs/<scenario>-<time>)')
    p_run.add_argument('--set', dest='overrides', action='append', default=[], metavar='KEY=VALUE',
                       help='override a scenario value, e.g. --set channel.master_to_slave.delay_s=0.1')
    p_run.add_argument('--engine', choices=('graph', 'floor'), default='graph',
                       help='graph: the ROS 2 node graph (default); floor: the same cores and numbers in the '
                            'ROS-free loop, the same results folder, cheaper (docs/benchmarks.md)')
    p_run.add_argument('--processes', action='store_true', help='one process per node (console scripts)')
    p_run.add_argument('--real-time', action='store_true',
                       help='run the graph on wall-clock deadlines instead of lockstep: the plant steps every dt_s '
                            'whether or not the commands are in, misses are counted (docs/realtime.md)')
    p_run.add_argument('--no-progress', action='store_true')
    p_run.add_argument('--no-bag', action='store_true', help='skip the rosbag2 recording')
    p_run.add_argument('--no-plots', action='store_true')
    p_run.add_argument('--no-snapshots', action='store_true',
                       help='skip the rendered scene pictures snapshot_{start,middle,end}.png')
    p_run.add_argument('--gui', action='store_true',
                       help='open the PyBullet GUI (transport; needs a display, else a warning and headless)')
    p_run.add_argument('--domain-id', type=int, default=None,
                       help='DDS domain of the run, e.g. to watch it from a shell (default: with --processes a '
                            'domain nobody else on this host uses; in one process the graph discovers nothing; with an '
                            'operator device (master.operator.device) the shell\'s ROS_DOMAIN_ID, default 0)')

    p_plot = sub.add_parser('plot', help="redraw a run's figures from its rosbag2 folder")
    p_plot.add_argument('bag', help='bag folder of a run (runs/<name>/bag)')
    p_plot.add_argument('--scenario', help="scenario YAML (default: 'scenario_file' of summary.json beside the bag)")
    p_plot.add_argument('--out', help="folder for the PNGs (default: the bag's parent folder)")

    p_ri = sub.add_parser('bag-reindex', help='make the bag folder of a run that died before closing it '
                                              '(no metadata.yaml) a whole rosbag2 folder again')
    p_ri.add_argument('bag', help='bag folder of a run (runs/<name>/bag)')

    p_h = sub.add_parser('harness', help='run a chapter 3 scenario in the ROS-free closed-loop harness')
    p_h.add_argument('scenario', help='harness scenario YAML (e.g. harness_dynamic)')
    p_h.add_argument('--out', help='results folder (default runs/<scenario>-<time>)')

    p_f = sub.add_parser('faults', help='run the fault cases (outage, bad network, numerical, tank restart, '
                                        'intruder) and print the table')
    p_f.add_argument('--out', help='results folder (default runs/faults-<time>)')
    p_f.add_argument('--quick', action='store_true', help='shortened durations (as the tests use)')

    p_sw = sub.add_parser('sweep', help='run a parameter sweep or multi-objective search (docs/sweeps.md)')
    p_sw.add_argument('sweep', help='sweep YAML')
    p_sw.add_argument('--out', help='results folder (default runs/sweep-<name>-<time>); an existing one is resumed')
    p_sw.add_argument('--workers', type=int, default=1, help='local worker processes (default 1)')
    p_sw.add_argument('--scheduler', metavar='ADDRESS',
                      help='run the points on a Dask cluster instead, e.g. tcp://HOST:8786')
    p_sw.add_argument('--engine', choices=('floor', 'graph'), default='floor',
                      help='engine of every point (default floor; graph for small sweeps)')
    p_sw.add_argument('--no-progress', action='store_true')

    p_ref = sub.add_parser('scenario-reference', help='print the scenario reference (docs/scenario-reference.md)')
    p_ref.add_argument('--out', help='write it to this file instead')

    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == 'scenario-reference':
        from pathlib import Path
        from coop_teleop_description.scenario_model import reference_markdown
        text = reference_markdown()
        if args.out:
            Path(args.out).write_text(text + '\n')
        else:
            print(text)
        return 0
    if args.command == 'faults':
        return _faults(args)
    if args.command == 'plot':
        return _plot(args)
    if args.command == 'bag-reindex':
        return _bag_reindex(args)
    if args.command == 'harness':
        return _harness(args)
    if args.command == 'sweep':
        return _sweep(args)
    if args.command == 'run':
        from coop_teleop_description.scenario import ScenarioError
        from .runner import run
        if args.engine == 'floor':
            given = [opt for opt, on in (('--processes', args.processes), ('--gui', args.gui),
                                         ('--real-time', args.real_time),
                                         ('--domain-id', args.domain_id is not None)) if on]
            if given:
                print(f'coop-teleop: {", ".join(given)}: only for --engine graph (the floor engine has no nodes)',
                      file=sys.stderr)
                return 2
        try:
            summary = run(args.scenario, args.out, args.overrides, processes=args.processes,
                          progress=not args.no_progress, plots=not args.no_plots, bag=not args.no_bag,
                          domain_id=args.domain_id, snapshots=not args.no_snapshots, gui=args.gui,
                          engine=args.engine, real_time=args.real_time)
        except (ScenarioError, ValueError) as exc:     # ValueError: a scenario the floor cannot run
            print(f'coop-teleop: {exc}', file=sys.stderr)
            return 2
        except KeyboardInterrupt:              # before the run's own signal handling is in place
            print('coop-teleop: interrupted before the run began; nothing written', file=sys.stderr)
            return 130
        except RuntimeError as exc:            # a node process died, no free DDS domain
            print(f'coop-teleop: {exc}', file=sys.stderr)
            return 1
        if summary.get('interrupted'):
            print(f'coop-teleop: stopped by {summary.get("stopped_by", "a signal")} at '
                  f'{summary["sim_time_s"]:.3f} s of {args.scenario}; what ran is kept', file=sys.stderr)
        print(f'results: {summary["out_dir"]}')
        print(json.dumps({k: summary[k] for k in ('scenario', 'sim_time_s', 'wall_time_s', 'real_time_factor',
                                                  'passivity', 'metrics', 'realtime') if k in summary}, indent=2))
        return 0
    return 1


def _harness(args) -> int:
    from datetime import datetime
    from pathlib import Path
    from coop_teleop_description.scenario import ScenarioError
    from .harness import run_harness
    out = Path(args.out) if args.out else Path('runs') / (
        f'{Path(args.scenario).stem}-{datetime.now().strftime("%Y%m%d-%H%M%S")}')
    try:
        summary = run_harness(args.scenario, out)
    except (ScenarioError, ValueError, FileNotFoundError) as exc:
        print(f'coop-teleop: {exc}', file=sys.stderr)
        return 2
    print(f'results: {out}')
    print(json.dumps(summary, indent=2, default=float))
    return 0


def _sweep(args) -> int:
    from datetime import datetime
    from pathlib import Path
    from .sweep import SweepError, load_sweep, run_sweep
    try:
        spec = load_sweep(args.sweep)
        out = Path(args.out) if args.out else Path('runs') / (
            f'sweep-{Path(args.sweep).stem}-{datetime.now().strftime("%Y%m%d-%H%M%S")}')
        outcome = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler, engine=args.engine,
                            progress=not args.no_progress)
    except (SweepError, OSError) as exc:
        print(f'coop-teleop: {exc}', file=sys.stderr)
        return 2
    done = f'{outcome.ran} point(s) run, {outcome.skipped} finished one(s) skipped, {outcome.failed} failed'
    if outcome.stopped_by is not None:
        print(f'coop-teleop: sweep stopped by {outcome.stopped_by}: {done}; {outcome.remaining} point(s) remain '
              f'(the same command with --out {out} resumes)')
        return 0
    print(f'sweep: {done}')
    for name, best in outcome.best.items():
        print(f'best ({name}): configuration {best["config"]}: {best["file"]}')
    print(f'results: {out}')
    return 0


def _plot(args) -> int:
    from pathlib import Path
    from coop_teleop_description.scenario import ScenarioError
    from .bagio import open_bag
    from .plots import plot_run
    try:
        bag = open_bag(args.bag)
        scenario = bag.scenario(args.scenario)
        arms = bag.arms_for(scenario)
        out = Path(args.out) if args.out else bag.path.parent
        paths = plot_run(out, bag, scenario, arms)
    except (ScenarioError, FileNotFoundError) as exc:
        print(f'coop-teleop: {exc}', file=sys.stderr)
        return 2
    for path in paths:
        print(path)
    return 0


def _bag_reindex(args) -> int:
    from .bagio import reindex
    try:
        counts = reindex(args.bag)
    except (FileExistsError, FileNotFoundError) as exc:
        print(f'coop-teleop: {exc}', file=sys.stderr)
        return 2
    print(f'{args.bag}: {sum(counts.values())} messages on {len(counts)} topics')
    return 0


def _faults(args) -> int:
    from datetime import datetime
    from pathlib import Path
    from coop_teleop_description.scenario import ScenarioError
    from .faults import format_table, run_faults
    out = Path(args.out) if args.out else Path('runs') / f'faults-{datetime.now().strftime("%Y%m%d-%H%M%S")}'
    try:
        rows = run_faults(out, quick=args.quick, progress=True)
    except ScenarioError as exc:
        print(f'coop-teleop: {exc}', file=sys.stderr)
        return 2
    print(format_table(rows))
    print(f'results: {out / "faults.json"}')
    return 0 if all(r['passed'] for r in rows) else 1


def console_main() -> int:
    """The ``coop-teleop`` executable: :func:`main`, then the process ends with its exit code at most
    ``exit_guard.TEARDOWN_TIMEOUT_S`` later, whatever the middleware's teardown of the run's DDS
    participant does at interpreter exit (``coop_teleop_runtime.exit_guard`` says why it can hang).
    Everything the command writes is written before main returns."""
    from coop_teleop_runtime.exit_guard import end_process_after
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    end_process_after(code=code)
    return code


if __name__ == '__main__':
    sys.exit(console_main())
