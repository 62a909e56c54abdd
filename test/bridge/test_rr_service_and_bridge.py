"""The Robot Raconteur test robot and the ROS-free bridge core against it.

The service listens on loopback only; its servo converges to the reference; both
client styles (Motoman-style properties and the standard robot type's wires) drive
it; the planar and the Motoman arms of Table D.1 are served; stopping and restarting
the service is reported, held and resumed without a jump.
"""

import time

import numpy as np
import pytest

from coop_teleop_description import load_arm
from coop_teleop_hardware.bridge_process import RRBridge
from coop_teleop_hardware.config import ArmLinkConfig, BridgeConfig

from conftest import PLANAR_Q0, port_for, wait_for


def listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) with a LISTEN socket on ``port``."""
    out = set()
    for path in ('/proc/net/tcp', '/proc/net/tcp6'):
        try:
            lines = open(path).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(':')
            if state == '0A' and int(p, 16) == port:
                out.add(addr)
    return out


def bridge_config(urls: dict, style: str = 'hsc', **kw) -> BridgeConfig:
    arms = {a: ArmLinkConfig(u, style) for a, u in urls.items()}
    return BridgeConfig(arms=arms, retry_initial_s=0.1, retry_max_s=0.4, stale_timeout_s=1.0, **kw)


def test_service_listens_on_loopback_only_and_its_servo_converges(test_robot_factory):
    import RobotRaconteur as RR
    port = port_for(0)
    robot = test_robot_factory(port, PLANAR_Q0)
    addrs = listening_addresses(port)
    loopback = {'0100007F', '00000000000000000000000001000000'}          # 127.0.0.1 and ::1
    assert addrs and addrs <= loopback, addrs
    node = RR.RobotRaconteurNode()
    node.Init()
    setup = RR.ClientNodeSetup(node=node, argv=[])
    try:
        c = node.ConnectService(robot.url('right'))
        q0 = np.asarray(c.ActualRobotJointAngles)
        np.testing.assert_allclose(q0, PLANAR_Q0['right'])
        ref = q0 + np.array([0.05, -0.03, 0.02])
        c.DesiredRobotJointAngles = ref
        t0 = time.monotonic()
        samples = []
        while time.monotonic() - t0 < 0.3:
            samples.append((time.monotonic() - t0, np.asarray(c.ActualRobotJointAngles)))
            time.sleep(0.005)
        err = [np.abs(q - ref).max() for _, q in samples]
        assert err[-1] < 1e-3 * 0.05 + 1e-6                               # converged: e^(-0.3/0.02) ~ 3e-7
        assert max(err[:2]) > 0.2 * 0.05                                   # and not instantly: a servo lag
        assert all(b <= a + 1e-9 for a, b in zip(err, err[1:]))            # monotone (first order, no overshoot)
        with pytest.raises(Exception):
            c.DesiredRobotJointAngles = np.array([np.nan, 0, 0])          # a NaN reference is refused
        np.testing.assert_allclose(np.asarray(c.ActualRobotJointAngles), ref, atol=1e-4)
    finally:
        setup.close() if hasattr(setup, 'close') else None
        node.Shutdown()


@pytest.mark.parametrize('style', ['hsc', 'robot'])
def test_bridge_drives_the_motoman_arms_in_both_styles(test_robot_factory, style):
    arms = {'right': 'motoman_dia10_right', 'left': 'motoman_dia10_left'}
    q0 = {a: [0.1 * (i + 1) for i in range(load_arm(r).n)] for a, r in arms.items()}
    robot = test_robot_factory(port_for(1 if style == 'hsc' else 2), q0, robot=arms)
    logs = []
    bridge = RRBridge(bridge_config({a: robot.url(a, style) for a in arms}, style), [(a, 8) for a in arms],
                      log=lambda level, text: logs.append(text))
    bridge.start()
    try:
        assert wait_for(lambda: bridge.all_connected, 5.0)
        snap = bridge.snapshot()
        for a in arms:
            np.testing.assert_allclose(snap[a].q, q0[a], atol=1e-9)
        target = {a: np.asarray(q0[a]) + 0.05 for a in arms}
        for a in arms:
            bridge.command(a, target[a])
        assert wait_for(lambda: all(np.abs(bridge.snapshot()[a].q - target[a]).max() < 1e-3 for a in arms), 30.0)
        # holding there, the writes go on: every cycle writes one reference, or skips it while the previous
        # write is still in flight (counted), whatever rate the loop reached on this machine
        s0 = bridge.stats()
        assert wait_for(lambda: bridge.stats()['cycles'] >= s0['cycles'] + 100, 30.0, step=0.05)
        s = bridge.stats()
        cycles = s['cycles'] - s0['cycles']
        assert s['loop_errors'] == 0
        for a in arms:
            arm, arm0 = s['arms'][a], s0['arms'][a]
            assert arm['disconnects'] == 0, logs
            writes = arm['writes'] - arm0['writes']
            assert writes > 0 and abs(writes + arm['write_overruns'] - arm0['write_overruns'] - cycles) <= 2
            np.testing.assert_allclose(bridge.snapshot()[a].q, target[a], atol=1e-3)
        assert max(s['arms'][a]['max_reference_step_rad'] for a in arms) <= 1.0 / 500 + 1e-12
    finally:
        bridge.stop()


def test_service_stop_and_restart_is_reported_held_and_resumed_without_a_jump(test_robot_factory, tmp_path):
    port = port_for(3)
    robot = test_robot_factory(port, PLANAR_Q0, state_file=str(tmp_path / 'state.json'))
    logs = []
    bridge = RRBridge(bridge_config({a: robot.url(a) for a in PLANAR_Q0}), [(a, 3) for a in PLANAR_Q0],
                      log=lambda level, text: logs.append((level, text)))
    bridge.start()
    try:
        assert wait_for(lambda: bridge.all_connected, 5.0)
        # a slow sweep, like the controller's references
        t0 = time.monotonic()
        q_start = {a: np.asarray(q) for a, q in PLANAR_Q0.items()}

        def sweep(duration, until=None):
            end = time.monotonic() + duration
            while time.monotonic() < end:
                t = time.monotonic() - t0
                for a in PLANAR_Q0:
                    bridge.command(a, q_start[a] + 0.1 * np.sin(t))
                if until is not None and until(t):
                    return True
                time.sleep(0.01)
            return False
        sweep(0.8)
        t_stop = time.monotonic()
        robot.stop()
        assert wait_for(lambda: not any(bridge.snapshot()[a].connected for a in PLANAR_Q0), 2.0)
        writes_before = {a: bridge.stats()['arms'][a]['writes'] for a in PLANAR_Q0}
        errors = [t for level, t in logs if level == 'error']
        assert any('lost' in t for t in errors)
        sweep(1.0)                                                     # commands keep coming while it is away
        s = bridge.stats()
        assert all(s['arms'][a]['writes'] <= writes_before[a] + 1 for a in PLANAR_Q0)   # nothing written
        robot.start()                                  # may wait for the port (TIME_WAIT) under load
        t_up = time.monotonic()
        assert wait_for(lambda: bridge.all_connected, 5.0)
        sweep(1.0)
        s = bridge.stats()
        for a in PLANAR_Q0:
            arm = s['arms'][a]
            # the stop; on a heavily loaded machine a reading stall beyond stale_timeout_s may add an outage
            assert arm['disconnects'] >= 1 and arm['reconnects'] == arm['disconnects']
            assert arm['connect_attempts'] >= 2                        # retried (with back-off) until it was back
            # resumption: the first reference is the measured q; the robot held its last reference, so the
            # step against the last reference before the outage is only the servo lag left at that moment
            assert max(arm['resume_step_rad']) < 0.01
            assert max(arm['resume_q_jump_rad']) < 0.01                # the arm did not move while away
            assert arm['max_reference_step_rad'] <= 1.0 / 500 + 1e-12  # rate limit held throughout
            # the outage lasted at least the stop; that the bridge came back within 5 s of the service being up
            # again (back-off 0.4 s, plus an attempt that may have to time out against the service shutting
            # down or starting, on a loaded machine) is the wait_for above
            assert 0.9 < max(arm['outages_s']) < (t_up - t_stop) + 5.0
        # and it tracks the sweep again (the reference catches up at the rate limit, per cycle the loop ran)
        assert sweep(30.0, until=lambda t: all(np.abs(bridge.snapshot()[a].q - (q_start[a] + 0.1 * np.sin(t))).max()
                                               < 0.02 for a in PLANAR_Q0))
        lost_logs = sum(1 for level, t in logs if level == 'error' and 'lost' in t)
        assert lost_logs == sum(s['arms'][a]['disconnects'] for a in PLANAR_Q0)        # once per outage, not per cycle
    finally:
        bridge.stop()


def test_bridge_reports_an_absent_service_and_keeps_retrying():
    logs = []
    cfg = bridge_config({'right': f'rr+tcp://127.0.0.1:{port_for(4)}?service=right'})
    bridge = RRBridge(cfg, [('right', 3)], log=lambda level, text: logs.append((level, text)))
    bridge.start()
    try:
        time.sleep(2.5)
        s = bridge.stats()
        assert not s['arms']['right']['connected']
        assert 2 <= s['arms']['right']['connect_attempts'] <= 15       # back-off 0.1, 0.2, 0.4, 0.4 ... s
        assert sum(1 for level, _ in logs if level == 'warn') == 1     # reported once
        assert not bridge.snapshot()['right'].connected
    finally:
        bridge.stop()


def test_force_from_a_wrench_sensor_service(test_robot_factory):
    robot = test_robot_factory(port_for(6), PLANAR_Q0, extra=['--ft', 'right=-3.0,0.5,0', '--ft', 'left=2.5,0,0'])
    arms = {a: ArmLinkConfig(robot.url(a), 'hsc', force_url=f'rr+tcp://127.0.0.1:{robot.port}?service={a}_ft',
                             force_sign=-1.0 if a == 'left' else 1.0) for a in PLANAR_Q0}
    cfg = BridgeConfig(arms=arms, force_source='service')
    bridge = RRBridge(cfg, [(a, 3) for a in PLANAR_Q0])
    bridge.start()
    try:
        assert wait_for(lambda: bridge.all_connected and all(bridge.snapshot()[a].force is not None
                                                             and np.any(bridge.snapshot()[a].force)
                                                             for a in PLANAR_Q0), 5.0)
        snap = bridge.snapshot()
        np.testing.assert_allclose(snap['right'].force, [-3.0, 0.5, 0.0])
        np.testing.assert_allclose(snap['left'].force, [-2.5, 0.0, 0.0])      # force_sign -1
    finally:
        bridge.stop()


@pytest.mark.parametrize('style', ['hsc', 'robot'])
def test_stopping_the_bridge_holds_the_arms_where_they_are(test_robot_factory, style):
    """stop() writes the measured joint angles as the last reference: an arm ramping towards a far
    command stops where it is instead of being left with a reference it is still moving to."""
    import RobotRaconteur as RR
    # a slow servo (T = 0.3 s), so the measured q is well behind the ramping reference at the stop
    robot = test_robot_factory(port_for(8 if style == 'hsc' else 9), PLANAR_Q0, extra=['--time-constant', '0.3'])
    bridge = RRBridge(bridge_config({a: robot.url(a, style) for a in PLANAR_Q0}, style),
                      [(a, 3) for a in PLANAR_Q0])
    bridge.start()
    far = {a: np.asarray(q) + 1.0 for a, q in PLANAR_Q0.items()}       # >= 1 s of ramp at <= 1 rad/s
    try:
        assert wait_for(lambda: bridge.all_connected, 30.0)
        for a in PLANAR_Q0:
            bridge.command(a, far[a])
        assert wait_for(lambda: all(np.abs(bridge.snapshot()[a].q - PLANAR_Q0[a]).max() > 0.1
                                    for a in PLANAR_Q0), 30.0)
    finally:
        bridge.stop()
    s = bridge.stats()
    assert set(s['held_on_stop']) == set(PLANAR_Q0) and not bridge.all_connected
    for a in PLANAR_Q0:
        # the hold reference is the measured q, behind the last ramp reference by the servo lag: the
        # ramp rate times T = 0.3 s, about 0.3 rad at 1 rad/s, 0.019 rad when a loaded machine slowed
        # the bridge's ramp to ~0.06 rad/s; 2 mrad is far above round-off and below any lag measured
        hold, last = np.asarray(s['held_on_stop'][a]), np.asarray(s['arms'][a]['last_reference'])
        assert np.abs(hold - last).max() > 2e-3
    node = RR.RobotRaconteurNode()
    node.Init()
    setup = RR.ClientNodeSetup(node=node, argv=[])  # noqa: F841 - the transports live as long as it
    try:
        for a in PLANAR_Q0:
            c = node.ConnectService(robot.url(a))
            desired = np.asarray(c.DesiredRobotJointAngles)
            np.testing.assert_allclose(desired, s['held_on_stop'][a], rtol=0, atol=1e-12)
            q = np.asarray(c.ActualRobotJointAngles)                      # where it stopped: near the hold
            assert np.abs(q - desired).max() < 0.01 < np.abs(q - np.asarray(s['arms'][a]['last_reference'])).max()
    finally:
        node.Shutdown()
