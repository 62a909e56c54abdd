"""The scenario's ``hardware`` section, checked: :class:`BridgeConfig` and one :class:`ArmLinkConfig` per arm.

Every bad value raises :class:`~coop_teleop_description.scenario.ScenarioError` naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass

from coop_teleop_description.scenario import ScenarioError
from coop_teleop_description.scenario_model import TransportScenario


@dataclass
class ArmLinkConfig:
    url: str
    style: str = 'hsc'
    force_url: str = ''
    force_sign: float = 1.0


@dataclass
class BridgeConfig:
    """The scenario's ``hardware`` section (docs/hardware.md)."""

    arms: dict                                   # arm name -> ArmLinkConfig
    rate_hz: float = 500.0
    connect_timeout_s: float = 2.0
    stale_timeout_s: float = 0.25
    retry_initial_s: float = 0.2
    retry_max_s: float = 2.0
    retry_factor: float = 2.0
    max_reference_speed: float = 1.0             # rad/s
    extrapolate_max_s: float = 0.02
    velocity_filter_hz: float = 25.0
    servo_stiffness: float = 20.0                # N m / rad, the metering model of the position loop
    servo_time_constant_s: float = 0.02
    force_source: str = 'deformation'
    force_stiffness: float | None = None         # N/m; default: object.stiffness
    force_length_m: float | None = None          # L of (4.30); default: from the initial poses
    force_noise_std_N: float = 0.0

    @classmethod
    def from_scenario(cls, sc: TransportScenario) -> 'BridgeConfig':
        """The checked ``hardware`` section of a transport scenario (dict or typed; the model,
        ``scenario_model.Hardware``, holds every key's bounds and the rules between sections)."""
        if sc.kind != 'transport':
            raise ScenarioError('the hardware bridge drives transport scenarios (arms: [...])')
        hw = sc.hardware
        if hw is None:
            raise ScenarioError('hardware: missing (required by the bridge; see docs/hardware.md)')
        arms = {a.name: ArmLinkConfig(hw.arms[a.name].url, hw.arms[a.name].style, hw.arms[a.name].force_url,
                                      float(hw.arms[a.name].force_sign)) for a in sc.arms}
        servo = hw.servo
        return cls(arms=arms, rate_hz=hw.rate_hz, connect_timeout_s=hw.connect_timeout_s,
                   stale_timeout_s=hw.stale_timeout_s, retry_initial_s=hw.retry.initial_s,
                   retry_max_s=hw.retry.max_s, retry_factor=hw.retry.factor,
                   max_reference_speed=hw.max_reference_speed, extrapolate_max_s=hw.extrapolate_max_s,
                   velocity_filter_hz=hw.velocity_filter_hz,
                   servo_stiffness=servo.stiffness if servo is not None else cls.servo_stiffness,
                   servo_time_constant_s=servo.time_constant_s if servo is not None else cls.servo_time_constant_s,
                   force_source=hw.force.source, force_stiffness=hw.force.stiffness,
                   force_length_m=hw.force.length_m, force_noise_std_N=hw.force.noise_std_N)
