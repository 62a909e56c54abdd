"""What a sweep keeps: the results file, the per-configuration table, the Pareto front and
the best configuration per objective weighting.

``results.csv`` has one row per point (key, configuration and condition indices, the
parameters, the conditions, every summary figure the sweep reads, status, error, wall time),
appended and flushed as each point ends, so an interrupted sweep keeps what ended and a
resumed one skips the keys it holds. At the end of a sweep it is rewritten in the points'
order (configuration, then condition), so the table does not depend on which worker ended first.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .spec import SweepError, SweepSpec
from .strategies import Point, parameter_overrides

FINISHED = ('ok', 'invalid', 'failed')       # statuses a resumed sweep does not run again


def summary_value(summary: dict, path: str) -> float:
    """The figure at a dotted path of summary.json, as a float (a boolean as 0/1); KeyError if absent."""
    node = summary
    for part in path.split('.'):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(f'summary.json has no {path!r}')
        node = node[part]
    if isinstance(node, bool):
        return float(node)
    if isinstance(node, (int, float)):
        return float(node)
    raise KeyError(f'summary.json: {path!r} is not a number ({type(node).__name__})')


class ResultsFile:
    """``results.csv`` of a sweep, resumed if it exists (its columns must be this sweep's)."""

    def __init__(self, path: Path, spec: SweepSpec) -> None:
        self.path, self.spec = Path(path), spec
        self.columns = (['key', 'config', 'condition'] + list(spec.parameters) + list(spec.condition_axes())
                        + spec.paths() + ['status', 'error', 'wall_time_s'])
        self.rows: dict[str, dict] = {}
        if self.path.exists():
            with self.path.open(newline='') as f:
                reader = csv.DictReader(f)
                if reader.fieldnames != self.columns:
                    raise SweepError(f'{self.path}: its columns are not this sweep file\'s; '
                                     'give another --out or remove it')
                self.rows = {r['key']: r for r in reader if r['status'] in FINISHED}
            self._rewrite(self.rows.values())        # drop a row cut short by a kill
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._rewrite([])

    def _rewrite(self, rows) -> None:
        tmp = self.path.with_suffix('.csv.tmp')
        with tmp.open('w', newline='') as f:
            writer = csv.DictWriter(f, self.columns)
            writer.writeheader()
            writer.writerows(rows)
        os.replace(tmp, self.path)

    def add(self, point: Point, result: dict) -> dict:
        """Append the row of a point that ended (status ok, invalid or failed) and flush it; an ok
        point's whole summary goes to ``points/<key>.json``."""
        row = {'key': point.key, 'config': point.config, 'condition': point.condition,
               **{k: _cell(v) for k, v in point.parameters.items()},
               **{k: _cell(v) for k, v in point.conditions.items()},
               'status': result['status'], 'error': result.get('error', ''),
               'wall_time_s': repr(float(result.get('wall_time_s', 0.0)))}
        if result['status'] == 'ok':
            summaries = self.path.parent / 'points'
            summaries.mkdir(exist_ok=True)
            (summaries / f'{point.key}.json').write_text(json.dumps(result['summary'], indent=2, default=float))
            try:
                row.update({p: repr(summary_value(result['summary'], p)) for p in self.spec.paths()})
            except KeyError as exc:
                row.update(status='failed', error=str(exc.args[0]))
        with self.path.open('a', newline='') as f:
            csv.DictWriter(f, self.columns).writerow(row)
            f.flush()
            os.fsync(f.fileno())
        self.rows[point.key] = row
        return row

    def finish(self, keys: list[str]) -> None:
        """Rewrite the file in the points' order ``keys``; rows of other points (a sweep file whose
        values changed since they ran) follow."""
        planned = list(dict.fromkeys(k for k in keys if k in self.rows))
        self._rewrite([self.rows[k] for k in planned] + [r for k, r in self.rows.items() if k not in set(planned)])


def _cell(value) -> str:
    return repr(value) if isinstance(value, float) else str(value)


@dataclass
class ConfigResult:
    """One configuration over every condition: objectives aggregated, constraints' worst violations."""

    config: int
    parameters: dict
    status: str                      # ok when every condition's point is ok
    error: str = ''
    objectives: dict = field(default_factory=dict)
    violations: list = field(default_factory=list)

    @property
    def feasible(self) -> bool:
        return self.status == 'ok' and all(v <= 0 for v in self.violations)


def aggregate(spec: SweepSpec, config: int, parameters: dict, rows: list[dict]) -> ConfigResult:
    """The configuration's result from its points' rows (one per condition)."""
    bad = [r for r in rows if r['status'] != 'ok']
    if bad:
        return ConfigResult(config, parameters, bad[0]['status'], bad[0]['error'])
    res = ConfigResult(config, parameters, 'ok')
    for obj in spec.objectives:
        vals = np.array([float(r[obj.path]) for r in rows])
        how = obj.aggregate if obj.aggregate != 'worst' else ('max' if obj.direction == 'minimize' else 'min')
        res.objectives[obj.label] = float(getattr(np, how)(vals))
    res.violations = [max(c.violation(float(r[c.path])) for r in rows) for c in spec.constraints]
    return res


def pareto_front(spec: SweepSpec, results: list[ConfigResult]) -> list[ConfigResult]:
    """The feasible configurations no other feasible one dominates (as good in every objective,
    better in one), in configuration order."""
    feasible = [r for r in results if r.feasible]
    signs = [1.0 if o.direction == 'minimize' else -1.0 for o in spec.objectives]
    costs = {r.config: [s * r.objectives[o.label] for s, o in zip(signs, spec.objectives)] for r in feasible}

    def dominated(a):
        return any(all(x <= y for x, y in zip(costs[b.config], costs[a.config])) and costs[b.config] != costs[a.config]
                   for b in feasible)
    return [r for r in feasible if not dominated(r)]


def best_per_weighting(spec: SweepSpec, results: list[ConfigResult]) -> dict:
    """Weighting name -> the feasible configuration with the lowest weighted sum of its objectives,
    each scaled to [0, 1] over the feasible configurations (1 = worst); None if none is feasible."""
    feasible = [r for r in results if r.feasible]
    best = {}
    for w in spec.weighting_list():
        scores = {r.config: 0.0 for r in feasible}
        for o in spec.objectives:
            weight = w.weights.get(o.label, 0.0)
            vals = {r.config: r.objectives[o.label] * (1 if o.direction == 'minimize' else -1) for r in feasible}
            lo, hi = min(vals.values(), default=0.0), max(vals.values(), default=0.0)
            for c, v in vals.items():
                scores[c] += weight * ((v - lo) / (hi - lo) if hi > lo else 0.0)
        pick = min(feasible, key=lambda r: (scores[r.config], r.config), default=None)
        best[w.name] = pick
    return best


def best_scenario(spec: SweepSpec, weighting: str, res: ConfigResult) -> dict:
    """A scenario file's mapping: ``extends:`` the base, with the sweep's fixed values and the chosen ones."""
    from coop_teleop_description.scenario import apply_overrides
    base_name = Path(spec.base).stem
    body = apply_overrides({}, parameter_overrides(spec, res.parameters))
    return {'extends': spec.base, 'scenario': f'{base_name}_best_{weighting}',
            'description': f'best configuration ({weighting}) of the sweep {Path(spec.source).name}', **body}


def write_tables(out: Path, spec: SweepSpec, results: list[ConfigResult]) -> dict:
    """configs.csv, pareto.csv and best_<weighting>.yaml; returns the front and the best configurations."""
    objs = [o.label for o in spec.objectives]
    header = ['config'] + list(spec.parameters) + objs + [f'violation:{c.path}' for c in spec.constraints] \
        + ['feasible', 'status', 'error']

    def table(path, rows):
        with path.open('w', newline='') as f:
            w = csv.writer(f)
            w.writerow(header)
            for r in rows:
                w.writerow([r.config] + [_cell(r.parameters[k]) for k in spec.parameters]
                           + [_cell(r.objectives.get(o, math.nan)) if r.status == 'ok' else '' for o in objs]
                           + [_cell(v) for v in r.violations] + [r.feasible, r.status, r.error])
    table(out / 'configs.csv', results)
    front = pareto_front(spec, results)
    table(out / 'pareto.csv', front)
    best = {}
    for name, res in best_per_weighting(spec, results).items():
        if res is None:
            continue
        path = out / f'best_{name}.yaml'
        path.write_text(f'# {name}: configuration {res.config} of the sweep, objectives '
                        + ', '.join(f'{k} = {v:.6g}' for k, v in res.objectives.items()) + '\n'
                        + yaml.safe_dump(best_scenario(spec, name, res), sort_keys=False))
        best[name] = {'config': res.config, 'file': str(path), 'parameters': res.parameters}
    return {'front': front, 'best': best}
