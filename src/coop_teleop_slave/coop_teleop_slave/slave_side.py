"""One sample of the shared slave tank (Remark 2), ROS-free.

The slave tank node and the ROS-free reference loop both call
:meth:`SlaveTankSide.serve` once per sample with every arm's request.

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

from coop_teleop_channel.tank_port import TankPort

from .reflection import ForceReflection, slave_arms
from .step_model import NextStepModel


@dataclass
class SlaveTankOutput:
    packet: bytes | None                 # energy packet for the master tank, if any energy is sent
    reflected_force: np.ndarray          # f_e for the master (3,)
    commands: dict[str, np.ndarray]      # approved torque per arm: saturated part + gravity
    telemetry: list[float]               # tank telemetry (topics.TANK_FIELDS)


def servo_model(scenario: dict) -> tuple[float, float]:
    """(K_s [N m/rad], T_s [s]) of ``hardware.servo``: the position loop as a joint spring (module doc)."""
    from coop_teleop_description.scenario import ScenarioError
    hw = scenario.get('hardware') or {}
    servo = hw.get('servo') if isinstance(hw, dict) else None
    if not isinstance(servo, dict) or 'stiffness' not in servo:
        raise ScenarioError('controller.mode velocity (position-controlled arms) needs hardware.servo.stiffness '
                            '[N m/rad], the servo model the slave tank meters (2.11) with')
    out = []
    for key, default in (('stiffness', None), ('time_constant_s', 0.02)):
        v = servo.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
            raise ScenarioError(f'hardware.servo.{key} must be a finite number > 0, got {v!r}')
        out.append(float(v))
    return out[0], out[1]


class SlaveTankSide:
    def __init__(self, scenario: dict) -> None:
        self.dt = float(scenario['dt_s'])
        self.arms = slave_arms(scenario)
        self.reflection = ForceReflection.from_scenario(scenario)
        self.port = TankPort.for_side(scenario, 'slave')
        self._q_prev: dict[str, np.ndarray | None] = {a: None for a, _ in self.arms}
        self._approved = {a: np.zeros(n) for a, n in self.arms}   # tank-limited part held over the sample
        # the arms' nominal dynamics, so the budget guard sees the next sample's acceleration (step_model)
        self.step_model = NextStepModel.from_scenario(scenario, self.port.tank.config.mobility_margin)
        self.position_mode = scenario.get('kind') == 'transport' and \
            (scenario.get('controller') or {}).get('mode', 'torque') == 'velocity'
        self.servo_stiffness, self.servo_time_constant_s = servo_model(scenario) if self.position_mode \
            else (None, None)

    def hold_request(self, arm: str, q, dq):
        """What to serve for an arm whose controller is gone: in torque mode the 2 x n hold
        request (damping through the tank, nominal gravity around it, step_model), in position
        mode the reference q (stay where it is)."""
        if self.position_mode:
            return np.array(q, dtype=float)
        if self.step_model is None:                     # the 1-DOF testbed: no force at all
            return np.zeros((2, len(q)))
        return self.step_model.hold_request(arm, q, dq)

    def serve_position(self, t_ns: int, q: dict, dq: dict, requests: dict, forces: dict) -> SlaveTankOutput:
        """Position mode: meter (2.11) with the servo torque, exchange, saturate the reference offset.

        ``requests[arm]`` is the requested joint reference q_ref (n); ``commands`` of
        the output are the approved references q + k_s (q_ref - q) (module docstring).
        """
        tank = self.port.tank
        K = self.servo_stiffness
        packet = self._meter_and_exchange(t_ns, q)                                  # (2.11) with tau_p
        reflected = self.reflection.force(forces)
        names = [a for a, _ in self.arms]
        offset = np.concatenate([np.asarray(requests[a], dtype=float).ravel() - q[a] for a in names])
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

    def serve(self, t_ns: int, q: dict, dq: dict, requests: dict, forces: dict) -> SlaveTankOutput:
        """Meter (2.11) over all arms, exchange (2.12)/(2.13), saturate (2.15)-(2.17) with one k_s.

        ``requests[arm]`` is the 2 x n request: row 0 metered torque, row 1
        gravity compensation, which is added after the saturation (Remark 4).
        """
        tank = self.port.tank
        packet = self._meter_and_exchange(t_ns, q)                                  # (2.11)-(2.13)
        reflected = self.reflection.force(forces)
        names = [a for a, _ in self.arms]
        requested = np.concatenate([requests[a][0] for a in names])
        velocity = np.concatenate([dq[a] for a in names])
        model = {}
        if self.step_model is not None and tank.config.enabled:
            mobility, drift = self.step_model.terms(q, dq, {a: requests[a][1] for a in names}, forces)
            model = {'mobility': mobility, 'drift': drift}
        approved = self._split(tank.saturate(requested, velocity, self.dt, **model))   # (2.15)-(2.17)
        commands = {a: part + requests[a][1] for a, part in approved.items()}      # Remark 4
        return SlaveTankOutput(packet, reflected, commands, self.port.telemetry(t_ns))
