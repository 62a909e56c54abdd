"""The scenario's ``hardware`` section, checked: :class:`BridgeConfig` and one :class:`ArmLinkConfig` per arm.

Every bad value raises :class:`~coop_teleop_description.scenario.ScenarioError` naming the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from coop_teleop_description.scenario import ScenarioError, section

HARDWARE_KEYS = {'rate_hz', 'connect_timeout_s', 'stale_timeout_s', 'retry', 'max_reference_speed',
                 'extrapolate_max_s', 'servo', 'force', 'arms', 'velocity_filter_hz'}
RETRY_KEYS = {'initial_s', 'max_s', 'factor'}
SERVO_KEYS = {'stiffness', 'time_constant_s'}
FORCE_KEYS = {'source', 'stiffness', 'length_m', 'noise_std_N'}
ARM_KEYS = {'url', 'style', 'force_url', 'force_sign'}
STYLES = ('hsc', 'robot')
FORCE_SOURCES = ('deformation', 'service')


def _number(where: str, value, positive: bool = True, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f'{where} must be a finite number, got {value!r}')
    value = float(value)
    if positive and (value < 0 or (value == 0 and not allow_zero)):
        raise ScenarioError(f'{where} must be {">= 0" if allow_zero else "> 0"}, got {value!r}')
    return value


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
    def from_scenario(cls, scenario: dict) -> 'BridgeConfig':
        hw = section(scenario, 'hardware', HARDWARE_KEYS)
        names = [a.get('name') for a in scenario.get('arms') or []]
        arms_cfg = hw.get('arms')
        if not isinstance(arms_cfg, dict) or not arms_cfg:
            raise ScenarioError('hardware.arms must map every arm name to {url: ..., style: hsc | robot}')
        missing = sorted(set(names) - set(arms_cfg))
        extra = sorted(set(arms_cfg) - set(names))
        if missing or extra:
            raise ScenarioError(f'hardware.arms must name exactly the scenario arms {names}; '
                                f'missing {missing}, unknown {extra}')
        arms = {}
        for name in names:
            spec = arms_cfg[name]
            if not isinstance(spec, dict):
                raise ScenarioError(f'hardware.arms.{name} must be a mapping')
            unknown = sorted(set(spec) - ARM_KEYS)
            if unknown:
                raise ScenarioError(f'hardware.arms.{name}: unknown key(s) {unknown}; known: {sorted(ARM_KEYS)}')
            url = spec.get('url')
            if not isinstance(url, str) or not url.startswith('rr+'):
                raise ScenarioError(f'hardware.arms.{name}.url must be a Robot Raconteur URL '
                                    f'(rr+tcp://host:port?service=name), got {url!r}')
            style = spec.get('style', 'hsc')
            if style not in STYLES:
                raise ScenarioError(f'hardware.arms.{name}.style must be one of {STYLES}, got {style!r}')
            sign = _number(f'hardware.arms.{name}.force_sign', spec.get('force_sign', 1.0), positive=False)
            if sign not in (-1.0, 1.0):
                raise ScenarioError(f'hardware.arms.{name}.force_sign must be 1 or -1, got {sign!r}')
            arms[name] = ArmLinkConfig(url, style, str(spec.get('force_url', '') or ''), sign)
        retry = hw.get('retry') or {}
        if not isinstance(retry, dict) or set(retry) - RETRY_KEYS:
            raise ScenarioError(f'hardware.retry: known keys are {sorted(RETRY_KEYS)}, got {retry!r}')
        servo = hw.get('servo') or {}
        if not isinstance(servo, dict) or set(servo) - SERVO_KEYS:
            raise ScenarioError(f'hardware.servo: known keys are {sorted(SERVO_KEYS)}, got {servo!r}')
        force = hw.get('force') or {}
        if not isinstance(force, dict) or set(force) - FORCE_KEYS:
            raise ScenarioError(f'hardware.force: known keys are {sorted(FORCE_KEYS)}, got {force!r}')
        source = force.get('source', 'deformation')
        if source not in FORCE_SOURCES:
            raise ScenarioError(f'hardware.force.source must be one of {FORCE_SOURCES}, got {source!r}')
        if source == 'service':
            no_url = [a for a, c in arms.items() if not c.force_url]
            if no_url:
                raise ScenarioError(f'hardware.force.source is service: hardware.arms.<arm>.force_url '
                                    f'is missing for {no_url}')
        elif len(arms) != 2:
            raise ScenarioError('hardware.force.source deformation (4.30) is the two-arm model of 4.2.2; '
                                f'the scenario has {len(arms)} arms (use source: service)')
        cfg = cls(arms=arms,
                  rate_hz=_number('hardware.rate_hz', hw.get('rate_hz', 500.0)),
                  connect_timeout_s=_number('hardware.connect_timeout_s', hw.get('connect_timeout_s', 2.0)),
                  stale_timeout_s=_number('hardware.stale_timeout_s', hw.get('stale_timeout_s', 0.25)),
                  retry_initial_s=_number('hardware.retry.initial_s', retry.get('initial_s', 0.2)),
                  retry_max_s=_number('hardware.retry.max_s', retry.get('max_s', 2.0)),
                  retry_factor=_number('hardware.retry.factor', retry.get('factor', 2.0)),
                  max_reference_speed=_number('hardware.max_reference_speed', hw.get('max_reference_speed', 1.0)),
                  extrapolate_max_s=_number('hardware.extrapolate_max_s', hw.get('extrapolate_max_s', 0.02),
                                            allow_zero=True),
                  velocity_filter_hz=_number('hardware.velocity_filter_hz', hw.get('velocity_filter_hz', 25.0)),
                  servo_stiffness=_number('hardware.servo.stiffness', servo.get('stiffness', 20.0)),
                  servo_time_constant_s=_number('hardware.servo.time_constant_s',
                                                servo.get('time_constant_s', 0.02)),
                  force_source=source,
                  force_stiffness=None if force.get('stiffness') is None
                  else _number('hardware.force.stiffness', force['stiffness']),
                  force_length_m=None if force.get('length_m') is None
                  else _number('hardware.force.length_m', force['length_m']),
                  force_noise_std_N=_number('hardware.force.noise_std_N', force.get('noise_std_N', 0.0),
                                            allow_zero=True))
        if cfg.rate_hz > 5000:
            raise ScenarioError(f'hardware.rate_hz must be <= 5000, got {cfg.rate_hz}')
        if cfg.retry_factor < 1.0 or cfg.retry_max_s < cfg.retry_initial_s:
            raise ScenarioError('hardware.retry: factor must be >= 1 and max_s >= initial_s')
        return cfg

