"""The explicit-sampling margin of the damper -K_d σ of (3.40).

The torque of (3.40) is computed from the sensor read at t_k and held over the
sample, so near a grasp the tracking error obeys M(q) σ̇ ≈ -K_d σ sampled with
forward Euler: σ_{k+1} = (I - dt M⁻¹K_d) σ_k. That is stable only for
dt λ_max(M⁻¹K_d) < 2 (for a scalar K_d: dt K_d / min eig M(q) < 2), and above 1
the sampled error alternates in sign each step. ROS-free: the runner prints
:func:`warn_sampling` before a run, and tools/thesis_gains.py tracks
:func:`damper_margin` along one.
"""

from __future__ import annotations

import sys
from typing import NamedTuple

import numpy as np

from coop_teleop_description import load_arm
from coop_teleop_description.scenario_model import Scenario

from .cooperative import gain_matrix
from .dynamics import ArmDynamics

__all__ = ['WARN_AT', 'Margin', 'arm_dampers', 'damper_margin', 'sampling_margin', 'sampling_warnings', 'warn_sampling']

WARN_AT = 1.5          # the sampled damper is unstable at 2; at 1.5 its pole is at -0.5


class Margin(NamedTuple):
    """dt λ_max(M(q)⁻¹ K_d) of one arm at q0 (true model): ``value`` for ``gain`` at ``dt_s``."""

    arm: str
    gain: str
    value: float
    dt_s: float


def damper_margin(dyn: ArmDynamics, K_d: np.ndarray, q, dt_s: float) -> float:
    """dt λ_max(M(q)⁻¹ K_d): the largest eigenvalue of the sampled damper's step (2 = unstable)."""
    M = dyn.mass_matrix(np.asarray(q, dtype=float))
    return float(dt_s * np.max(np.real(np.linalg.eigvals(np.linalg.solve(M, K_d)))))


def sampling_margin(sc: Scenario) -> list[Margin]:
    """The margin of every torque-controlled arm of a transport scenario at its start pose q0.

    The true model (the plant's robot file) gives M(q0): the plant's inertia is what the
    sampled loop acts on. Empty for 1-DOF scenarios and position-controlled arms (no K_d).
    """
    if sc.kind != 'transport' or sc.controller.mode != 'torque':
        return []
    return [Margin(spec.name, 'K_d', damper_margin(dyn, K_d, spec.q0, sc.dt_s), float(sc.dt_s))
            for spec, (dyn, K_d) in zip(sc.arms, arm_dampers(sc).values())]


def arm_dampers(sc: Scenario) -> dict[str, tuple[ArmDynamics, np.ndarray]]:
    """Per arm of a transport scenario: the true model's dynamics and the K_d matrix of its controller."""
    out = {}
    for spec in sc.arms:
        dyn = ArmDynamics(load_arm(spec.robot), gravity=sc.plant.gravity)
        out[spec.name] = dyn, gain_matrix('K_d', sc.controller.gains.K_d, dyn.n)
    return out


def sampling_warnings(scenario: Scenario, limit: float = WARN_AT) -> list[str]:
    """One message per gain whose margin at q0 exceeds ``limit`` on some arm, naming the arms,
    the largest value and the step (the runner prints them once, before the run)."""
    over: dict[str, list[Margin]] = {}
    for m in sampling_margin(scenario):
        if m.value > limit:
            over.setdefault(m.gain, []).append(m)
    name = scenario.scenario
    return [f'{name}: dt·{g}/min eig M(q0) = {max(m.value for m in ms):.2f} at dt_s = {ms[0].dt_s:g} '
            f'(arms {", ".join(m.arm for m in ms)}; the sampled damper is unstable at 2, '
            f'warned above {limit:g}): lower {g} or dt_s'
            for g, ms in over.items()]


def warn_sampling(scenario: Scenario, file=None) -> list[str]:
    """Print :func:`sampling_warnings` (``coop-teleop: warning: ...``, stderr by default); returns them."""
    lines = sampling_warnings(scenario)
    for line in lines:
        print(f'coop-teleop: warning: {line}', file=file or sys.stderr)
    return lines
