"""The typed scenario model: every shipped scenario validates, and a bad value anywhere (wrong
type, wrong size, out of bounds, unknown key; in a file or a ``--set``) is one ScenarioError line
that starts with the key path. Through the CLI and a node started alone: that line and exit code 2."""

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import pytest

import worker_resources
from coop_teleop_description.scenario import ScenarioError, load_scenario, resolve_scenario_path, scenarios_dir
from coop_teleop_description.scenario_model import (SCENARIO_MODELS, Gains, Link, Tank, TransportScenario,
                                                    validate_scenario)

SHIPPED = sorted(p.stem for p in scenarios_dir().glob('*.yaml'))


@pytest.mark.parametrize('name', SHIPPED)
def test_every_shipped_scenario_validates_as_its_kind(name):
    sc = load_scenario(name)
    assert isinstance(sc, SCENARIO_MODELS[sc.kind])
    assert sc.source == str(resolve_scenario_path(name))
    mapping = sc.mapping()                      # the keys as loaded: validated again, the same scenario
    assert mapping['_source'] == sc.source and mapping['seed'] == sc.seed
    assert validate_scenario(mapping) == sc and validate_scenario(mapping).source == sc.source


# (scenario, overrides, the line must start with this)
BAD_SETS = [
    # wrong type
    ('transport_base', ['object.mass=heavy'], "object.mass: expected a number, got 'heavy'"),
    ('transport_base', ['object.mass=true'], 'object.mass: expected a number, got True'),
    ('transport_base', ['plant.gui=yes please'], 'plant.gui: expected true or false'),
    ('transport_base', ['tanks.master.exchange_every=1.5'], 'tanks.master.exchange_every: expected an integer'),
    ('transport_base', ['operator=5'], 'operator: expected a mapping, got 5'),
    ('transport_base', ['controller.gains.K_v=fast'], 'controller.gains.K_v: expected a number, a list'),
    ('onedof_base', ['slave.k_v=[1, 2]'], 'slave.k_v: expected a number'),
    ('transport_base', ['arms.0=1'], "override 'arms.0=1': 'arms' is not a mapping"),
    # wrong size
    ('transport_base', ['plant.gravity=[0, 0]'], 'plant.gravity: expected 3 numbers, got 2'),
    ('transport_base', ['object.position=[0, 0.5, 0, 1]'], 'object.position: expected 3 numbers, got 4'),
    ('transport_base', ['master.plane_point=[0, x, 0]'], "master.plane_point: expected 3 numbers, item 1 is 'x'"),
    ('transport_base', ['object.initial_squeeze_N=[1, 2, 3]'], 'object.initial_squeeze_N has 3 entries for 2 arms'),
    ('transport_base', ['channel.master_to_slave.outages=[[1.0]]'],
     'channel.master_to_slave.outages[0]: expected 2 numbers, got 1'),
    # out of bounds
    ('transport_base', ['object.mass=-1'], 'object.mass: input should be greater than 0'),
    ('transport_base', ['object.stiffness=.nan'], 'object.stiffness: expected a finite number'),
    ('transport_base', ['tanks.slave.desired_J=0'], 'tanks.slave.desired_J: input should be greater than 0'),
    ('transport_base', ['channel.slave_to_master.loss_p=1.5'],
     'channel.slave_to_master.loss_p: input should be less than or equal to 1'),
    ('transport_base', ['controller.max_velocity=-0.1'], 'controller.max_velocity: input should be greater than'),
    ('transport_base', ['master.plane_normal=[0, 0, 0]'], 'master.plane_normal: expected a non-zero vector'),
    ('transport_base', ['plant.engine=bullet'], "plant.engine: input should be 'pybullet' or 'rigid'"),
    ('transport_base', ['controller.mode=force'], "controller.mode: input should be 'torque' or 'velocity'"),
    ('transport_base', ['seed=-1'], 'seed: input should be greater than or equal to 0'),
    ('transport_base', ['dt_s=100'], 'dt_s (100.0) is longer than duration_s'),
    ('transport_base', ['kind=planar'], "kind: expected one of ['harness', 'onedof', 'transport'], got 'planar'"),
    ('transport_base', ['arms=[]', 'arm_ring.n=1'], 'arm_ring.n: input should be greater than or equal to 2'),
    ('transport_rr_planar', ['hardware.servo.stiffness=0'], 'hardware.servo.stiffness: input should be greater'),
    ('transport_rr_planar', ['hardware.arms.right.style=ros'], "hardware.arms.right.style: input should be 'hsc'"),
    ('transport_rr_planar', ['hardware.rate_hz=6000'], 'hardware.rate_hz: input should be less than or equal to 5000'),
    ('transport_rr_planar', ['hardware.arms.right.url=http://x'], 'hardware.arms.right.url: must be a Robot Raconteur'),
    ('transport_rr_planar', ['hardware.retry.max_s=0.1'], 'hardware.retry.max_s: must be >= initial_s'),
    ('transport_rr_planar', ['hardware.force.source=service'], 'hardware.force: source service needs'),
    ('transport_rr_planar', ['hardware.arms.extra={url: "rr+tcp://127.0.0.1:1?service=x"}'],
     "hardware.arms: must name exactly the arms ['right', 'left']; missing [], unknown ['extra']"),
    ('harness_dynamic', ['desired.velocity.type=square'], "desired.velocity.type: input should be 'zero'"),
    # unknown key
    ('transport_base', ['object.colour=red'], 'object.colour: unknown key'),
    ('transport_base', ['controller.gains.Kv=1'], 'controller.gains.Kv: unknown key'),
    ('transport_base', ['tanks.master.betta=0.1'], 'tanks.master.betta: unknown key'),
    ('transport_base', ['arms=[]', 'arm_ring.n=3', 'arm_ring.spacing=1'], 'arm_ring.spacing: unknown key'),
    ('transport_base', ['desired.grasp_force_N=3'], 'desired: unknown key for kind transport'),
    ('onedof_base', ['arms=[]'], 'arms: unknown key for kind onedof'),
    # required
    ('transport_rr_planar', ['arms=[{name: a, robot: planar3, q0: [0, 0, 0]}, {name: b, robot: planar3}]'],
     'arms[0].grasp_normal: missing (required)'),
]


@pytest.mark.parametrize('name, overrides, start', BAD_SETS, ids=[' '.join(o) for _, o, _ in BAD_SETS])
def test_a_bad_override_is_one_line_naming_the_key(name, overrides, start):
    with pytest.raises(ScenarioError) as info:
        load_scenario(name, overrides)
    line = str(info.value)
    assert '\n' not in line
    assert line.startswith(start), line


def test_the_message_of_the_issue(tmp_path):
    f = tmp_path / 'two_arms.yaml'
    f.write_text('extends: transport_base\nscenario: two_arms\narms:\n'
                 '  - {name: right, robot: planar3, q0: [1.155536, 1.537379, 0.448678], grasp_normal: [-1, 0, 0]}\n'
                 '  - {name: left, robot: planar3, base_xyz: [-0.45, 0.0], q0: [1.986057, -1.537379, -0.448678],'
                 ' grasp_normal: [1, 0, 0]}\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    assert str(info.value) == f'arms[1].base_xyz: expected 3 numbers, got 2 [{f}]'


BAD_FILES = [
    ('extends: transport_base\nscenario: x\nplant: {gravity: [0, 0, -9.81], wind: 3}\n', 'plant.wind: unknown key'),
    ('extends: transport_base\nscenario: x\nduration_s: soon\n', "duration_s: expected a number, got 'soon'"),
    ('extends: onedof_base\nscenario: x\nplant: {mass: 0}\n', 'plant.mass: input should be greater than 0'),
    ('extends: onedof_base\nscenario: x\ntanks: {master: {limit: -1}}\n', 'tanks.master.limit: input should be'),
    ('extends: transport_base\nscenario: x\nchannel: {master_to_slave: {delay_s: -1}}\n',
     'channel.master_to_slave.delay_s: input should be greater than or equal to 0'),
    ('extends: transport_base\nscenario: x\narms:\n  - {name: 1a, robot: planar3, q0: [0, 0, 0], grasp_normal: [1, 0, 0]}\n'
     '  - {name: b, robot: planar3, q0: [0, 0, 0], grasp_normal: [1, 0, 0]}\n', 'arms[0].name: expected a ROS name'),
    ('scenario: x\nduration_s: 1\ndt_s: 0.001\n', "kind: expected one of ['harness', 'onedof', 'transport'], missing"),
    ('extends: harness_kinematic\nscenario: x\nchecks: {storage: V_x}\n', "checks.storage: input should be 'V_k'"),
]


@pytest.mark.parametrize('text, start', BAD_FILES)
def test_a_bad_value_in_a_file_is_one_line_naming_the_key(text, start, tmp_path):
    f = tmp_path / 'bad.yaml'
    f.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    assert '\n' not in str(info.value)
    assert str(info.value).startswith(start), str(info.value)
    assert str(info.value).endswith(f'[{f}]')


def test_a_section_default_is_the_cores_default():
    """Where a core also has a constructor default (used when built directly, e.g. in tests), it is
    the model's: the two cannot drift apart unnoticed."""
    from coop_teleop_channel.link import LinkConfig
    from coop_teleop_channel.tank import TankConfig
    from coop_teleop_slave.cooperative import CooperativeGains
    for model, core, skip in ((Tank, TankConfig, {'enabled'}), (Gains, CooperativeGains, set()),
                              (Link, LinkConfig, {'seed'})):
        core_defaults = {f.name: f.default for f in dataclasses.fields(core)}
        for name, field in model.model_fields.items():
            if name not in skip:
                assert field.default == core_defaults[name], (model.__name__, name)
        assert set(model.model_fields) == set(core_defaults), model.__name__


def test_typed_sections_carry_the_defaults():
    sc = load_scenario('transport_base', ['tanks.master={initial_J: 1.0}'])
    assert isinstance(sc, TransportScenario)
    assert sc.tanks.master.desired_J == 1.0            # the tank's own default, not "missing"
    assert sc.controller.brake_stiffness == 1000.0 and not sc.controller.position_mode
    assert load_scenario('transport_rr_planar').controller.position_mode
    assert sc.arm('left').base_xyz == (-0.45, 0.0, 0.0)
    with pytest.raises(ScenarioError, match="arm 'middle' is not in the scenario"):
        sc.arm('middle')


# ---------------------------------------------------------------------------- through the executables
BAD_FILE = 'extends: transport_base\nscenario: bad\nobject: {mass: -2.0}\n'


def _run(cmd, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(worker_resources.domain(1 + (os.getpid() + 70) % 101)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)


def _exe(name):
    return str(Path(sys.executable).with_name(name))


@pytest.mark.parametrize('argv', [
    ['run', 'bad.yaml', '--no-progress', '--out', 'out'],
    ['run', 'transport_base', '--set', 'object.mass=-2.0', '--no-progress', '--out', 'out'],
    ['harness', 'bad.yaml', '--out', 'out'],
])
def test_the_cli_prints_the_line_and_exits_2_before_anything_starts(argv, tmp_path):
    (tmp_path / 'bad.yaml').write_text(BAD_FILE)
    proc = _run([_exe('coop-teleop'), *argv], tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('coop-teleop: object.mass: input should be greater than 0'), \
        proc.stderr
    assert not (tmp_path / 'out').exists()


def test_a_node_started_alone_prints_the_line_and_exits_2(tmp_path):
    (tmp_path / 'bad.yaml').write_text(BAD_FILE)
    proc = _run([_exe('plant_node'), '--ros-args', '-p', f'scenario_file:={tmp_path / "bad.yaml"}'], tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'object.mass: input should be greater than 0' in lines[0], proc.stderr


# ---------------------------------------------------------------------------- generated reference
def test_the_checked_in_reference_page_is_the_models(capsys):
    from coop_teleop_bringup import cli
    from coop_teleop_description.scenario_model import reference_markdown
    page = Path(__file__).resolve().parents[2] / 'docs' / 'scenario-reference.md'
    assert page.read_text() == reference_markdown() + '\n', \
        'docs/scenario-reference.md is stale: coop-teleop scenario-reference --out docs/scenario-reference.md'
    assert cli.main(['scenario-reference']) == 0
    assert capsys.readouterr().out == page.read_text()
    for key in ('`initial_squeeze_N`', '`desired_J`', '`base_xyz`', '`servo`', '`grasp_force_N`'):
        assert key in page.read_text()
