"""Test helper: the 1-DOF graph with one process per node executable, started as ``ros2 run`` does.

Each process gets its own session (a signal reaches only the process it is sent to), the
given DDS domain, and a log file of its combined stdout and stderr.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import worker_resources

SCENARIO = 'onedof_case2'
BAD_WORDS = ('Traceback', 'FATAL', 'RCLError')
START_TIMEOUT_S = 120.0     # imports (PyBullet, Pinocchio) and discovery on a loaded machine
STOP_TIMEOUT_S = 30.0


def domain_id(offset: int) -> str:
    """A DDS domain for one test graph, held by this process (worker_resources.domain: parallel test
    processes differ), the same for the same ``offset``."""
    return str(worker_resources.domain(1 + (os.getpid() * 3 + offset) % 101))


def node_args(exe: str, path: str, overrides=()) -> list[str]:
    """The command line of one node of the 1-DOF graph, named as the launch files name it."""
    args = [path, '--ros-args', '-p', f'scenario_file:={SCENARIO}']
    if overrides:
        args += ['-p', 'scenario_overrides:=[' + ','.join(f'"{o}"' for o in overrides) + ']']
    if exe == 'arm_controller_node':
        args += ['-p', 'arm:=slave', '-r', '__node:=arm_controller_slave']
    if exe == 'plant_node':
        args += ['-p', 'start_delay_s:=0.5']
    else:
        args += ['-p', 'use_sim_time:=true']
    return args


def stacks_of(pid: int) -> str:
    """The native and Python stacks of every thread of a process that does not stop, for the failure
    message: py-spy beside this interpreter if installed, else gdb, else a line saying neither is."""
    spy = Path(sys.executable).with_name('py-spy')
    commands = ([[str(spy), 'dump', '--native', '--pid', str(pid)]] if spy.exists() else []) + \
        ([['gdb', '-p', str(pid), '-batch', '-ex', 'thread apply all bt 25']] if shutil.which('gdb') else [])
    out = []
    for cmd in commands:
        try:
            run = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
            out.append(f'$ {" ".join(cmd)}\n{run.stdout}{run.stderr}')
        except (OSError, subprocess.TimeoutExpired) as exc:
            out.append(f'$ {" ".join(cmd)}: {exc}')
    return '\n'.join(out) or '(no py-spy or gdb here to show where it waits)'


class Graph:
    """The processes of one graph, started on entering ``with``; whatever still runs is killed on leaving."""

    def __init__(self, executables: dict[str, str], log_dir: Path, env: dict, overrides=(), extra_args=None) -> None:
        self.executables, self.log_dir, self.env, self.overrides = dict(executables), log_dir, env, overrides
        self.extra_args = dict(extra_args or {})      # exe -> more ROS arguments, after node_args'
        self.procs: dict[str, subprocess.Popen] = {}
        self.stacks: dict[str, str] = {}     # exe -> its threads' stacks, taken when it did not stop

    def __enter__(self) -> 'Graph':
        try:
            for exe, path in self.executables.items():
                with open(self.log_path(exe), 'w') as log:
                    self.procs[exe] = subprocess.Popen(node_args(exe, path, self.overrides)
                                                       + list(self.extra_args.get(exe, ())), stdout=log,
                                                       stderr=subprocess.STDOUT, env=self.env, cwd=self.log_dir,
                                                       start_new_session=True)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()

    def log_path(self, exe: str) -> Path:
        return self.log_dir / f'{exe}.log'

    def log(self, exe: str) -> str:
        path = self.log_path(exe)
        return path.read_text(errors='replace') if path.exists() else ''

    def logs(self, exes) -> str:
        return '\n'.join(f'--- {exe}\n{self.log(exe)[-2000:]}' for exe in exes)

    def wait_for_log(self, exe: str, text: str, timeout_s: float = START_TIMEOUT_S, others_alive: bool = True) -> None:
        """Until ``text`` is in the log of ``exe``; fails if it does not come, or (``others_alive``)
        another process exits meanwhile."""
        end = time.monotonic() + timeout_s
        while text not in self.log(exe):
            dead = {e: p.returncode for e, p in self.procs.items()
                    if p.poll() is not None and (others_alive or e == exe)}
            assert not dead, f'exited while waiting for {text!r} from {exe}: {dead}\n{self.logs(dead)}'
            assert time.monotonic() < end, f'{exe}: no {text!r} in {timeout_s} s:\n{self.log(exe)[-3000:]}'
            time.sleep(0.1)

    def stop(self, sig, exes=None) -> dict:
        """Send ``sig`` to the running processes (all, or ``exes``) at once; every exit code."""
        for exe, p in self.procs.items():
            if (exes is None or exe in exes) and p.poll() is None:
                p.send_signal(sig)
        codes = {}
        for exe, p in self.procs.items():
            try:
                codes[exe] = p.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                codes[exe] = 'still running'
                self.stacks[exe] = stacks_of(p.pid)
        return codes

    def assert_clean(self, codes: dict) -> None:
        """Every process exited with 0 and printed no traceback, FATAL or RCLError."""
        for exe in self.procs:
            out = self.log(exe)
            assert codes[exe] == 0, f'{exe}: exit {codes[exe]}:\n{out[-3000:]}\n{self.stacks.get(exe, "")}'
            bad = [w for w in BAD_WORDS if w in out]
            assert not bad, f'{exe} printed {bad}:\n{out[-3000:]}'
