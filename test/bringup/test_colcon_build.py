"""colcon build of every package under src/, and what ``ros2 run`` / ``ros2 launch`` need from it.

Slow-ish: the module copies ``src/`` alone into a temporary workspace (nothing
else of the repository, as a user's ``ws/src`` holds it) and runs one ``colcon
build`` of all packages there (~15-60 s), shared by the tests below.
Skipped, with the reason, when there is no ``colcon`` next to the running
Python (``pip install colcon-common-extensions ros-jazzy-ament-package``).

Checks:

* each package.xml parses with catkin_pkg (what colcon-ros uses) without
  warnings, and colcon identifies each package as ``ros.ament_python``;
* all packages build;
* every console script in each ``src/*/setup.py`` (read from the file, not a
  list kept here) is an executable ``install/<pkg>/lib/<pkg>/<exe>``, which is
  where ``ros2 run <pkg> <exe>`` looks;
* the ament index marker and ``share/<pkg>/package.xml`` are installed;
* the bringup package installs config/scenarios, config/robots (its package data,
  ``src/coop_teleop_bringup/config``; the top-level ``config`` is a symlink to it) and launch/;
* the installed ``coop-teleop --help`` runs with the environment
  ``source install/setup.bash`` would give, importing the installed packages
  and finding the installed config/;
* the 1-DOF graph runs from ``install/`` (each node started as ``install/<pkg>/lib/<pkg>/<exe>``,
  which is what ``ros2 run`` starts), the plant ends its short run, the others stop on SIGINT,
  all with exit code 0 and no traceback;
* the launch files compile, start exactly the executables the setup.py files
  declare, and build the graph the runner builds (through stand-in ``launch``
  modules when ROS's ``launch``/``launch_ros`` are not installed, as here).
"""

from __future__ import annotations

import ast
import configparser
import filecmp
import json
import os
import py_compile
import re
import shutil
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / 'src'
COLCON = Path(sys.executable).with_name('colcon')
BUILD_TIMEOUT_S = 900
RUN_TIMEOUT_S = 120

BRINGUP = 'coop_teleop_bringup'
LAUNCH_DIR = SRC / BRINGUP / 'launch'
LAUNCH_FILES = ('transport.launch.py', 'onedof.launch.py', 'transport_rr.launch.py')
# the node executables a launch file does not start: the simulated graphs have the plant, the
# hardware graph the Robot Raconteur bridge in its place
NOT_STARTED = {'transport.launch.py': {'rr_bridge_node'}, 'onedof.launch.py': {'rr_bridge_node'},
               'transport_rr.launch.py': {'plant_node'}}
# packages whose executables are the nodes of the graph the launch files start
NODE_PACKAGES = ('coop_teleop_sim', 'coop_teleop_hardware', 'coop_teleop_channel', 'coop_teleop_master', 'coop_teleop_slave')


# ---------------------------------------------------------------------------- source-tree facts

def package_dirs() -> list[Path]:
    return sorted(p.parent for p in SRC.glob('*/package.xml'))


PACKAGES = [p.name for p in package_dirs()]


def _setup_keywords(setup_py: Path) -> dict[str, ast.expr]:
    tree = ast.parse(setup_py.read_text(), str(setup_py))
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and (getattr(n.func, 'id', None) == 'setup' or getattr(n.func, 'attr', None) == 'setup')]
    assert len(calls) == 1, f'{setup_py}: expected exactly one setup(...) call, found {len(calls)}'
    return {k.arg: k.value for k in calls[0].keywords if k.arg}


def console_scripts(package: str) -> dict[str, str]:
    """``{executable: 'module:function'}`` from the entry_points of src/<package>/setup.py."""
    setup_py = SRC / package / 'setup.py'
    node = _setup_keywords(setup_py).get('entry_points')
    if node is None:
        return {}
    try:
        entry_points = ast.literal_eval(node)
    except ValueError:
        pytest.fail(f'{setup_py}: entry_points must be a literal (dict or ini string) so that it can be read')
    if isinstance(entry_points, str):
        cp = configparser.ConfigParser(delimiters=('=',))
        cp.optionxform = str
        cp.read_string(entry_points)
        lines = [f'{k} = {v}' for k, v in cp['console_scripts'].items()] if 'console_scripts' in cp else []
    else:
        lines = entry_points.get('console_scripts', [])
    scripts = {}
    for line in lines:
        name, sep, target = line.partition('=')
        assert sep and name.strip() and ':' in target, f'{setup_py}: malformed console script {line!r}'
        scripts[name.strip()] = target.strip()
    return scripts


# console scripts of the node packages that are no node of the graph: an operator's terminal tool,
# which needs a terminal (test/master/test_keyboard.py runs it in one)
OPERATOR_TOOLS = {'coop-teleop-keyboard'}


def node_executables() -> dict[str, set[str]]:
    """The graph's node executables of each node package."""
    return {pkg: set(console_scripts(pkg)) - OPERATOR_TOOLS for pkg in NODE_PACKAGES}


# ---------------------------------------------------------------------------- package.xml / colcon list

@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_parses_with_catkin_pkg(package):
    catkin_package = pytest.importorskip('catkin_pkg.package')
    warnings: list[str] = []
    path = SRC / package / 'package.xml'
    try:
        pkg = catkin_package.parse_package(str(path), warnings=warnings)
    except catkin_package.InvalidPackage as exc:
        pytest.fail(f'{path} does not parse, so colcon does not treat it as a ROS package: {exc}')
    assert not warnings, f'{path}: catkin_pkg warnings: {warnings}'
    assert pkg.name == package
    assert pkg.package_format == 3
    assert pkg.get_build_type() == 'ament_python'
    assert pkg.maintainers and all(m.email for m in pkg.maintainers)
    setup = _setup_keywords(SRC / package / 'setup.py')
    if 'version' in setup:
        assert ast.literal_eval(setup['version']) == pkg.version, \
            f'{package}: setup.py version differs from package.xml version {pkg.version}'
    assert (SRC / package / 'resource' / package).is_file(), f'{package}: resource/{package} marker missing'


@pytest.mark.parametrize('package', PACKAGES)
def test_setup_cfg_installs_scripts_under_lib_pkg(package):
    cp = configparser.ConfigParser()
    cp.read(SRC / package / 'setup.cfg')
    assert cp.get('develop', 'script_dir', fallback=None) == f'$base/lib/{package}'
    assert cp.get('install', 'install_scripts', fallback=None) == f'$base/lib/{package}'


def _require_colcon() -> None:
    if not COLCON.exists():
        pytest.skip(f'colcon not found next to the running Python ({COLCON}); '
                    'pip install colcon-common-extensions ros-jazzy-ament-package')


def test_colcon_identifies_every_package_as_ament_python(tmp_path):
    _require_colcon()
    proc = subprocess.run([str(COLCON), '--log-base', str(tmp_path / 'log'), 'list', '--base-paths', str(SRC)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    found = {}
    for line in proc.stdout.splitlines():
        name, _path, kind = line.split('\t')
        found[name] = kind.strip('()')
    assert set(found) == set(PACKAGES)
    wrong = {name: kind for name, kind in found.items() if kind != 'ros.ament_python'}
    assert not wrong, (f'colcon does not see these as ament_python packages (a package.xml that does not '
                       f'parse makes colcon fall back to a plain python package): {wrong}')


# ---------------------------------------------------------------------------- the build

class Build(types.SimpleNamespace):
    root: Path
    install: Path
    output: str
    seconds: float


@pytest.fixture(scope='module')
def build(tmp_path_factory) -> Build:
    _require_colcon()
    root = tmp_path_factory.mktemp('colcon_ws')
    # src/ alone, links kept as links: one that points out of src/ dangles here as in a user's workspace
    shutil.copytree(SRC, root / 'src', symlinks=True,
                    ignore=shutil.ignore_patterns('*.egg-info', '__pycache__', 'build', 'install', 'log'))
    cmd = [str(COLCON), '--log-base', str(root / 'log'), 'build',
           '--base-paths', str(root / 'src'), '--build-base', str(root / 'build'),
           '--install-base', str(root / 'install'), '--event-handlers', 'console_direct-']
    t0 = time.monotonic()
    try:
        proc = subprocess.run(cmd, cwd=root, env=dict(os.environ), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True, timeout=BUILD_TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f'colcon build did not finish in {BUILD_TIMEOUT_S} s:\n{(exc.output or "")[-4000:]}')
    seconds = time.monotonic() - t0
    print(f'colcon build: {seconds:.1f} s, exit {proc.returncode}')
    if proc.returncode != 0:
        pytest.fail(f'colcon build failed (exit {proc.returncode}, {seconds:.0f} s):\n{proc.stdout[-6000:]}')
    return Build(root=root, install=root / 'install', output=proc.stdout, seconds=seconds)


def test_all_packages_build(build):
    m = re.search(r'Summary: (\d+) packages? finished', build.output)
    assert m, f'no colcon summary in the output:\n{build.output[-3000:]}'
    assert int(m.group(1)) == len(PACKAGES), build.output[-3000:]
    assert not re.search(r'\d+ packages? (failed|aborted)', build.output), build.output[-3000:]
    for pkg in PACKAGES:
        assert (build.install / pkg / 'share' / 'colcon-core' / 'packages' / pkg).is_file(), f'{pkg} not installed'


@pytest.mark.parametrize('package', PACKAGES)
def test_console_scripts_installed_where_ros2_run_looks(build, package):
    lib = build.install / package / 'lib' / package
    for exe in console_scripts(package):
        path = lib / exe
        assert path.is_file(), f'{package}: console script {exe!r} not installed as {path} (check setup.cfg)'
        assert os.access(path, os.X_OK), f'{path} is not executable'
        first = path.read_text().splitlines()[0]
        assert first.startswith('#!'), f'{path}: no shebang'
        interpreter = first[2:].split()[0]
        assert Path(interpreter).exists(), f'{path}: shebang interpreter {interpreter} does not exist'


@pytest.mark.parametrize('package', PACKAGES)
def test_ament_index_marker_and_package_xml_installed(build, package):
    share = build.install / package / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / package).is_file()
    assert filecmp.cmp(share / package / 'package.xml', SRC / package / 'package.xml', shallow=False)


def test_bringup_installs_config_and_launch_files(build):
    share = build.install / BRINGUP / 'share' / BRINGUP
    config = SRC / BRINGUP / 'config'
    assert config.is_dir() and not config.is_symlink(), f'{config}: the configuration must live in the package'
    assert (REPO / 'config').resolve() == config.resolve(), 'the top-level config is not the package\'s config'
    for sub in ('scenarios', 'robots'):
        sources = sorted(p.name for p in (config / sub).glob('*.yaml'))
        assert sources, f'no {config}/{sub}/*.yaml'
        installed = sorted(p.name for p in (share / 'config' / sub).glob('*.yaml'))
        assert installed == sources, f'config/{sub} not fully installed under {share}'
        for name in sources:
            assert filecmp.cmp(share / 'config' / sub / name, config / sub / name, shallow=False)
    sources = sorted(p.name for p in LAUNCH_DIR.glob('*.launch.py'))
    assert set(LAUNCH_FILES) <= set(sources)
    assert sorted(p.name for p in (share / 'launch').glob('*.launch.py')) == sources


def _install_env(install: Path) -> dict[str, str]:
    """Roughly what ``source install/setup.bash`` gives, without the source tree on the path."""
    env = dict(os.environ)
    site = sorted(str(p) for p in install.glob('*/lib/python3*/site-packages'))
    assert site, f'no lib/python3*/site-packages under {install}'
    src = str(SRC.resolve())
    kept = [p for p in env.get('PYTHONPATH', '').split(os.pathsep)
            if p and not str(Path(p).resolve()).startswith(src)]
    env['PYTHONPATH'] = os.pathsep.join(site + kept)
    prefixes = [str(install / pkg) for pkg in PACKAGES]
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(prefixes + [p for p in env.get('AMENT_PREFIX_PATH', '').split(
        os.pathsep) if p])
    env.pop('COOP_TELEOP_CONFIG', None)   # the installed package must find its own config/
    return env


def test_installed_cli_starts(build):
    exe = build.install / BRINGUP / 'lib' / BRINGUP / 'coop-teleop'
    assert 'coop-teleop' in console_scripts(BRINGUP)
    proc = subprocess.run([str(exe), '--help'], cwd=build.root, env=_install_env(build.install),
                          capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert proc.returncode == 0, f'{exe} --help failed (exit {proc.returncode}):\n{proc.stdout}\n{proc.stderr}'
    assert 'usage' in proc.stdout.lower()


def test_install_is_self_contained(build):
    """With the install's environment the packages, their config and their ament prefixes come from install/."""
    probe = (
        'import importlib, json, sys\n'
        f'pkgs = {PACKAGES!r}\n'
        'out = {"files": {p: importlib.import_module(p).__file__ for p in pkgs}}\n'
        'from coop_teleop_description import config_dir\n'
        'out["config"] = str(config_dir())\n'
        'try:\n'
        '    from ament_index_python.packages import get_package_prefix\n'
        '    out["prefixes"] = {p: get_package_prefix(p) for p in pkgs}\n'
        'except ImportError:\n'
        '    pass\n'
        'print(json.dumps(out))\n'
    )
    proc = subprocess.run([sys.executable, '-c', probe], cwd=build.root, env=_install_env(build.install),
                          capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.splitlines()[-1])
    install = build.install.resolve()
    for pkg, file in out['files'].items():
        assert Path(file).resolve().is_relative_to(install / pkg), f'{pkg} imported from {file}, not the install'
    installed_config = install / BRINGUP / 'share' / BRINGUP / 'config'
    assert Path(out['config']).resolve() == installed_config.resolve()   # found through the ament index
    for pkg, prefix in out.get('prefixes', {}).items():
        assert Path(prefix).resolve() == install / pkg


def test_installed_graph_runs_and_stops_cleanly(build, tmp_path):
    """The 1-DOF graph from install/ alone: its scenario found in the installed share/, a short run
    that the plant ends by itself (exit 0), then SIGINT to the others (exit 0, no traceback)."""
    from node_procs import Graph, domain_id
    exes = {exe: str(build.install / pkg / 'lib' / pkg / exe)
            for pkg, names in node_executables().items() for exe in names if exe != 'rr_bridge_node'}
    env = dict(_install_env(build.install), ROS_DOMAIN_ID=domain_id(40), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    with Graph(exes, tmp_path, env, overrides=['duration_s=0.3']) as graph:
        graph.wait_for_log('plant_node', 'run finished at t = 0.300 s')
        assert graph.procs['plant_node'].wait(timeout=60) == 0, graph.log('plant_node')[-3000:]
        codes = graph.stop(signal.SIGINT)
    graph.assert_clean(codes)


def _ros2(args: list[str], env: dict, cwd: Path) -> subprocess.CompletedProcess:
    """The ``ros2`` CLI (ros2cli, pure Python; not on PyPI), skipped where it is not importable."""
    probe = subprocess.run([sys.executable, '-c', 'import ros2cli.cli, ros2run, ros2pkg'], env=env,
                           capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    if probe.returncode != 0:
        pytest.skip('the ros2 CLI (ros2cli, ros2run, ros2pkg) is not importable here')
    code = 'import sys; from ros2cli.cli import main; sys.argv[0] = "ros2"; sys.exit(main())'
    return subprocess.run([sys.executable, '-c', code] + args, env=env, cwd=cwd, capture_output=True, text=True,
                          timeout=RUN_TIMEOUT_S)


def test_ros2_run_finds_and_starts_the_installed_nodes(build, tmp_path):
    """``ros2 pkg executables`` lists every console script of the install, and ``ros2 run`` starts one
    from it (here with a scenario that does not exist: its one-line error and exit code come through)."""
    from node_procs import domain_id
    env = dict(_install_env(build.install), ROS_DOMAIN_ID=domain_id(41), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = _ros2(['pkg', 'executables'], env, tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    listed = {tuple(line.split()) for line in proc.stdout.splitlines() if line.strip()}
    for pkg in PACKAGES:
        for exe in console_scripts(pkg):
            assert (pkg, exe) in listed, f'ros2 pkg executables does not list {pkg} {exe}:\n{proc.stdout}'
    proc = _ros2(['run', 'coop_teleop_master', 'master_node', '--ros-args', '-p', 'scenario_file:=no_such_scenario'],
                 env, tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'master_node: error: ScenarioError' in proc.stderr and 'Traceback' not in proc.stderr, proc.stderr
    assert str(build.install / BRINGUP / 'share' / BRINGUP / 'config') in proc.stderr   # looked in the install


# ---------------------------------------------------------------------------- launch files

def _launch_path(name: str) -> Path:
    path = LAUNCH_DIR / name
    assert path.is_file(), f'{path} missing'
    return path


@pytest.mark.parametrize('name', LAUNCH_FILES)
def test_launch_file_compiles(name, tmp_path):
    py_compile.compile(str(_launch_path(name)), cfile=str(tmp_path / 'launch.pyc'), doraise=True)


@pytest.mark.parametrize('name', LAUNCH_FILES)
def test_launch_file_starts_declared_executables(name, monkeypatch):
    """What the launch file starts (graph.graph_specs): every node executable a setup.py declares,
    but the one it replaces, each a console script of the package it is started from."""
    _, nodes = _evaluate_with_fakes(monkeypatch, _launch_path(name))
    started = {n['executable'] for n in nodes}
    declared = {exe for exes in node_executables().values() for exe in exes}
    assert started == declared - NOT_STARTED[name]
    for n in nodes:
        assert n['executable'] in console_scripts(n['package']), \
            f'{name}: {n["package"]}/{n["executable"]} is not a console script of {n["package"]}'


# stand-ins for launch / launch_ros: record what the launch file builds

class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _fake_module(name: str, **classes) -> types.ModuleType:
    mod = types.ModuleType(name)
    mod.__dict__.update(classes)

    def __getattr__(attr):   # anything else the launch file imports: a recording stand-in
        if attr.startswith('__'):
            raise AttributeError(attr)
        return type(attr, (_Recorded,), {})
    mod.__getattr__ = __getattr__
    return mod


class _FakeLaunchDescription(_Recorded):
    pass


class _FakeDeclareLaunchArgument(_Recorded):
    pass


class _FakeOpaqueFunction(_Recorded):
    pass


class _FakeNode(_Recorded):
    pass


class _FakeLaunchConfiguration(_Recorded):
    def perform(self, context):
        return context.launch_configurations[self.args[0] if self.args else self.kwargs['variable_name']]


def _fake_launch_modules() -> dict[str, types.ModuleType]:
    launch = _fake_module('launch', LaunchDescription=_FakeLaunchDescription)
    actions = _fake_module('launch.actions', DeclareLaunchArgument=_FakeDeclareLaunchArgument,
                           OpaqueFunction=_FakeOpaqueFunction)
    substitutions = _fake_module('launch.substitutions', LaunchConfiguration=_FakeLaunchConfiguration)
    handlers = _fake_module('launch.event_handlers')
    launch.actions, launch.substitutions, launch.event_handlers = actions, substitutions, handlers
    launch_ros = _fake_module('launch_ros')
    ros_actions = _fake_module('launch_ros.actions', Node=_FakeNode)
    launch_ros.actions = ros_actions
    return {'launch': launch, 'launch.actions': actions, 'launch.substitutions': substitutions,
            'launch.event_handlers': handlers, 'launch_ros': launch_ros, 'launch_ros.actions': ros_actions}


def _load_launch_module(path: Path) -> types.ModuleType:
    # exec the source directly: no __pycache__ written into the repository
    mod = types.ModuleType(f'_launch_{path.name.replace(".", "_")}')
    mod.__file__ = str(path)
    exec(compile(path.read_text(), str(path), 'exec'), mod.__dict__)
    return mod


def _real_launch_available() -> bool:
    try:
        import launch  # noqa: F401
        import launch_ros  # noqa: F401
    except ImportError:
        return False
    return True


def _evaluate_with_fakes(monkeypatch, path: Path, **arguments) -> tuple[dict, list[dict]]:
    """(declared arguments with defaults, [{'executable', 'package', 'name', 'params'}]) of a launch file."""
    for name, mod in _fake_launch_modules().items():
        monkeypatch.setitem(sys.modules, name, mod)
    ld = _load_launch_module(path).generate_launch_description()
    assert isinstance(ld, _FakeLaunchDescription)
    entities = list(ld.args[0] if ld.args else ld.kwargs.get('initial_entities', []))
    declared = {}
    for e in entities:
        if isinstance(e, _FakeDeclareLaunchArgument):
            declared[e.args[0] if e.args else e.kwargs['name']] = e.kwargs.get('default_value')
    unknown = set(arguments) - set(declared)
    assert not unknown, f'{path.name} declares no launch argument(s) {unknown}'
    context = types.SimpleNamespace(launch_configurations={**declared, **arguments})
    actions = []
    for e in entities:
        if isinstance(e, _FakeOpaqueFunction):
            fn = e.kwargs['function']
            actions += list(fn(context, *e.kwargs.get('args', None) or [], **(e.kwargs.get('kwargs', None) or {})))
        else:
            actions.append(e)
    nodes = []
    for a in actions:
        if isinstance(a, _FakeNode):
            params = {}
            for p in a.kwargs.get('parameters', []):
                assert isinstance(p, dict), f'{path.name}: parameters must be dicts here, got {p!r}'
                params.update(p)
            nodes.append({'package': a.kwargs['package'], 'executable': a.kwargs['executable'],
                          'name': a.kwargs.get('name'), 'params': params})
    return declared, nodes


def _check_graph(nodes: list[dict], scenario: str, arms: list[str]) -> None:
    """The graph runner.start_processes starts (minus the recorder)."""
    by_exe: dict[str, list[dict]] = {}
    for n in nodes:
        by_exe.setdefault(n['executable'], []).append(n)
    assert sorted(by_exe) == sorted(exe for exes in node_executables().values() for exe in exes
                                    if exe != 'rr_bridge_node')
    for exe in ('plant_node', 'relay_node', 'master_node', 'slave_tank_node'):
        assert len(by_exe[exe]) == 1, f'{exe} started {len(by_exe[exe])} times'
    for n in nodes:
        assert n['params']['scenario_file'] == scenario
        assert n['executable'] in console_scripts(n['package'])
    plant, = by_exe['plant_node']
    assert 'use_sim_time' not in plant['params'] or plant['params']['use_sim_time'] is False
    sim_time = [n for n in nodes if n is not plant]
    assert all(n['params'].get('use_sim_time') is True for n in sim_time)
    assert plant['params']['expected_clock_subscribers'] == len(sim_time) + 1   # + the relay's own /clock
    arm_nodes = by_exe['arm_controller_node']
    assert [n['params']['arm'] for n in arm_nodes] == arms
    assert [n['name'] for n in arm_nodes] == [f'arm_controller_{a}' for a in arms]
    names = [n['name'] or n['executable'] for n in nodes]
    assert len(set(names)) == len(names), f'node names not unique: {names}'


def test_transport_launch_graph(monkeypatch):
    path = _launch_path('transport.launch.py')
    declared, nodes = _evaluate_with_fakes(monkeypatch, path)
    assert declared['scenario'] == 'transport_base'
    _check_graph(nodes, 'transport_base', ['right', 'left'])
    assert all('scenario_overrides' not in n['params'] for n in nodes)

    # the arms are the scenario's
    _, nodes = _evaluate_with_fakes(monkeypatch, path, scenario='transport_3arms',
                                    overrides='tanks.enabled=false; seed=3')
    from coop_teleop_description.scenario import load_scenario
    _check_graph(nodes, 'transport_3arms', [a.name for a in load_scenario('transport_3arms').arms])
    assert all(n['params']['scenario_overrides'] == ['tanks.enabled=false', 'seed=3'] for n in nodes)


def test_launch_files_refuse_a_bad_scenario_before_any_node(monkeypatch):
    """A scenario that does not load, fails its check, or is of another kind: the launch
    description's function raises with the reason (a launch failure), no node is built."""
    from coop_teleop_description.scenario import ScenarioError
    cases = [('transport.launch.py', dict(scenario='no_such_scenario'), 'no_such_scenario'),
             ('transport.launch.py', dict(overrides='controller.no_such_key=1'), 'no_such_key'),
             ('onedof.launch.py', dict(scenario='transport_base'), 'transport scenario'),
             ('transport_rr.launch.py', dict(scenario='onedof_case4'), 'onedof scenario')]
    for name, args, reason in cases:
        with pytest.raises((ScenarioError, FileNotFoundError), match=reason):
            _evaluate_with_fakes(monkeypatch, _launch_path(name), **args)


def test_onedof_launch_graph(monkeypatch):
    path = _launch_path('onedof.launch.py')
    declared, nodes = _evaluate_with_fakes(monkeypatch, path)
    assert declared['scenario'] == 'onedof_case4'
    _check_graph(nodes, 'onedof_case4', ['slave'])    # coop_teleop_slave.reflection.slave_arms of a 1-DOF scenario

    _, nodes = _evaluate_with_fakes(monkeypatch, path, scenario='onedof_case2')
    _check_graph(nodes, 'onedof_case2', ['slave'])


def test_hardware_launch_graph(monkeypatch):
    """transport_rr.launch.py: the bridge in place of the plant, everything on wall time."""
    path = _launch_path('transport_rr.launch.py')
    declared, nodes = _evaluate_with_fakes(monkeypatch, path)
    assert declared['scenario'] == 'transport_rr_planar'
    by_exe = {}
    for n in nodes:
        by_exe.setdefault(n['executable'], []).append(n)
    assert sorted(by_exe) == sorted(exe for exes in node_executables().values() for exe in exes
                                    if exe != 'plant_node')
    assert all(n['params']['scenario_file'] == 'transport_rr_planar' for n in nodes)
    assert not any(n['params'].get('use_sim_time') for n in nodes)          # real time: no /clock
    assert by_exe['master_node'][0]['params']['real_time'] is True
    assert by_exe['relay_node'][0]['params']['poll_period_s'] > 0.0
    from coop_teleop_description.scenario import load_scenario
    assert [n['params']['arm'] for n in by_exe['arm_controller_node']] == [
        a.name for a in load_scenario('transport_rr_planar').arms]


@pytest.mark.parametrize('name', LAUNCH_FILES)
def test_launch_file_with_real_launch(name):
    """With ROS's own launch/launch_ros installed: the description loads and declares its arguments."""
    if not _real_launch_available():
        pytest.skip("ROS's launch/launch_ros are not installed (they are not on PyPI)")
    from launch import LaunchDescription
    ld = _load_launch_module(_launch_path(name)).generate_launch_description()
    assert isinstance(ld, LaunchDescription)
    assert {'scenario', 'overrides'} <= {a.name for a in ld.get_launch_arguments()}
