"""The configurations a sweep runs, and its points (a configuration under one condition).

``grid`` is every combination of the parameters' grid values; ``random`` draws ``budget``
configurations from a seeded generator; ``optuna`` asks a study (TPE or NSGA-II, seeded)
``batch`` configurations per round and tells it the round's results in trial order. None of
them depends on how many workers run the points, so neither do the results.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from typing import Iterator

import yaml

from .spec import SweepSpec


@dataclass(frozen=True)
class Point:
    """One run: configuration ``config`` (its index) under condition ``condition`` (its index)."""

    config: int
    condition: int
    parameters: dict
    conditions: dict
    key: str


def point_key(parameters: dict, conditions: dict) -> str:
    """The results file's key of a point: a hash of its parameter values and its condition."""
    text = json.dumps([parameters, conditions], sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def yaml_scalar(value) -> str:
    """``value`` as ``--set`` parses it back exactly (YAML; a float keeps every digit)."""
    return yaml.safe_dump(value, default_flow_style=True).split('\n...')[0].strip()


def _sets(items) -> list[str]:
    return [f'{k}={yaml_scalar(v)}' for k, v in items]


def parameter_overrides(spec: SweepSpec, parameters: dict) -> list[str]:
    """The sweep's fixed ``--set`` values, then the configuration's."""
    return list(spec.overrides) + _sets(parameters.items())


def point_overrides(spec: SweepSpec, point: Point) -> list[str]:
    """Every ``--set`` of a point: the fixed ones, the condition's keys, the configuration's values."""
    axes = spec.condition_axes()
    cond = [(k, v) for name, v in point.conditions.items() for k in axes[name].keys]
    return list(spec.overrides) + _sets(cond) + _sets(point.parameters.items())


def points_of(spec: SweepSpec, configs: list[tuple[int, dict]]) -> list[Point]:
    """Every (configuration, condition) pair, configurations first, conditions in their order."""
    conditions = spec.condition_list()
    return [Point(i, j, params, cond, point_key(params, cond))
            for i, params in configs for j, cond in enumerate(conditions)]


class GridStrategy:
    """Every combination of the parameters' grid values, in the file's order (the last varies fastest)."""

    def __init__(self, spec: SweepSpec) -> None:
        keys = list(spec.parameters)
        combos = itertools.product(*(spec.parameters[k].grid() for k in keys))
        self.configs = [(i, dict(zip(keys, c))) for i, c in enumerate(combos)]
        self.total_configs = len(self.configs)

    def rounds(self) -> Iterator[list[tuple[int, dict]]]:
        yield self.configs

    def tell(self, results) -> None:
        pass


class RandomStrategy(GridStrategy):
    """``budget`` configurations drawn from a generator seeded with the sweep's ``seed``: a value of
    a list, or uniform (log-uniform with ``log``) over a range."""

    def __init__(self, spec: SweepSpec) -> None:
        import numpy as np
        rng = np.random.default_rng(spec.seed)
        self.configs = []
        for i in range(spec.budget):
            params = {}
            for key, p in spec.parameters.items():
                if not p.is_range:
                    options = p.values if p.values is not None else p.choices
                    params[key] = options[int(rng.integers(len(options)))]
                elif p.integer:
                    params[key] = int(rng.integers(int(p.low), int(p.high) + 1))
                elif p.log:
                    params[key] = float(np.exp(rng.uniform(np.log(p.low), np.log(p.high))))
                else:
                    params[key] = float(rng.uniform(p.low, p.high))
            self.configs.append((i, params))
        self.total_configs = len(self.configs)


class OptunaStrategy:
    """An Optuna study, asked ``strategy.batch`` trials per round until ``budget`` trials; each
    trial's values are its objectives aggregated over the conditions, and its constraints
    (``Trial.set_constraint``, <= 0 feasible) the largest violation of each under any condition. A trial
    with a failed point is told as failed."""

    def __init__(self, spec: SweepSpec) -> None:
        import warnings
        import optuna
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        warnings.filterwarnings('ignore', category=optuna.exceptions.ExperimentalWarning)
        self.spec, self.total_configs = spec, spec.budget
        self.distributions = {k: _distribution(p) for k, p in spec.parameters.items()}
        if spec.strategy.sampler == 'nsga2':
            sampler = optuna.samplers.NSGAIISampler(seed=spec.seed, population_size=max(2, spec.strategy.batch))
        else:
            sampler = optuna.samplers.TPESampler(seed=spec.seed, n_startup_trials=max(spec.strategy.batch, 4))
        self.study = optuna.create_study(sampler=sampler, directions=[o.direction for o in spec.objectives])
        self._trials: dict[int, object] = {}

    def rounds(self) -> Iterator[list[tuple[int, dict]]]:
        asked = 0
        while asked < self.spec.budget:
            n = min(self.spec.strategy.batch, self.spec.budget - asked)
            trials = [self.study.ask(self.distributions) for _ in range(n)]
            self._trials = {t.number: t for t in trials}
            asked += n
            yield [(t.number, dict(t.params)) for t in trials]

    def tell(self, results) -> None:
        from optuna.trial import TrialState
        for res in sorted(results, key=lambda r: r.config):
            trial = self._trials[res.config]
            if res.status == 'ok':
                for c, violation in zip(self.spec.constraints, res.violations):
                    trial.set_constraint(c.path, violation)
                self.study.tell(trial, [res.objectives[o.label] for o in self.spec.objectives])
            else:
                self.study.tell(trial, state=TrialState.FAIL)


def _distribution(p):
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution
    if not p.is_range:
        return CategoricalDistribution(p.values if p.values is not None else p.choices)
    if p.integer:
        return IntDistribution(int(p.low), int(p.high), log=p.log)
    return FloatDistribution(p.low, p.high, log=p.log)


STRATEGIES = {'grid': GridStrategy, 'random': RandomStrategy, 'optuna': OptunaStrategy}


def make_strategy(spec: SweepSpec):
    return STRATEGIES[spec.strategy.name](spec)
