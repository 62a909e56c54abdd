"""One sample of the shared slave tank (Remark 2), ROS-free.

The slave tank node and the ROS-free reference loop both call
:meth:`SlaveTankSide.serve` once per sample with every arm's request, a
:class:`~coop_teleop_slave.arm_request.TorqueRequest` (position mode:
:meth:`SlaveTankSide.serve_position` with :class:`~coop_teleop_slave.arm_request.PositionRequest`);
a request of the other mode is refused with a TypeError.

Position-controlled arms (``controller.mode: velocity``; the hardware bridge)
---------------------------------------------------------------------------
A position-controlled robot (the Motoman HSC of appendix D.2) takes joint
references, not torques: its own position loop decides the torque. The tank
cannot see that torque, so :meth:`SlaveTankSide.serve_position` meters the
position loop through a servo model, a joint spring of stiffness K_s
(``hardware.servo.stiffness``) between the reference and the arm:

    tau_p(k) = K_s (q_ref*(k) - q(k))                                 virtual servo torque
    Delta E(k+1) = sum_i tau_p,i(k)^T (q_i(k+1) - q_i(k))             (2.11) with tau_p

(positive: energy the position loop gave the arm and the world). The saturation
(2.15)-(2.17) acts on the requested virtual torque K_s (q_ref - q) exactly as on a
torque, with one k_s for all arms, and is mapped back to a reference:

    q_ref* = q + tau_p* / K_s = q + k_s (q_ref - q)   (component-wise limited by (2.16)/(2.17))

so an empty tank gives q_ref* = q, "stay where you are", the position-mode
analogue of Remark 4's gravity torque. The one-sample budget guard predicts the
arm's motion over the next sample as its measured velocity plus the servo's
response to the new offset, (q_ref - q)(1 - exp(-dt/T_s))/dt (first-order servo,
``hardware.servo.time_constant_s``). The metering is exact for a servo that is a
joint spring; for a real position loop it is a model, and K_s sets how much
energy a unit of tracking error is worth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_teleop_channel.tank import EnergyTank
from coop_teleop_channel.tank_port import TankPort
from coop_teleop_description.scenario_model import Scenario
from coop_teleop_runtime.safe_state import Ramp, SafeState, SafeStateMachine
from coop_teleop_runtime.tunable import Prefixed

from .arm_request import ArmRequest, PositionRequest, TorqueRequest, position_request, torque_request
from .reflection import ForceReflection, slave_arms
from .step_model import NextStepModel


@dataclass
class SlaveTankOutput:
    packet: bytes | None                 # energy packet for the master tank, if any energy is sent
    reflected_force: np.ndarray          # f_e for the master (3,)
    commands: dict[str, np.ndarray]      # approved torque per arm: saturated part + gravity
    telemetry: list[float]               # tank telemetry (topics.TANK_FIELDS)


def servo_model(scenario: Scenario) -> tuple[float, float]:
    """(K_s [N m/rad], T_s [s]) of ``hardware.servo``: the position loop as a joint spring (module doc)."""
    from coop_teleop_description.scenario import ScenarioError
    hw = scenario.hardware
    if hw is None or hw.servo is None:
        raise ScenarioError('controller.mode velocity (position-controlled arms) needs hardware.servo.stiffness '
                            '[N m/rad], the servo model the slave tank meters (2.11) with')
    return hw.servo.stiffness, hw.servo.time_constant_s


REJOIN_BLEND_S = 2.0    # a rejoining tank, once filled to E_d, blends its commands in over this time [s]


class SlaveTankSide:
    def __init__(self, sc: Scenario) -> None:
        self.dt = sc.dt_s
        self.arms = slave_arms(sc)
        self.reflection = ForceReflection.from_scenario(sc)
        self.port = TankPort.for_side(sc, 'slave')
        self._tank_parameters = Prefixed('tank', self.port.tank)
        self._q_prev: dict[str, np.ndarray | None] = {a: None for a, _ in self.arms}
        self._approved = {a: np.zeros(n) for a, n in self.arms}   # tank-limited part held over the sample
        # the arms' nominal dynamics, so the budget guard sees the next sample's acceleration (step_model)
        self.step_model = NextStepModel.from_scenario(sc, self.port.tank.config.mobility_margin)
        self.position_mode = sc.kind == 'transport' and sc.controller.position_mode
        self.request_type = PositionRequest if self.position_mode else TorqueRequest
        self.servo_stiffness, self.servo_time_constant_s = servo_model(sc) if self.position_mode \
            else (None, None)
        self._brakes: dict[str, tuple] = {}    # arm -> (q0, tau0) of its brake (hold_request)
        self._braked_now: set[str] = set()     # arms braked in the sample being served
        # RUNNING, or after rejoin: FILLING (braked until the tank holds E_d), then BLENDING
        self.state = SafeStateMachine('slave_tank')
        self._rejoin_ramp = Ramp(REJOIN_BLEND_S, self.dt)

    def hold_request(self, arm: str, q, dq, applied=None, force=None) -> ArmRequest:
        """What to serve for an arm whose controller is gone: in torque mode the brake hold
        (step_model.NextStepModel.brake), latched on the first tick of a run of holds at the
        arm's q with the torque ``applied`` to it over the last sample (joint state effort; else
        the measured contact ``force`` sets the preload), as a TorqueRequest whose whole torque
        is in the unmetered gravity part (it is passive on its own and must work with an empty
        tank); in position mode the reference q (stay where it is)."""
        if self.position_mode:
            return PositionRequest(q, np.zeros(len(q)))
        if self.step_model is None:                     # the 1-DOF testbed: no force at all
            return TorqueRequest(np.zeros(len(q)), np.zeros(len(q)))
        if arm not in self._brakes:
            self._brakes[arm] = (np.array(q, dtype=float), self.step_model.brake_preload(arm, q, applied, force))
        self._braked_now.add(arm)
        q0, tau0 = self._brakes[arm]
        return TorqueRequest(np.zeros(len(q)), self.step_model.brake(arm, q, dq, q0, tau0))

    def rejoin(self, t_ns: int) -> None:
        """This tank joins a loop already running (a restarted node): it starts empty (a restart
        brings no energy in, TankPort.start_empty) and, until SETP has filled it to its desired
        level, :meth:`serve` brakes every arm where it is, with the grasp it finds (torque mode;
        in position mode an empty tank already means "stay where you are"); then the approved
        commands are blended in over ``REJOIN_BLEND_S``. An empty tank alone would leave the
        arms with gravity compensation only (k_s = 0 in (2.15)): no damping and no squeeze, and
        the energy in the squeezed contacts would slosh undamped."""
        self.port.start_empty()
        if not (self.position_mode or self.step_model is None):
            self._rejoin_ramp.restart()
            self.state.to(SafeState.FILLING, t_ns, 'joined a running loop: braked until filled')

    def serve_position(self, t_ns: int, q: dict, dq: dict, requests: dict, forces: dict) -> SlaveTankOutput:
        """Position mode: meter (2.11) with the servo torque, exchange, saturate the reference offset.

        ``requests[arm]`` is the arm's PositionRequest (its q_ref is metered); ``commands`` of
        the output are the approved references q + k_s (q_ref - q) (module docstring).
        """
        requests = {a: position_request(a, requests[a], n) for a, n in self.arms}
        tank = self.port.tank
        K = self.servo_stiffness
        packet = self._meter_and_exchange(t_ns, q)                                  # (2.11) with tau_p
        reflected = self.reflection.force(forces)
        names = [a for a, _ in self.arms]
        offset = np.concatenate([requests[a].q_ref - q[a] for a in names])
        response = 1.0 - np.exp(-self.dt / self.servo_time_constant_s)
        velocity = np.concatenate([dq[a] for a in names]) + offset * (response / self.dt)
        approved = self._split(tank.saturate(K * offset, velocity, self.dt))        # (2.15)-(2.17) on tau_p
        commands = {a: np.asarray(q[a], dtype=float) + part / K for a, part in approved.items()}  # q + k_s (q_ref - q)
        return SlaveTankOutput(packet, reflected, commands, self.port.telemetry(t_ns))

    def _meter_and_exchange(self, t_ns: int, q: dict) -> bytes | None:
        """(2.11) with the commands approved last sample, then (2.12)/(2.13); the packet to send."""
        tank = self.port.tank
        metered = 0.0
        for a, _ in self.arms:
            if self._q_prev[a] is not None:
                metered += tank.meter(self._approved[a], q[a] - self._q_prev[a])
            self._q_prev[a] = np.array(q[a], dtype=float)
        return self.port.tick(t_ns, metered)

    def _split(self, approved: np.ndarray) -> dict:
        """The stacked approved commands, per arm; kept as what the next sample meters."""
        out, i = {}, 0
        for a, n in self.arms:
            out[a] = approved[i:i + n]
            i += n
        self._approved = dict(out)
        return out

    def serve(self, t_ns: int, q: dict, dq: dict, requests: dict, forces: dict,
              applied: dict | None = None) -> SlaveTankOutput:
        """Meter (2.11) over all arms, exchange (2.12)/(2.13), saturate (2.15)-(2.17) with one k_s.

        ``requests[arm]`` is the arm's TorqueRequest: the metered torque, and the gravity
        compensation, which is added after the saturation (Remark 4).
        ``applied[arm]`` (optional) is the torque the arm had over the last sample (its
        joint state's effort), for the brake of a rejoining tank (:meth:`rejoin`).
        """
        requests = {a: torque_request(a, requests[a], n) for a, n in self.arms}
        applied = applied or {}
        tank = self.port.tank
        packet = self._meter_and_exchange(t_ns, q)                                  # (2.11)-(2.13)
        reflected = self.reflection.force(forces)
        names = [a for a, _ in self.arms]
        blend = self._rejoin_step(t_ns, tank)
        if blend == 0.0:                        # rejoining, tank still filling: brake every arm
            requests = {a: self.hold_request(a, q[a], dq[a], applied.get(a), forces.get(a)) for a in names}
        requested = np.concatenate([requests[a].metered for a in names])
        velocity = np.concatenate([dq[a] for a in names])
        model = {}
        if self.step_model is not None and tank.config.enabled:
            mobility, drift = self.step_model.terms(q, dq, {a: requests[a].gravity for a in names}, forces)
            model = {'mobility': mobility, 'drift': drift}
        approved = tank.saturate(requested, velocity, self.dt, **model)             # (2.15)-(2.17)
        if 0.0 < blend < 1.0:                   # rejoining: brake -> approved commands
            brakes = {a: self.hold_request(a, q[a], dq[a], applied.get(a), forces.get(a)).gravity for a in names}
            parts = self._split(blend * approved)
            commands = {a: parts[a] + blend * requests[a].gravity + (1.0 - blend) * brakes[a] for a in names}
        else:
            commands = {a: part + requests[a].gravity for a, part in self._split(approved).items()}  # Remark 4
        self._brakes = {a: b for a, b in self._brakes.items() if a in self._braked_now}
        self._braked_now = set()
        return SlaveTankOutput(packet, reflected, commands, self.port.telemetry(t_ns))

    @property
    def rejoining(self) -> bool:
        """True from :meth:`rejoin` until the approved commands are fully blended in."""
        return self.state.state is not SafeState.RUNNING

    @property
    def braking(self) -> bool:
        """True while a rejoining tank still brakes every arm (its level is below E_d)."""
        return self.state.state is SafeState.FILLING

    def _rejoin_step(self, t_ns: int, tank) -> float:
        """1 in normal operation; while rejoining 0 until the tank holds its desired level
        (k_s = 1), then rising to 1 over REJOIN_BLEND_S (smooth step)."""
        if self.state.state is SafeState.RUNNING:
            return 1.0
        if self.state.state is SafeState.FILLING:
            if tank.level < tank.config.desired_J:
                return 0.0
            self.state.to(SafeState.BLENDING, t_ns, f'filled to {tank.level:.3f} J: blending the commands in')
        blend = self._rejoin_ramp.advance()
        if self._rejoin_ramp.done:
            self.state.to(SafeState.RUNNING, t_ns, 'rejoined: the approved commands are in')
        return blend

    # ------------------------------------------------------------------ run-time settings
    RUNTIME = Prefixed.descriptions('tank', EnergyTank.RUNTIME)     # name -> description

    def runtime_parameters(self) -> dict[str, float]:
        return self._tank_parameters.runtime_parameters()

    def check_parameters(self, changes: dict[str, float]) -> None:
        self._tank_parameters.check_parameters(changes)

    def apply_parameters(self, changes: dict[str, float]) -> None:
        self._tank_parameters.apply_parameters(changes)
