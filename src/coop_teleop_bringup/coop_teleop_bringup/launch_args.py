"""Parsing of the launch files' text arguments (shared by every launch file in launch/)."""

from __future__ import annotations


def split_list(text: str, sep: str) -> list[str]:
    """The non-empty, stripped items of ``text`` split at ``sep``."""
    return [s.strip() for s in text.split(sep) if s.strip()]


def arm_names(text: str) -> list[str]:
    """The slave arm names of an ``arms:=right,left`` argument; ValueError on a bad list."""
    arms = split_list(text, ',')
    if not arms:
        raise ValueError('launch argument arms must name at least one arm (e.g. arms:=right,left)')
    if len(set(arms)) != len(arms):
        raise ValueError(f'launch argument arms must name distinct arms, got duplicate names: {arms}')
    bad = [a for a in arms if not (a[0].isalpha() and all(c.isalnum() or c == '_' for c in a))]
    if bad:
        raise ValueError(f'arm names must be valid ROS name parts (letters, digits, _): {bad}')
    return arms


def declare_arguments(default_scenario: str, what: str, default_arms: str | None = None) -> list:
    """The launch arguments every launch file declares: ``scenario`` (``what``: which kind of
    scenario YAML), ``arms`` (only with ``default_arms``) and ``overrides``."""
    from launch.actions import DeclareLaunchArgument
    out = [DeclareLaunchArgument('scenario', default_value=default_scenario,
                                 description=f'{what}: a name under config/scenarios or a path')]
    if default_arms is not None:
        out.append(DeclareLaunchArgument('arms', default_value=default_arms,
                                         description="comma-separated slave arm names, as in the scenario's arms[].name"))
    out.append(DeclareLaunchArgument('overrides', default_value='',
                                     description="';'-separated key.sub=value scenario overrides (optional)"))
    return out
