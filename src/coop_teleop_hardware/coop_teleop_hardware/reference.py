"""Reference shaping: the joint reference written in every cycle of the 500 Hz loop from the slower
approved position commands (100-200 Hz), extrapolated a bounded time ahead and rate limited, so the
written reference never jumps (not at start, not on a reconnection, not on a bad command)."""

from __future__ import annotations

import numpy as np


class ReferenceShaper:
    """The joint reference written in every cycle of the fast loop, from the slower approved commands.

    target(t) = q_cmd + qdot_est min(t - t_cmd, extrapolate_max_s), with qdot_est the
    finite difference of the last two commands (over their arrival times, at least
    ``min_interval_s`` apart); the written reference moves towards the target by at
    most ``max_speed`` dt per cycle. :meth:`restart` (connection, reconnection) sets
    the written reference to the measured q and drops the velocity estimate.
    """

    def __init__(self, n: int, max_speed: float, extrapolate_max_s: float, min_interval_s: float = 1e-3) -> None:
        self.n = n
        self.max_speed = float(max_speed)
        self.horizon = float(extrapolate_max_s)
        self.min_interval = float(min_interval_s)
        self.out: np.ndarray | None = None
        self.cmd: np.ndarray | None = None
        self.cmd_t = 0.0
        self.velocity = np.zeros(n)
        self.rejected = 0

    @staticmethod
    def checked(q_ref, n: int) -> np.ndarray:
        """``q_ref`` as n finite joint angles (ValueError otherwise)."""
        q = np.asarray(q_ref, dtype=float).ravel()
        if q.shape != (n,) or not np.all(np.isfinite(q)):
            raise ValueError(f'position command must be {n} finite joint angles, got {q.tolist()}')
        return q

    def command(self, q_ref, t: float) -> None:
        try:
            q = self.checked(q_ref, self.n)
        except ValueError:
            self.rejected += 1
            raise
        if self.cmd is not None and t - self.cmd_t >= self.min_interval:
            self.velocity = (q - self.cmd) / (t - self.cmd_t)
        elif self.cmd is None:
            self.velocity = np.zeros(self.n)
        self.cmd, self.cmd_t = q.copy(), float(t)

    def restart(self, q_measured) -> None:
        self.out = np.asarray(q_measured, dtype=float).copy()
        self.velocity = np.zeros(self.n)
        self.cmd = None

    def target(self, t: float) -> np.ndarray | None:
        if self.cmd is None:
            return None
        return self.cmd + self.velocity * min(max(t - self.cmd_t, 0.0), self.horizon)

    def next(self, t: float, dt: float) -> np.ndarray | None:
        """The reference to write now (None before the first restart)."""
        if self.out is None:
            return None
        target = self.target(t)
        if target is not None:
            step = np.clip(target - self.out, -self.max_speed * dt, self.max_speed * dt)
            self.out = self.out + step
        return self.out.copy()

