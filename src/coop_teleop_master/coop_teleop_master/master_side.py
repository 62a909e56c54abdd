"""One sample of the master side: transparency layer + passivity layer (ROS-free).

The master node and the ROS-free reference loop both call :meth:`MasterSide.tick`
then :meth:`MasterSide.advance` once per sample, so the graph and the loop
compute exactly the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_teleop_channel.tank_port import TankPort
from coop_teleop_description.scenario import section


def build_master_model(scenario: dict):
    """The master model a scenario asks for (operator + device)."""
    if scenario['kind'] == 'onedof':
        from .onedof import OneDofMaster
        return OneDofMaster.from_dict(section(scenario, 'master'))
    from .haptic import HapticMaster
    return HapticMaster.from_scenario(scenario)


@dataclass
class MasterOutput:
    """What one master sample sends and records."""

    packet: bytes | None        # energy packet for the slave tank, if any energy is sent
    position: np.ndarray        # sent to the slaves (p_m for P-F)
    velocity: np.ndarray        # sent to the slaves (pdot_o^d for V/F-F)
    grasp_force: float          # sent to the slaves (f_h)
    state: np.ndarray           # [p, v, f_cmd, f*, f_LC] of the actuator port
    telemetry: list[float]      # tank telemetry (topics.TANK_FIELDS)


class MasterSide:
    def __init__(self, scenario: dict) -> None:
        self.dt = float(scenario['dt_s'])
        self.model = build_master_model(scenario)
        self.port = TankPort.for_side(scenario, 'master')
        n = self.model.position.size
        self.f_env = np.zeros(3)            # newest reflected force delivered by the channel
        self._f_star = np.zeros(n)          # saturated reflected force held over the last sample
        self._f_lc = np.zeros(n)            # level-controller force held over the last sample
        self._p_prev = self.model.position.copy()

    def tick(self, t_ns: int) -> MasterOutput:
        """Sample k: meter (2.10), exchange (2.12)/(2.13), saturate (2.15)-(2.17), LC (2.14)."""
        model, tank = self.model, self.port.tank
        p, v = model.position, model.velocity
        dp = p - self._p_prev
        self._p_prev = p.copy()
        metered = tank.meter(self._f_star, dp)              # (2.10)
        harvested = -tank.meter(self._f_lc, dp)             # taken from the operator by the LC
        packet = self.port.tick(t_ns, metered, harvested)   # (2.12), (2.13)
        f_cmd = model.reflect(self.f_env)                   # transparency layer, e.g. (2.6)/(4.19a)
        self._f_star = tank.saturate(f_cmd, v, self.dt)     # (2.15)-(2.17)
        self._f_lc = tank.level_controller(v)               # (2.14)
        position, velocity, grasp = model.outputs()
        state = np.concatenate([p, v, f_cmd, self._f_star, self._f_lc])
        return MasterOutput(packet, position, velocity, grasp, state, self.port.telemetry(t_ns))

    def advance(self) -> None:
        """Move the device over one sample under tau*_m = tau^_m* + tau_LC  (2.18)."""
        self.model.step(self._f_star + self._f_lc, self.dt)
