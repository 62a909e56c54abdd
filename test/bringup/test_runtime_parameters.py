"""Run-time parameters through the real parameter services (rclpy's AsyncParameterClient, as
``ros2 param`` uses them): a float parameter takes an integer, a bad value is refused with the
node's own reason (not rclpy's type check), a batch with one bad value changes nothing, a value
given at start is checked and applied, and the operator scaling exists on the 1-DOF master as on
the transport master. Then the cores' own check/apply (ROS-free) and the table in docs/nodes.md."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from coop_teleop_master.onedof import OneDofMaster
from node_procs import BAD_WORDS, domain_id
from tunable_checks import assert_refused

TIMEOUT_S = 30.0


def _scenario(name: str) -> list[Parameter]:
    return [Parameter('scenario_file', Parameter.Type.STRING, name)]


class Remote:
    """One node under test and a parameter client talking to it over DDS (the ``ros`` fixture's context)."""

    def __init__(self, ros, factory, overrides) -> None:
        self.ros = ros
        self.node = ros.add(factory(context=ros.context, parameter_overrides=overrides))
        probe = ros.add(rclpy.create_node('param_probe', context=ros.context))
        self.client = AsyncParameterClient(probe, self.node.get_fully_qualified_name())
        assert ros.spin_until(self.client.services_are_ready, TIMEOUT_S), 'parameter services not ready'

    def call(self, future):
        assert self.ros.spin_until(future.done, TIMEOUT_S), 'no answer from the parameter service'
        return future.result()

    def set(self, name: str, value):
        return self.call(self.client.set_parameters([Parameter(name, value=value)])).results[0]

    def set_batch(self, values: dict):
        """One atomic request (SetParametersAtomically) of all of ``values``."""
        return self.call(self.client.set_parameters_atomically(
            [Parameter(k, value=v) for k, v in values.items()])).result

    def get(self, name: str):
        return self.call(self.client.get_parameters([name])).values[0]


@pytest.fixture
def onedof_master(ros):
    from coop_teleop_master.master_node import MasterNode
    return Remote(ros, MasterNode, _scenario('onedof_case2'))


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


def test_a_value_given_at_start_is_checked_and_applied(ros):
    from coop_teleop_master.master_node import MasterNode
    remote = Remote(ros, MasterNode, _scenario('onedof_case2') + [
        Parameter('velocity_scale', Parameter.Type.INTEGER, 3), Parameter('force_scale', Parameter.Type.DOUBLE, 0.5)])
    assert remote.node.side.model.velocity_scale == 3.0 and remote.node.side.model.force_scale == 0.5
    v = remote.get('velocity_scale')
    assert v.type == Parameter.Type.DOUBLE.value and v.double_value == 3.0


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


def test_transport_arm_controller_takes_integers_too(ros):
    from coop_teleop_slave.arm_controller_node import ArmControllerNode

    def factory(**kwargs):
        return ArmControllerNode(arm='right', **kwargs)
    remote = Remote(ros, factory, _scenario('transport_base') + [Parameter('arm', Parameter.Type.STRING, 'right')])
    assert remote.set('gains.K_v', 3).successful
    assert remote.get('gains.K_v').double_value == 3.0
    r = remote.set('gains.K_v', -1)
    assert not r.successful and 'gains.K_v' in r.reason and 'Wrong parameter type' not in r.reason, r.reason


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


@pytest.fixture
def onedof_slave_tank(ros):
    from coop_teleop_slave.slave_tank_node import SlaveTankNode
    return Remote(ros, SlaveTankNode, _scenario('onedof_case2'))


def _ros_values(remote, names):
    out = {}
    for name in names:
        v = remote.get(name)
        assert v.type == Parameter.Type.DOUBLE.value, (name, v)
        out[name] = v.double_value
    return out


@pytest.mark.parametrize('node, bad, words', [
    ('onedof_master', {'tank.beta': 0.3, 'velocity_scale': 2, 'tank.desired_J': -1.0}, ('tank.desired_J', '> 0')),
    ('onedof_master', {'clutch_ramp_s': 0.5, 'force_scale': float('nan')}, ('force_scale', 'finite')),
    ('onedof_master', {'tank.alpha': 1.0, 'velocity_scale': 'fast'}, ('velocity_scale', 'expects double', 'string')),
    ('onedof_slave_tank', {'tank.alpha': 1.0, 'tank.beta': 1.5}, ('tank.beta', '<= 1')),
])
def test_a_batch_with_one_bad_value_is_refused_and_changes_nothing(request, node, bad, words):
    remote = request.getfixturevalue(node)
    side = remote.node.side
    before = side.runtime_parameters()
    r = remote.set_batch(bad)
    assert not r.successful
    for w in words:
        assert w in r.reason, r.reason
    assert side.runtime_parameters() == before                              # the core: nothing applied
    assert _ros_values(remote, before) == before                            # the ROS parameters: nothing stored


@pytest.mark.parametrize('node, good', [
    ('onedof_master', {'tank.beta': 0.3, 'tank.limit': 7, 'velocity_scale': 2, 'clutch_ramp_s': 0.25}),
    ('onedof_slave_tank', {'tank.alpha': 1, 'tank.desired_J': 2.5}),
])
def test_a_good_batch_applies_all_of_it_and_integers_count_as_floats(request, node, good):
    remote = request.getfixturevalue(node)
    side = remote.node.side
    r = remote.set_batch(good)
    assert r.successful, r.reason
    expected = {**side.runtime_parameters(), **{k: float(v) for k, v in good.items()}}
    assert side.runtime_parameters() == expected
    assert _ros_values(remote, expected) == expected


def test_the_parameters_are_described(ros):
    """Every run-time parameter of the master and the slave tank has the description its core gives."""
    from coop_teleop_master.master_node import MasterNode
    from coop_teleop_master.master_side import MasterSide
    from coop_teleop_slave.slave_side import SlaveTankSide
    from coop_teleop_slave.slave_tank_node import SlaveTankNode
    for factory, side in ((MasterNode, MasterSide), (SlaveTankNode, SlaveTankSide)):
        node = factory(context=ros.context, parameter_overrides=_scenario('onedof_case2'))
        names = list(node.side.runtime_parameters())
        assert names == list(side.RUNTIME)
        for name, d in zip(names, node.describe_parameters(names)):
            assert d.description == side.RUNTIME[name] and d.type == Parameter.Type.DOUBLE.value


# ---------------------------------------------------------------------- the cores, ROS-free
def _sides():
    from coop_teleop_description.scenario import load_scenario
    from coop_teleop_master.master_side import MasterSide
    from coop_teleop_slave.slave_side import SlaveTankSide
    return [MasterSide(load_scenario('onedof_case2')), MasterSide(load_scenario('transport_base')),
            SlaveTankSide(load_scenario('onedof_case2'))]


@pytest.mark.parametrize('changes, words', [
    ({'beta': 0.5}, ('beta', 'not a run-time parameter', 'tank.beta')),        # the tank's name, unprefixed
    ({'tank.beta': 0.5, 'tank.gamma': 1.0}, ('tank.gamma', 'not a run-time parameter')),
    ({'tank.alpha': float('nan')}, ('tank.alpha', 'finite')),
    ({'tank.beta': 0.1, 'tank.desired_J': 0.0}, ('tank.desired_J', '> 0')),
])
def test_a_side_refuses_a_bad_tank_change_naming_the_key_and_changes_nothing(changes, words):
    for side in _sides():
        assert_refused(side, changes, words)


@pytest.mark.parametrize('changes, words', [
    ({'grasp_scale': 2.0}, ('grasp_scale', 'not a run-time parameter')),
    ({'tank.beta': 0.5, 'velocity_scale': float('nan')}, ('velocity_scale', 'finite')),
    ({'tank.beta': 0.5, 'force_scale': 0.0}, ('force_scale', '> 0')),
    ({'clutch_ramp_s': -1.0}, ('clutch_ramp_s', '> 0')),
])
def test_the_master_side_refuses_a_bad_change_naming_the_key_and_changes_nothing(changes, words):
    for side in _sides()[:2]:
        assert_refused(side, changes, words)


def test_the_sides_list_and_apply_their_run_time_parameters():
    for side in _sides():
        values = side.runtime_parameters()
        assert list(values) == list(side.RUNTIME)
        changes = {name: 2.0 * value if value > 0.0 else 0.5 for name, value in values.items()}
        changes['tank.beta'] = 0.25
        side.check_parameters(changes)
        assert side.runtime_parameters() == values                             # a check changes nothing
        side.apply_parameters(changes)
        assert side.runtime_parameters() == changes
    master = _sides()[0]
    master.apply_parameters({'velocity_scale': 3.0, 'force_scale': 0.5, 'clutch_ramp_s': 0.2})
    assert master.model.velocity_scale == 3.0 and master.model.force_scale == 0.5
    assert master.clutch_ramp_s == 0.2


def test_docs_table_lists_every_run_time_parameter():
    """docs/nodes.md: the run-time parameter table has the master's, the slave tank's and the
    arm controllers' parameters with the descriptions their cores give, in the same order."""
    import re
    from coop_teleop_master.master_side import MasterSide
    from coop_teleop_slave.slave_side import SlaveTankSide
    from coop_teleop_slave.transport_control import TransportArmController
    text = (Path(__file__).resolve().parents[2] / 'docs' / 'nodes.md').read_text()
    rows = re.findall(r'^\| `([\w<>]+)` \| `([\w.]+)` \| (.*?) \|$', text, re.M)
    for node, side in (('master', MasterSide), ('slave_tank', SlaveTankSide),
                       ('arm_controller_<arm>', TransportArmController)):
        assert [(n, d) for who, n, d in rows if who == node] == list(side.RUNTIME.items())
