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
