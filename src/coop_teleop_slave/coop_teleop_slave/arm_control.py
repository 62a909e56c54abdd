"""Per-arm controllers as the arm controller node sees them (ROS-free).

Each controller takes the arm's sensor readings and the newest master command
and returns ``(metered, gravity, diagnostics)``: the torque the slave tank
meters and saturates, the gravity compensation that bypasses the tank
(Remark 4), and a flat array of diagnostics for the recording.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coop_teleop_description.scenario import ScenarioError
from coop_teleop_description.scenario_model import typed_scenario

from .onedof import onedof_slave_force


@dataclass
class MasterCommand:
    """The newest command the channel delivered from the master.

    A reordering channel may deliver an older message after a newer one:
    :meth:`update` keeps, per stream, only what is newer than what it has.
    """

    position: np.ndarray = field(default_factory=lambda: np.zeros(3))   # p_m (P-F)
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))   # pdot_o^d (V/F-F)
    grasp_force: float = 0.0                                            # f_h
    stamp_ns: int = -1                                                  # newest send time; -1 = none yet
    stamps: dict = field(default_factory=dict)                          # newest send time per stream

    def update(self, stream: str, value, stamp_ns: int) -> bool:
        """Take ``value`` for ``stream`` ('position', 'velocity', 'grasp_force') unless it is older."""
        if stamp_ns < self.stamps.get(stream, -1):
            return False
        self.stamps[stream] = stamp_ns
        setattr(self, stream, value)
        self.stamp_ns = max(self.stamp_ns, stamp_ns)
        return True


class OneDofArmController:
    """The slave controller of 4.1.3: f_s = -k_p (p_s - p_m^{T_m}) - k_v pdot_s  (4.19b)."""

    def __init__(self, k_p: float, k_v: float) -> None:
        for name, v in (('k_p', k_p), ('k_v', k_v)):
            if not (np.isfinite(v) and v >= 0):
                raise ScenarioError(f'slave.{name} must be a finite number >= 0, got {v!r}')
        self.k_p, self.k_v = float(k_p), float(k_v)
        self.n = 1

    def step(self, t_ns, q, dq, force, ee, command: MasterCommand):
        p_m = float(command.position[0]) if command.stamp_ns >= 0 else float(q[0])
        f_s = onedof_slave_force(q[0], dq[0], p_m, self.k_p, self.k_v)     # (4.19b)
        return np.array([f_s]), np.zeros(1), np.array([p_m, f_s])

    def hold(self, q, dq):
        """Safe command when the inputs cannot be used: damping only."""
        return np.array([-self.k_v * dq[0]]), np.zeros(1), None


def build_arm_controller(scenario, arm: str):
    sc = typed_scenario(scenario)
    if sc.kind == 'onedof':
        if arm != 'slave':
            raise ScenarioError(f'the onedof scenario has one arm, "slave"; got {arm!r}')
        return OneDofArmController(**dict(sc.slave))
    from .transport_control import TransportArmController
    return TransportArmController.from_scenario(sc, arm)
