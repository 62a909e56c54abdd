"""The set-up script says clearly what is missing when no Python 3.12 can be found."""

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_dev_sh_without_python_312_fails_with_a_clear_message(tmp_path):
    env = {'PATH': '/usr/bin:/bin', 'HOME': str(tmp_path), 'COOP_TELEOP_VENV': str(tmp_path / 'venv'),
           'PYTHON312': str(tmp_path / 'no-such-python')}
    if any(Path(p).exists() for p in ('/usr/bin/python3.12',)):
        import pytest
        pytest.skip('this machine has a system Python 3.12: the failure path cannot be shown here')
    proc = subprocess.run([str(ROOT / 'dev.sh'), 'env'], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert 'no Python 3.12 found' in proc.stderr
    assert not (tmp_path / 'venv').exists()


def test_dev_sh_rejects_an_unknown_command():
    proc = subprocess.run([str(ROOT / 'dev.sh'), 'frobnicate'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'usage' in proc.stderr
