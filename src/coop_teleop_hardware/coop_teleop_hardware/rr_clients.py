"""The Robot Raconteur clients of the bridge, two arm styles behind one interface and a force sensor.

* :class:`HscArmClient`: the Motoman HSC style of thesis appendix D.2, properties
  ``ActualRobotJointAngles`` / ``DesiredRobotJointAngles``;
* :class:`StdRobotClient`: the standard ``com.robotraconteur.robotics.robot.Robot`` with its
  ``robot_state`` and ``position_command`` wires;
* :class:`WrenchSensorClient`: a ``com.robotraconteur.sensor.WrenchSensor`` force source.

An arm client has ``q``, ``dq`` (None if the service does not report it), ``q_time``
(monotonic time of the newest reading), ``writes``, ``write_overruns``, and ``poll()``,
``write(q_ref)``, ``hold(q)``, ``close()``; every failure of the link raises :class:`ServiceLost`.
"""

from __future__ import annotations

import time

import numpy as np

POSITION_COMMAND_MODE = 3             # com.robotraconteur.robotics.robot.RobotCommandMode.position_command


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

    def hold(self, q: np.ndarray) -> None:
        """Write ``q`` synchronously (after any write still in flight): the last reference the arm gets."""
        end = time.monotonic() + self.timeout
        while self._writing and time.monotonic() < end:
            time.sleep(0.001)
        self.obj.DesiredRobotJointAngles = np.asarray(q, dtype=float)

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

    def hold(self, q: np.ndarray) -> None:
        """Send ``q`` on the command wire, then one request round trip, so it has left before a disconnect."""
        self.write(q)
        int(self.obj.command_mode)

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
