"""The simulated world of a scenario, behind one small interface (ROS-free).

The plant node, the ROS-free loop of the benchmarks and the tests all drive a
world the same way (:class:`World`): ``sensors()`` gives what each arm's sensors
read at the current tick, ``step(commands)`` applies one torque vector per arm for
one sample. What only some worlds have is part of the interface too, as a method
that returns None where the world lacks it: ``object_state()`` (no grasped
object) and ``capture()`` (nothing to draw). Each world owns its PyBullet client.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from coop_teleop_description.scenario import ScenarioError
from coop_teleop_description.scenario_model import Scenario


@dataclass
class ArmReading:
    """What one arm's sensors read at a tick (world frame, SI units)."""

    q: np.ndarray
    dq: np.ndarray
    effort: np.ndarray          # torque applied over the last sample
    force: np.ndarray           # measured contact force f_i (3,)
    ee_position: np.ndarray     # measured end-effector position p_i (3,)


@runtime_checkable
class World(Protocol):
    """What the plant node and the plain loop need of a simulated world."""

    dt: float                              # sample time [s]
    t: float                               # simulated time [s]
    arm_names: list[str]
    joint_names: dict[str, list[str]]      # arm -> its joint names

    def sensors(self) -> dict[str, ArmReading]:
        """What each arm's sensors read at the current tick."""

    def hold_command(self, arm: str) -> np.ndarray:
        """The safe command for ``arm`` when no approved command arrives."""

    def step(self, commands: dict[str, np.ndarray]) -> None:
        """Apply one torque vector per arm for one sample."""

    def object_state(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(p_o, ṗ_o) of the grasped object, world frame; None: this world has no object."""

    def capture(self) -> Any | None:
        """A copy of the state to draw later (transport_world.save_snapshot); None: nothing to draw."""

    def ground_truth(self) -> dict:
        """The true quantities, for recording and checks."""

    def close(self) -> None:
        """Release the physics client."""


class OneDofWorld:
    """The slave of 4.1.3: a prismatic joint against the wall (4.21), in PyBullet."""

    def __init__(self, sc: Scenario) -> None:
        from .onedof_plant import OneDofPlant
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

    def object_state(self) -> None:
        """None: the 1-DOF slave pushes a wall, it grasps no object."""
        return None

    def capture(self) -> None:
        """None: the 1-DOF testbed has no picture."""
        return None

    def ground_truth(self) -> dict:
        s = self._state
        return {'slave_position': s.p, 'slave_velocity': s.v, 'wall_force_true': s.f_e_true}

    def close(self) -> None:
        self.plant.close()


def build_world(sc: Scenario) -> World:
    """The world a scenario asks for."""
    if sc.kind == 'onedof':
        return OneDofWorld(sc)
    if sc.kind == 'transport':
        from .transport_world import TransportWorld
        return TransportWorld(sc)
    raise ScenarioError(f'no world for scenario kind {sc.kind!r}')
