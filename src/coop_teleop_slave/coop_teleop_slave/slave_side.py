"""One sample of the shared slave tank (Remark 2), ROS-free.

The slave tank node and the ROS-free reference loop both call
:meth:`SlaveTankSide.serve` once per sample with every arm's request.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_teleop_channel.tank_port import TankPort

from .reflection import ForceReflection, slave_arms


@dataclass
class SlaveTankOutput:
    packet: bytes | None                 # energy packet for the master tank, if any energy is sent
    reflected_force: np.ndarray          # f_e for the master (3,)
    commands: dict[str, np.ndarray]      # approved torque per arm: saturated part + gravity
    telemetry: list[float]               # tank telemetry (topics.TANK_FIELDS)


class SlaveTankSide:
    def __init__(self, scenario: dict) -> None:
        self.dt = float(scenario['dt_s'])
        self.arms = slave_arms(scenario)
        self.reflection = ForceReflection.from_scenario(scenario)
        self.port = TankPort.for_side(scenario, 'slave')
        self._q_prev: dict[str, np.ndarray | None] = {a: None for a, _ in self.arms}
        self._approved = {a: np.zeros(n) for a, n in self.arms}   # tank-limited part held over the sample

    def serve(self, t_ns: int, q: dict, dq: dict, requests: dict, forces: dict) -> SlaveTankOutput:
        """Meter (2.11) over all arms, exchange (2.12)/(2.13), saturate (2.15)-(2.17) with one k_s.

        ``requests[arm]`` is the 2 x n request: row 0 metered torque, row 1
        gravity compensation, which is added after the saturation (Remark 4).
        """
        tank = self.port.tank
        metered = 0.0
        for a, _ in self.arms:
            if self._q_prev[a] is not None:
                metered += tank.meter(self._approved[a], q[a] - self._q_prev[a])     # (2.11)
            self._q_prev[a] = np.array(q[a], dtype=float)
        packet = self.port.tick(t_ns, metered)                                      # (2.12), (2.13)
        reflected = self.reflection.force(forces)
        names = [a for a, _ in self.arms]
        requested = np.concatenate([requests[a][0] for a in names])
        velocity = np.concatenate([dq[a] for a in names])
        approved = tank.saturate(requested, velocity, self.dt)                      # (2.15)-(2.17)
        commands = {}
        offset = 0
        for a, n in self.arms:
            part = approved[offset:offset + n]
            offset += n
            self._approved[a] = part
            commands[a] = part + requests[a][1]                                     # Remark 4
        return SlaveTankOutput(packet, reflected, commands, self.port.telemetry(t_ns))
