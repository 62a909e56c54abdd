"""The simulated world of a scenario, behind one small interface (ROS-free).

The plant node, the ROS-free loop of the benchmarks and the tests all drive a
world the same way: ``sensors()`` gives what each arm's sensors read at the
current tick, ``step(commands)`` applies one torque vector per arm for one
sample. Each world owns its PyBullet client.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_teleop_description.scenario import ScenarioError
from coop_teleop_description.scenario_model import typed_scenario


@dataclass
class ArmReading:
    """What one arm's sensors read at a tick (world frame, SI units)."""

    q: np.ndarray
    dq: np.ndarray
    effort: np.ndarray          # torque applied over the last sample
    force: np.ndarray           # measured contact force f_i (3,)
    ee_position: np.ndarray     # measured end-effector position p_i (3,)


class OneDofWorld:
    """The slave of 4.1.3: a prismatic joint against the wall (4.21), in PyBullet."""

    def __init__(self, scenario) -> None:
        from .onedof_plant import OneDofPlant
        sc = typed_scenario(scenario)
        self.dt = sc.dt_s
        self.arm_names = ['slave']
        self.joint_names = {'slave': ['slave_prismatic']}
        self.plant = OneDofPlant(dt=self.dt, seed=sc.seed, **dict(sc.plant))
        self._state = self.plant.state
        self._last_command = np.zeros(1)
        self.t = 0.0

    def sensors(self) -> dict[str, ArmReading]:
        s = self._state
        return {'slave': ArmReading(q=np.array([s.p]), dq=np.array([s.v]),
                                    effort=self._last_command.copy(),
                                    force=np.array([s.f_e, 0.0, 0.0]),
                                    ee_position=np.array([s.p, 0.0, 0.0]))}

    def hold_command(self, arm: str) -> np.ndarray:
        """The safe command when no approved command arrives: no force (no gravity on this axis)."""
        return np.zeros(1)

    def step(self, commands: dict[str, np.ndarray]) -> None:
        cmd = np.asarray(commands['slave'], dtype=float).reshape(1)
        self._state = self.plant.step(float(cmd[0]))
        self._last_command = cmd
        self.t = self._state.t

    def ground_truth(self) -> dict:
        s = self._state
        return {'slave_position': s.p, 'slave_velocity': s.v, 'wall_force_true': s.f_e_true}

    def close(self) -> None:
        self.plant.close()


def build_world(scenario):
    """The world a scenario asks for."""
    sc = typed_scenario(scenario)
    if sc.kind == 'onedof':
        return OneDofWorld(sc)
    if sc.kind == 'transport':
        from .transport_world import TransportWorld
        return TransportWorld(sc)
    raise ScenarioError(f'no world for scenario kind {sc.kind!r}')
