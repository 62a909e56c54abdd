"""The 1-DOF master side of the testbed of thesis section 4.1.3 (ROS-free).

A mass-damper master device (4.18a), the operator model (4.20) and the
force reflection of the P-F architecture (4.19a).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class OperatorModel:
    """f_h = -k_h (p_m - p_m^d) - b_h pdot_m  (4.20): a PD 'hand' pushing to p_m^d."""

    k_h: float = 5.0
    b_h: float = 1.0
    p_d: float = 0.20

    def force(self, p_m: float, v_m: float) -> float:
        return -self.k_h * (p_m - self.p_d) - self.b_h * v_m


@dataclass
class OneDofDevice:
    """m_t pddot_m + b_t pdot_m = f_h + f_m  (4.18a), integrated by semi-implicit Euler.

    The work a constant force does over one step is exactly f * (p(k+1) - p(k)),
    whatever the integrator, so the tank's metering (2.10) is exact.
    """

    mass: float = 1.0
    damping: float = 1.0
    p: float = 0.0
    v: float = 0.0

    def __post_init__(self) -> None:
        if not (self.mass > 0.0 and math.isfinite(self.mass)):
            raise ValueError(f'device mass must be > 0, got {self.mass!r}')
        if not (self.damping >= 0.0 and math.isfinite(self.damping)):
            raise ValueError(f'device damping must be >= 0, got {self.damping!r}')

    def step(self, force: float, dt: float) -> None:
        """Advance by dt under the total external force (operator + actuator)."""
        if not math.isfinite(force):
            raise ValueError('device force must be finite')
        a = (force - self.damping * self.v) / self.mass
        self.v += a * dt
        self.p += self.v * dt


def reflected_force(f_e_delayed: float) -> float:
    """f_m = f_e^{T_s}  (4.19a): the master applies the delayed environment force."""
    return f_e_delayed


class OneDofMaster:
    """The complete simulated master of 4.1.3: device (4.18a) driven by the operator (4.20).

    The master node treats every master model through this interface:
    ``position``/``velocity`` (arrays, the actuator port the tank meters),
    ``reflect(f_e)`` (the actuator force the transparency layer asks for),
    ``outputs()`` (what is sent to the slaves) and
    ``step(actuator_force, dt)``.

    Operator scaling (the scenario's ``operator`` section, changeable at run time like the
    transport master's): the slave is sent ``velocity_scale`` x the master's motion and the
    master reflects ``force_scale`` x f_e. A change of ``velocity_scale`` keeps the sent
    position where it is (an offset takes up the difference), so the slave's reference does
    not jump; at the default 1.0 both are exactly the unscaled (4.19a) values.
    """

    def __init__(self, mass: float = 1.0, damping: float = 1.0, p0: float = 0.0,
                 k_h: float = 5.0, b_h: float = 1.0, p_d: float = 0.20,
                 velocity_scale: float = 1.0, force_scale: float = 1.0) -> None:
        for name, v in (('velocity_scale', velocity_scale), ('force_scale', force_scale)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f'operator.{name} must be a finite number > 0, got {v!r}')
        self.device = OneDofDevice(mass=mass, damping=damping, p=p0)
        self.operator = OperatorModel(k_h=k_h, b_h=b_h, p_d=p_d)
        self.last_operator_force = 0.0
        self._velocity_scale = float(velocity_scale)
        self._offset = 0.0              # sent position = velocity_scale x p + offset
        self.force_scale = float(force_scale)

    @property
    def velocity_scale(self) -> float:
        return self._velocity_scale

    @velocity_scale.setter
    def velocity_scale(self, value: float) -> None:
        value = float(value)
        self._offset += (self._velocity_scale - value) * self.device.p
        self._velocity_scale = value

    @property
    def position(self) -> np.ndarray:
        return np.array([self.device.p])

    @property
    def velocity(self) -> np.ndarray:
        return np.array([self.device.v])

    def reflect(self, f_e: np.ndarray) -> np.ndarray:
        """(4.19a) on the joint axis (x), times force_scale."""
        return np.array([self.force_scale * reflected_force(float(f_e[0]))])

    def outputs(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(position, velocity, desired grasp force) sent to the slave: P-F sends p_m (scaled)."""
        s = self._velocity_scale
        return np.array([s * self.device.p + self._offset]), np.array([s * self.device.v]), 0.0

    def step(self, actuator_force: np.ndarray, dt: float) -> None:
        f_h = self.operator.force(self.device.p, self.device.v)
        self.last_operator_force = f_h
        self.device.step(f_h + float(np.asarray(actuator_force).ravel()[0]), dt)
