"""Where the project's config/ folder (robots/, scenarios/) lives."""

from __future__ import annotations

import os
import sys
from pathlib import Path

_SHARE = Path('share') / 'coop_teleop_bringup' / 'config'


def _source_tree_config() -> Path:
    # src/coop_teleop_description/coop_teleop_description/paths.py -> repo root is parents[3]
    return Path(__file__).resolve().parents[3] / 'config'


def config_dir() -> Path:
    """The config/ folder holding robots/ and scenarios/.

    Looked up in this order, first existing directory wins:

    1. the environment variable ``COOP_TELEOP_CONFIG``;
    2. ``<sys.prefix>/share/coop_teleop_bringup/config`` (pip / venv install);
    3. ``<prefix>/share/coop_teleop_bringup/config`` for each prefix of
       ``AMENT_PREFIX_PATH`` (colcon install);
    4. the source tree's ``config/`` found relative to this file.

    Raises FileNotFoundError (with the places tried) if none exists; a set but
    non-existent ``COOP_TELEOP_CONFIG`` is an error too, not silently skipped.
    """
    env = os.environ.get('COOP_TELEOP_CONFIG')
    if env:
        p = Path(env).expanduser()
        if p.is_dir():
            return p.resolve()
        raise FileNotFoundError(f'COOP_TELEOP_CONFIG={env!r} is not a directory')
    tried = []
    candidates = [Path(sys.prefix) / _SHARE]
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / _SHARE)
    candidates.append(_source_tree_config())
    for c in candidates:
        tried.append(str(c))
        if c.is_dir():
            return c.resolve()
    raise FileNotFoundError('coop_teleop config/ folder not found; tried: ' + ', '.join(tried)
                            + ' (set COOP_TELEOP_CONFIG)')
