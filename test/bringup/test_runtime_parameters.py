"""Run-time parameters through the real parameter services (rclpy's AsyncParameterClient, as
``ros2 param`` uses them): a float parameter takes an integer, a bad value is refused with the
node's own reason (not rclpy's type check), a value given at start is checked and applied, and
the operator scaling exists on the 1-DOF master as on the transport master."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from coop_teleop_master.onedof import OneDofMaster
from node_procs import BAD_WORDS, domain_id

TIMEOUT_S = 30.0


def _scenario(name: str) -> list[Parameter]:
    return [Parameter('scenario_file', Parameter.Type.STRING, name)]


class Remote:
    """One node under test and a parameter client talking to it over DDS, in a private context."""

    def __init__(self, factory, overrides) -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=int(domain_id(60)))
        self.node = factory(context=self.ctx, parameter_overrides=overrides)
        self.probe = rclpy.create_node('param_probe', context=self.ctx)
        self.client = AsyncParameterClient(self.probe, self.node.get_fully_qualified_name())
        self.ex = EventsExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.probe)
        end = time.monotonic() + TIMEOUT_S
        while not self.client.services_are_ready():
            assert time.monotonic() < end, 'parameter services not ready'
            self.ex.spin_once(timeout_sec=0.05)

    def call(self, future):
        self.ex.spin_until_future_complete(future, timeout_sec=TIMEOUT_S)
        assert future.done(), 'no answer from the parameter service'
        return future.result()

    def set(self, name: str, value):
        return self.call(self.client.set_parameters([Parameter(name, value=value)])).results[0]

    def get(self, name: str):
        return self.call(self.client.get_parameters([name])).values[0]

    def close(self) -> None:
        self.ex.shutdown()
        self.probe.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def onedof_master():
    from coop_teleop_master.master_node import MasterNode
    remote = Remote(MasterNode, _scenario('onedof_case2'))
    yield remote
    remote.close()


def test_onedof_master_has_the_operator_scaling(onedof_master):
    names = onedof_master.call(onedof_master.client.list_parameters([], 0)).result.names
    for name in ('velocity_scale', 'force_scale', 'clutch_ramp_s', 'tank.beta'):
        assert name in names, f'{name} not declared on the 1-DOF master: {sorted(names)}'


def test_an_integer_sets_a_float_parameter(onedof_master):
    r = onedof_master.set('velocity_scale', 2)
    assert r.successful, r.reason
    v = onedof_master.get('velocity_scale')
    assert v.type == Parameter.Type.DOUBLE.value and v.double_value == 2.0
    assert onedof_master.node.side.model.velocity_scale == 2.0
    assert onedof_master.set('tank.desired_J', 1).successful
    assert onedof_master.node.side.port.tank.config.desired_J == 1.0


@pytest.mark.parametrize('name, value, words', [
    ('velocity_scale', -1, ('velocity_scale', '> 0')),         # refused for its value, as an integer too
    ('velocity_scale', -1.0, ('velocity_scale', '> 0')),
    ('force_scale', 0, ('force_scale', '> 0')),
    ('velocity_scale', 'fast', ('velocity_scale', 'expects double', 'string')),
    ('velocity_scale', True, ('velocity_scale', 'expects double', 'bool')),
])
def test_a_bad_value_is_refused_with_the_nodes_reason(onedof_master, name, value, words):
    before = onedof_master.get(name).double_value
    r = onedof_master.set(name, value)
    assert not r.successful
    assert 'Wrong parameter type' not in r.reason
    for w in words:
        assert w in r.reason, r.reason
    after = onedof_master.get(name)
    assert after.type == Parameter.Type.DOUBLE.value and after.double_value == before   # nothing changed


def test_a_value_given_at_start_is_checked_and_applied():
    from coop_teleop_master.master_node import MasterNode
    remote = Remote(MasterNode, _scenario('onedof_case2') + [Parameter('velocity_scale', Parameter.Type.INTEGER, 3),
                                                             Parameter('force_scale', Parameter.Type.DOUBLE, 0.5)])
    try:
        assert remote.node.side.model.velocity_scale == 3.0 and remote.node.side.model.force_scale == 0.5
        v = remote.get('velocity_scale')
        assert v.type == Parameter.Type.DOUBLE.value and v.double_value == 3.0
    finally:
        remote.close()


def test_a_refused_value_at_start_stops_the_node_with_its_reason(tmp_path):
    exe = Path(sys.executable).with_name('master_node')
    env = dict(os.environ, ROS_DOMAIN_ID=domain_id(61), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.run([str(exe), '--ros-args', '-p', 'scenario_file:=onedof_case2', '-p', 'velocity_scale:=-1'],
                          capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert not [w for w in BAD_WORDS if w in out], out
    line, = [s for s in proc.stderr.splitlines() if 'error' in s]
    assert line.startswith('master_node: error: ') and 'velocity_scale' in line and '> 0' in line, line


def test_transport_arm_controller_takes_integers_too():
    from coop_teleop_slave.arm_controller_node import ArmControllerNode

    def factory(**kwargs):
        return ArmControllerNode(arm='right', **kwargs)
    remote = Remote(factory, _scenario('transport_base') + [Parameter('arm', Parameter.Type.STRING, 'right')])
    try:
        assert remote.set('gains.K_v', 3).successful
        assert remote.get('gains.K_v').double_value == 3.0
        r = remote.set('gains.K_v', -1)
        assert not r.successful and 'gains.K_v' in r.reason and 'Wrong parameter type' not in r.reason, r.reason
    finally:
        remote.close()


def test_onedof_scaling_scales_and_a_change_does_not_jump():
    """ROS-free: sent motion = velocity_scale x master motion, reflected = force_scale x f_e; at 1.0
    exactly the unscaled values; a change of velocity_scale keeps the sent position."""
    plain, scaled = OneDofMaster(), OneDofMaster()
    for m in (plain, scaled):
        for _ in range(200):
            m.step(np.array([0.3]), 0.001)
    p0, v0, _ = plain.outputs()
    assert p0[0] == plain.device.p and v0[0] == plain.device.v          # 1.0: bit for bit the unscaled values
    scaled.velocity_scale = 0.5
    p1, v1, _ = scaled.outputs()
    assert p1[0] == pytest.approx(p0[0], abs=1e-15) and v1[0] == 0.5 * v0[0]
    x = scaled.device.p
    scaled.step(np.array([0.3]), 0.001)
    p2, _, _ = scaled.outputs()
    assert p2[0] - p1[0] == pytest.approx(0.5 * (scaled.device.p - x), rel=1e-12)
    scaled.force_scale = 2.0
    assert scaled.reflect(np.array([1.5]))[0] == 3.0 and plain.reflect(np.array([1.5]))[0] == 1.5
    with pytest.raises(ValueError, match='velocity_scale'):
        OneDofMaster(velocity_scale=0.0)
