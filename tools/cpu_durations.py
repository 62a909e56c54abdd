"""pytest plugin: CPU seconds and wall seconds of each test, appended to a TSV file.

CPU is user + system time of the pytest process and of its children it has waited for (node
processes, colcon, burners), the deltas of ``resource.getrusage`` over the test's whole run
protocol: a module- or session-scoped fixture counts in the first test that uses it. CPU depends
far less on the machine's load than wall time does, so it ranks tests on a shared machine.

    PYTHONPATH=tools CPU_DUR_OUT=/tmp/cpu.tsv python -m pytest -p cpu_durations test/faults
    awk -F'\\t' '{split($3, a, "::"); s[a[1]] += $1} END {for (f in s) print s[f], f}' /tmp/cpu.tsv | sort -rn

Each line: CPU [s], wall [s], test id. The file is appended to, never truncated.
"""

import os
import resource
import time

import pytest

OUT = os.environ.get('CPU_DUR_OUT', 'cpu_durations.tsv')


def _cpu() -> float:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    cpu, wall = _cpu(), time.perf_counter()
    yield
    with open(OUT, 'a') as f:
        f.write(f'{_cpu() - cpu:.2f}\t{time.perf_counter() - wall:.2f}\t{item.nodeid}\n')
