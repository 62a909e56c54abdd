"""Per-arm controllers as the arm controller node sees them (ROS-free).

Each controller (:class:`ArmController`) takes the arm's sensor readings and the newest
master command and returns its request to the slave tank, of the type of its mode
(:mod:`coop_teleop_slave.arm_request`: a :class:`TorqueRequest`, the torque the tank meters
and saturates and the gravity compensation that bypasses it (Remark 4), or a
:class:`PositionRequest`), with a flat array of diagnostics for the recording.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from coop_teleop_description.scenario import ScenarioError
from coop_teleop_description.scenario_model import Scenario
from coop_teleop_runtime.safe_state import SafeStateMachine
from coop_teleop_runtime.tunable import refuse_unknown

from .arm_request import ArmRequest, TorqueRequest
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


@runtime_checkable
class ArmController(Protocol):
    """What the arm controller node (and the plain loop) needs of an arm's controller."""

    n: int                                   # joints
    request_type: type                       # TorqueRequest or PositionRequest: the mode
    state: SafeStateMachine | None           # its safe states, reported on /diagnostics; None: has none
    RUNTIME: dict[str, str]                  # run-time parameter -> description (coop_teleop_runtime.tunable)

    def request(self, t_ns: int, q, dq, force, ee, command: MasterCommand) -> tuple[ArmRequest, np.ndarray | None]:
        """This tick's request and diagnostics (None: nothing to record); ValueError on unusable inputs."""

    def hold_request(self, q, dq, force=None) -> ArmRequest:
        """The safe request when this tick's inputs cannot be used."""

    def master_lost(self, command: MasterCommand) -> None:
        """The master is gone: what it sent is not followed any more."""

    def join_running(self) -> bool:
        """This controller starts inside a loop that is already running; True if it blends its
        control in (False: it has nothing to blend)."""

    def runtime_parameters(self) -> dict[str, float]:
        """Name -> current value of what can change while running."""

    def check_parameters(self, changes: dict[str, float]) -> None:
        """ValueError naming the key and why, if a change cannot be taken; changes nothing."""

    def apply_parameters(self, changes: dict[str, float]) -> None:
        """Check, then apply all changes or none."""


class OneDofArmController:
    """The slave controller of 4.1.3: f_s = -k_p (p_s - p_m^{T_m}) - k_v pdot_s  (4.19b)."""

    def __init__(self, k_p: float, k_v: float) -> None:
        for name, v in (('k_p', k_p), ('k_v', k_v)):
            if not (np.isfinite(v) and v >= 0):
                raise ScenarioError(f'slave.{name} must be a finite number >= 0, got {v!r}')
        self.k_p, self.k_v = float(k_p), float(k_v)
        self.n = 1

    request_type = TorqueRequest
    state = None
    RUNTIME: dict[str, str] = {}

    def request(self, t_ns, q, dq, force, ee, command: MasterCommand) -> tuple[TorqueRequest, np.ndarray]:
        p_m = float(command.position[0]) if command.stamp_ns >= 0 else float(q[0])
        f_s = onedof_slave_force(q[0], dq[0], p_m, self.k_p, self.k_v)     # (4.19b)
        return TorqueRequest.of_fresh(np.array([f_s], dtype=float), np.zeros(1)), np.array([p_m, f_s])

    def hold_request(self, q, dq, force=None) -> TorqueRequest:
        """Safe command when the inputs cannot be used: damping only."""
        return TorqueRequest([-self.k_v * dq[0]], np.zeros(1))

    def step(self, t_ns, q, dq, force, ee, command: MasterCommand):
        """:meth:`request` as the tuple the plain loop unpacks: (metered, gravity, diag)."""
        request, diag = self.request(t_ns, q, dq, force, ee, command)
        return (*request.arrays(), diag)

    def hold(self, q, dq):
        """:meth:`hold_request` as the tuple the plain loop unpacks."""
        return (*self.hold_request(q, dq).arrays(), None)

    def master_lost(self, command: MasterCommand) -> None:
        """Nothing to do: (4.19b) follows the last position the channel delivered."""

    def join_running(self) -> bool:
        """Nothing to blend: (4.19b) has no state."""
        return False

    def runtime_parameters(self) -> dict[str, float]:
        return {}

    def check_parameters(self, changes: dict[str, float]) -> None:
        refuse_unknown(changes, self.RUNTIME)

    def apply_parameters(self, changes: dict[str, float]) -> None:
        self.check_parameters(changes)


def build_arm_controller(sc: Scenario, arm: str) -> ArmController:
    if sc.kind == 'onedof':
        if arm != 'slave':
            raise ScenarioError(f'the onedof scenario has one arm, "slave"; got {arm!r}')
        return OneDofArmController(**dict(sc.slave))
    from .transport_control import TransportArmController
    return TransportArmController.from_scenario(sc, arm)
