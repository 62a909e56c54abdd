"""The typed scenario: one class per section, each key with type, unit, default, bounds and meaning.

A scenario file (``scenario.py`` merges ``extends:`` parents, applies ``--set``
overrides and expands ``arm_ring``) is validated here once, and the result is a
:class:`Scenario` of the kind the file names: :class:`OneDofScenario`
(thesis 4.1.3), :class:`TransportScenario` (4.1.4 / 4.2.2) or
:class:`HarnessScenario` (the ROS-free chapter 3 harness). Every key of every
section is declared below and nowhere else: a new key is one line in its
section class, and the generated reference (``coop-teleop scenario-reference``,
``docs/scenario-reference.md``) lists it from there.

Validation uses pydantic v2 (typed fields with bounds and defaults, unknown keys
refused with ``extra='forbid'``, error locations down to list items). The first
error becomes one line naming the key path, e.g.
``arms[1].base_xyz: expected 3 numbers, got 2``, raised as
:class:`~coop_teleop_description.scenario.ScenarioError`.
"""

from __future__ import annotations

import math
import numbers
import re
from typing import Annotated, Any, Literal, Union

from pydantic import (AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, PrivateAttr, ValidationError,
                      model_validator)
from pydantic_core import PydanticCustomError

from .scenario import ScenarioError

__all__ = ['Scenario', 'OneDofScenario', 'TransportScenario', 'HarnessScenario', 'SCENARIO_MODELS',
           'DEFAULT_GRAVITY', 'validate_scenario', 'validate_section', 'reference_markdown', 'format_error']

DEFAULT_GRAVITY = (0.0, 0.0, -9.81)      # world gravity [m/s^2] of the transport plant and controllers
_NAME_RE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')


# ---------------------------------------------------------------------------- value types
def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _finite(v):
    if not _is_number(v):
        raise PydanticCustomError('number', 'expected a number, got {got}', {'got': repr(v)})
    if not math.isfinite(v):
        raise PydanticCustomError('finite', 'expected a finite number, got {got}', {'got': repr(v)})
    return float(v)


def _number_or_inf(v):
    if not _is_number(v) or math.isnan(v):
        raise PydanticCustomError('number', 'expected a number, got {got}', {'got': repr(v)})
    return float(v)


def _vector(size: int | None):
    what = f'{size} numbers' if size else 'a list of numbers'

    def check(v):
        if hasattr(v, 'tolist') and not isinstance(v, (str, bytes)):      # a numpy array
            v = v.tolist()
        if isinstance(v, (str, bytes, dict)) or not isinstance(v, (list, tuple)):
            raise PydanticCustomError('vector', 'expected {what}, got {got}', {'what': what, 'got': repr(v)})
        if size is not None and len(v) != size:
            raise PydanticCustomError('vector_size', 'expected {what}, got {n}', {'what': what, 'n': len(v)})
        for i, x in enumerate(v):
            if not _is_number(x) or not math.isfinite(x):
                raise PydanticCustomError('vector_item', 'expected {what}, item {i} is {got}',
                                          {'what': what, 'i': i, 'got': repr(x)})
        return tuple(float(x) for x in v)
    check.type_name = what
    return BeforeValidator(check)


def _integer(v):
    if isinstance(v, bool) or not isinstance(v, int):
        raise PydanticCustomError('integer', 'expected an integer, got {got}', {'got': repr(v)})
    return v


def _boolean(v):
    if not isinstance(v, bool):
        raise PydanticCustomError('boolean', 'expected true or false, got {got}', {'got': repr(v)})
    return v


def _text(v):
    if not isinstance(v, str):
        raise PydanticCustomError('text', 'expected a string, got {got}', {'got': repr(v)})
    return v


def _ros_name(v):
    if not isinstance(v, str) or not _NAME_RE.match(v):
        raise PydanticCustomError('ros_name', 'expected a ROS name token ([A-Za-z][A-Za-z0-9_]*), got {got}',
                                  {'got': repr(v)})
    return v


def _gain(v):
    """A gain: a number, a list (diagonal) or a list of lists (matrix), all finite."""
    if _is_number(v):
        return _finite(v)
    if isinstance(v, (list, tuple)) and v:
        rows = [list(r) if isinstance(r, (list, tuple)) else r for r in v]
        flat = [x for r in rows for x in (r if isinstance(r, list) else [r])]
        if all(_is_number(x) and math.isfinite(x) for x in flat):
            return v if not isinstance(v, tuple) else list(v)
    raise PydanticCustomError('gain', 'expected a number, a list or a matrix of finite numbers, got {got}',
                              {'got': repr(v)})


Real = Annotated[float, BeforeValidator(_finite)]
RealOrInf = Annotated[float, BeforeValidator(_number_or_inf)]
Int = Annotated[int, BeforeValidator(_integer)]
Bool = Annotated[bool, BeforeValidator(_boolean)]
Text = Annotated[str, BeforeValidator(_text)]
Name = Annotated[str, BeforeValidator(_ros_name)]
Vec3 = Annotated[tuple[float, float, float], _vector(3)]
Vector = Annotated[tuple[float, ...], _vector(None)]
Gain = Annotated[Any, BeforeValidator(_gain)]


def _nonzero(v):
    if math.sqrt(sum(x * x for x in v)) == 0.0:
        raise PydanticCustomError('nonzero', 'expected a non-zero vector, got {got}', {'got': list(v)})
    return v


NonZeroVec3 = Annotated[Vec3, AfterValidator(_nonzero)]


def _distinct(v):
    if not v or len(set(v)) != len(v):
        raise PydanticCustomError('axes', 'expected distinct axis indices, got {got}', {'got': list(v)})
    return v


Axis = Annotated[Int, Field(ge=0, le=2)]
TaskAxes = Annotated[tuple[Axis, ...], AfterValidator(_distinct)]


def key(default: Any = ..., description: str = '', unit: str = '', **bounds) -> Any:
    """One scenario key: default (``...`` = required), one-line description, unit, bounds (ge/gt/le/lt)."""
    extra = {'unit': unit} if unit else None
    return Field(default, description=description, json_schema_extra=extra, **bounds)


class Section(BaseModel):
    """A scenario section: unknown keys are errors, values are checked on construction."""

    model_config = ConfigDict(extra='forbid', frozen=True, validate_default=False)


# ---------------------------------------------------------------------------- shared sections
class OperatorScaling(Section):
    """``operator``: master <-> slave scaling."""

    velocity_scale: Real = key(1.0, 'slave object velocity = scale x master in-plane velocity', gt=0)
    grasp_scale: Real = key(1.0, 'slave grasp force = scale x operator force f_h', ge=0)
    force_scale: Real = key(1.0, 'force on the operator = scale x reflected f_e', ge=0)


class Link(Section):
    """One direction of the channel (``coop_teleop_channel.link.LinkConfig``)."""

    delay_s: Real = key(0.0, 'one-way delay (the minimum with a variable delay)', 's', ge=0)
    delay_max_s: Real | None = key(None, 'variable delay drawn in [delay_s, delay_max_s]; default delay_s', 's',
                                   ge=0)
    jitter_s: Real = key(0.0, 'Gaussian jitter added to the delay', 's', ge=0)
    loss_model: Literal['none', 'bernoulli', 'gilbert_elliott'] = key('none', 'packet loss model')
    loss_p: Real = key(0.0, 'Bernoulli loss probability', ge=0, le=1)
    p_good_to_bad: Real = key(0.0, 'Gilbert-Elliott: good -> bad per packet', ge=0, le=1)
    p_bad_to_good: Real = key(1.0, 'Gilbert-Elliott: bad -> good per packet', ge=0, le=1)
    loss_good: Real = key(0.0, 'Gilbert-Elliott: loss probability in the good state', ge=0, le=1)
    loss_bad: Real = key(1.0, 'Gilbert-Elliott: loss probability in the bad state', ge=0, le=1)
    duplicate_p: Real = key(0.0, 'probability that a packet is delivered twice', ge=0, le=1)
    reorder: Bool = key(False, 'packets may overtake each other (variable delay)')
    outages: tuple[Annotated[tuple[float, float], _vector(2)], ...] = key(
        (), 'windows [start_s, end_s) of sim time in which nothing sent arrives', 's')
    seed: Int | None = key(None, 'random seed of this direction; default 1000 seed + direction index', ge=0)


class Channel(Section):
    """``channel``: one link model per direction."""

    master_to_slave: Link = key(Link(), 'commands and energy from the master to the slaves')
    slave_to_master: Link = key(Link(), 'force reflection and energy from the slaves to the master')


class Tank(Section):
    """One energy tank (``coop_teleop_channel.tank.TankConfig``), Table 4.1 / 4.2 names in brackets."""

    initial_J: Real = key(0.0, 'energy in the tank at start', 'J', ge=0)
    desired_J: Real = key(1.0, 'desired level E_d [H_d], the knee of k_s in (2.15b)', 'J', gt=0)
    beta: Real = key(0.0, 'SETP fraction sent to the other tank per exchange [beta], Remark 1', ge=0)
    alpha: Real = key(0.0, 'level-controller rate of (2.14) [alpha]; 0 = off', '1/s', ge=0)
    limit: RealOrInf = key(math.inf, 'command magnitude limit of the second saturation [f_lm, f_ls]',
                           'N or N m', ge=0)
    enabled: Bool | None = key(None, 'this tank on or off; default tanks.enabled')
    budget_fraction: Real = key(0.5, 'at most this fraction of the level spent in one predicted sample',
                                ge=0, le=1)
    exchange_every: Int = key(1, 'SETP every this many samples', ge=1)
    peer_timeout_s: Real = key(0.0, 'SETP pauses after this long without news from the other tank; 0 = never',
                               's', ge=0)
    mobility_margin: Real = key(1.5, "factor on the budget guard's model of M^-1 (model error)", ge=1)


class Tanks(Section):
    """``tanks``: the master's and the slave side's energy tanks (chapter 2)."""

    enabled: Bool = key(True, 'false gives the tank-less cases: commands pass, energy is only metered')
    master: Tank = key(Tank(), "the master's tank")
    slave: Tank = key(Tank(), "the slave side's tank (one for all arms)")
    max_packet_J: Real = key(100.0, 'largest energy one packet may carry; larger packets are rejected', 'J',
                             gt=0)


class Security(Section):
    """``security``: energy-packet key and the publishers each guarded topic accepts."""

    hmac_key_env: Text | None = key(None, 'environment variable holding the shared energy-packet key')
    hmac_key_file: Text | None = key(None, 'file holding the shared energy-packet key')
    allowed_publishers: dict[Text, list[Text]] | None = key(
        None, 'guarded topic -> node names allowed to publish on it (checked against the graph)')


class Empty(Section):
    """A section that holds no keys yet (any key given is an error)."""


# ---------------------------------------------------------------------------- 1-DOF (4.1.3)
class OneDofPlant(Section):
    """``plant`` of the 1-DOF testbed: slave device (4.18b) and compliant wall (4.21)."""

    mass: Real = key(1.0, 'slave mass m_t', 'kg', gt=0)
    damping: Real = key(1.0, 'slave damping b_t', 'kg/s', ge=0)
    p0: Real = key(0.0, 'initial slave position', 'm')
    wall_position: Real = key(0.15, 'wall surface p_ws', 'm')
    wall_stiffness: Real = key(25.0, 'wall stiffness k_e', 'N/m', ge=0)
    wall_damping: Real = key(10.0, 'wall damping b_e (multiplies |p_u| pdot_u)', 'N s/m^2', ge=0)
    force_noise_std: Real = key(0.0, 'force-sensor noise (Gaussian)', 'N', ge=0)


class OneDofMaster(Section):
    """``master`` of the 1-DOF testbed: device (4.18a) and operator (4.20)."""

    mass: Real = key(1.0, 'master mass m_t', 'kg', gt=0)
    damping: Real = key(1.0, 'master damping b_t', 'kg/s', ge=0)
    p0: Real = key(0.0, 'initial master position', 'm')
    k_h: Real = key(5.0, 'operator stiffness', 'N/m', ge=0)
    b_h: Real = key(1.0, 'operator damping', 'N s/m', ge=0)
    p_d: Real = key(0.20, 'operator target p_m^d', 'm')


class OneDofSlave(Section):
    """``slave``: the 1-DOF slave controller (4.19b)."""

    k_p: Real = key(description='position gain k_p', unit='N/m', ge=0)
    k_v: Real = key(description='velocity gain k_v', unit='N s/m', ge=0)


# ---------------------------------------------------------------------------- transport (4.1.4)
class TransportPlant(Section):
    """``plant`` of the transport: the arms and the object in PyBullet or Pinocchio."""

    engine: Literal['pybullet', 'rigid'] = key('pybullet', 'simulator: pybullet, or rigid (Pinocchio ABA)')
    gravity: Vec3 = key(DEFAULT_GRAVITY, 'world gravity on the arms and the object', 'm/s^2')
    force_noise_std: Real = key(0.0, 'force-sensor noise (Gaussian, per axis)', 'N', ge=0)
    hold_damping: Real = key(5.0, 'joint damping D of the hold command', 'N m s/rad', ge=0)
    hold_stiffness: Real = key(1000.0, 'joint stiffness K_b of the hold command', 'N m/rad', ge=0)
    gui: Bool = key(False, 'open the PyBullet window (engine pybullet only)')

    @model_validator(mode='after')
    def _gui_needs_pybullet(self):
        if self.gui and self.engine != 'pybullet':
            raise PydanticCustomError('gui', 'gui: needs engine pybullet (the rigid engine has no window)')
        return self


class ObjectBase(Section):
    """The object's keys common to the graph's plant and the harness: contact springs (3.4)."""

    mass: Real = key(description='object mass m_o', unit='kg', gt=0)
    stiffness: Real = key(description='contact spring stiffness (normal)', unit='N/m', gt=0)
    tangential_stiffness: Real | None = key(None, 'tangential contact stiffness; default stiffness', 'N/m',
                                            ge=0)
    position: Vec3 = key(description='initial object position p_o(0)', unit='m')


class GraspObject(ObjectBase):
    """``object``: the deformable object the arms carry."""

    initial_squeeze_N: Annotated[Real, Field(ge=0)] | tuple[Annotated[Real, Field(ge=0)], ...] = key(
        0.0, 'contact force at t = 0 (one number, or one per arm)', 'N')
    half_extents: Vec3 | None = key(None, 'half sizes of the box drawn in PyBullet (and its inertia)', 'm',)

    @model_validator(mode='after')
    def _positive_extents(self):
        if self.half_extents is not None and min(self.half_extents) <= 0:
            raise PydanticCustomError('extents', 'half_extents: must be positive, got {got}',
                                      {'got': list(self.half_extents)})
        return self


class Arm(Section):
    """One entry of ``arms``: a slave arm grasping the object."""

    name: Name = key(description='arm name, used in topics and node names')
    robot: Text = key(description='robot file under config/robots (name[:branch])')
    base_xyz: Vec3 = key((0.0, 0.0, 0.0), 'base position in the world', 'm')
    base_rpy: Vec3 = key((0.0, 0.0, 0.0), 'base orientation (roll, pitch, yaw)', 'rad')
    q0: Vector = key(description='initial joint angles', unit='rad')
    grasp_normal: NonZeroVec3 = key(description='d_i: unit direction from the end-effector into the object')
    task_axes: TaskAxes | None = key(None, 'controlled task axes (0 = x, 1 = y, 2 = z); default all three')


class ArmRing(Section):
    """``arm_ring``: N arms evenly around the object (``formations.py``), replaced by ``arms``."""

    n: Int = key(description='number of arms', ge=2)
    robot: Text = key('planar3', 'robot file of every arm (a planar 3R arm)')
    contact_radius_m: Real = key(0.1, 'distance of the contacts from the object centre', 'm', gt=0)
    first_angle_deg: Real = key(0.0, 'direction of the first contact around the object', 'deg')
    names: tuple[Name, ...] | None = key(None, 'arm names; default arm0, arm1, ...')
    base_distance_m: Real | None = key(None, 'end-effector to base along the ray; default link 3 + 0.45 m', 'm',
                                       gt=0)
    elbows: Literal['alternate', 'same'] = key('alternate', 'elbow side of successive arms')
    task_axes: TaskAxes = key((0, 1), 'controlled task axes of every arm')


class NominalError(Section):
    """``controller.nominal_error``: how far the nominal model starts from the truth."""

    kinematic: Real = key(0.0, 'relative error of the kinematic parameters b (0.1 = 10 % high)', ge=-0.9)
    dynamic: Real = key(0.0, 'relative error of the dynamic parameters a (0.1 = 10 % high)', ge=-0.9)


class Gains(Section):
    """``controller.gains`` (``coop_teleop_slave.cooperative.CooperativeGains``, Table 4.2 names)."""

    K_v: Gain = key(0.01, 'kinematic control gain of (3.19), scalar or m x m')
    lambda_k: Real = key(1.0, 'force-filter cut-off of (3.20)', 'rad/s', gt=0)
    Gamma_k: Gain = key(100.0, 'kinematic adaptation gain, scalar or l x l')
    Gamma_eps: Real = key(1.0, 'weight of the prediction error Z^T eps in (3.15)/(3.42); 1 = as printed', gt=0)
    K_d: Gain = key(20.0, 'dynamic gain of (3.40), scalar, per joint or n x n')
    lambda_d: Real = key(1.0, 'lambda_d of (3.38), the q_d diagnostic of the cascade', 'rad/s', gt=0)
    Gamma_d: Gain = key(100.0, 'dynamic adaptation gain, scalar or 10n x 10n')
    damping: Real = key(0.0, 'mu of the damped pseudo-inverse (3.16); 0 = exact', ge=0)
    kinematic_law: Literal['composite', 'combined', 'gradient', 'none'] = key(
        'composite', 'kinematic adaptation law: (3.15)/(3.42), after (3.51), (3.13), or frozen')
    adapt_dynamics: Bool = key(True, 'false freezes the dynamic estimates')


class TransportController(Section):
    """``controller``: the per-arm adaptive cascade controller (Table 3.2 + 3.4.2)."""

    mode: Literal['torque', 'velocity'] = key(
        'torque', 'torque (Table 3.2, the cascade) or velocity (Table 3.1, position-controlled arms)')
    gains: Gains = key(Gains(), 'controller gains')
    nominal_error: NominalError = key(NominalError(), 'error of the nominal model')
    command_timeout_s: Real = key(0.5, 'no master command for this long: desired velocity -> 0', 's', ge=0)
    resume_ramp_s: Real = key(2.0, 'when commands come again, the velocity blends back in over this time', 's',
                              ge=0)
    max_velocity: Real = key(0.5, 'bound on the commanded object speed', 'm/s', ge=0)
    max_grasp_force_N: Real = key(50.0, 'bound on the commanded grasp force', 'N', ge=0)
    hold_damping: Real = key(5.0, 'joint damping of the hold request', 'N m s/rad', ge=0)
    brake_stiffness: Real = key(1000.0, 'joint stiffness K_b of the brake hold', 'N m/rad', ge=0)

    @property
    def position_mode(self) -> bool:
        """The arms are position-controlled (velocity mode, the hardware bridge)."""
        return self.mode == 'velocity'


_TOPIC_RE = re.compile(r'^/?[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*$')


def _topic(v):
    if not isinstance(v, str) or not _TOPIC_RE.match(v):
        raise PydanticCustomError('topic', 'expected a ROS topic name (/a/b_c), got {got}', {'got': repr(v)})
    return v


Topic = Annotated[str, BeforeValidator(_topic)]


class DeviceInput(Section):
    """What every operator device has (``master.operator.joy``, ``master.operator.twist``): the speed it
    commands, how it changes the grasp force, and when its input is stale."""

    topic: Topic | None = key(None, 'topic the device publishes on; default topics.JOY (joy) or topics.OPERATOR_TWIST '
                              '(twist); ROS remapping works as well')
    max_speed_mps: Real = key(0.05, 'desired object speed at full deflection, and its bound', 'm/s', gt=0)
    grasp_rate_N_s: Real = key(5.0, 'rate of the grasp force asked for at full grasp input (0: a fixed grasp)',
                               'N/s', ge=0)
    grasp_min_N: Real = key(1.0, 'lowest grasp force the device may ask for', 'N', ge=0)
    grasp_max_N: Real = key(30.0, 'highest grasp force the device may ask for', 'N', ge=0)
    device_timeout_s: Real = key(0.5, 'no good sample for this long (node clock): stale, the slaves hold', 's',
                                 gt=0)

    @model_validator(mode='after')
    def _grasp_bounds(self):
        if self.grasp_max_N < self.grasp_min_N:
            raise PydanticCustomError('grasp_bounds', 'grasp_max_N: must be >= grasp_min_N ({lo}), got {got}',
                                      {'lo': self.grasp_min_N, 'got': self.grasp_max_N})
        return self


ButtonIndex = Annotated[Int, Field(ge=0)]


class JoyDevice(DeviceInput):
    """``master.operator.joy``: a gamepad as ``sensor_msgs/Joy`` (the joy driver: axes in [-1, 1], buttons 0/1).
    Desired object velocity = max_speed_mps x (scale_e1 axes[axis_e1], scale_e2 axes[axis_e2]) in the virtual
    plane's (e1, e2), its norm bounded by max_speed_mps; the deadman button must be held. The force the
    operator would feel comes back as rumble, |force| / rumble_full_N (clipped to 1), at most every 50 ms."""

    axis_e1: ButtonIndex = key(0, 'axis index of the in-plane direction e1 (left stick horizontal)')
    axis_e2: ButtonIndex = key(1, 'axis index of the in-plane direction e2 (left stick vertical)')
    scale_e1: Real = key(-1.0, 'sign and scale of axis_e1 (the joy driver gives +1 for stick left)', ge=-1, le=1)
    scale_e2: Real = key(1.0, 'sign and scale of axis_e2 (+1 for stick up)', ge=-1, le=1)
    deadman_button: ButtonIndex = key(4, 'button that must be held for the operator to drive (LB)')
    grasp_axis: ButtonIndex | None = key(None, 'axis whose value times grasp_rate_N_s changes the grasp force; '
                                         'default: the buttons below')
    grasp_up_button: ButtonIndex | None = key(3, 'button raising the grasp force at grasp_rate_N_s (Y)')
    grasp_down_button: ButtonIndex | None = key(0, 'button lowering the grasp force at grasp_rate_N_s (A)')
    rumble_full_N: Real = key(20.0, 'force on the operator (reflected and level controller) at which the '
                              'rumble is full, sensor_msgs/JoyFeedback on /joy/set_feedback (0: no rumble)',
                              'N', ge=0)


class TwistDevice(DeviceInput):
    """``master.operator.twist``: ``geometry_msgs/Twist`` (or ``TwistStamped``) from a SpaceMouse driver or
    teleop_twist_keyboard. Desired object velocity = scale x (linear.x, linear.y) in the virtual plane's
    (e1, e2), its norm bounded by max_speed_mps; linear.z (clipped to [-1, 1]) x grasp_rate_N_s changes the
    grasp force. No deadman: a stale input holds."""

    stamped: Bool = key(False, 'the device publishes geometry_msgs/TwistStamped instead of Twist')
    scale: Real = key(1.0, 'desired object velocity per unit of linear.x and linear.y', gt=0)


class HandModel(Section):
    """``master.operator``: the simulated operator's hand (PI(D) tracking of the 4.1.4 circle, or of the
    reference a device moves: ``device``)."""

    device: Literal['model', 'joy', 'twist'] = key(
        'model', 'what moves the reference the hand tracks: the scripted 4.1.4 circle (model), a gamepad on '
        'sensor_msgs/Joy (joy: the keys under joy) or a twist device (twist); a device needs the node graph')
    joy: JoyDevice = key(JoyDevice(), 'the gamepad of device joy')
    twist: TwistDevice = key(TwistDevice(), 'the twist device of device twist')

    kp: Real = key(2000.0, 'hand stiffness', 'N/m', ge=0)
    kd: Real = key(100.0, 'hand damping', 'N s/m', ge=0)
    ki: Real = key(4000.0, 'hand integral gain', 'N/(m s)', ge=0)
    speed: Real = key(0.1 * math.pi / 16, 'speed of the reference circle (4.1.4)', 'm/s', ge=0)
    omega: Real = key(math.pi / 16, 'angular rate of the reference circle (4.1.4)', 'rad/s', gt=0)
    grasp_force_N: Real = key(10.0, 'grasp force the operator asks for', 'N', ge=0)
    grasp_ramp_s: Real = key(2.0, 'smooth ramp of the grasp force from initial_grasp_N', 's', ge=0)
    initial_grasp_N: Real | None = key(None, 'grasp force at t = 0; default object.initial_squeeze_N', 'N', ge=0)


class HapticMaster(Section):
    """``master`` of the transport: the simulated haptic device and its virtual plane."""

    device: Literal['cartesian', 'phantom3r'] = key('cartesian', 'device model')
    mass: Real = key(0.5, 'device mass', 'kg', gt=0)
    damping: Real = key(2.0, 'device damping', 'N s/m', ge=0)
    plane_point: Vec3 = key((0.0, 0.0, 0.0), 'a point of the virtual plane', 'm')
    plane_normal: NonZeroVec3 = key((0.0, 0.0, 1.0), 'normal v_m of the virtual plane')
    plane_stiffness: Real = key(500.0, 'f_h = k x penetration', 'N/m', gt=0)
    operator: HandModel = key(HandModel(), "the operator's hand")


class Retry(Section):
    """``hardware.retry``: reconnection back-off."""

    initial_s: Real = key(0.2, 'first wait', 's', gt=0)
    max_s: Real = key(2.0, 'longest wait (at least initial_s)', 's', gt=0)
    factor: Real = key(2.0, 'growth per attempt', ge=1)

    @model_validator(mode='after')
    def _max_not_below_initial(self):
        if self.max_s < self.initial_s:
            raise PydanticCustomError('retry', 'max_s: must be >= initial_s ({initial}), got {got}',
                                      {'initial': self.initial_s, 'got': self.max_s})
        return self


class Servo(Section):
    """``hardware.servo``: the robot's position loop as a joint spring, for the tank (2.11)."""

    stiffness: Real = key(description='K_s of the servo model (the slave tank meters position mode with it)',
                          unit='N m/rad', gt=0)
    time_constant_s: Real = key(0.02, 'T_s of the servo model (budget guard)', 's', gt=0)


class HardwareForce(Section):
    """``hardware.force``: where the contact forces come from."""

    source: Literal['deformation', 'service'] = key('deformation', '(4.30) from the end-effectors, or a '
                                                    'WrenchSensor service per arm')
    stiffness: Real | None = key(None, 'spring of (4.30); default object.stiffness', 'N/m', gt=0)
    length_m: Real | None = key(None, 'L of (4.30); default from the initial poses', 'm', gt=0)
    noise_std_N: Real = key(0.0, 'added force noise', 'N', ge=0)


class HardwareArm(Section):
    """``hardware.arms.<name>``: one arm's Robot Raconteur service."""

    url: Text = key(description='Robot Raconteur URL, rr+tcp://host:port?service=name')
    style: Literal['hsc', 'robot'] = key('hsc', 'service type: hsc, or the standard robot type')
    force_url: Text = key('', 'URL of the WrenchSensor service (force.source service)')
    force_sign: Literal[1, -1, 1.0, -1.0] = key(1.0, 'sign applied to the measured force')

    @model_validator(mode='after')
    def _robot_raconteur_urls(self):
        for name in ('url', 'force_url'):
            url = getattr(self, name)
            if (url or name == 'url') and not url.startswith('rr+'):
                raise PydanticCustomError('url', name + ': must be a Robot Raconteur URL '
                                          '(rr+tcp://host:port?service=name), got {got}', {'got': repr(url)})
        return self


class Hardware(Section):
    """``hardware``: the Robot Raconteur bridge to position-controlled arms."""

    arms: dict[Name, HardwareArm] = key(description='arm name -> its service')
    rate_hz: Real = key(500.0, 'reference writing loop rate', 'Hz', gt=0, le=5000)
    connect_timeout_s: Real = key(2.0, 'time allowed to connect', 's', gt=0)
    stale_timeout_s: Real = key(0.25, 'no fresh joint angles for this long: the service is lost', 's', gt=0)
    retry: Retry = key(Retry(), 'reconnection back-off')
    max_reference_speed: Real = key(1.0, 'the written reference never moves faster', 'rad/s', gt=0)
    extrapolate_max_s: Real = key(0.02, 'q_ref + qdot (t - t_ref) at most this far ahead', 's', ge=0)
    velocity_filter_hz: Real = key(25.0, 'cut-off of the joint velocity filter', 'Hz', gt=0)
    servo: Servo | None = key(None, 'the position loop model (required in position mode)')
    force: HardwareForce = key(HardwareForce(), 'the contact force source')

    @model_validator(mode='after')
    def _service_forces_need_urls(self):
        no_url = [a for a, c in self.arms.items() if not c.force_url]
        if self.force.source == 'service' and no_url:
            raise PydanticCustomError('force_url', 'force: source service needs hardware.arms.<arm>.force_url; '
                                      'missing for {arms}', {'arms': no_url})
        return self


# ---------------------------------------------------------------------------- harness (chapter 3)
class HarnessPlant(Section):
    """``plant`` of the harness (always the rigid plant in torque mode)."""

    gravity: Vec3 = key((0.0, 0.0, 0.0), 'world gravity', 'm/s^2')
    force_noise_std: Real = key(0.0, 'force-sensor noise (Gaussian, per axis)', 'N', ge=0)


class HarnessObject(ObjectBase):
    """``object`` of the harness."""

    initial_squeeze_N: Real = key(0.0, 'contact force at t = 0', 'N', ge=0)


class HarnessArm(Arm):
    """One entry of the harness's ``arms``: q0, or p0 (+ q_guess) for an inverse kinematics start."""

    name: Name | None = key(None, 'arm name; default arm<i>')
    q0: Vector | None = key(None, 'initial joint angles (or give p0)', 'rad')
    p0: Vec3 | None = key(None, 'initial end-effector position (inverse kinematics from q_guess)', 'm')
    q_guess: Vector | None = key(None, 'start of the inverse kinematics', 'rad')
    contact_offset: Vec3 | None = key(None, 'contact offset r_i (give it for every arm or none)', 'm')

    @model_validator(mode='after')
    def _q0_or_p0(self):
        if (self.q0 is None) == (self.p0 is None):
            raise PydanticCustomError('q0_or_p0', 'give exactly one of q0 or p0 (+ q_guess)')
        return self


class HarnessController(Section):
    """``controller`` of the harness."""

    mode: Literal['torque', 'velocity'] = key(description='torque (Table 3.2) or velocity (Table 3.1)')
    nominal_error: NominalError = key(NominalError(), 'error of the nominal model')
    regressor_geometry: Literal[True, False, 'true', 'nominal'] = key(
        True, 'Y on the true link lengths (true) or on the nominal ones (nominal, false)')
    gains: Gains = key(Gains(), 'controller gains')


class DesiredVelocity(Section):
    """``desired.velocity``: the desired object velocity."""

    type: Literal['zero', 'constant', 'circle'] = key(description='zero, constant (value) or circle')
    value: Vec3 | None = key(None, 'constant velocity', 'm/s')
    radius: Real = key(0.1, 'circle radius', 'm', gt=0)
    period: Real = key(32.0, 'circle period', 's', gt=0)
    axes: Annotated[tuple[Axis, Axis], AfterValidator(_distinct)] = key((0, 1), 'the two world axes of the circle')

    @model_validator(mode='after')
    def _constant_needs_value(self):
        if self.type == 'constant' and self.value is None:
            raise PydanticCustomError('value', 'value: required with type constant')
        return self


class Desired(Section):
    """``desired``: what the harness's arms are asked to do."""

    velocity: DesiredVelocity = key(description='desired object velocity')
    grasp_force_N: Real = key(10.0, 'f_g of (3.21)', 'N', ge=0)


class Checks(Section):
    """``checks``: pass/fail thresholds on the harness summary."""

    storage: Literal['V_k', 'V_d', 'none'] = key('none', 'storage function that must not increase')
    storage_rel_tol: Real = key(1e-3, 'sum of increases / V(0) allowed', ge=0)
    final_window_s: Real = key(1.0, 'window at the end for the final figures', 's', gt=0)
    f_tilde_max: Real | None = key(None, 'max |f~| in the window', 'N', ge=0)
    delta_tilde_max: Real | None = key(None, 'max |delta~| in the window', 'm', ge=0)
    eps_max: Real | None = key(None, 'max |eps| in the window', 'm', ge=0)
    velocity_error_max: Real | None = key(None, 'max |pdot_o - pdot_o^d| in the window', 'm/s', ge=0)
    sigma_max: Real | None = key(None, 'max |sigma| in the window', 'rad/s', ge=0)


# ---------------------------------------------------------------------------- scenarios
class ScenarioBase(Section):
    """The keys every scenario has."""

    scenario: Text = key(description='scenario name (results folder, summary)')
    description: Text = key('', 'one line about the case')
    duration_s: Real = key(description='simulated duration', unit='s', gt=0)
    dt_s: Real = key(description='sample period of plant, controllers and tanks (lockstep tick)', unit='s', gt=0)
    seed: Int = key(0, 'random seed (noise, channel)', ge=0)

    _source: str = PrivateAttr('')      # the file it was loaded from (validate_scenario sets it)

    @property
    def source(self) -> str:
        """The scenario file (resolved path) it was loaded from; '' for one built from a mapping."""
        return self._source

    def mapping(self) -> dict:
        """The scenario as a plain mapping: the keys its files and overrides set (values as
        validated), with ``seed`` and ``_source``. ``validate_scenario`` of it, edited or not,
        gives a scenario again; the graph's nodes get the file and overrides instead
        (``load_scenario``)."""
        return self.model_dump(exclude_unset=True) | {'seed': self.seed, '_source': self.source}

    @model_validator(mode='after')
    def _dt_within_duration(self):
        if self.dt_s > self.duration_s:
            raise PydanticCustomError('dt', 'dt_s ({dt}) is longer than duration_s ({d})',
                                      {'dt': self.dt_s, 'd': self.duration_s})
        return self


class GraphSections(Section):
    """The sections the node graph reads in both 1-DOF and transport scenarios."""

    channel: Channel = key(Channel(), 'the link model, one per direction')
    tanks: Tanks = key(Tanks(), 'the energy tanks')
    security: Security = key(Security(), 'energy-packet key and allowed publishers')
    metrics: Empty = key(Empty(), 'reserved')
    recording: Empty = key(Empty(), 'reserved')
    faults: Empty = key(Empty(), 'reserved')


class OneDofScenario(GraphSections, ScenarioBase):
    """``kind: onedof``: the 1-DOF master/slave testbed of thesis 4.1.3."""

    kind: Literal['onedof'] = key(description='onedof')
    plant: OneDofPlant = key(OneDofPlant(), 'slave device and wall')
    master: OneDofMaster = key(OneDofMaster(), 'master device and operator')
    operator: OperatorScaling = key(OperatorScaling(), 'master <-> slave scaling (velocity_scale, force_scale)')
    slave: OneDofSlave = key(description='slave controller')


class TransportScenario(GraphSections, ScenarioBase):
    """``kind: transport``: N arms carry one object, one haptic master (thesis 4.1.4 / 4.2.2)."""

    kind: Literal['transport'] = key(description='transport')
    log_every: Int = key(10, 'harness log interval when this file runs in the harness (samples)', ge=1)
    plant: TransportPlant = key(TransportPlant(), 'simulated arms and object')
    object: GraspObject = key(description='the carried object')
    arms: Annotated[list[Arm], Field(min_length=2)] = key(description='one entry per slave arm (at least 2)')
    controller: TransportController = key(TransportController(), 'per-arm adaptive controller')
    operator: OperatorScaling = key(OperatorScaling(), 'master <-> slave scaling')
    master: HapticMaster = key(HapticMaster(), 'the simulated haptic master')
    hardware: Hardware | None = key(None, 'Robot Raconteur bridge (position-controlled arms)')

    @model_validator(mode='after')
    def _arms_consistent(self):
        names = [a.name for a in self.arms]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise PydanticCustomError('arm_names', 'arms[{i}].name {name!r} is used twice (arm names must '
                                          'be distinct)', {'i': i, 'name': name})
        hw = self.hardware
        if hw is not None:
            missing, unknown = sorted(set(names) - set(hw.arms)), sorted(set(hw.arms) - set(names))
            if missing or unknown:
                raise PydanticCustomError('hardware_arms', 'hardware.arms: must name exactly the arms {names}; '
                                          'missing {missing}, unknown {unknown}',
                                          {'names': names, 'missing': missing, 'unknown': unknown})
            if hw.force.source == 'deformation' and len(names) != 2:
                raise PydanticCustomError('hardware_force', 'hardware.force.source: deformation (4.30) is the '
                                          'two-arm model of 4.2.2; the scenario has {n} arms (use source: service)',
                                          {'n': len(names)})
        sq = self.object.initial_squeeze_N
        if isinstance(sq, tuple) and len(sq) != len(names):
            raise PydanticCustomError('squeeze', 'object.initial_squeeze_N has {k} entries for {n} arms (give '
                                      'one number, or one per arm)', {'k': len(sq), 'n': len(names)})
        return self

    def arm(self, name: str) -> Arm:
        for a in self.arms:
            if a.name == name:
                return a
        raise ScenarioError(f'arm {name!r} is not in the scenario (arms: {[a.name for a in self.arms]})')


class HarnessScenario(ScenarioBase):
    """``kind: harness``: a chapter 3 case in the ROS-free closed-loop harness."""

    kind: Literal['harness'] = key('harness', 'harness')
    log_every: Int = key(10, 'log interval (samples)', ge=1)
    plant: HarnessPlant = key(HarnessPlant(), 'gravity and sensor noise')
    object: HarnessObject = key(description='the carried object')
    arms: Annotated[list[HarnessArm], Field(min_length=1)] = key(description='one entry per arm')
    controller: HarnessController = key(description='the adaptive controller')
    desired: Desired = key(description='desired object velocity and grasp force')
    checks: Checks = key(Checks(), 'pass/fail thresholds')


Scenario = Union[OneDofScenario, TransportScenario, HarnessScenario]
SCENARIO_MODELS = {'onedof': OneDofScenario, 'transport': TransportScenario, 'harness': HarnessScenario}


# ---------------------------------------------------------------------------- errors
def _path(loc) -> str:
    out = ''
    for part in loc:
        if isinstance(part, int):
            out += f'[{part}]'
        elif isinstance(part, str) and not re.match(r'^[A-Za-z_][A-Za-z0-9_]*$', part) and out:
            out += f'[{part!r}]'
        else:
            out += ('.' if out else '') + str(part)
    return out


def _drop_union_tags(loc) -> tuple:
    """pydantic names the union member it tried (``float``, ``tuple[...]``...) in the location: drop those."""
    return tuple(p for p in loc if isinstance(p, int) or not re.search(r'[\[\]()]|^(function-|float$|int$|'
                                                                        r'none$|bool$|str$|list$|tuple$|dict$)', p))


def format_error(exc: ValidationError, prefix: str = '', kind: str = '') -> str:
    """The first error as one line naming the key path (below ``prefix``, a section's own path)."""
    errors = exc.errors(include_url=False)
    # prefer errors that say more than "wrong union member" and name the deepest key
    err = max(errors, key=lambda e: (e['type'] not in ('none_required', 'literal_error') or len(errors) == 1,
                                     len(_drop_union_tags(e['loc']))))
    loc = _drop_union_tags(err['loc'])
    msg = err['msg']
    if msg.startswith('Value error, '):
        msg = msg[len('Value error, '):]
    if err['type'] == 'extra_forbidden':
        msg = f'unknown key for kind {kind}' if kind and len(loc) == 1 else 'unknown key'
    elif err['type'] == 'missing':
        msg = 'missing (required)'
    elif err['type'] in ('model_type', 'model_attributes_type', 'dict_type'):
        msg = f'expected a mapping, got {err.get("input")!r}'
    elif err['type'] in ('too_short', 'too_long'):
        ctx = err.get('ctx', {})
        bound = ctx.get('min_length') if err['type'] == 'too_short' else ctx.get('max_length')
        msg = f'expected {"at least" if err["type"] == "too_short" else "at most"} {bound} items, ' \
              f'got {ctx.get("actual_length")}'
    elif err['type'].startswith(('greater', 'less', 'literal', 'list_type', 'tuple_type', 'int_', 'float_',
                                 'string_')):
        msg = f'{msg[0].lower()}{msg[1:]}, got {err.get("input")!r}'
    key = re.match(r'^([A-Za-z_][A-Za-z0-9_]*): (.*)$', msg)      # a rule of a section about one of its keys
    if key:
        loc, msg = tuple(loc) + (key.group(1),), key.group(2)
    more = len({_drop_union_tags(e['loc']) for e in errors}) - 1      # union members tried count once
    where = _path(((prefix,) if prefix else ()) + tuple(loc))
    text = f'{where}: {msg}' if where else msg
    return text + (f' (and {more} more error{"s" * (more > 1)})' if more else '')


def validate_scenario(data: dict, source: str = '') -> Scenario:
    """The typed scenario of a merged, overridden, ring-expanded mapping; ScenarioError (one line)
    if bad. ``source`` (default the mapping's ``_source``) names the file in errors and becomes
    ``Scenario.source``. ``load_scenario`` calls this once per load."""
    if not isinstance(data, dict):
        raise ScenarioError(f'a scenario must be a mapping, got {type(data).__name__}')
    source = source or str(data.get('_source', ''))
    body = {k: v for k, v in data.items() if not (isinstance(k, str) and k.startswith('_'))}
    kind = body.get('kind')
    model = SCENARIO_MODELS.get(kind) if isinstance(kind, str) else None
    suffix = f' [{source}]' if source else ''
    if model is None:
        got = 'missing' if 'kind' not in body else f'got {kind!r}'
        raise ScenarioError(f'kind: expected one of {sorted(SCENARIO_MODELS)}, {got}{suffix}')
    try:
        sc = model.model_validate(body)
    except ValidationError as exc:
        raise ScenarioError(format_error(exc, kind=kind) + suffix) from None
    sc._source = source
    return sc


def validate_section(model: type[Section], data, where: str) -> Section:
    """One section on its own (``where`` = its key path); ScenarioError (one line) if bad."""
    if isinstance(data, model):
        return data
    try:
        return model.model_validate({} if data is None else data)
    except ValidationError as exc:
        raise ScenarioError(format_error(exc, where)) from None


# ---------------------------------------------------------------------------- generated reference
_TYPE_NAMES = {_finite: 'number', _number_or_inf: 'number or .inf', _integer: 'integer', _boolean: 'true/false',
               _text: 'string', _ros_name: 'name', _gain: 'number, list or matrix'}
_AFTER_NAMES = {_nonzero: 'non-zero', _distinct: 'distinct'}


def _type_name(tp) -> str:
    import typing
    from annotated_types import BaseMetadata
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Annotated:
        names = [getattr(m.func, 'type_name', None) or _TYPE_NAMES.get(m.func) for m in args[1:]
                 if isinstance(m, BeforeValidator)]
        after = [_AFTER_NAMES[m.func] for m in args[1:] if isinstance(m, AfterValidator) and m.func in _AFTER_NAMES]
        bounds = _bounds([m for m in args[1:] if isinstance(m, BaseMetadata)] +
                         [x for m in args[1:] if hasattr(m, 'metadata') for x in m.metadata])
        base = next((n for n in names if n), None) or _type_name(args[0])
        return ' '.join([*after, base] + ([f'({bounds})'] if bounds else []))
    if origin is Literal:
        return ' \\| '.join(f'`{str(a).lower() if isinstance(a, bool) else a}`' for a in args)
    if origin in (Union, getattr(__import__('types'), 'UnionType')):
        return ' or '.join(_type_name(a) for a in args if a is not type(None))
    if origin in (list, tuple):
        items = [a for a in args if a is not Ellipsis]
        if len(items) > 1 and len(set(map(str, items))) == 1:
            return f'{len(items)} × {_type_name(items[0])}'
        return f'list of {_type_name(items[0])}' if items else 'list'
    if origin is dict:
        return f'map {_type_name(args[0])} → {_type_name(args[1])}'
    if isinstance(tp, type) and issubclass(tp, Section):
        return f'[{tp.__name__}](#{tp.__name__.lower()})'
    return {float: 'number', int: 'integer', bool: 'true/false', str: 'string'}.get(tp, str(tp))


def _bounds(metadata) -> str:
    signs = {'gt': '>', 'ge': '>=', 'lt': '<', 'le': '<='}
    return ', '.join(f'{signs[k]} {getattr(m, k):g}' for m in metadata for k in signs
                     if getattr(m, k, None) is not None)


def _default(field) -> str:
    from pydantic_core import PydanticUndefined
    v = field.default
    if v is PydanticUndefined:
        return '**required**'
    if v is None:
        return '—'
    if isinstance(v, Section):
        return 'see section'
    if isinstance(v, bool):
        return f'`{str(v).lower()}`'
    if isinstance(v, float) and math.isinf(v):
        return '`.inf`'
    if isinstance(v, tuple):
        return f'`{list(v)}`'
    if isinstance(v, str):
        return f'`{v}`' if v else "`''`"
    return f'`{v!r}`'


def _sections(model: type[Section], seen: list) -> list:
    """``model`` and every section class below it, depth first, each once."""
    import typing
    if model in seen:
        return seen
    seen.append(model)

    def walk(tp):
        if isinstance(tp, type) and issubclass(tp, Section):
            _sections(tp, seen)
        for a in typing.get_args(tp):
            walk(a)
    for field in model.model_fields.values():
        walk(field.annotation)
    return seen


def reference_markdown() -> str:
    """``docs/scenario-reference.md``: every section and key of the model (``coop-teleop scenario-reference``)."""
    out = ['# Scenario reference', '',
           'Generated from `coop_teleop_description/scenario_model.py` by `coop-teleop scenario-reference`;',
           'do not edit (a test fails when this page and the model differ). How a scenario is loaded and',
           'validated: [configuration.md](configuration.md). Units are SI; "—" means "not set" (the row says',
           'what is used then).', '']
    seen: list = []
    for kind, model in SCENARIO_MODELS.items():
        _sections(model, seen)
    out += ['Kinds: ' + ', '.join(f'[`{k}`](#{m.__name__.lower()})' for k, m in SCENARIO_MODELS.items()), '']
    for model in seen:
        out += [f'## {model.__name__}', '', ' '.join((model.__doc__ or '').split()), '',
                '| key | type | unit | default | description |', '| --- | --- | --- | --- | --- |']
        for name, field in model.model_fields.items():
            unit = (field.json_schema_extra or {}).get('unit', '') if isinstance(field.json_schema_extra, dict) else ''
            bounds = _bounds(field.metadata)
            tp = _type_name(field.annotation) + (f' ({bounds})' if bounds else '')
            out.append(f'| `{name}` | {tp} | {unit} | {_default(field)} | {field.description or ""} |')
        out.append('')
    return '\n'.join(out)
