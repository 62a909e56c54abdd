"""A person at the master, in the real-time graph (master.operator.device, coop_teleop_master/devices.py).

A device node publishes on its own DDS participant (as the joy driver or a SpaceMouse driver
does from its own process) into an in-process real-time run of the transport
(``run(..., real_time=True)``, docs/realtime.md) on a domain of the test's own:

* ``joy``: sensor_msgs/Joy with the deadman (button 4) held and the left stick pushed towards
  +e1 (axis 0 = -1, the joy driver's +1 is stick left); in the middle of the push a few samples
  with NaN axes and a few with too few axes; then the deadman is released;
* ``twist``: geometry_msgs/Twist along +e2; a few samples with NaN; then the device falls silent
  (stale after ``device_timeout_s``).

While driven the object moves in the commanded direction; the unusable samples are counted
rejections and leave no trace (all torques finite, no energy created); after the release or
the silence the master sends zero velocity and the grasp force it had, the object stops
following, no contact is released, and summary.json counts the clutch opening under
``operator_device``; the gamepad gets the force the operator feels back as rumble. The device's phases follow the plant's /clock (sim time), which the master
also stamps the samples with, so the machine's speed changes how long a run takes, not what is
asserted; the device node is spun with ``ros.spin_until`` until the run is over.
"""

import math
import threading

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Joy, JoyFeedback

from coop_teleop_bringup.analysis import diagnostics_blocks
from coop_teleop_bringup.runner import private_domain_id, run
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_slave.transport_control import TransportArmController

import worker_resources

PUSH_S = 1.6          # sim time with the device driving
BAD_AT_S = 0.8        # unusable samples in the middle of the push
N_BAD = 3             # of each kind
HOLD_WITHIN_S = 0.5   # after the release (or the staleness) the object has stopped following
MAX_SPEED = 0.05      # master.operator.<device>.max_speed_mps (default): the gamepad's full stick
TWIST_SPEED = 0.03    # the twist device's linear.y [m/s]
DEVICE_TIMEOUT_S = 0.5   # master.operator.<device>.device_timeout_s (default)
RUN_TIMEOUT_S = 600   # a bound for a loaded machine, not a wait


class Device(Node):
    """Publishes a device's samples at 50 Hz (wall) by the sim time it heard on /clock
    (``sample(driving)``: the message, or None for silence); keeps the sim time its driving
    ended and how many unusable samples it sent."""

    def __init__(self, context, msg_type, topic: str) -> None:
        super().__init__('operator_device', context=context)
        self.pub = self.create_publisher(msg_type, topic, 10)   # reliable, as the joy driver publishes
        self.sim_s = 0.0
        self.ended_at = None          # sim time the device stopped driving (released, or silent)
        self.bad_sent = {}
        self.create_subscription(Clock, topics.CLOCK, self._on_clock, qos_profile_sensor_data)
        self.create_timer(0.02, self._publish)

    def _on_clock(self, msg: Clock) -> None:
        self.sim_s = msg.clock.sec + msg.clock.nanosec * 1e-9

    def bad(self, kind: str) -> bool:
        """Whether to send an unusable sample of ``kind`` now (N_BAD of each, from BAD_AT_S)."""
        if self.sim_s < BAD_AT_S or self.bad_sent.get(kind, 0) >= N_BAD:
            return False
        self.bad_sent[kind] = self.bad_sent.get(kind, 0) + 1
        return True

    def _publish(self) -> None:
        driving = self.sim_s < PUSH_S
        if not driving and self.ended_at is None:
            self.ended_at = self.sim_s
        msg = self.sample(driving)
        if msg is not None:
            self.pub.publish(msg)


class Gamepad(Device):
    """LB (button 4) held and the left stick full towards +e1, then all released (still publishing)."""

    def __init__(self, context) -> None:
        super().__init__(context, Joy, topics.JOY)
        self.rumble = []                 # (sim time heard, intensity) of the master's rumble commands
        self.create_subscription(JoyFeedback, topics.JOY_FEEDBACK,
                                 lambda m: self.rumble.append((self.sim_s, m.type, m.intensity)), 10)

    def sample(self, driving: bool) -> Joy:
        msg = Joy()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.axes = [-1.0 if driving else 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        msg.buttons = [0, 0, 0, 0, 1 if driving else 0, 0, 0, 0]
        if driving and self.bad('nan'):
            msg.axes[0] = math.nan
        elif driving and self.bad('short'):
            msg.axes = [-1.0]
        return msg


class TwistSource(Device):
    """linear.y = TWIST_SPEED (+e2), then silence."""

    def __init__(self, context) -> None:
        super().__init__(context, Twist, topics.OPERATOR_TWIST)

    def sample(self, driving: bool) -> Twist | None:
        if not driving:
            return None
        msg = Twist()
        msg.linear.y = math.nan if self.bad('nan') else TWIST_SPEED
        return msg


def device_run(make_ros, tmp_path, device_cls, overrides, domain_offset):
    """(summary, device, object.csv, per arm its joints.csv and its diagnostics by block) of one
    real-time run driven by ``device_cls``, on a DDS domain of its own."""
    domain = worker_resources.domain(1 + (private_domain_id() - 1 + domain_offset) % 101)
    ros = make_ros(domain)
    device = ros.add(device_cls(ros.context))
    over = threading.Event()
    spinner = threading.Thread(target=ros.spin_until, args=(over.is_set, RUN_TIMEOUT_S), daemon=True)
    spinner.start()
    try:
        summary = run('transport_base', tmp_path, overrides, progress=False, plots=False, bag=False,
                      snapshots=False, real_time=True, domain_id=domain)
    finally:
        over.set()
        spinner.join(RUN_TIMEOUT_S)
    series, sc = tmp_path / 'timeseries', load_scenario('transport_base', overrides)
    arms = {arm.name: {'joints': np.loadtxt(series / f'arm_{arm.name}_joints.csv', delimiter=',', skiprows=1),
                       **diagnostics_blocks(np.loadtxt(series / f'arm_{arm.name}_diagnostics.csv', delimiter=',', skiprows=1),
                                            TransportArmController.from_scenario(sc, arm.name).layout)}
            for arm in sc.arms}
    return summary, device, np.loadtxt(series / 'object.csv', delimiter=',', skiprows=1), arms


def check_driven_and_held(summary, device, obj, arms, axis, speed, quiet_s=0.0):
    """The run's common checks. ``axis``: 0 (+e1 = +x) or 1 (+e2 = +y), the commanded direction at
    ``speed``; ``quiet_s``: from the device's end until the master holds (device_timeout_s when the
    device fell silent, 0 when it said release)."""
    assert summary['real_time'] is True and not summary['interrupted']
    assert summary['passivity']['max_created_J'] <= 1e-9
    assert np.all(np.isfinite(obj)) and all(np.all(np.isfinite(a['joints'])) for a in arms.values())
    t = obj[:, 0]
    held_from = device.ended_at + quiet_s       # the master's hold, in sim time
    assert device.ended_at is not None and PUSH_S <= device.ended_at and held_from + HOLD_WITHIN_S < t[-1] - 0.2
    # driven: the object moved in the commanded direction (a good part of the commanded path: the
    # grasp's first transient, the hand's tracking and the slaves' lag take the rest), hardly across
    start, end = np.searchsorted(t, 0.3), np.searchsorted(t, device.ended_at)
    along, across = (obj[end, 1 + a] - obj[start, 1 + a] for a in (axis, 1 - axis))
    assert along > 0.2 * speed * (device.ended_at - 0.3) and abs(across) < 0.25 * along, (along, across)
    # held: the master sends zero velocity and the grasp force it had (the clutch is open), so once
    # that crossed the channel (50 ms) every arm's desired object velocity is zero and its desired
    # contact force constant, and the object stops following
    for name, arm in arms.items():
        late = arm['t'] >= held_from + 0.05 + 0.1
        assert np.any(late) and not np.any(arm['pdot_o_d'][late]), (name, arm['pdot_o_d'][late][:3])
        f_d = arm['f_d'][late]
        assert np.all(f_d == f_d[0]) and np.linalg.norm(f_d[0]) > 5.0, (name, f_d[:3])
    after = np.searchsorted(t, held_from + HOLD_WITHIN_S)
    drift = np.linalg.norm(obj[-1, 1:3] - obj[after, 1:3]) / (t[-1] - t[after])
    assert drift < 0.1 * speed, drift
    print(f'{summary["operator_device"]["kind"]}: along {along * 1e3:.1f} mm, across {across * 1e3:.1f} mm, '
          f'drift while held {drift * 1e3:.2f} mm/s, real-time factor {summary["real_time_factor"]:.2f}, '
          f'missed deadlines {summary["realtime"]["plant"]["missed_deadlines"]}')
    assert summary['metrics']['contact_released'] is False


def test_a_gamepad_drives_the_object_its_garbage_is_counted_and_releasing_the_deadman_holds(make_ros, tmp_path):
    summary, pad, obj, arms = device_run(make_ros, tmp_path, Gamepad,
                                           ['master.operator.device=joy', 'duration_s=2.6'], 70)
    assert summary['operator_device']['kind'] == 'joy' and summary['operator_device']['status'] == 'released'
    check_driven_and_held(summary, pad, obj, arms, axis=0, speed=MAX_SPEED)
    assert summary['operator_device']['entered_released'] == 1 and summary['operator_device']['entered_driving'] >= 1
    # the rumble: the force the operator feels (the reflected grasp force, about 10 N of the
    # default rumble_full_N = 20 N) while driving, none once the clutch is open (nothing reflected)
    assert all(kind == JoyFeedback.TYPE_RUMBLE and 0.0 <= i <= 1.0 for _, kind, i in pad.rumble), pad.rumble[:3]
    driving = [i for t, _, i in pad.rumble if 0.5 <= t < PUSH_S]
    held = [i for t, _, i in pad.rumble if t >= pad.ended_at + 0.3]
    print(f'rumble while driving {min(driving, default=None)}..{max(driving, default=None)}, '
          f'held {max(held, default=None)}')
    assert driving and held and min(driving) > 0.2 and max(held) < 0.05, (driving[:3], held[:3])
    # the unusable samples: counted by reason (best effort may lose one, never invent one)
    assert pad.bad_sent == {'nan': N_BAD, 'short': N_BAD}
    counted = summary['rejections']['master']
    assert 1 <= counted.get('device_joy_not_finite', 0) <= N_BAD, counted
    assert 1 <= counted.get('device_joy_axes_size', 0) <= N_BAD, counted


def test_a_twist_device_drives_the_object_and_a_silent_one_goes_stale_and_holds(make_ros, tmp_path):
    summary, source, obj, arms = device_run(make_ros, tmp_path, TwistSource,
                                              ['master.operator.device=twist', 'duration_s=3.2'], 71)
    assert summary['operator_device']['kind'] == 'twist' and summary['operator_device']['status'] == 'stale'
    check_driven_and_held(summary, source, obj, arms, axis=1, speed=TWIST_SPEED,
                          quiet_s=DEVICE_TIMEOUT_S)
    assert summary['operator_device']['entered_stale'] == 1 and summary['operator_device']['entered_released'] == 0
    assert source.bad_sent == {'nan': N_BAD}
    assert 1 <= summary['rejections']['master'].get('device_twist_not_finite', 0) <= N_BAD, summary['rejections']
