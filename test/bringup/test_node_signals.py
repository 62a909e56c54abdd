"""Every node executable stops cleanly on SIGINT and SIGTERM, and fails loudly on a bad scenario.

The 1-DOF graph (plant, relay, master, slave tank, one arm controller) runs with one
process per node executable on a DDS domain of its own, exactly as ``ros2 run`` starts
them; once the plant has stepped for a while every process gets the same signal at once
(what ``ros2 launch`` does on Ctrl-C), so callbacks are still running while the others
go away. Each must exit with code 0 and print no "Traceback", "FATAL" or "RCLError";
the plant, stopped mid-run, leaves the arms braked with its hold command.

A node whose scenario does not load exits with code 2 and one line on stderr that names
the scenario, without a traceback.

The executables are read from the packages' setup.py files (not a list kept here); the
hardware bridge needs Robot Raconteur robots and is left to its own tests.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_colcon_build import NODE_PACKAGES, console_scripts  # noqa: E402

BAD_WORDS = ('Traceback', 'FATAL', 'RCLError')
SCENARIO = 'onedof_case2'
# stepping for this long (wall) before the signal: every node is then inside its callbacks
RUNNING_S = 1.5
START_TIMEOUT_S = 120.0     # imports (PyBullet, Pinocchio) and discovery on a loaded machine
STOP_TIMEOUT_S = 30.0
NOT_ALONE = {'rr_bridge_node'}   # needs robots (test/bridge)


def _executables() -> list[str]:
    return sorted(exe for pkg in NODE_PACKAGES for exe in console_scripts(pkg) if exe not in NOT_ALONE)


def _exe(name: str) -> str:
    path = Path(sys.executable).with_name(name)
    assert path.exists(), f'console script {name} not installed next to {sys.executable}'
    return str(path)


def _domain(offset: int) -> str:
    return str(1 + (os.getpid() * 3 + offset) % 101)


def _graph_args(exe: str) -> list[str]:
    args = [_exe(exe), '--ros-args', '-p', f'scenario_file:={SCENARIO}']
    if exe == 'arm_controller_node':
        args += ['-p', 'arm:=slave', '-r', '__node:=arm_controller_slave']
    if exe == 'plant_node':
        args += ['-p', 'start_delay_s:=0.5']
    else:
        args += ['-p', 'use_sim_time:=true']
    return args


def _read(path: Path) -> str:
    return path.read_text(errors='replace') if path.exists() else ''


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_every_node_exits_cleanly_on_signal(sig, tmp_path):
    exes = _executables()
    assert {'plant_node', 'relay_node', 'master_node', 'slave_tank_node', 'arm_controller_node'} <= set(exes)
    env = dict(os.environ, ROS_DOMAIN_ID=_domain(int(sig)), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    procs = {}
    try:
        for exe in exes:
            log = tmp_path / f'{exe}.log'
            # a new session each: the signal reaches only the process it is sent to
            procs[exe] = subprocess.Popen(_graph_args(exe), stdout=log.open('w'), stderr=subprocess.STDOUT,
                                          env=env, start_new_session=True, cwd=tmp_path)
        plant_log = tmp_path / 'plant_node.log'
        end = time.monotonic() + START_TIMEOUT_S
        while 'starting lockstep run' not in _read(plant_log):
            dead = {exe: p.returncode for exe, p in procs.items() if p.poll() is not None}
            assert not dead, f'exited before the signal: {dead}\n' + '\n'.join(
                f'--- {exe}\n{_read(tmp_path / f"{exe}.log")[-2000:]}' for exe in dead)
            assert time.monotonic() < end, f'the plant did not start in {START_TIMEOUT_S} s:\n{_read(plant_log)}'
            time.sleep(0.1)
        time.sleep(RUNNING_S)
        for p in procs.values():
            p.send_signal(sig)
        codes = {}
        for exe, p in procs.items():
            try:
                codes[exe] = p.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                codes[exe] = 'still running'
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    logs = {exe: _read(tmp_path / f'{exe}.log') for exe in exes}
    for exe in exes:
        assert codes[exe] == 0, f'{exe}: exit {codes[exe]} on {sig.name}:\n{logs[exe][-3000:]}'
        bad = [w for w in BAD_WORDS if w in logs[exe]]
        assert not bad, f'{exe} printed {bad} on {sig.name}:\n{logs[exe][-3000:]}'
        assert f'{sig.name}: stopping' in logs[exe], f'{exe} did not log the signal:\n{logs[exe][-2000:]}'
    assert 'arms braked with the hold command' in logs['plant_node'], logs['plant_node'][-2000:]
    assert "'braked': True" in logs['plant_node']


@pytest.mark.parametrize('exe', _executables())
def test_a_scenario_that_does_not_load_is_one_line_and_a_failure(exe, tmp_path):
    args = [_exe(exe), '--ros-args', '-p', 'scenario_file:=no_such_scenario']
    if exe == 'arm_controller_node':
        args += ['-p', 'arm:=slave']
    env = dict(os.environ, ROS_DOMAIN_ID=_domain(20), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.run(args, capture_output=True, text=True, timeout=START_TIMEOUT_S, env=env, cwd=tmp_path)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, f'{exe}: exit {proc.returncode}:\n{out}'
    assert not [w for w in BAD_WORDS if w in out], out
    errors = [line for line in proc.stderr.splitlines() if 'error' in line.lower()]
    assert len(errors) == 1, f'{exe}: expected one error line, got:\n{proc.stderr}'
    assert errors[0].startswith(f'{exe}: error: ') and 'no_such_scenario' in errors[0], errors[0]
