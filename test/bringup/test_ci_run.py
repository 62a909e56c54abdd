""".ci/run: runs exactly ``./dev.sh test``, prints the machine calibration before and the suite's
wall time after, and exits with the suite's code (a failing suite fails CI).

Run here against a stand-in dev.sh in a copy of the repository's layout, which records how it
was called and exits with a chosen code: the suite itself is what .ci/run runs, not what it tests.
"""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize('code', [0, 1])
def test_ci_run_keeps_the_suite_command_and_its_exit_code(tmp_path, code):
    (tmp_path / '.ci').mkdir()
    shutil.copy(ROOT / '.ci' / 'run', tmp_path / '.ci' / 'run')
    dev = tmp_path / 'dev.sh'
    dev.write_text(f'#!/usr/bin/env bash\necho "$0 $*" > called\nsleep 1\nexit {code}\n')
    dev.chmod(0o755)
    proc = subprocess.run([str(tmp_path / '.ci' / 'run')], cwd='/', capture_output=True, text=True, timeout=120,
                          env=dict(os.environ))
    assert proc.returncode == code, proc.stdout + proc.stderr
    assert (tmp_path / 'called').read_text().split() == ['./dev.sh', 'test']
    before, after = proc.stdout.index('calibration'), proc.stdout.index('wall time')
    assert before < after
    assert re.search(r'calibration \(1e7-iteration pure-Python loop\) \d+\.\d\d s', proc.stdout), proc.stdout
    minutes, seconds = map(int, re.search(r'wall time[^\d]*(\d+) min (\d+) s', proc.stdout).groups())
    assert 1 <= 60 * minutes + seconds < 120                   # it timed the stand-in's second
    assert f'exit code {code}' in proc.stdout
