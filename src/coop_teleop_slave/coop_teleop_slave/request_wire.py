"""Arm requests on the ROS topics: the one place that converts between
:mod:`coop_teleop_slave.arm_request` and the standard messages of :mod:`coop_teleop_msgs.convert`
(``effort_request`` / ``position_request``, Float64MultiArray)."""

from __future__ import annotations

from std_msgs.msg import Float64MultiArray

from coop_teleop_msgs.convert import (effort_request_from_msg, effort_request_msg, position_request_from_msg,
                                      position_request_msg)

from .arm_request import ArmRequest, PositionRequest, TorqueRequest

TOPIC = {TorqueRequest: 'effort_request', PositionRequest: 'position_request'}     # per arm, topics.arm_topic
COMMAND_TOPIC = {TorqueRequest: 'effort_command', PositionRequest: 'position_command'}


def request_msg(stamp_ns: int, request: ArmRequest) -> Float64MultiArray:
    """The message of ``request``, stamped with the tick it answers."""
    if isinstance(request, TorqueRequest):
        return effort_request_msg(stamp_ns, request.metered, request.gravity)
    if isinstance(request, PositionRequest):
        return position_request_msg(stamp_ns, request.q_ref, request.qdot_ref)
    raise TypeError(f'not an arm request: {type(request).__name__}')


def request_from_msg(msg: Float64MultiArray, n: int, kind: type) -> tuple[int, ArmRequest]:
    """(stamp ns, request of type ``kind``) of an n-joint arm's message; BadMessage if malformed."""
    if kind is TorqueRequest:
        t, metered, gravity = effort_request_from_msg(msg, n)
        return t, TorqueRequest(metered, gravity)
    if kind is PositionRequest:
        t, q_ref, qdot_ref = position_request_from_msg(msg, n)
        return t, PositionRequest(q_ref, qdot_ref)
    raise TypeError(f'not an arm request type: {kind!r}')
