"""The Robot Raconteur hardware bridge, ROS-free: configuration, reference shaping, RR clients, faults.

The bridge takes the place of the plant node for position-controlled arms
(thesis appendix D.2: the Motoman HSC takes joint-angle references and tracks
them with its own 500 Hz position loop). This module holds everything but the
ROS side (``rr_bridge_node``):

* :class:`BridgeConfig`: the scenario's ``hardware`` section, checked
  (:class:`~coop_teleop_description.scenario.ScenarioError` names the key);
* :class:`ReferenceShaper`: turns the approved position commands that arrive
  at the ROS control rate (100-200 Hz) into a reference for every cycle of the
  500 Hz loop: q_ref + qdot_est (t - t_ref), the extrapolation capped at
  ``extrapolate_max_s``, and the written reference rate-limited to
  ``max_reference_speed`` so it never jumps (not at start, not on a
  reconnection, not on a bad command);
* two client styles behind one interface (:class:`HscArmClient` for the
  Motoman-style ``ActualRobotJointAngles`` / ``DesiredRobotJointAngles``
  properties, :class:`StdRobotClient` for the standard
  ``com.robotraconteur.robotics.robot.Robot`` with its ``robot_state`` and
  ``position_command`` wires), and :class:`WrenchSensorClient` for a
  ``com.robotraconteur.sensor.WrenchSensor`` force source;
* :class:`RRBridge`: the 500 Hz loop thread (reads, writes, timing
  statistics: achieved rate, period jitter p50/p99, missed cycles) and the
  connection handling: a lost service is reported, the arm's last reference
  is held by the robot's own loop (the bridge writes nothing), the bridge
  retries with exponential back-off in a worker thread, and on reconnection
  the written reference starts from the measured q, so nothing jumps;
* :func:`deformation_forces`: the contact force of thesis 4.2.2, (4.30),
  computed from the end-effector positions alone.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from coop_teleop_description.scenario import ScenarioError, section

HARDWARE_KEYS = {'rate_hz', 'connect_timeout_s', 'stale_timeout_s', 'retry', 'max_reference_speed',
                 'extrapolate_max_s', 'servo', 'force', 'arms', 'velocity_filter_hz'}
RETRY_KEYS = {'initial_s', 'max_s', 'factor'}
SERVO_KEYS = {'stiffness', 'time_constant_s'}
FORCE_KEYS = {'source', 'stiffness', 'length_m', 'noise_std_N'}
ARM_KEYS = {'url', 'style', 'force_url', 'force_sign'}
STYLES = ('hsc', 'robot')
FORCE_SOURCES = ('deformation', 'service')
POSITION_COMMAND_MODE = 3             # com.robotraconteur.robotics.robot.RobotCommandMode.position_command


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
    """The scenario's ``hardware`` section (see the README section "Hardware")."""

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


# ---------------------------------------------------------------------------- contact force (4.30)
def deformation_forces(positions: dict, normals: dict, length_m: float, stiffness: float) -> dict:
    """Contact forces from the end-effector positions alone, thesis 4.2.2, (4.30).

    (4.30): delta = |p_c,x - p_R,x| - L/2 with p_c,x = (p_R,x + p_L,x)/2, for two
    end-effectors holding an object of length L along x. Written with each arm's
    grasp normal d_i (end-effector -> object, unit) and the centre p_c = mean p_i,
    the compression seen by arm i is c = L/2 - (p_c - p_i) . d_i, which for the
    two facing arms of 4.2.2 is -delta of (4.30) (the same for both arms). The
    returned f_i = k max(c, 0) d_i is the force the end-effector exerts ON the
    object (the plant's convention, (3.4)); a released contact gives zero.
    """
    names = list(positions)
    p = {a: np.asarray(positions[a], dtype=float) for a in names}
    centre = np.mean([p[a] for a in names], axis=0)
    out = {}
    for a in names:
        d = np.asarray(normals[a], dtype=float)
        d = d / np.linalg.norm(d)
        compression = 0.5 * length_m - float((centre - p[a]) @ d)
        out[a] = stiffness * max(compression, 0.0) * d
    return out


def object_length_from_poses(positions: dict, normals: dict, squeeze_N: float, stiffness: float) -> float:
    """L of (4.30) such that the initial poses squeeze the object with ``squeeze_N``."""
    names = list(positions)
    centre = np.mean([np.asarray(positions[a], float) for a in names], axis=0)
    a = names[0]
    d = np.asarray(normals[a], float) / np.linalg.norm(normals[a])
    half = float((centre - np.asarray(positions[a], float)) @ d)
    return 2.0 * (half + squeeze_N / stiffness)


# ---------------------------------------------------------------------------- reference shaping
class ReferenceShaper:
    """The joint reference written in every cycle of the fast loop, from the slower approved commands.

    target(t) = q_cmd + qdot_est min(t - t_cmd, extrapolate_max_s), with qdot_est the
    finite difference of the last two commands (over their arrival times, at least
    ``min_interval_s`` apart); the written reference moves towards the target by at
    most ``max_speed`` dt per cycle. :meth:`restart` (connection, reconnection) sets
    the written reference to the measured q and drops the velocity estimate.
    """

    def __init__(self, n: int, max_speed: float, extrapolate_max_s: float, min_interval_s: float = 1e-3) -> None:
        self.n = n
        self.max_speed = float(max_speed)
        self.horizon = float(extrapolate_max_s)
        self.min_interval = float(min_interval_s)
        self.out: np.ndarray | None = None
        self.cmd: np.ndarray | None = None
        self.cmd_t = 0.0
        self.velocity = np.zeros(n)
        self.rejected = 0

    def command(self, q_ref, t: float) -> None:
        q = np.asarray(q_ref, dtype=float).ravel()
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            self.rejected += 1
            raise ValueError(f'position command must be {self.n} finite joint angles, got {q.tolist()}')
        if self.cmd is not None and t - self.cmd_t >= self.min_interval:
            self.velocity = (q - self.cmd) / (t - self.cmd_t)
        elif self.cmd is None:
            self.velocity = np.zeros(self.n)
        self.cmd, self.cmd_t = q.copy(), float(t)

    def restart(self, q_measured) -> None:
        self.out = np.asarray(q_measured, dtype=float).copy()
        self.velocity = np.zeros(self.n)
        self.cmd = None

    def target(self, t: float) -> np.ndarray | None:
        if self.cmd is None:
            return None
        return self.cmd + self.velocity * min(max(t - self.cmd_t, 0.0), self.horizon)

    def next(self, t: float, dt: float) -> np.ndarray | None:
        """The reference to write now (None before the first restart)."""
        if self.out is None:
            return None
        target = self.target(t)
        if target is not None:
            step = np.clip(target - self.out, -self.max_speed * dt, self.max_speed * dt)
            self.out = self.out + step
        return self.out.copy()


# ---------------------------------------------------------------------------- RR clients
class ServiceLost(RuntimeError):
    """The Robot Raconteur service of an arm (or its force sensor) is not reachable."""


class HscArmClient:
    """Motoman HSC style (appendix D.2): properties ActualRobotJointAngles and DesiredRobotJointAngles.

    Reads and writes are asynchronous (one of each in flight), so a slow round
    trip never stalls the fast loop; the newest reply is the reading.
    """

    style = 'hsc'

    def __init__(self, node, url: str, timeout_s: float) -> None:
        self.node = node
        self.timeout = float(timeout_s)
        self.obj = node.ConnectService(url)
        self.q = np.asarray(self.obj.ActualRobotJointAngles, dtype=float)
        self.q_time = time.monotonic()
        self.dq = None
        self.error: Exception | None = None
        self._reading = False
        self._writing = False
        self.write_overruns = 0
        self.writes = 0

    def _on_read(self, value, err):
        self._reading = False
        if err is not None:
            self.error = err
            return
        self.q = np.asarray(value, dtype=float)
        self.q_time = time.monotonic()

    def _on_write(self, err):
        self._writing = False
        if err is not None:
            self.error = err
        else:
            self.writes += 1

    def poll(self) -> None:
        if self.error is not None:
            raise ServiceLost(str(self.error))
        if not self._reading:
            self._reading = True
            try:
                self.obj.async_get_ActualRobotJointAngles(self._on_read, self.timeout)
            except Exception as exc:                   # noqa: BLE001 - any RR error means the link is gone
                self._reading = False
                raise ServiceLost(str(exc)) from exc

    def write(self, q_ref: np.ndarray) -> None:
        if self._writing:
            self.write_overruns += 1                   # the previous write is still in flight: skip this one
            return
        self._writing = True
        try:
            self.obj.async_set_DesiredRobotJointAngles(np.asarray(q_ref, dtype=float), self._on_write, self.timeout)
        except Exception as exc:                       # noqa: BLE001
            self._writing = False
            raise ServiceLost(str(exc)) from exc

    def close(self) -> None:
        try:
            self.node.DisconnectService(self.obj)
        except Exception:                              # noqa: BLE001 - already gone
            pass


class StdRobotClient:
    """com.robotraconteur.robotics.robot.Robot: robot_state wire in, position_command wire out."""

    style = 'robot'

    def __init__(self, node, url: str, timeout_s: float) -> None:
        self.node = node
        self.obj = node.ConnectService(url)
        try:
            if int(self.obj.command_mode) != POSITION_COMMAND_MODE:
                self.obj.command_mode = 0                      # halt first, as the standard drivers require
                self.obj.command_mode = POSITION_COMMAND_MODE
        except Exception as exc:                               # noqa: BLE001
            self.close()
            raise ServiceLost(f'cannot enter position_command mode: {exc}') from exc
        self.state = self.obj.robot_state.Connect()
        self.cmd_wire = self.obj.position_command.Connect()
        deadline = time.monotonic() + timeout_s
        state = None
        while state is None and time.monotonic() < deadline:
            ok, state, _ = self.state.TryGetInValue()
            if not ok:
                state = None
                time.sleep(0.005)
        if state is None:
            self.close()
            raise ServiceLost('no robot_state within the connect timeout')
        self._seqno_seen = int(state.seqno)
        self.q = np.asarray(state.joint_position, dtype=float)
        self.dq = np.asarray(state.joint_velocity, dtype=float)
        self.q_time = time.monotonic()
        self.seqno = 0
        self.writes = 0
        self.write_overruns = 0
        self.error = None
        self._cmd = None

    def poll(self) -> None:
        try:
            ok, state, _ = self.state.TryGetInValue()
        except Exception as exc:                               # noqa: BLE001
            raise ServiceLost(str(exc)) from exc
        if ok and int(state.seqno) != self._seqno_seen:
            self._seqno_seen = int(state.seqno)
            self.q = np.asarray(state.joint_position, dtype=float)
            self.dq = np.asarray(state.joint_velocity, dtype=float)
            self.q_time = time.monotonic()

    def write(self, q_ref: np.ndarray) -> None:
        cmd = self._cmd
        if cmd is None:                                        # one structure, reused every cycle
            cmd = self._cmd = self.node.NewStructure('com.robotraconteur.robotics.robot.RobotJointCommand',
                                                     self.obj)
        self.seqno += 1
        cmd.seqno = self.seqno
        cmd.state_seqno = self._seqno_seen
        cmd.command = np.asarray(q_ref, dtype=float)
        cmd.units = np.zeros(0, dtype=np.uint8)
        try:
            self.cmd_wire.OutValue = cmd
        except Exception as exc:                               # noqa: BLE001
            raise ServiceLost(str(exc)) from exc
        self.writes += 1

    def close(self) -> None:
        try:
            self.node.DisconnectService(self.obj)
        except Exception:                                      # noqa: BLE001
            pass


class WrenchSensorClient:
    """com.robotraconteur.sensor.WrenchSensor: the wrench_sensor_value wire (force in world axes)."""

    def __init__(self, node, url: str, timeout_s: float) -> None:
        self.node = node
        self.obj = node.ConnectService(url)
        self.wire = self.obj.wrench_sensor_value.Connect()
        self.force = None                                      # until the first reading
        self.time = time.monotonic()

    def poll(self) -> None:
        try:
            ok, w, _ = self.wire.TryGetInValue()
        except Exception as exc:                               # noqa: BLE001
            raise ServiceLost(str(exc)) from exc
        if ok:
            w = np.asarray(w).ravel()
            if w.dtype.names:                                  # the Wrench namedarray: (torque xyz, force xyz)
                f = w[0]['force']
                force = np.array([f['x'], f['y'], f['z']], dtype=float)
            else:                                              # a plain [tx ty tz fx fy fz]
                force = np.asarray(w[3:6], dtype=float)
            if np.all(np.isfinite(force)):
                self.force = force
                self.time = time.monotonic()

    def close(self) -> None:
        try:
            self.node.DisconnectService(self.obj)
        except Exception:                                      # noqa: BLE001
            pass


CLIENTS = {'hsc': HscArmClient, 'robot': StdRobotClient}


# ---------------------------------------------------------------------------- the bridge
@dataclass
class ArmReading:
    q: np.ndarray
    dq: np.ndarray
    time: float                 # monotonic time of the reading
    connected: bool
    force: np.ndarray | None = None


@dataclass
class ArmLink:
    name: str
    n: int
    cfg: ArmLinkConfig
    shaper: ReferenceShaper
    client: object = None
    force_client: object = None
    connected: bool = False
    connecting: bool = False
    retry_at: float = 0.0
    backoff: float = 0.0
    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    q_time: float = 0.0
    force: np.ndarray | None = None
    disconnects: int = 0
    reconnects: int = 0
    attempts: int = 0
    last_error: str = ''
    outage_started: float | None = None
    outages: list = field(default_factory=list)     # durations [s]
    written: list = field(default_factory=list)     # (t, q_ref, q) of recent cycles (record_written > 0)
    last_ref: np.ndarray | None = None               # the last reference written
    q_before_outage: np.ndarray | None = None
    max_ref_step: float = 0.0                        # max |change| of the written reference between cycles [rad]
    resume_steps: list = field(default_factory=list)  # per reconnection: max |first reference - last one before|
    resume_q_jumps: list = field(default_factory=list)  # per reconnection: max |q now - q before the outage|
    restarted: bool = False
    failure_reported: bool = False                  # a failed connection attempt was logged in this outage
    writes_done: int = 0                             # completed writes of earlier connections
    overruns_done: int = 0


class RRBridge:
    """The fast loop and the connections of every arm. Thread-safe: the ROS node calls
    :meth:`command` and :meth:`snapshot` from its executor; the loop runs in its own thread.

    ``log(level, text)`` receives the connection reports (once per outage, not per cycle).
    """

    def __init__(self, cfg: BridgeConfig, arms: list[tuple[str, int]], log=None, record_written: int = 0) -> None:
        import RobotRaconteur as RR
        from RobotRaconteurCompanion import RegisterStdRobDefServiceTypes
        self.cfg = cfg
        self.period = 1.0 / cfg.rate_hz
        self.log = log or (lambda level, text: None)
        self._node = RR.RobotRaconteurNode()
        self._node.Init()
        self._setup = RR.ClientNodeSetup(node=self._node, argv=[])
        self._node._SetRequestTimeout(int(max(cfg.connect_timeout_s, 0.5) * 1000))   # ms
        try:                # TCP connect timeout (default 5 s; whole seconds): a retry must not hang longer
            self._setup.tcp_transport.DefaultConnectTimeout = max(1, int(round(cfg.connect_timeout_s)))
        except Exception:                                      # noqa: BLE001 - keep the default
            pass
        RegisterStdRobDefServiceTypes(self._node)
        self.links = {a: ArmLink(a, n, cfg.arms[a], ReferenceShaper(n, cfg.max_reference_speed,
                                                                    cfg.extrapolate_max_s))
                      for a, n in arms}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._record = int(record_written)
        self._periods = deque(maxlen=200_000)
        self.cycles = 0
        self.missed_cycles = 0
        self.loop_errors = 0
        self._t0 = None
        self._t_last = None

    # ------------------------------------------------------------------ public
    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name='rr_bridge_loop', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for link in self.links.values():
            for c in (link.client, link.force_client):
                if c is not None:
                    c.close()
        try:
            self._node.Shutdown()
        except Exception:                                      # noqa: BLE001
            pass

    def command(self, arm: str, q_ref, t: float | None = None) -> None:
        """An approved position command for ``arm`` (ValueError if malformed: it is not used)."""
        link = self.links[arm]
        with self._lock:
            link.shaper.command(q_ref, time.monotonic() if t is None else t)

    def snapshot(self) -> dict:
        """ArmReading per arm (copies)."""
        out = {}
        with self._lock:
            for a, link in self.links.items():
                if link.q is None:
                    out[a] = ArmReading(np.zeros(link.n), np.zeros(link.n), 0.0, False)
                else:
                    out[a] = ArmReading(link.q.copy(), link.dq.copy(), link.q_time, link.connected,
                                        None if link.force is None else link.force.copy())
        return out

    @property
    def all_connected(self) -> bool:
        return all(link.connected for link in self.links.values())

    def stats(self) -> dict:
        p = np.array(self._periods) if self._periods else np.zeros(1)
        jitter = np.abs(p - self.period)
        elapsed = (self._t_last - self._t0) if self._t0 is not None and self._t_last is not None else 0.0
        out = {'rate_hz_nominal': self.cfg.rate_hz,
               'rate_hz_achieved': (self.cycles - 1) / elapsed if elapsed > 0 else 0.0,
               'cycles': self.cycles, 'missed_cycles': self.missed_cycles, 'loop_errors': self.loop_errors,
               'period_ms_p50': float(np.percentile(p, 50) * 1e3), 'period_ms_p99': float(np.percentile(p, 99) * 1e3),
               'jitter_ms_p50': float(np.percentile(jitter, 50) * 1e3),
               'jitter_ms_p99': float(np.percentile(jitter, 99) * 1e3), 'arms': {}}
        for a, link in self.links.items():
            c = link.client
            out['arms'][a] = {'connected': link.connected, 'connecting': link.connecting,
                              'disconnects': link.disconnects,
                              'reconnects': link.reconnects, 'connect_attempts': link.attempts,
                              'outages_s': [round(x, 3) for x in link.outages],
                              'writes': link.writes_done + getattr(c, 'writes', 0),
                              'write_overruns': link.overruns_done + getattr(c, 'write_overruns', 0),
                              'rejected_commands': link.shaper.rejected,
                              'max_reference_step_rad': link.max_ref_step,
                              'resume_step_rad': [float(x) for x in link.resume_steps],
                              'resume_q_jump_rad': [float(x) for x in link.resume_q_jumps],
                              'last_error': link.last_error}
        return out

    # ------------------------------------------------------------------ connections
    def _connect_worker(self, link: ArmLink) -> None:
        link.attempts += 1
        client = force_client = None
        try:
            client = CLIENTS[link.cfg.style](self._node, link.cfg.url, self.cfg.connect_timeout_s)
            q = np.asarray(client.q, dtype=float)
            if q.shape != (link.n,) or not np.all(np.isfinite(q)):
                raise ServiceLost(f'service reports {q.shape} joint angles, expected {link.n} finite values')
            if self.cfg.force_source == 'service':
                force_client = WrenchSensorClient(self._node, link.cfg.force_url, self.cfg.connect_timeout_s)
            client.write(q)                       # hold where the arm is: the first reference is the measured q
        except Exception as exc:                  # noqa: BLE001 - any failure: back off and retry
            for c in (client, force_client):
                if c is not None:
                    c.close()
            with self._lock:
                link.connecting = False
                link.backoff = min(max(link.backoff * self.cfg.retry_factor, self.cfg.retry_initial_s),
                                   self.cfg.retry_max_s)
                link.retry_at = time.monotonic() + link.backoff
                first = not link.failure_reported
                link.failure_reported = True
                link.last_error = str(exc)
            if first:
                self.log('warn', f'{link.name}: cannot connect to {link.cfg.url} ({exc}); retrying with back-off')
            return
        with self._lock:
            link.client, link.force_client = client, force_client
            link.force = None
            link.q = q.copy()
            link.dq = np.zeros(link.n) if client.dq is None else np.asarray(client.dq, dtype=float)
            link.q_time = time.monotonic()
            link.shaper.restart(q)
            if link.last_ref is not None:
                link.resume_steps.append(float(np.max(np.abs(q - link.last_ref))))
            if link.q_before_outage is not None:
                link.resume_q_jumps.append(float(np.max(np.abs(q - link.q_before_outage))))
            link.restarted = True
            link.connected, link.connecting = True, False
            link.backoff = 0.0
            if link.outage_started is not None:
                link.outages.append(time.monotonic() - link.outage_started)
                link.outage_started = None
                link.reconnects += 1
                self.log('info', f'{link.name}: reconnected to {link.cfg.url} after {link.outages[-1]:.2f} s; '
                                 'the reference restarts from the measured joint angles')
            else:
                self.log('info', f'{link.name}: connected to {link.cfg.url} ({link.cfg.style} style)')
            link.last_error = ''
            link.failure_reported = False

    def _lost(self, link: ArmLink, why: str) -> None:
        with self._lock:
            if not link.connected:
                return
            link.connected = False
            link.disconnects += 1
            link.q_before_outage = None if link.q is None else link.q.copy()
            link.outage_started = time.monotonic()
            link.last_error = why
            link.backoff = self.cfg.retry_initial_s
            link.retry_at = time.monotonic() + link.backoff
            clients = (link.client, link.force_client)
            link.writes_done += getattr(link.client, 'writes', 0)
            link.overruns_done += getattr(link.client, 'write_overruns', 0)
            link.client = link.force_client = None
        self.log('error', f'{link.name}: service {link.cfg.url} lost ({why}); holding the last reference '
                          f'(the robot keeps position), retrying every {self.cfg.retry_initial_s:g}..'
                          f'{self.cfg.retry_max_s:g} s')
        for c in clients:
            if c is not None:
                threading.Thread(target=c.close, daemon=True).start()

    # ------------------------------------------------------------------ the fast loop
    def _cycle(self, now: float) -> None:
        for link in self.links.values():
            if not link.connected:
                if not link.connecting and now >= link.retry_at:
                    link.connecting = True
                    threading.Thread(target=self._connect_worker, args=(link,), daemon=True).start()
                continue
            client = link.client
            try:
                client.poll()
                if link.force_client is not None:
                    link.force_client.poll()
                with self._lock:
                    q = np.asarray(client.q, dtype=float)
                    if client.q_time > link.q_time and q.shape == (link.n,) and np.all(np.isfinite(q)):
                        dt = client.q_time - link.q_time
                        if client.dq is not None:
                            link.dq = np.asarray(client.dq, dtype=float)
                        elif dt > 0:
                            a = 1.0 - math.exp(-2 * math.pi * self.cfg.velocity_filter_hz * dt)
                            link.dq = link.dq + a * ((q - link.q) / dt - link.dq)
                        link.q, link.q_time = q, client.q_time
                    if link.force_client is not None and link.force_client.force is not None:
                        link.force = link.cfg.force_sign * link.force_client.force
                    ref = link.shaper.next(now, self.period)
                if now - link.q_time > self.cfg.stale_timeout_s:
                    raise ServiceLost(f'no joint angles for {now - link.q_time:.2f} s')
                fc = link.force_client
                if fc is not None and link.force is not None and now - fc.time > self.cfg.stale_timeout_s:
                    raise ServiceLost(f'no force reading for {now - fc.time:.2f} s')
                if ref is not None:
                    if link.last_ref is not None and not link.restarted:
                        link.max_ref_step = max(link.max_ref_step, float(np.max(np.abs(ref - link.last_ref))))
                    link.restarted = False
                    link.last_ref = ref
                    client.write(ref)
                    if self._record:
                        link.written.append((now, ref, link.q.copy()))
                        if len(link.written) > self._record:
                            del link.written[:len(link.written) - self._record]
            except ServiceLost as exc:
                self._lost(link, str(exc))

    def _loop(self) -> None:
        period = self.period
        next_t = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if self._t_last is not None:
                self._periods.append(now - self._t_last)
            else:
                self._t0 = now
            self._t_last = now
            self.cycles += 1
            try:
                self._cycle(now)
            except Exception as exc:                           # noqa: BLE001 - never let the loop die
                self.loop_errors += 1
                try:
                    self.log('error', f'bridge loop error: {exc!r}')
                except Exception:                              # noqa: BLE001
                    pass
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                late = int(-delay // period)
                if late:
                    self.missed_cycles += late                 # deadlines skipped, not caught up
                    next_t += late * period
