"""Scenario files: loading, inheritance, command-line overrides.

A scenario is one YAML mapping. ``extends: other.yaml`` (a path relative to
the file, or a name under ``config/scenarios``) deep-merges the file onto its
parent, so the cases of a study differ only in what they change. Overrides of
the form ``key.sub=value`` (values parsed as YAML) are applied last; then an
``arm_ring`` section (N arms evenly around the object, ``formations.py``) is
replaced by the ``arms`` list it stands for.

Every key is then validated once against the typed model of
``scenario_model.py`` (types, sizes, bounds, unknown keys), so a bad value stops a
run before any node starts, with one line naming the key.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

if TYPE_CHECKING:
    from .scenario_model import Scenario


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message says where and why."""


def scenarios_dir() -> Path:
    from . import config_dir
    return config_dir() / 'scenarios'


def resolve_scenario_path(name_or_path: str | Path, relative_to: Path | None = None) -> Path:
    p = Path(name_or_path)
    candidates = [p]
    if relative_to is not None:
        candidates.append(relative_to / p)
    candidates.append(scenarios_dir() / p)
    if p.suffix == '':
        candidates += [c.with_suffix('.yaml') for c in list(candidates)]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise ScenarioError(f'scenario {str(name_or_path)!r} not found (looked in: '
                        + ', '.join(str(c) for c in candidates) + ')')


def deep_merge(base: dict, top: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _load_raw(path: Path, seen: tuple[Path, ...]) -> dict:
    if path in seen:
        raise ScenarioError(f'scenario inheritance cycle: {" -> ".join(map(str, seen + (path,)))}')
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{path}: not valid YAML: {exc}') from exc
    if not isinstance(data, dict):
        raise ScenarioError(f'{path}: a scenario must be a mapping, got {type(data).__name__}')
    parent = data.pop('extends', None)
    if parent is not None:
        base = _load_raw(resolve_scenario_path(parent, path.parent), seen + (path,))
        data = deep_merge(base, data)
    return data


def parse_override(text: str) -> tuple[list[str], object]:
    if '=' not in text:
        raise ScenarioError(f'override {text!r} must look like key.sub=value')
    key, value = text.split('=', 1)
    parts = [k for k in key.strip().split('.') if k]
    if not parts:
        raise ScenarioError(f'override {text!r} has an empty key')
    try:
        return parts, yaml.safe_load(value)
    except yaml.YAMLError as exc:
        raise ScenarioError(f'override {text!r}: value is not valid YAML: {exc}') from exc


def apply_overrides(data: dict, overrides: list[str] | tuple[str, ...]) -> dict:
    out = copy.deepcopy(data)
    for text in overrides:
        parts, value = parse_override(text)
        node = out
        for k in parts[:-1]:
            nxt = node.get(k)
            if nxt is None:
                nxt = node[k] = {}
            if not isinstance(nxt, dict):
                raise ScenarioError(f'override {text!r}: {k!r} is not a mapping')
            node = nxt
        node[parts[-1]] = value
    return out


def load_scenario(name_or_path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> 'Scenario':
    """The typed scenario of a file: parents merged, ``key=value`` overrides applied, ``arm_ring``
    expanded, and every key validated once against the model (``scenario_model``); ScenarioError
    (one line naming the key) if bad.

    The result is the one object every constructor is given (a section of it, or all of it).
    Nodes receive the file and the overrides as ROS parameters (``scenario_file``,
    ``scenario_overrides``) and call this once each; ``Scenario.source`` is the file and
    ``Scenario.mapping()`` the keys as loaded."""
    from .formations import expand_arm_ring      # arms evenly around the object (formations.py)
    from .scenario_model import validate_scenario
    path = resolve_scenario_path(name_or_path)
    data = apply_overrides(_load_raw(path, ()), overrides)
    try:
        expand_arm_ring(data)
    except ScenarioError as exc:
        raise ScenarioError(f'{exc} [{path}]') from None
    return validate_scenario(data, str(path))
