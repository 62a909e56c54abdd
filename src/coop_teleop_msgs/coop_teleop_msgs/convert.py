"""numpy <-> standard-message conversions, with strict checks on the way in.

Every ``*_from_msg`` helper raises :class:`BadMessage` (and nothing else) when a
message is malformed: wrong sizes, non-finite numbers. Nodes catch that one
type, count the rejection and keep the last good value; the maths never sees
a NaN.
"""

from __future__ import annotations

import array

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, UInt8MultiArray


class BadMessage(ValueError):
    """A received message that cannot be used (malformed or non-finite)."""


def _finite(values: np.ndarray, what: str) -> np.ndarray:
    if not np.isfinite(values).all():
        raise BadMessage(f'{what} contains non-finite values')
    return values


# ------------------------------------------------------------------ time
def time_msg(ns: int) -> Time:
    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def clock_msg(ns: int) -> Clock:
    return Clock(clock=time_msg(ns))


# ------------------------------------------------------------------ vectors
def _doubles(values) -> array.array:
    """The value of a float64[] field: the doubles of ``values`` in C order (no Python float each)."""
    return array.array('d', np.asarray(values, dtype=float).tobytes())


def _vec3(v) -> np.ndarray:
    a = np.asarray(v, dtype=float).ravel()
    if a.size > 3:
        raise ValueError(f'expected at most 3 components, got {a.size}')
    out = np.zeros(3)
    out[:a.size] = a
    return out


def _stamped(msg, stamp_ns: int, frame_id: str):
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    return msg


def _set_xyz(target, values) -> None:
    """Write a 3-vector into a Vector3 or Point message field."""
    a = np.asarray(values, dtype=float).ravel()
    target.x, target.y, target.z = (a if a.size == 3 else _vec3(a)).tolist()


def _xyz(source, what: str) -> np.ndarray:
    """A Vector3 or Point field as a finite 3-vector (BadMessage otherwise)."""
    return _finite(np.array([source.x, source.y, source.z], dtype=float), what)


def wrench_msg(force, stamp_ns: int, frame_id: str = 'world', torque=(0.0, 0.0, 0.0)) -> WrenchStamped:
    m = _stamped(WrenchStamped(), stamp_ns, frame_id)
    _set_xyz(m.wrench.force, force)
    _set_xyz(m.wrench.torque, torque)
    return m


def force_from_msg(m: WrenchStamped) -> np.ndarray:
    return _xyz(m.wrench.force, 'wrench force')


def twist_msg(linear, stamp_ns: int, frame_id: str = 'world') -> TwistStamped:
    m = _stamped(TwistStamped(), stamp_ns, frame_id)
    _set_xyz(m.twist.linear, linear)
    return m


def linear_from_twist(m: TwistStamped) -> np.ndarray:
    return _xyz(m.twist.linear, 'twist linear velocity')


def pose_msg(position, stamp_ns: int, frame_id: str = 'world') -> PoseStamped:
    m = _stamped(PoseStamped(), stamp_ns, frame_id)
    _set_xyz(m.pose.position, position)
    m.pose.orientation.w = 1.0
    return m


def position_from_pose(m: PoseStamped) -> np.ndarray:
    return _xyz(m.pose.position, 'pose position')


def point_msg(position, stamp_ns: int, frame_id: str = 'world') -> PointStamped:
    m = _stamped(PointStamped(), stamp_ns, frame_id)
    _set_xyz(m.point, position)
    return m


def position_from_point(m: PointStamped) -> np.ndarray:
    return _xyz(m.point, 'point')


# ------------------------------------------------------------------ joints
def joint_state_msg(names, q, dq, effort, stamp_ns: int) -> JointState:
    m = JointState()
    m.header.stamp = time_msg(stamp_ns)
    m.name = list(names)
    m.position, m.velocity, m.effort = _doubles(q), _doubles(dq), _doubles(effort)
    return m


def joints_from_msg(m: JointState, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(q, qdot) of an n-joint arm; sizes and finiteness checked."""
    q = np.asarray(m.position, dtype=float)
    dq = np.asarray(m.velocity, dtype=float)
    if q.size != n or dq.size != n:
        raise BadMessage(f'joint state has {q.size} positions and {dq.size} velocities, expected {n}')
    return _finite(q, 'joint positions'), _finite(dq, 'joint velocities')


# ------------------------------------------------------------------ arrays
def array_msg(values, labels: tuple[str, ...] = ()) -> Float64MultiArray:
    """Float64MultiArray of a 1-D or 2-D array; dims labelled by ``labels``."""
    a = np.asarray(values, dtype=float)
    if a.ndim not in (1, 2):
        raise ValueError(f'array_msg takes 1-D or 2-D arrays, got {a.ndim}-D')
    m = Float64MultiArray()
    stride = a.size
    names = list(labels) + [f'dim{i}' for i in range(len(labels), a.ndim)]
    for size, label in zip(a.shape, names):
        m.layout.dim.append(MultiArrayDimension(label=label, size=int(size), stride=int(stride)))
        stride //= max(int(size), 1)
    m.data = _doubles(a)
    return m


def array_from_msg(m: Float64MultiArray, shape: tuple[int, ...]) -> np.ndarray:
    """The data of ``m`` as an array of ``shape``; size and finiteness checked."""
    a = np.asarray(m.data, dtype=float)
    want = int(np.prod(shape))
    if a.size != want:
        raise BadMessage(f'array has {a.size} values, expected {want} for shape {shape}')
    return _finite(a.reshape(shape), 'array')


def effort_request_msg(stamp_ns: int, metered, gravity) -> Float64MultiArray:
    """An arm's torque request: [stamp s, metered torque (n), gravity torque (n)].

    The stamp is the tick of the joint state it answers, so the slave tank can
    pair requests and states even when they arrive in any order (processes).
    """
    m_, g_ = np.ravel(metered), np.ravel(gravity)
    if m_.size != g_.size:
        raise ValueError('metered and gravity torques differ in size')
    return array_msg(np.concatenate([[stamp_ns * 1e-9], m_, g_]), ('stamp_metered_gravity',))


def effort_request_from_msg(m: Float64MultiArray, n: int) -> tuple[int, np.ndarray, np.ndarray]:
    """(stamp ns, metered (n), gravity (n)) of an effort request; sizes and finiteness checked."""
    a = array_from_msg(m, (1 + 2 * n,))
    return int(round(a[0] * 1e9)), a[1:1 + n], a[1 + n:]


def position_request_msg(stamp_ns: int, q_ref, qdot_ref) -> Float64MultiArray:
    """A position-controlled arm's request: [stamp sec, stamp nanosec, q_ref (n), qdot_ref (n)].

    q_ref = integral of u and qdot_ref = u of the kinematic control (3.16); the stamp is
    the tick of the joint state it answers, as in :func:`effort_request_msg`, but split
    into whole seconds and nanoseconds: position-controlled arms run on wall-clock stamps
    (~1.8e18 ns), which one float64 of seconds cannot carry to the nanosecond, and the
    slave tank pairs requests and joint states by their exact stamp.
    """
    q_, v_ = np.ravel(q_ref), np.ravel(qdot_ref)
    if q_.size != v_.size:
        raise ValueError('q_ref and qdot_ref differ in size')
    stamp_ns = int(stamp_ns)
    head = [float(stamp_ns // 1_000_000_000), float(stamp_ns % 1_000_000_000)]
    return array_msg(np.concatenate([head, q_, v_]), ('sec_nanosec_qref_qdotref',))


def position_request_from_msg(m: Float64MultiArray, n: int) -> tuple[int, np.ndarray, np.ndarray]:
    """(stamp ns, q_ref (n), qdot_ref (n)) of a position request; sizes, finiteness and stamp checked."""
    a = array_from_msg(m, (2 + 2 * n,))
    sec, nsec = a[0], a[1]
    if sec < 0 or sec != int(sec) or not 0 <= nsec < 1e9 or nsec != int(nsec):
        raise BadMessage(f'position request stamp ({sec!r} s, {nsec!r} ns) is not a valid time')
    return int(sec) * 1_000_000_000 + int(nsec), a[2:2 + n], a[2 + n:]


# ------------------------------------------------------------------ bytes
def bytes_msg(data: bytes) -> UInt8MultiArray:
    m = UInt8MultiArray()
    m.data = bytes(data)
    return m


def bytes_from_msg(m: UInt8MultiArray) -> bytes:
    return bytes(m.data)


def channel_payload_msg(name: str, value, stamp_ns: int):
    """The message of channel payload ``name`` as its side publishes it (``topics.channel_topic``):
    the energy packet's bytes, the master's pose and twist, the grasp force f_h along x of a
    wrench, the reflected force as a wrench."""
    if name == 'energy':
        return bytes_msg(value)
    if name == 'pose':
        return pose_msg(value, stamp_ns)
    if name == 'twist':
        return twist_msg(value, stamp_ns)
    if name == 'grasp_force':
        return wrench_msg([value, 0.0, 0.0], stamp_ns)
    if name == 'reflected_force':
        return wrench_msg(value, stamp_ns)
    raise ValueError(f'unknown channel payload {name!r}')


def safe_state_msg(node_name: str, transition, in_charge: bool) -> DiagnosticArray:
    """One transition of a core's safe state (``coop_teleop_runtime.safe_state.Transition``) as a
    DiagnosticArray: level OK when the control law is in charge (``in_charge``), WARN in every
    safe state."""
    status = DiagnosticStatus(
        level=DiagnosticStatus.OK if in_charge else DiagnosticStatus.WARN,
        name=f'coop_teleop/{node_name}/safe_state', message=f'{transition.after.value}: {transition.reason}',
        hardware_id=node_name,
        values=[KeyValue(key='state', value=transition.after.value),
                KeyValue(key='previous', value=transition.before.value),
                KeyValue(key='t_s', value=f'{transition.t_ns * 1e-9:.9f}')])
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = time_msg(transition.t_ns)
    return msg
