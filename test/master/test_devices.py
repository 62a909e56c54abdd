"""Operator devices, ROS-free (coop_teleop_master/devices.py): the joy and twist mappings, the
deadman and the clutch, staleness, rejected samples, and the scripted operator left as it was.

The master side runs alone here (no slaves: nothing is reflected), sample by sample as the
master node runs it: the device's rules, ``MasterSide.tick``, ``MasterSide.advance``.
"""

import math

import numpy as np
import pytest

from coop_teleop_bringup.floor import run_floor
from coop_teleop_description.scenario import ScenarioError, load_scenario
from coop_teleop_master.devices import (RUMBLE_PERIOD_NS, DeviceRejected, attach_device, joy_sample, rumble_intensity,
                                        twist_sample)
from coop_teleop_master.master_side import MasterSide

MS = 1_000_000      # ns


def joy(e1=0.0, e2=0.0, deadman=1, up=0, down=0, n_axes=6, n_buttons=8):
    """Axes and buttons of a sensor_msgs/Joy for the default mapping (e1 = -axis 0, e2 = axis 1,
    deadman 4, grasp up 3, down 0)."""
    axes = [-e1, e2, 0.0, 0.0, 0.0, 0.0]
    buttons = [down, 0, 0, up, deadman, 0, 0, 0]
    return axes[:n_axes], buttons[:n_buttons]


class Master:
    """A master side with a device, driven sample by sample as master_node does."""

    def __init__(self, device='joy', overrides=()):
        self.sc = load_scenario('transport_base', [f'master.operator.device={device}', *overrides])
        self.side = MasterSide(self.sc)
        self.device = attach_device(self.sc, self.side.model)
        self.dt_ns = int(round(self.sc.dt_s * 1e9))
        self.k = 0
        self.out = []

    @property
    def t_ns(self):
        return self.k * self.dt_ns

    def run(self, seconds, sample=None, every=20):
        """Run ``seconds``; ``sample(t_ns)`` offers a device sample every ``every`` samples (20 ms)."""
        for _ in range(int(round(seconds / self.sc.dt_s))):
            if sample is not None and self.k % every == 0:
                sample(self.t_ns)
            self.side.set_clutch(self.device.update(self.t_ns))
            self.out.append(self.side.tick(self.t_ns))
            self.side.advance()
            self.k += 1
        return self.out[-1]

    def joy(self, **kw):
        return lambda t: self.device.offer_joy(*joy(**kw), t)


def test_the_joy_mapping_gives_the_plane_velocity_bounded_and_the_grasp_rate():
    cfg = load_scenario('transport_base').master.operator.joy
    s = joy_sample(cfg, *joy(e1=1.0), 5)
    assert np.allclose(s.velocity, [cfg.max_speed_mps, 0.0]) and s.deadman and s.t_ns == 5
    s = joy_sample(cfg, *joy(e1=-0.5, e2=0.5), 0)
    assert np.allclose(s.velocity, [-0.5 * cfg.max_speed_mps, 0.5 * cfg.max_speed_mps])
    # the corner of the stick: bounded to max_speed_mps, the direction kept
    s = joy_sample(cfg, *joy(e1=1.0, e2=1.0), 0)
    assert math.isclose(np.linalg.norm(s.velocity), cfg.max_speed_mps) and s.velocity[0] == s.velocity[1]
    assert joy_sample(cfg, *joy(up=1), 0).grasp_rate == cfg.grasp_rate_N_s
    assert joy_sample(cfg, *joy(down=1), 0).grasp_rate == -cfg.grasp_rate_N_s
    assert joy_sample(cfg, *joy(deadman=0), 0).deadman is False
    axis = load_scenario('transport_base', ['master.operator.joy.grasp_axis=5']).master.operator.joy
    axes, buttons = joy()
    axes[5] = -0.5
    assert joy_sample(axis, axes, buttons, 0).grasp_rate == -0.5 * axis.grasp_rate_N_s


@pytest.mark.parametrize('sample, reason', [
    (joy(e1=float('nan')), 'joy_not_finite'),
    (joy(e2=float('inf')), 'joy_not_finite'),
    (joy(e1=1.5), 'joy_axis_range'),
    (joy(n_axes=1), 'joy_axes_size'),
    (joy(n_buttons=4), 'joy_buttons_size'),
    (([0.0] * 6, [0, 0, 0, 0, 2, 0, 0, 0]), 'joy_button_value'),
])
def test_an_unusable_joy_sample_is_rejected_with_its_reason(sample, reason):
    cfg = load_scenario('transport_base').master.operator.joy
    with pytest.raises(DeviceRejected) as exc:
        joy_sample(cfg, *sample, 0)
    assert exc.value.reason == reason


def test_the_twist_mapping_clips_the_speed_and_the_grasp_rate_and_rejects_non_finite():
    cfg = load_scenario('transport_base').master.operator.twist
    s = twist_sample(cfg, [0.01, -0.02, 0.0], 7)
    assert np.allclose(s.velocity, [0.01, -0.02]) and s.deadman and s.grasp_rate == 0.0
    s = twist_sample(cfg, [0.5, 0.0, 3.0], 0)          # teleop_twist_keyboard's 0.5 m/s
    assert np.allclose(s.velocity, [cfg.max_speed_mps, 0.0]) and s.grasp_rate == cfg.grasp_rate_N_s
    for bad, reason in (([float('nan'), 0, 0], 'twist_not_finite'), ([0.0, 0.0], 'twist_size')):
        with pytest.raises(DeviceRejected) as exc:
            twist_sample(cfg, bad, 0)
        assert exc.value.reason == reason


def test_the_deadman_held_drives_the_slaves_in_the_commanded_direction():
    m = Master()
    out = m.run(2.0, m.joy(e1=1.0))
    v_max = m.sc.master.operator.joy.max_speed_mps
    assert m.device.status == 'driving' and m.side.engaged
    # the hand has caught up with the reference: the slaves are sent the commanded velocity
    assert out.velocity[0] == pytest.approx(v_max, rel=0.02) and abs(out.velocity[1]) < 1e-3 * v_max
    assert m.side.model.position[0] > 0.8 * v_max * 2.0 - 0.02
    # the grasp asked for is the scripted one (transport_base: 10 N from t = 0)
    assert out.grasp_force == pytest.approx(m.sc.master.operator.grasp_force_N, rel=0.02)


def velocities(outs):
    return np.array([o.velocity for o in outs])


def test_releasing_the_deadman_holds_the_slaves_and_pressing_it_blends_back_without_a_jump():
    m = Master()
    m.run(1.5, m.joy(e1=1.0))
    grasp = m.out[-1].grasp_force
    n = len(m.out)
    m.run(1.0, m.joy(e1=1.0, deadman=0))
    held = m.out[n:]
    assert m.device.status == 'released' and not m.side.engaged
    # from the first sample after the release: zero velocity, the grasp force kept
    first = next(i for i, o in enumerate(held) if not np.any(o.velocity))
    assert first <= 20 + 1
    assert all(not np.any(o.velocity) and o.grasp_force == grasp for o in held[first:])
    n = len(m.out)
    m.run(1.5, m.joy(e1=1.0))
    back = velocities(m.out[n - 1:])
    assert m.device.status == 'driving' and m.side.engaged
    assert m.device.stats() == {'kind': 'joy', 'status': 'driving', 'samples': 200, 'entered_driving': 2,
                                'entered_released': 1, 'entered_stale': 0}
    # the clutch ramp: the live velocity comes back in small steps, never at once
    v_max = m.sc.master.operator.joy.max_speed_mps
    assert np.max(np.abs(np.diff(back[:, 0]))) < 0.01 * v_max
    assert back[-1, 0] == pytest.approx(v_max, rel=0.05)


def test_a_stale_device_holds_like_a_released_deadman_and_is_blended_back_when_it_returns():
    m = Master()
    timeout = m.sc.master.operator.joy.device_timeout_s
    m.run(1.0, m.joy(e1=1.0))
    t_last = m.k - 20
    n = len(m.out)
    m.run(timeout + 0.2)                 # the device says nothing
    silent = m.out[n:]
    assert m.device.status == 'stale' and not m.side.engaged
    assert (m.device.stats()['entered_stale'], m.device.stats()['entered_released']) == (1, 0)
    stale_from = next(i for i, o in enumerate(silent) if not np.any(o.velocity))
    # held once no sample came for device_timeout_s, and not before
    assert (n + stale_from - t_last) * m.sc.dt_s == pytest.approx(timeout, abs=2 * m.sc.dt_s)
    assert all(not np.any(o.velocity) for o in silent[stale_from:])
    position = m.side.model.position
    n = len(m.out)
    m.run(2.0, m.joy(e2=1.0))
    back = velocities(m.out[n - 1:])
    assert m.device.status == 'driving' and m.side.engaged
    assert np.max(np.abs(np.diff(back[:, 1]))) < 0.01 * m.sc.master.operator.joy.max_speed_mps
    assert m.side.model.position[1] > position[1] + 0.03


def test_a_rejected_sample_leaves_the_last_good_one_in_use():
    m = Master()
    m.run(1.0, m.joy(e1=1.0))
    kept = m.device.sample
    for bad in (joy(e1=float('nan')), joy(e1=-3.0), joy(n_axes=1)):
        with pytest.raises(DeviceRejected):
            m.device.offer_joy(*bad, m.t_ns)
    assert m.device.sample is kept
    before = m.out[-1]
    out = m.run(0.2)
    # no torque step: what is sent and the device force change as before, smoothly
    assert np.linalg.norm(out.velocity - before.velocity) < 1e-3 and np.all(np.isfinite(out.state))


def test_the_grasp_buttons_move_the_grasp_asked_for_at_the_rate_within_the_bounds():
    m = Master(overrides=['master.operator.joy.grasp_max_N=12.0'])
    start = m.device.grasp_asked(0.0)
    m.run(0.2, m.joy(up=1))
    rate = m.sc.master.operator.joy.grasp_rate_N_s
    assert m.device.grasp_asked(m.side.model.t) == pytest.approx(start + rate * 0.2, abs=rate * 0.021)
    m.run(1.0, m.joy(up=1))
    assert m.device.grasp_asked(m.side.model.t) == 12.0
    m.run(0.4, m.joy(down=1))
    assert m.device.grasp_asked(m.side.model.t) == pytest.approx(12.0 - rate * 0.4, abs=rate * 0.021)
    # the depth follows it: f_h = k_plane x penetration tracks the grasp asked for
    m.run(1.0, m.joy())
    assert m.out[-1].grasp_force == pytest.approx(m.device.grasp_asked(m.side.model.t), rel=0.02)


def test_the_rumble_is_the_force_on_the_operator_over_rumble_full_n_at_most_every_50_ms():
    m = Master(overrides=['master.operator.joy.rumble_full_N=20'])
    cfg = m.sc.master.operator.joy
    assert rumble_intensity(cfg, [6.0, 0.0, 8.0]) == pytest.approx(0.5)
    assert rumble_intensity(cfg, [0.0, -45.0, 0.0]) == 1.0 and rumble_intensity(cfg, [math.nan, 0, 0]) == 0.0
    sent = [m.device.rumble([10.0, 0.0, 0.0], k * MS) for k in range(0, 120, 10)]
    period = RUMBLE_PERIOD_NS // MS // 10
    assert sent[::period] == [0.5] * len(sent[::period]) and all(i is None for k, i in enumerate(sent) if k % period)
    off = Master(overrides=['master.operator.joy.rumble_full_N=0'])
    assert off.device.rumble([10.0, 0.0, 0.0], 0) is None and Master('twist').device.rumble([10.0, 0, 0], 0) is None


def test_before_the_first_sample_the_hand_waits_still_with_the_scripted_grasp():
    m = Master()
    out = m.run(0.5)
    assert m.device.status == 'waiting' and m.side.engaged
    assert not np.any(out.velocity) and out.grasp_force == pytest.approx(10.0, rel=0.05)


def test_the_twist_device_drives_and_a_stale_twist_holds():
    m = Master('twist')
    out = m.run(1.5, lambda t: m.device.offer_twist([0.0, -0.02, 0.0], t))
    assert out.velocity[1] == pytest.approx(-0.02, rel=0.02) and m.side.engaged
    m.run(m.sc.master.operator.twist.device_timeout_s + 0.1)
    assert m.device.status == 'stale' and not m.side.engaged and not np.any(m.out[-1].velocity)


def test_the_scripted_operator_stays_the_default_and_has_no_device():
    sc = load_scenario('transport_base')
    assert sc.master.operator.device == 'model'
    side = MasterSide(sc)
    assert attach_device(sc, side.model) is None and side.model.reference_source is None
    assert attach_device(load_scenario('onedof_base'), MasterSide(load_scenario('onedof_base')).model) is None


def test_the_floor_engine_refuses_a_device():
    with pytest.raises(ValueError, match='master.operator.device joy: .*needs the node graph'):
        run_floor(load_scenario('transport_base', ['master.operator.device=joy', 'duration_s=0.01']))


@pytest.mark.parametrize('overrides, line', [
    (['master.operator.device=gamepad'], 'master.operator.device:'),
    (['master.operator.joy.grasp_min_N=5', 'master.operator.joy.grasp_max_N=4'],
     'master.operator.joy.grasp_max_N: must be >= grasp_min_N'),
    (['master.operator.twist.topic=no spaces'], 'master.operator.twist.topic: expected a ROS topic name'),
    (['master.operator.joy.deadman_button=-1'], 'master.operator.joy.deadman_button:'),
    (['master.operator.joy.scale_e1=2'], 'master.operator.joy.scale_e1:'),
])
def test_a_bad_device_key_is_one_line_naming_it(overrides, line):
    with pytest.raises(ScenarioError) as exc:
        load_scenario('transport_base', overrides)
    assert str(exc.value).startswith(line), str(exc.value)
