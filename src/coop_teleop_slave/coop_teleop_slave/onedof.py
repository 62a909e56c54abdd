"""Slave controller of the 1-DOF teleoperation example, thesis 4.1.3 (P-F architecture).

    f_s = -k_p (p_s - p_m^{T_m}) - k_v ṗ_s                      (4.19b)

p_m^{T_m} is the master position as received over the channel (delayed by T_m); the
channel, not this function, supplies the delay.  Table 4.1: k_p = 1, k_v = 10.
"""

from __future__ import annotations

from coop_teleop_description.checks import real

__all__ = ['onedof_slave_force', 'OneDofSlaveController']


def onedof_slave_force(p_s: float, pdot_s: float, p_m_delayed: float, k_p: float = 1.0, k_v: float = 10.0) -> float:
    """f_s = -k_p (p_s - p_m^{T_m}) - k_v ṗ_s  (4.19b) [N]; positions in m, velocity in m/s."""
    p_s, pdot_s, p_m = real('p_s', p_s), real('pdot_s', pdot_s), real('p_m_delayed', p_m_delayed)
    return -real('k_p', k_p) * (p_s - p_m) - real('k_v', k_v) * pdot_s


class OneDofSlaveController:
    """(4.19b) with fixed gains; ``force(p_s, pdot_s, p_m_delayed)`` per tick."""

    def __init__(self, k_p: float = 1.0, k_v: float = 10.0):
        self.k_p = real('k_p', k_p)
        self.k_v = real('k_v', k_v)
        if self.k_p < 0 or self.k_v < 0:
            raise ValueError(f'gains must be >= 0, got k_p={k_p}, k_v={k_v}')

    def force(self, p_s: float, pdot_s: float, p_m_delayed: float) -> float:
        return onedof_slave_force(p_s, pdot_s, p_m_delayed, self.k_p, self.k_v)

    __call__ = force
