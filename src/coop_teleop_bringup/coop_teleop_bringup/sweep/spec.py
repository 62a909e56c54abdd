"""The sweep file: a typed model (pydantic, like the scenario model) and its loader.

A sweep names a base scenario, the parameters to vary (scenario keys as ``--set`` spells
them) with grid values, a range or choices, the conditions every configuration runs under
(each condition axis sets one or more scenario keys; the conditions are their product),
the objectives and constraints read from each run's ``summary.json`` (dotted paths), the
search strategy, its seed and budget. docs/sweeps.md is the reference for users.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from coop_teleop_description.scenario import ScenarioError, resolve_scenario_path

Scalar = bool | int | float | str


class SweepError(ValueError):
    """A sweep file that cannot be used; the message is one line naming the key."""


class _Model(BaseModel):
    model_config = ConfigDict(extra='forbid', frozen=True)


class Parameter(_Model):
    """One varied scenario key: exactly one of ``values`` (a grid), ``low``/``high`` (a range;
    a grid needs ``steps``) or ``choices`` (categorical)."""

    values: list[Scalar] | None = Field(None, min_length=1)
    low: float | None = None
    high: float | None = None
    steps: int | None = Field(None, ge=2, description='grid points over [low, high] (grid strategy)')
    log: bool = False
    integer: bool = False
    choices: list[Scalar] | None = Field(None, min_length=1)

    @model_validator(mode='after')
    def _one_kind(self) -> 'Parameter':
        kinds = [k for k, given in (('values', self.values is not None), ('low/high', self.low is not None
                 or self.high is not None), ('choices', self.choices is not None)) if given]
        if len(kinds) != 1:
            raise ValueError(f'give exactly one of values, low/high, choices (got {kinds or "none"})')
        if kinds == ['low/high']:
            if self.low is None or self.high is None or not self.low < self.high:
                raise ValueError('a range needs low < high')
            if self.log and self.low <= 0:
                raise ValueError('a log range needs low > 0')
        return self

    @property
    def is_range(self) -> bool:
        return self.low is not None

    def grid(self) -> list:
        """The values a grid takes: the listed ones, or ``steps`` over the range."""
        if not self.is_range:
            return list(self.values if self.values is not None else self.choices)
        if self.steps is None:
            raise ValueError('a range in a grid needs steps')
        import numpy as np
        pts = (np.geomspace if self.log else np.linspace)(self.low, self.high, self.steps)
        return [int(round(v)) for v in pts] if self.integer else [float(v) for v in pts]


class ConditionAxis(_Model):
    """A condition axis: every value sets each of ``keys`` (e.g. the delay of both directions)."""

    keys: list[str] = Field(min_length=1)
    values: list[Scalar] = Field(min_length=1)


class Objective(_Model):
    """A figure of ``summary.json`` to minimise or maximise, aggregated over the conditions
    (``worst``: the max when minimising, the min when maximising)."""

    path: str
    name: str = ''
    direction: Literal['minimize', 'maximize'] = 'minimize'
    aggregate: Literal['mean', 'median', 'max', 'min', 'worst'] = 'mean'

    @property
    def label(self) -> str:
        return self.name or self.path


class Constraint(_Model):
    """A figure of ``summary.json`` that must stay within bounds under every condition
    (a boolean such as ``metrics.contact_released`` counts as 0/1)."""

    path: str
    le: float | None = None
    ge: float | None = None

    @model_validator(mode='after')
    def _bound(self) -> 'Constraint':
        if self.le is None and self.ge is None:
            raise ValueError('give le and/or ge')
        return self

    def violation(self, value: float) -> float:
        """How far ``value`` is outside the bounds (<= 0: satisfied)."""
        over = [value - self.le] if self.le is not None else []
        under = [self.ge - value] if self.ge is not None else []
        return max(over + under)


class Weighting(_Model):
    """A weighting of the objectives for the best configuration (objectives normalised to [0, 1])."""

    name: str = Field(pattern=r'^[A-Za-z0-9_-]+$')
    weights: dict[str, float]


class Strategy(_Model):
    """``grid``: every combination; ``random`` and ``optuna``: ``budget`` configurations, seeded.
    Optuna asks ``batch`` configurations per round (the round's results are told in order, so
    the search does not depend on the number of workers)."""

    name: Literal['grid', 'random', 'optuna'] = 'grid'
    sampler: Literal['tpe', 'nsga2'] = 'tpe'
    batch: int = Field(4, ge=1)


class SweepSpec(_Model):
    base: str
    overrides: list[str] = Field(default_factory=list, description='--set values of every point')
    parameters: dict[str, Parameter] = Field(min_length=1)
    conditions: dict[str, ConditionAxis | list[Scalar]] = Field(default_factory=dict)
    objectives: list[Objective] = Field(min_length=1)
    constraints: list[Constraint] = Field(default_factory=list)
    weightings: list[Weighting] = Field(default_factory=list)
    strategy: Annotated[Strategy, Field(default_factory=Strategy)]
    seed: int = 0
    budget: int | None = Field(None, ge=1, description='configurations (random, optuna)')
    source: str = Field('', exclude=True)

    @model_validator(mode='after')
    def _consistent(self) -> 'SweepSpec':
        labels = [o.label for o in self.objectives]
        if len(set(labels)) != len(labels):
            raise ValueError(f'objectives: names repeat: {labels}')
        for w in self.weightings:
            unknown = sorted(set(w.weights) - set(labels))
            if unknown:
                raise ValueError(f'weightings: {w.name}: no objective(s) {unknown}; objectives: {labels}')
        if self.strategy.name == 'grid':
            for key, p in self.parameters.items():
                if p.is_range and p.steps is None:
                    raise ValueError(f'parameters: {key}: a range in a grid needs steps')
        elif self.budget is None:
            raise ValueError(f'budget: missing (required by strategy {self.strategy.name})')
        return self

    def condition_axes(self) -> dict[str, ConditionAxis]:
        return {name: ax if isinstance(ax, ConditionAxis) else ConditionAxis(keys=[name], values=ax)
                for name, ax in self.conditions.items()}

    def condition_list(self) -> list[dict[str, Any]]:
        """Every condition (axis name -> value), in a fixed order; one empty condition if none."""
        axes = self.condition_axes()
        return [dict(zip(axes, combo)) for combo in itertools.product(*(a.values for a in axes.values()))]

    def weighting_list(self) -> list[Weighting]:
        """The given weightings, else one per objective and one with equal weights."""
        if self.weightings:
            return list(self.weightings)
        labels = [o.label for o in self.objectives]
        one = [Weighting(name=_safe(label), weights={label: 1.0}) for label in labels]
        return one + ([Weighting(name='equal', weights={lb: 1.0 for lb in labels})] if len(labels) > 1 else [])

    def paths(self) -> list[str]:
        """Every summary path the sweep reads (objectives, then constraints), once each."""
        return list(dict.fromkeys([o.path for o in self.objectives] + [c.path for c in self.constraints]))


def _safe(label: str) -> str:
    return ''.join(ch if ch.isalnum() or ch in '-_' else '_' for ch in label)


def load_sweep(path: str | Path) -> SweepSpec:
    """The typed sweep of a YAML file; SweepError (one line naming the key) if it cannot be used.
    ``base`` is resolved like ``extends:`` (relative to the file, or a name under config/scenarios)."""
    from coop_teleop_description.scenario_model import format_error
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise SweepError(f'{path}: {exc}'.replace('\n', ' ')) from None
    if not isinstance(data, dict):
        raise SweepError(f'{path}: a sweep file must be a mapping')
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise SweepError(f'{format_error(exc)} [{path}]') from None
    try:
        base = resolve_scenario_path(spec.base, path.resolve().parent)
    except ScenarioError as exc:
        raise SweepError(f'base: {exc} [{path}]') from None
    return spec.model_copy(update={'base': str(base), 'source': str(path)})
