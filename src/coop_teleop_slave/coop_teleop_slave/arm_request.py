"""What an arm controller asks the shared slave tank for, one type per mode (ROS-free).

* :class:`TorqueRequest` (torque-controlled arms, Table 3.2): the torque the tank meters
  (2.11) and saturates (2.15)-(2.17), and the gravity compensation that passes the tank
  (Remark 4: an empty tank leaves the arm holding its pose).
* :class:`PositionRequest` (position-controlled arms, Table 3.1 / Theorem 2): the joint
  reference q_ref and its rate qdot_ref; the tank meters it as a servo spring
  (:mod:`coop_teleop_slave.slave_side`).

The tank side takes only the type of its mode (:func:`torque_request`,
:func:`position_request`) and refuses the other with a TypeError that names the arm. On
the ROS topics the requests travel as the standard messages of
:mod:`coop_teleop_msgs.convert`; :mod:`coop_teleop_slave.request_wire` converts.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

__all__ = ['TorqueRequest', 'PositionRequest', 'ArmRequest', 'torque_request', 'position_request']


def _joint_vectors(kind: str, names: tuple[str, str], a, b) -> tuple[np.ndarray, np.ndarray]:
    """Two finite joint vectors of one length, as read-only float arrays."""
    out = []
    for name, x in zip(names, (a, b)):
        v = np.array(x, dtype=float)
        if v.ndim != 1:
            raise ValueError(f'{kind}.{name} must be a joint vector, got shape {v.shape}')
        if not np.isfinite(v).all():
            raise ValueError(f'{kind}.{name} is not finite: {v}')
        v.setflags(write=False)
        out.append(v)
    if out[0].shape != out[1].shape:
        raise ValueError(f'{kind}: {names[0]} has {out[0].size} joints, {names[1]} {out[1].size}')
    return out[0], out[1]


class _JointPair:
    """Two finite joint vectors of one length (the dataclass's two fields), read-only."""

    def __post_init__(self) -> None:
        names = tuple(f.name for f in fields(self))
        for name, v in zip(names, _joint_vectors(type(self).__name__, names, *(getattr(self, f) for f in names))):
            object.__setattr__(self, name, v)

    @classmethod
    def of_fresh(cls, a: np.ndarray, b: np.ndarray):
        """From two new float joint vectors of one length that nobody else holds (a controller's
        own results): taken without a copy, made read-only; finite values are checked, and a
        non-finite one raises the ValueError of construction."""
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            return cls(a, b)
        a.setflags(write=False)
        b.setflags(write=False)
        obj = object.__new__(cls)
        obj.__dict__.update(zip(cls.__dataclass_fields__, (a, b)))
        return obj

    @property
    def n(self) -> int:
        return self.arrays()[0].size

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The two vectors in field order."""
        return tuple(getattr(self, name) for name in self.__dataclass_fields__)


@dataclass(frozen=True, eq=False)
class TorqueRequest(_JointPair):
    """Torque mode: ``metered`` [N m] goes through the slave tank, ``gravity`` [N m] around it."""

    metered: np.ndarray
    gravity: np.ndarray


@dataclass(frozen=True, eq=False)
class PositionRequest(_JointPair):
    """Position mode: the joint reference ``q_ref`` [rad] and its rate ``qdot_ref`` [rad/s]."""

    q_ref: np.ndarray
    qdot_ref: np.ndarray


ArmRequest = TorqueRequest | PositionRequest


def _refuse(arm: str, wanted: type, request, n: int | None):
    got = type(request).__name__
    raise TypeError(f'arm {arm}: this slave tank serves {wanted.__name__}s'
                    + (f' of {n} joints' if n is not None else '') + f', got {got}'
                    + (f' of {request.n} joints' if isinstance(request, (TorqueRequest, PositionRequest)) else ''))


def torque_request(arm: str, request, n: int | None = None) -> TorqueRequest:
    """``request`` as the TorqueRequest of ``arm`` (of ``n`` joints if given); TypeError otherwise."""
    if not isinstance(request, TorqueRequest) or (n is not None and request.n != n):
        _refuse(arm, TorqueRequest, request, n)
    return request


def position_request(arm: str, request, n: int | None = None) -> PositionRequest:
    """``request`` as the PositionRequest of ``arm`` (of ``n`` joints if given); TypeError otherwise."""
    if not isinstance(request, PositionRequest) or (n is not None and request.n != n):
        _refuse(arm, PositionRequest, request, n)
    return request
