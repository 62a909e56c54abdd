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

from node_procs import BAD_WORDS, START_TIMEOUT_S, Graph, domain_id
from test_colcon_build import node_executables

# stepping for this long (wall) before the signal: every node is then inside its callbacks
RUNNING_S = 1.5
NOT_ALONE = {'rr_bridge_node'}   # needs robots (test/bridge)


def _executables() -> list[str]:
    return sorted(exe for exes in node_executables().values() for exe in exes if exe not in NOT_ALONE)


def _exe(name: str) -> str:
    path = Path(sys.executable).with_name(name)
    assert path.exists(), f'console script {name} not installed next to {sys.executable}'
    return str(path)


def _env(offset: int) -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=domain_id(offset), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONUNBUFFERED='1')


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_every_node_exits_cleanly_on_signal(sig, tmp_path):
    exes = _executables()
    assert {'plant_node', 'relay_node', 'master_node', 'slave_tank_node', 'arm_controller_node'} <= set(exes)
    with Graph({exe: _exe(exe) for exe in exes}, tmp_path, _env(int(sig))) as graph:
        graph.wait_for_log('plant_node', 'starting lockstep run')
        time.sleep(RUNNING_S)
        codes = graph.stop(sig)
    graph.assert_clean(codes)
    for exe in exes:
        assert f'{sig.name}: stopping' in graph.log(exe), f'{exe} did not log the signal:\n{graph.log(exe)[-2000:]}'
    plant = graph.log('plant_node')
    assert 'arms braked with the hold command' in plant and "'braked': True" in plant, plant[-2000:]


@pytest.mark.parametrize('exe', _executables())
def test_a_scenario_that_does_not_load_is_one_line_and_a_failure(exe, tmp_path):
    args = [_exe(exe), '--ros-args', '-p', 'scenario_file:=no_such_scenario']
    if exe == 'arm_controller_node':
        args += ['-p', 'arm:=slave']
    proc = subprocess.run(args, capture_output=True, text=True, timeout=START_TIMEOUT_S, env=_env(20), cwd=tmp_path)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, f'{exe}: exit {proc.returncode}:\n{out}'
    assert not [w for w in BAD_WORDS if w in out], out
    errors = [line for line in proc.stderr.splitlines() if 'error' in line.lower()]
    assert len(errors) == 1, f'{exe}: expected one error line, got:\n{proc.stderr}'
    assert errors[0].startswith(f'{exe}: error: ') and 'no_such_scenario' in errors[0], errors[0]
