"""Where the project's config/ folder (robots/, scenarios/) lives.

The YAML files are package data of ``coop_teleop_bringup``: they live in
``src/coop_teleop_bringup/config`` (the repository's top-level ``config`` is a
symlink to it, for users), and its setup.py installs them into
``share/coop_teleop_bringup/config``, so that a ``colcon build`` of ``src/``
alone carries them into ``install/``. ament_index_python finds that share
directory the way every ROS package finds its own data; in the development
venv (editable installs put no data into ``share/``) the source tree is used.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE = 'coop_teleop_bringup'
_SHARE = Path('share') / PACKAGE / 'config'


def _source_tree_config() -> Path:
    # src/coop_teleop_description/coop_teleop_description/paths.py -> src/ is parents[2]
    return Path(__file__).resolve().parents[2] / PACKAGE / 'config'


def _ament_index_config() -> Path | None:
    """``<share of coop_teleop_bringup>/config`` as the ament index (AMENT_PREFIX_PATH) knows it."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory(PACKAGE)) / 'config'
    except (PackageNotFoundError, ValueError, OSError):     # OSError: AMENT_PREFIX_PATH not set
        return None


def config_dir() -> Path:
    """The config/ folder holding robots/ and scenarios/.

    Looked up in this order, first existing directory wins:

    1. the environment variable ``COOP_TELEOP_CONFIG``;
    2. ``<share of coop_teleop_bringup>/config`` through ament_index_python
       (a colcon install, or a pip install whose prefix is on ``AMENT_PREFIX_PATH``);
    3. ``<sys.prefix>/share/coop_teleop_bringup/config`` (a pip install, no ament index set);
    4. the source tree's ``src/coop_teleop_bringup/config`` found relative to this file
       (the editable installs of the development venv).

    Raises FileNotFoundError (with the places tried) if none exists; a set but
    non-existent ``COOP_TELEOP_CONFIG`` is an error too, not silently skipped.
    """
    env = os.environ.get('COOP_TELEOP_CONFIG')
    if env:
        p = Path(env).expanduser()
        if p.is_dir():
            return p.resolve()
        raise FileNotFoundError(f'COOP_TELEOP_CONFIG={env!r} is not a directory')
    candidates = [c for c in (_ament_index_config(), Path(sys.prefix) / _SHARE, _source_tree_config())
                  if c is not None]
    for c in candidates:
        if c.is_dir():
            return c.resolve()
    raise FileNotFoundError('coop_teleop config/ folder not found; tried: ' + ', '.join(map(str, candidates))
                            + ' (set COOP_TELEOP_CONFIG)')
