"""``coop-teleop sweep``: parameter sweeps and multi-objective search over scenario keys.

spec.py (the typed sweep file), strategies.py (grid, random, Optuna; the points),
execution.py (a point's run; the local process pool and the Dask pool), results.py (the
results file, aggregation over conditions, Pareto front, best configurations), figures.py,
driver.py (one sweep from start to end). docs/sweeps.md is the user's reference.
"""

from .driver import SweepOutcome, run_sweep
from .spec import SweepError, SweepSpec, load_sweep

__all__ = ['SweepError', 'SweepOutcome', 'SweepSpec', 'load_sweep', 'run_sweep']
