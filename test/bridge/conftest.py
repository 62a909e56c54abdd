"""Helpers of the hardware-bridge tests: the Robot Raconteur test robot as a subprocess.

Every test picks its own TCP port in 62200-62299 (loopback only) from the block of ten that
this process holds (worker_resources.port_block), so parallel pytest processes do not collide.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import worker_resources

TOOL = ['-m', 'coop_teleop_hardware.rr_test_robot']
PLANAR_Q0 = {'right': [1.155536, 1.537379, 0.448678], 'left': [1.986057, -1.537379, -0.448678]}


def port_for(offset: int) -> int:
    """A port in 62200-62299 for this test process (offset 0-9 within the process's block)."""
    return worker_resources.port_block(os.getpid() % 9) + offset


class RobotService:
    """coop_teleop_hardware.rr_test_robot in a subprocess; stop() and start() again keep the joint angles."""

    def __init__(self, port: int, arms: dict, robot: str = 'planar3', state_file: str = '', extra=()) -> None:
        self.port, self.arms, self.robot, self.state_file, self.extra = port, arms, robot, state_file, list(extra)
        self.proc = None
        self.log = None

    def start(self, timeout: float = 10.0) -> "RobotService":
        specs = [f'{a}={self.robot[a] if isinstance(self.robot, dict) else self.robot}:'
                 + ','.join(str(x) for x in q) for a, q in self.arms.items()]
        args = [sys.executable, *TOOL, '--port', str(self.port)] + specs + self.extra
        if self.state_file:
            args += ['--state-file', self.state_file]
        import tempfile
        self.log = tempfile.NamedTemporaryFile('w+', prefix='rr_test_robot_', suffix='.log', delete=False)
        self.proc = subprocess.Popen(args, stdout=self.log, stderr=subprocess.STDOUT, text=True)
        end = time.monotonic() + timeout + 20.0           # the robot retries a held port for up to 20 s
        while time.monotonic() < end:                     # 'listening' is printed once the services exist
            text = Path(self.log.name).read_text()
            if 'listening' in text:
                return self
            if self.proc.poll() is not None:
                break
            time.sleep(0.02)
        self.proc.kill()
        raise RuntimeError(f'rr_test_robot did not start: {Path(self.log.name).read_text()[-500:]!r}')

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None
        if self.log is not None:                          # a robot that started and stopped: its log goes
            self.log.close()
            Path(self.log.name).unlink(missing_ok=True)
            self.log = None

    def url(self, arm: str, style: str = 'hsc') -> str:
        return f'rr+tcp://127.0.0.1:{self.port}?service={arm}' + ('_robot' if style == 'robot' else '')


@pytest.fixture
def test_robot_factory():
    made = []

    def make(*args, **kwargs):
        r = RobotService(*args, **kwargs)
        made.append(r)
        return r.start()

    yield make
    for r in made:
        r.stop()


def wait_for(cond, timeout: float, step: float = 0.01) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return cond()
