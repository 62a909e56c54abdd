"""The master side and the slave side on two hosts: two network namespaces joined by a veth pair.

The test (as root) makes the hosts ``ctm<pid>`` (master, 10.78.0.1) and ``cts<pid>`` (slave side,
10.78.0.2), each with only its end of the veth pair and loopback, a multicast route for
DDS discovery, and Fast DDS restricted to UDPv4 (its shared-memory transport would
otherwise cross the namespaces through /dev/shm). The runner, inside ``cts<pid>``, starts
every node as its own process there (plant, relay, slave tank, arm controllers, its
recorder) except the master, which it starts inside ``ctm<pid>``. The run must match the
same run in one process (the suite's shared 1 s ``transport_base_run``): the same lockstep
ticks, the grasp kept, no energy created, and the object where the in-process run puts it
(to the tolerance of the multi-process test: DDS may deliver a cross-process message a tick
later). The veth counters prove the
traffic really crossed the link. Skipped, with the reason, where namespaces cannot be made.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coop_teleop_bringup import runner

# named per test process: two test processes at once (xdist workers, two checkouts' suites) make
# hosts of their own; a veth name has at most 15 characters
MASTER_NS, SLAVE_NS = f'ctm{os.getpid()}', f'cts{os.getpid()}'
VETH_M, VETH_S = f'vm{os.getpid()}', f'vs{os.getpid()}'
SETTINGS = ['duration_s=1.0']      # those of transport_base_run, the one-process reference


def _ip(*args, check=True):
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check)


def _veth_bytes(ns, dev):
    out = _ip('-n', ns, '-s', 'link', 'show', dev).stdout.splitlines()
    rx = int(out[out.index(next(l for l in out if 'RX:' in l)) + 1].split()[0])
    tx = int(out[out.index(next(l for l in out if 'TX:' in l)) + 1].split()[0])
    return rx + tx


@pytest.fixture(scope='module')
def hosts():
    if os.geteuid() != 0 or shutil.which('ip') is None:
        pytest.skip('two-host test needs root and iproute2 (ip netns) to make its network namespaces')
    for ns in (MASTER_NS, SLAVE_NS):
        _ip('netns', 'del', ns, check=False)
    try:
        _ip('netns', 'add', MASTER_NS)
        _ip('netns', 'add', SLAVE_NS)
        _ip('link', 'add', VETH_M, 'type', 'veth', 'peer', 'name', VETH_S)
        for ns, dev, addr in ((MASTER_NS, VETH_M, '10.78.0.1/24'), (SLAVE_NS, VETH_S, '10.78.0.2/24')):
            _ip('link', 'set', dev, 'netns', ns)
            _ip('-n', ns, 'addr', 'add', addr, 'dev', dev)
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            _ip('-n', ns, 'link', 'set', dev, 'up', 'multicast', 'on')
            _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)
    except subprocess.CalledProcessError as exc:
        for ns in (MASTER_NS, SLAVE_NS):
            _ip('netns', 'del', ns, check=False)
        pytest.skip(f'cannot make network namespaces here: {exc.stderr.strip()}')
    yield
    for ns in (MASTER_NS, SLAVE_NS):
        _ip('netns', 'del', ns, check=False)


def test_master_and_slave_side_on_two_hosts_match_one_process(hosts, tmp_path, transport_base_run):
    one_dir, one = transport_base_run
    assert one['scenario_overrides'] == SETTINGS
    before = _veth_bytes(SLAVE_NS, VETH_S)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    bindir = str(Path(sys.executable).parent)
    env['PATH'] = bindir + os.pathsep + env.get('PATH', '')
    code = ('import json, sys; from coop_teleop_bringup import runner; '
            f's = runner.run("transport_base", sys.argv[1], {SETTINGS!r}, processes=True, progress=False, '
            f'plots=False, bag=False, node_prefix={{"master": ["ip", "netns", "exec", "{MASTER_NS}"]}}); '
            'print(json.dumps(s["passivity"]))')
    proc = subprocess.run(['ip', 'netns', 'exec', SLAVE_NS, sys.executable, '-c', code, str(tmp_path / 'two')],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    crossed = _veth_bytes(SLAVE_NS, VETH_S) - before
    assert crossed > 100_000, crossed               # the master's streams went over the veth pair
    two = json.loads((tmp_path / 'two' / 'summary.json').read_text())
    assert two['passivity']['max_created_J'] <= 1e-9
    assert not two['metrics']['contact_released']
    assert two['messages_recorded'][f'/clock'] == one['messages_recorded']['/clock']
    obj_one = np.loadtxt(one_dir / 'timeseries' / 'object.csv', delimiter=',', skiprows=1)
    obj_two = np.loadtxt(tmp_path / 'two' / 'timeseries' / 'object.csv', delimiter=',', skiprows=1)
    assert obj_one.shape == obj_two.shape
    assert np.abs(obj_one[:, 1:4] - obj_two[:, 1:4]).max() < 5e-3
