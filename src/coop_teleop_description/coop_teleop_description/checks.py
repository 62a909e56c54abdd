"""The one scalar check of the ROS-free cores' constructors (robot files, plants, controllers, links).

Scenario values are validated by the typed model (``scenario_model.py``) before they reach a
core; a core built directly (tests, tools) still refuses a bad number with this ValueError.
"""

from __future__ import annotations

import math

__all__ = ['real']


def real(where: str, value, lo: float | None = None, hi: float | None = None, strict: bool = False) -> float:
    """``value`` as a finite float in [lo, hi] (``strict``: lo excluded); ValueError naming ``where``."""
    if isinstance(value, (bool, str, bytes)):
        raise ValueError(f'{where}: expected a number, got {value!r}')
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{where}: expected a number, got {value!r}') from None
    if not math.isfinite(x):
        raise ValueError(f'{where}: must be finite, got {value!r}')
    if lo is not None and (x < lo or (strict and x == lo)):
        raise ValueError(f'{where}: must be {">" if strict else ">="} {lo:g}, got {x!r}')
    if hi is not None and x > hi:
        raise ValueError(f'{where}: must be <= {hi:g}, got {x!r}')
    return x
