#!/usr/bin/env python3
"""A Robot Raconteur test robot: position-controlled arms with a first-order servo at 500 Hz.

Stands in for the real robot behind the hardware bridge (coop_teleop_hardware.rr_bridge_node)
in tests, the bridge benchmark and the documentation's example. It listens on the loopback
interface only (127.0.0.1, TCP; no discovery announcements, no local transport) and
emulates, per arm:

* the robot's own position loop, a first-order servo q' = (q_ref - q) / T run at
  ``--rate`` Hz (500 Hz like the Motoman HSC of thesis appendix D.2) in a thread;
* two service objects on the same state, so both client styles of the bridge can be tested:

  - ``<arm>``: the Motoman HSC style of appendix D.2, type
    ``experimental.coop_teleop_hsc.HscArm``: the properties ``ActualRobotJointAngles``
    (read: q) and ``DesiredRobotJointAngles`` (write: q_ref);
  - ``<arm>_robot``: the standard ``com.robotraconteur.robotics.robot.Robot`` type of
    robotraconteurcompanion, with the ``robot_state`` wire (joint_position,
    joint_velocity, joint_position_command) and the ``position_command`` wire
    (RobotJointCommand), in command mode ``position_command``. Only the members the
    bridge uses are implemented; the others raise.

With ``--ft NAME=fx,fy,fz`` the arm also gets ``<arm>_ft``, a
``com.robotraconteur.sensor.WrenchSensor`` whose ``wrench_sensor_value`` wire reports
that constant force (N, world axes), to test the bridge's ``service`` force source.

Arms are given as ``NAME=ROBOT[:q1,q2,...]`` (ROBOT a file of config/robots; q the
initial joint angles, default zeros). ``--state-file`` keeps the joint angles across a
restart (written on exit and every 0.1 s, read on start): a real robot does not move
when its driver restarts, and the tests stop and restart this service to check that
the bridge resumes without a jump.

Example::

    python -m coop_teleop_hardware.rr_test_robot --port 62222 \
        right=planar3:1.155536,1.537379,0.448678 left=planar3:1.986057,-1.537379,-0.448678
    # url of the right arm (Motoman style): rr+tcp://127.0.0.1:62222?service=right
    # the same arm as a standard robot:      rr+tcp://127.0.0.1:62222?service=right_robot
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

HSC_ROBDEF = """\
service experimental.coop_teleop_hsc

stdver 0.10

object HscArm
    property double[] ActualRobotJointAngles [readonly]
    property double[] DesiredRobotJointAngles
    property double ServoTimeConstant [readonly]
end
"""
ROBOT_TYPE = 'com.robotraconteur.robotics.robot.Robot'
POSITION_COMMAND_MODE = 3          # RobotCommandMode.position_command


def joint_count(robot: str) -> int:
    """Number of joints of a robot file of config/robots (ROS-free loader)."""
    from coop_teleop_description import load_arm
    return load_arm(robot).n


class ServoArm:
    """One position-controlled arm: q' = (q_ref - q)/T, integrated exactly over each servo period
    (the wall time since the last one, so a late cycle on a loaded machine does not slow the servo)."""

    def __init__(self, name: str, n: int, q0, time_constant_s: float, max_velocity: float = 2.0) -> None:
        self.name, self.n = name, n
        self.q = np.array(q0, dtype=float)
        self.q_ref = self.q.copy()
        self.dq = np.zeros(n)
        self.T = float(time_constant_s)
        self.max_velocity = float(max_velocity)
        self.lock = threading.Lock()
        self.writes = 0
        self.rejected = 0

    def set_reference(self, q_ref) -> None:
        a = np.asarray(q_ref, dtype=float).ravel()
        if a.shape != (self.n,) or not np.all(np.isfinite(a)):
            self.rejected += 1
            raise ValueError(f'{self.name}: reference must be {self.n} finite joint angles, got {a.shape}')
        with self.lock:
            self.q_ref = a.copy()
            self.writes += 1

    def step(self, dt: float) -> None:
        with self.lock:
            # exact ZOH solution of the first-order servo, joint speed limited like a real drive
            q_new = self.q_ref + (self.q - self.q_ref) * np.exp(-dt / self.T)
            step = np.clip(q_new - self.q, -self.max_velocity * dt, self.max_velocity * dt)
            self.dq = step / dt
            self.q = self.q + step

    def snapshot(self):
        with self.lock:
            return self.q.copy(), self.dq.copy(), self.q_ref.copy()


class HscArmObject:
    """The Motoman-style service object (appendix D.2)."""

    def __init__(self, arm: ServoArm) -> None:
        self._arm = arm

    @property
    def ActualRobotJointAngles(self):
        return self._arm.snapshot()[0]

    @property
    def DesiredRobotJointAngles(self):
        return self._arm.snapshot()[2]

    @DesiredRobotJointAngles.setter
    def DesiredRobotJointAngles(self, value):
        self._arm.set_reference(value)

    @property
    def ServoTimeConstant(self):
        return float(self._arm.T)


class StdRobotObject:
    """The members of com.robotraconteur.robotics.robot.Robot the bridge uses."""

    def __init__(self, arm: ServoArm, node) -> None:
        self._arm = arm
        self._node = node
        self._seqno = 0
        self._mode = POSITION_COMMAND_MODE
        self.robot_state = None            # set to the wire server by Robot Raconteur
        self.position_command = None
        self._broadcaster = None
        self._receiver = None
        self._last_command_seqno = -1
        self._state = None

    def RRServiceObjectInit(self, context, service_path):
        import RobotRaconteur as RR
        self._broadcaster = RR.WireBroadcaster(self.robot_state)
        self._receiver = RR.WireUnicastReceiver(self.position_command)
        self._receiver.InValueChanged += self._on_command

    @property
    def command_mode(self):
        return self._mode

    @command_mode.setter
    def command_mode(self, value):
        self._mode = int(value)

    def _on_command(self, value, ts, ep):
        if self._mode != POSITION_COMMAND_MODE or value is None:
            return
        if int(value.seqno) <= self._last_command_seqno:
            return
        self._last_command_seqno = int(value.seqno)
        try:
            self._arm.set_reference(value.command)
        except ValueError:
            pass

    def publish(self) -> None:
        if self._broadcaster is None or self._broadcaster.ActiveWireConnectionCount == 0:
            return
        q, dq, q_ref = self._arm.snapshot()
        s = self._state
        if s is None:                          # one structure, reused every cycle
            s = self._state = self._node.NewStructure('com.robotraconteur.robotics.robot.RobotState')
        self._seqno += 1
        s.seqno = self._seqno
        s.command_mode = self._mode
        s.joint_position = q
        s.joint_velocity = dq
        s.joint_effort = np.zeros(self._arm.n)
        s.joint_position_command = q_ref
        s.joint_velocity_command = np.zeros(self._arm.n)
        s.trajectory_running = False
        self._broadcaster.OutValue = s


class WrenchSensorObject:
    """The wrench_sensor_value wire of com.robotraconteur.sensor.WrenchSensor, a constant force."""

    def __init__(self, node, force) -> None:
        self._node = node
        self.wrench_sensor_value = None            # set to the wire server by Robot Raconteur
        self._broadcaster = None
        self._value = np.zeros((1,), dtype=node.GetNamedArrayDType('com.robotraconteur.geometry.Wrench'))
        for axis, f in zip('xyz', force):
            self._value[0]['force'][axis] = float(f)

    def RRServiceObjectInit(self, context, service_path):
        import RobotRaconteur as RR
        self._broadcaster = RR.WireBroadcaster(self.wrench_sensor_value)

    def publish(self) -> None:
        if self._broadcaster is not None and self._broadcaster.ActiveWireConnectionCount:
            self._broadcaster.OutValue = self._value


def parse_arm(text: str):
    if '=' not in text:
        raise SystemExit(f'arm {text!r} must look like NAME=ROBOT[:q1,q2,...]')
    name, rest = text.split('=', 1)
    robot, _, qs = rest.partition(':')
    n = joint_count(robot)
    q0 = [float(x) for x in qs.split(',')] if qs else [0.0] * n
    if len(q0) != n:
        raise SystemExit(f'arm {name}: {robot} has {n} joints, got {len(q0)} initial angles')
    return name, n, q0


def _parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('arms', nargs='+', help='NAME=ROBOT[:q1,q2,...], e.g. right=planar3:1.16,1.54,0.45')
    ap.add_argument('--port', type=int, default=62222, help='TCP port on 127.0.0.1 (default 62222)')
    ap.add_argument('--rate', type=float, default=500.0, help='servo loop rate [Hz] (default 500)')
    ap.add_argument('--time-constant', type=float, default=0.02, help='servo time constant T [s] (default 0.02)')
    ap.add_argument('--state-file', default='', help='keep joint angles across restarts in this JSON file')
    ap.add_argument('--node-name', default='coop_teleop_test_robot')
    ap.add_argument('--ft', action='append', default=[], metavar='NAME=fx,fy,fz',
                    help='serve <NAME>_ft, a WrenchSensor reporting this constant force')
    ap.add_argument('--bind-retry-s', type=float, default=20.0,
                    help='keep trying to listen this long if the port is still held (default 20 s)')
    args = ap.parse_args(argv)
    if not 0 < args.rate <= 5000 or not args.time_constant > 0:
        raise SystemExit('rate must be in (0, 5000] Hz and the time constant > 0')
    return args


def _register_services(node, arms: dict, ft_specs: list[str]) -> list:
    """Every arm as an HSC service and a standard robot; the --ft wrench sensors. Returns the
    objects whose wires the servo loop publishes."""
    node.RegisterServiceType(HSC_ROBDEF)
    from RobotRaconteurCompanion import RegisterStdRobDefServiceTypes
    RegisterStdRobDefServiceTypes(node)
    std_objects = []
    for name, arm in arms.items():
        node.RegisterService(name, 'experimental.coop_teleop_hsc.HscArm', HscArmObject(arm))
        obj = StdRobotObject(arm, node)
        node.RegisterService(f'{name}_robot', ROBOT_TYPE, obj)
        std_objects.append(obj)
    for spec in ft_specs:
        name, _, values = spec.partition('=')
        force = [float(x) for x in values.split(',')]
        if name not in arms or len(force) != 3:
            raise SystemExit(f'--ft {spec!r}: must be NAME=fx,fy,fz for one of the arms {sorted(arms)}')
        ft = WrenchSensorObject(node, force)
        node.RegisterService(f'{name}_ft', 'com.robotraconteur.sensor.WrenchSensor', ft)
        std_objects.append(ft)
    return std_objects


def _listen(node, port: int, retry_s: float) -> None:
    """Listen on 127.0.0.1:port, retrying while the port is still held (TIME_WAIT of a previous run).
    Called once every service exists: a client connecting earlier would wait for its connect timeout."""
    import RobotRaconteur as RR
    tcp = RR.TcpTransport()
    deadline = time.monotonic() + retry_s
    while True:
        try:
            tcp.StartServer(port, True)         # localhost_only: listens on 127.0.0.1 / ::1 only
            break
        except Exception as exc:                # noqa: BLE001 - port still held
            if time.monotonic() > deadline:
                raise SystemExit(f'rr_test_robot: cannot listen on 127.0.0.1:{port}: {exc}')
            time.sleep(0.25)
    node.RegisterTransport(tcp)


class _StateFile:
    """The joint angles of every arm, kept across restarts in a JSON file (nothing without a path)."""

    def __init__(self, path: str) -> None:
        self.path = path

    def load(self) -> dict:
        return json.loads(Path(self.path).read_text()) if self.path and os.path.exists(self.path) else {}

    def save(self, arms: dict) -> None:
        if self.path:
            tmp = self.path + '.tmp'
            Path(tmp).write_text(json.dumps({k: a.snapshot()[0].tolist() for k, a in arms.items()}))
            os.replace(tmp, self.path)


def _servo_loop(arms: dict, std_objects: list, rate: float, state: _StateFile, stop: threading.Event) -> None:
    """Step every servo on the time that really passed, publish the wires, save the state at 10 Hz."""
    period = 1.0 / rate
    next_t = last = time.perf_counter()
    last_save = 0.0
    while not stop.is_set():
        now = time.perf_counter()
        dt = min(max(now - last, 1e-6), 0.05)
        last = now
        for arm in arms.values():
            arm.step(dt)
        for obj in std_objects:
            obj.publish()
        now = time.perf_counter()
        if now - last_save > 0.1:
            state.save(arms)
            last_save = now
        next_t += period
        delay = next_t - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        elif delay < -10 * period:
            next_t = time.perf_counter()        # fell far behind: do not try to catch up


def main(argv=None) -> int:
    args = _parse_args(argv)
    state = _StateFile(args.state_file)
    saved = state.load()
    arms = {}
    for name, n, q0 in (parse_arm(a) for a in args.arms):
        q = saved.get(name, q0)
        arms[name] = ServoArm(name, n, q if len(q) == n else q0, args.time_constant)

    import RobotRaconteur as RR
    node = RR.RobotRaconteurNode.s
    node.SetLogLevelFromString('ERROR') if hasattr(node, 'SetLogLevelFromString') else None
    node.SetNodeName(args.node_name)
    std_objects = _register_services(node, arms, args.ft)
    _listen(node, args.port, args.bind_retry_s)

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    thread = threading.Thread(target=_servo_loop, args=(arms, std_objects, args.rate, state, stop), daemon=True)
    thread.start()
    print(f'rr_test_robot: listening on 127.0.0.1:{args.port}, services '
          + ', '.join(f'{a} and {a}_robot' for a in arms), flush=True)
    while not stop.is_set():
        stop.wait(0.2)
    thread.join(timeout=1.0)
    state.save(arms)
    # close the services first so the clients drop their connections (and the TIME_WAIT stays on
    # their side, not on this port), then shut the node down
    for name in arms:
        for service in (name, f'{name}_robot', f'{name}_ft'):
            try:
                node.CloseService(service)
            except Exception:                   # noqa: BLE001
                pass
    time.sleep(0.3)
    node.Shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
