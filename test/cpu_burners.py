"""Two CPU burners for tests whose claim must hold on a loaded machine.

``burning(seconds)`` starts ``stress-ng --cpu 2 --timeout <seconds>`` when stress-ng is
installed, else two Python processes that spin for ``seconds``; both stop by themselves
after that time and are stopped on leaving the block whatever happens in it.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys

BUSY_LOOP = 'import time\nend = time.monotonic() + {s}\nwhile time.monotonic() < end:\n    pass\n'


@contextlib.contextmanager
def burning(seconds: float, n: int = 2):
    """Run the block with ``n`` CPU burners, each bounded to ``seconds`` of wall time."""
    stress = shutil.which('stress-ng')
    if stress:
        cmds = [[stress, '--cpu', str(n), '--timeout', f'{int(seconds)}s', '--quiet']]
    else:
        cmds = [[sys.executable, '-c', BUSY_LOOP.format(s=float(seconds))] for _ in range(n)]
    procs = [subprocess.Popen(c, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
             for c in cmds]
    try:
        yield 'stress-ng' if stress else 'python'
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait()
