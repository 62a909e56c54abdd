"""One sample of the master side: transparency layer + passivity layer (ROS-free).

The master node and the ROS-free reference loop both call :meth:`MasterSide.tick`
then :meth:`MasterSide.advance` once per sample, so the graph and the loop
compute exactly the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_teleop_channel.tank import EnergyTank
from coop_teleop_channel.tank_port import TankPort
from coop_teleop_description.checks import real
from coop_teleop_description.scenario_model import Scenario
from coop_teleop_runtime.safe_state import Ramp, SafeState, SafeStateMachine, linear
from coop_teleop_runtime.tunable import Prefixed, refuse_unknown


def build_master_model(sc: Scenario):
    """The master model a scenario asks for (operator + device)."""
    if sc.kind == 'onedof':
        from .onedof import OneDofMaster
        return OneDofMaster(**dict(sc.master), velocity_scale=sc.operator.velocity_scale,
                            force_scale=sc.operator.force_scale)
    from .haptic import HapticMaster
    return HapticMaster.from_scenario(sc)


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
    """One sample of the master side, with a clutch.

    Clutch: while disengaged the operator can re-index the handle: nothing is
    reflected to it, the slaves are sent zero velocity and the grasp force
    they last received (so they hold the object), and the tank keeps running.
    On re-engaging, the sent velocity and grasp force blend from those held
    values to the live ones over ``clutch_ramp_s``, so nothing jumps.
    """

    def __init__(self, sc: Scenario, clutch_ramp_s: float = 1.0) -> None:
        self.dt = sc.dt_s
        self.model = build_master_model(sc)
        self.port = TankPort.for_side(sc, 'master')
        self._tank_parameters = Prefixed('tank', self.port.tank)
        self.engaged = True
        # RUNNING, HOLDING while the clutch is open, BLENDING (linear, clutch_ramp_s) once it closes
        self.state = SafeStateMachine('master')
        self._clutch_ramp = Ramp(clutch_ramp_s, self.dt, shape=linear)
        self._held_grasp = None             # grasp force sent when the clutch opened
        self._sent_grasp = 0.0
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
        f_cmd = model.reflect(self.f_env) if self.engaged else np.zeros_like(v)   # e.g. (2.6)/(4.19a)
        self._f_star = tank.saturate(f_cmd, v, self.dt)     # (2.15)-(2.17)
        self._f_lc = tank.level_controller(v)               # (2.14)
        position, velocity, grasp = self._clutched(t_ns, *model.outputs())
        state = np.concatenate([p, v, f_cmd, self._f_star, self._f_lc])
        return MasterOutput(packet, position, velocity, grasp, state, self.port.telemetry(t_ns))

    def _clutched(self, t_ns, position, velocity, grasp):
        if not self.engaged:
            self.state.to(SafeState.HOLDING, t_ns, 'clutch open: the slaves hold')
            return position, np.zeros_like(velocity), self._held_grasp
        if not self._clutch_ramp.done:
            self.state.to(SafeState.BLENDING, t_ns, 'clutch closed: blending the live commands in')
            blend = self._clutch_ramp.advance()
            velocity = blend * velocity
            grasp = self._held_grasp + blend * (grasp - self._held_grasp)
            if self._clutch_ramp.done:
                self.state.to(SafeState.RUNNING, t_ns, 'the live commands are in')
        self._sent_grasp = grasp
        return position, velocity, grasp

    @property
    def clutch_ramp_s(self) -> float:
        return self._clutch_ramp.duration_s

    def set_clutch(self, engaged: bool) -> None:
        """Open (False) or close (True) the clutch; see the class docstring. The change takes
        effect (and is reported through :attr:`state`) at the next sample."""
        engaged = bool(engaged)
        if engaged == self.engaged:
            return
        if not engaged:
            self._held_grasp = self._sent_grasp
        else:
            self._clutch_ramp.restart()
        self.engaged = engaged

    # ------------------------------------------------------------------ run-time settings
    # name -> description: the tank's under ``tank.``, the master model's operator scaling, the clutch
    MODEL_PARAMETERS = ('velocity_scale', 'force_scale')
    RUNTIME = {
        **Prefixed.descriptions('tank', EnergyTank.RUNTIME),
        'velocity_scale': 'the slaves are sent velocity_scale x the master motion; > 0',
        'force_scale': 'the master reflects force_scale x the environment force; > 0',
        'clutch_ramp_s': 'time over which the live commands blend back in after the clutch closes [s]; > 0',
    }

    def runtime_parameters(self) -> dict[str, float]:
        out = self._tank_parameters.runtime_parameters()
        out.update({name: float(getattr(self.model, name)) for name in self.MODEL_PARAMETERS})
        out['clutch_ramp_s'] = self.clutch_ramp_s
        return out

    def _checked(self, changes: dict) -> tuple[dict, dict]:
        """(the tank's changes, this side's own) after checking both; ValueError naming the first refused key."""
        refuse_unknown(changes, self.RUNTIME)
        tank = {k: v for k, v in changes.items() if k.startswith('tank.')}
        own = {k: real(k, v, 0.0, strict=True) for k, v in changes.items() if k not in tank}
        self._tank_parameters.check_parameters(tank)
        return tank, own

    def check_parameters(self, changes: dict[str, float]) -> None:
        self._checked(changes)

    def apply_parameters(self, changes: dict[str, float]) -> None:
        """All of ``changes`` or none (ValueError); a changed velocity_scale keeps the sent
        position where it is (the model's business), a changed clutch_ramp_s holds from the next sample."""
        tank, own = self._checked(changes)
        self._tank_parameters.apply_parameters(tank)
        for name, value in own.items():
            if name == 'clutch_ramp_s':
                self._clutch_ramp.duration_s = value
            else:
                setattr(self.model, name, value)

    @property
    def operator_force(self) -> np.ndarray:
        """The force the device applies to the operator over the next sample: the saturated
        reflected force (2.15)-(2.17) plus the level controller's (2.14), as :meth:`advance` applies."""
        return self._f_star + self._f_lc

    def advance(self) -> None:
        """Move the device over one sample under tau*_m = tau^_m* + tau_LC  (2.18)."""
        self.model.step(self._f_star + self._f_lc, self.dt)
