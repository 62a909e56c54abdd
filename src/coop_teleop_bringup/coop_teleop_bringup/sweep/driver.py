"""One sweep from start to end: strategy rounds, the points each needs, the pool that runs
them, the results file, and at the end the tables and figures (results.py, figures.py).

SIGINT or SIGTERM stops the sweep: no new point starts, the points still running are
dropped (run again when the sweep is resumed), and what ended stays in results.csv.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from coop_teleop_runtime.node_support import StopSignals

from .execution import make_pool
from .results import ResultsFile, aggregate, write_tables
from .spec import SweepError, SweepSpec
from .strategies import make_strategy, point_overrides, points_of


@dataclass
class SweepOutcome:
    out: Path
    ran: int = 0                  # points run by this call
    skipped: int = 0              # finished points found in results.csv
    failed: int = 0               # rows whose status is not ok
    finished: int = 0             # points with a row (this call's and earlier ones)
    keys: list = field(default_factory=list)      # the points' keys in the sweep's order
    remaining: int = 0            # points without a result (interrupted)
    stopped_by: str | None = None
    best: dict = field(default_factory=dict)


class _Progress:
    """Points done, failures and ETA on stderr (tqdm)."""

    def __init__(self, total: int, enabled: bool, label: str) -> None:
        from tqdm import tqdm
        self.bar = tqdm(total=total, desc=f'sweep ({label})', unit='pt', disable=not enabled, file=sys.stderr,
                        smoothing=0.1)
        self.failed = 0

    def update(self, n: int, failed: int) -> None:
        self.failed += failed
        self.bar.set_postfix_str(f'{self.failed} failed', refresh=False)
        self.bar.update(n)


def run_sweep(spec: SweepSpec, out: str | Path, workers: int = 1, scheduler: str | None = None,
              engine: str = 'floor', progress: bool = True) -> SweepOutcome:
    """Run (or resume) the sweep into ``out``; see the module and docs/sweeps.md."""
    out = Path(out)
    _check_same_runs(out / 'sweep.json', spec, engine)
    results = ResultsFile(out / 'results.csv', spec)           # refuses another sweep's file
    (out / 'sweep.json').write_text(json.dumps(spec.model_dump(mode='json') | {'source': spec.source,
                                                                                'engine': engine}, indent=2))
    strategy = make_strategy(spec)
    n_cond = len(spec.condition_list())
    outcome = SweepOutcome(out)
    pool = make_pool(workers, scheduler, out / 'scratch')
    bar = _Progress(strategy.total_configs * n_cond, progress, pool.description)
    configs = []
    try:
        with StopSignals() as stop:
            for round_configs in strategy.rounds():
                done = _run_round(spec, round_configs, results, pool, engine, bar, stop, outcome)
                configs += done
                if stop.received is not None:
                    outcome.stopped_by = stop.received
                    break
                strategy.tell(done)
    finally:
        pool.close()
        bar.bar.close()
    outcome.failed = sum(r['status'] != 'ok' for r in results.rows.values())
    if outcome.stopped_by is not None:
        outcome.remaining = strategy.total_configs * n_cond - outcome.finished
        return outcome
    results.finish(outcome.keys)
    tables = write_tables(out, spec, configs)
    from .figures import write_figures
    write_figures(out, spec, configs, tables['front'])
    outcome.best = tables['best']
    return outcome


def _check_same_runs(path: Path, spec: SweepSpec, engine: str) -> None:
    """A resumed folder must have been run with the same base, fixed overrides and engine: a point's
    key covers only its parameters and condition."""
    if not path.exists():
        return
    before = json.loads(path.read_text())
    now = {'base': spec.base, 'overrides': list(spec.overrides), 'engine': engine}
    changed = [k for k, v in now.items() if before.get(k) != v]
    if changed:
        raise SweepError(f'{path.parent}: ran with another {", ".join(changed)} ({before.get(changed[0])!r}); '
                         'give another --out')


def _run_round(spec, round_configs, results, pool, engine, bar, stop, outcome) -> list:
    """Run the points of one round that results.csv lacks; the round's configuration results."""
    points = points_of(spec, round_configs)
    outcome.keys += [p.key for p in points]
    todo = list({p.key: p for p in points if p.key not in results.rows}.values())
    outcome.skipped += len(points) - len(todo)
    bar.update(len(points) - len(todo), 0)

    def on_result(point, result):
        if result['status'] == 'interrupted':      # a worker's run stopped by a signal: not a result
            return
        row = results.add(point, result)
        outcome.ran += 1
        bar.update(1, row['status'] != 'ok')

    pool.run(todo, lambda p: (spec.base, point_overrides(spec, p), engine), on_result,
             lambda: stop.received is not None)
    outcome.finished += sum(p.key in results.rows for p in points)
    out = []
    for config, params in round_configs:
        rows = [results.rows.get(p.key) for p in points if p.config == config]
        if all(r is not None for r in rows):
            out.append(aggregate(spec, config, params, rows))
    return out
