"""The simulated graph in real time (``run(..., real_time=True)``, docs/realtime.md), in one process.

A real-time run completes whatever the machine's speed, waits on no lockstep trigger (the
relay publishes no lockstep/relay_done nor relay_delivered, no node rejects a
``lockstep_*`` wait, every tick applied a command without waiting for one), counts its
deadlines consistently (ticks done + missed = deadlines passed; every tick applied a fresh,
a held-over or the hold command), reports its statistics in ``summary['realtime']`` and on
/diagnostics, and keeps the energy balance. The achieved rate is the machine's and is not
asserted; with two CPU burners and a 10 kHz schedule no machine keeps up, so misses are
certain and must be reported, and passivity must still hold.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from cpu_burners import burning

from coop_teleop_bringup.graph import graph_specs
from coop_teleop_bringup.runner import run
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_sim.plant_node import REALTIME_STATUS

BURN_S = 900           # a bound only: the burners stop when the run is over
STATISTICS = ('ticks', 'missed_deadlines', 'deadlines_passed', 'period_s', 'keeping_up', 'period_p50_s',
              'period_p99_s', 'period_max_s', 'lateness_p50_s', 'lateness_p99_s', 'lateness_max_s')


class Watcher(Node):
    """Counts the lockstep triggers (there must be none) and keeps the plant's real-time statuses."""

    def __init__(self, context) -> None:
        super().__init__('realtime_watcher', context=context)
        self.lockstep = {topics.RELAY_DONE: 0, topics.RELAY_DELIVERED: 0}
        self.statuses = []
        self.create_subscription(Clock, topics.RELAY_DONE, lambda m: self._count(topics.RELAY_DONE),
                                 topics.CONTROL_QOS)
        self.create_subscription(Float64MultiArray, topics.RELAY_DELIVERED,
                                 lambda m: self._count(topics.RELAY_DELIVERED), topics.CONTROL_QOS)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, topics.RECORD_QOS)

    def _count(self, topic) -> None:
        self.lockstep[topic] += 1

    def _on_diagnostics(self, msg) -> None:
        self.statuses += [s for s in msg.status if s.name == REALTIME_STATUS]


def real_time_run(tmp_path, scenario, overrides):
    watchers = []

    def extra(context):
        watchers.append(Watcher(context))
        return watchers
    summary = run(scenario, tmp_path, overrides, progress=False, plots=False, bag=False, snapshots=False,
                  real_time=True, extra_nodes=extra)
    return summary, watchers[0]


def check_real_time_run(summary, watcher, n_ticks, arms):
    assert summary['real_time'] is True and not summary['interrupted']
    stats = summary['realtime']['plant']
    assert set(STATISTICS) <= set(stats), stats
    assert stats['ticks'] == n_ticks == summary['plant']['ticks']
    assert stats['ticks'] + stats['missed_deadlines'] == stats['deadlines_passed']
    assert stats['keeping_up'] == (stats['missed_deadlines'] <= 0.01 * stats['deadlines_passed'])
    assert 0 < stats['period_p50_s'] <= stats['period_p99_s'] <= stats['period_max_s']
    assert 0 <= stats['lateness_p50_s'] <= stats['lateness_max_s'] < stats['period_s']
    for arm in arms:
        used = [stats[f'command_{arm}_{kind}'] for kind in ('fresh', 'reused', 'held')]
        assert sum(used) == n_ticks, (arm, used)
        assert stats[f'command_{arm}_fresh'] > 0
    # nobody waited on a lockstep trigger
    assert watcher.lockstep == {topics.RELAY_DONE: 0, topics.RELAY_DELIVERED: 0}
    waits = {node: [r for r in reasons if r.startswith('lockstep_')] for node, reasons in summary['rejections'].items()}
    assert not any(waits.values()), waits
    plant = summary['plant']
    assert (plant['missed_ticks'], plant['republished_ticks'], plant['recorder_waits']) == (0, 0, 0)
    # the same figures on /diagnostics: the last status is the run's end
    assert watcher.statuses, 'no real-time status on /diagnostics'
    last = {kv.key: kv.value for kv in watcher.statuses[-1].values}
    assert int(last['ticks']) == n_ticks and int(last['missed_deadlines']) == stats['missed_deadlines']
    assert summary['passivity']['max_created_J'] <= 1e-9
    return stats


def test_a_real_time_run_completes_waits_for_nothing_and_counts_its_deadlines(tmp_path):
    summary, watcher = real_time_run(tmp_path, 'onedof_case2', ['duration_s=2'])
    check_real_time_run(summary, watcher, 2000, ['slave'])
    assert summary['metrics'] is not None


@pytest.mark.exclusive                  # its burners take both cores: no other xdist worker's test beside it
def test_under_cpu_load_the_real_time_run_completes_reports_its_misses_and_stays_passive(tmp_path):
    # 10 kHz: a tick's messages through rclpy cost more than 0.1 ms on any machine, so with
    # both cores burning, deadlines are missed for certain
    with burning(BURN_S):
        summary, watcher = real_time_run(tmp_path, 'onedof_case2', ['dt_s=0.0001', 'duration_s=0.2'])
    stats = check_real_time_run(summary, watcher, 2000, ['slave'])
    assert stats['missed_deadlines'] > 0 and not stats['keeping_up']
    assert any(s.level == DiagnosticStatus.WARN for s in watcher.statuses)


def test_lockstep_stays_the_default(tmp_path):
    summary = run('onedof_case2', tmp_path, ['duration_s=0.05'], progress=False, plots=False, bag=False,
                  snapshots=False)
    assert 'realtime' not in summary and 'realtime' not in summary['plant'] and 'real_time' not in summary


def test_the_graph_description_carries_real_time_to_every_way_of_starting_the_graph():
    sc = load_scenario('transport_base')
    lockstep, rt = graph_specs(sc, separate_processes=True, recorder=True), \
        graph_specs(sc, separate_processes=True, recorder=True, real_time=True)
    assert rt['plant'].parameters['real_time'] is True and 'real_time' not in lockstep['plant'].parameters
    assert rt['relay'].parameters['poll_period_s'] == sc.dt_s and 'poll_period_s' not in lockstep['relay'].parameters
    assert rt['master'].parameters['trigger_topic'] == topics.CLOCK and 'trigger_topic' not in lockstep['master'].parameters
    # real time waits for nobody: no ready reports, no recorder window
    assert 'expected_ready' not in rt['plant'].parameters and 'recorder_window_ticks' not in rt['plant'].parameters
    # the relay's own /clock subscription is gone, the master's trigger is one: the same count
    assert rt.clock_subscribers == lockstep.clock_subscribers
    assert '-p' in rt['plant'].command('plant_node', sc.source, []) and \
        'real_time:=true' in rt['plant'].command('plant_node', sc.source, [])
    with pytest.raises(ValueError):
        graph_specs(sc, hardware=True, real_time=True)


def test_real_time_as_processes_completes_and_reports_from_diagnostics(tmp_path):
    """One process per node: the summary's statistics come from the plant's last /diagnostics
    status, and the energy balance holds although a tank may serve an older tick after it
    received energy its peer sent at a later stamp (analysis.passivity bounds that lead by
    the packets each tank sent)."""
    summary = run('onedof_case2', tmp_path, ['duration_s=0.5'], progress=False, plots=False, bag=False,
                  snapshots=False, real_time=True, processes=True)
    assert summary['real_time'] is True and not summary['interrupted']
    assert set(summary['process_exit_codes'].values()) == {0}
    stats = summary['realtime']['plant']
    assert set(STATISTICS) <= set(stats), stats
    assert stats['ticks'] == 500
    assert stats['ticks'] + stats['missed_deadlines'] == stats['deadlines_passed']
    assert sum(stats[f'command_slave_{k}'] for k in ('fresh', 'reused', 'held')) == 500
    assert summary['passivity']['max_created_J'] <= 1e-9


def test_sigint_mid_run_stops_a_real_time_run_cleanly_and_keeps_its_statistics(tmp_path):
    """``coop-teleop run --real-time`` stopped by SIGINT 1.5 s (wall) into the run, long before
    its end: exit 0, no traceback, the summary says interrupted and holds the statistics of the
    ticks that ran."""
    out, log = tmp_path / 'run', tmp_path / 'runner.log'
    args = [sys.executable, '-m', 'coop_teleop_bringup.cli', 'run', 'onedof_case2', '--real-time', '--out', str(out),
            '--set', 'duration_s=600', '--no-snapshots', '--no-plots', '--no-bag', '--no-progress']
    with open(log, 'w') as stderr:
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
    try:
        t_end = time.monotonic() + 300.0             # generous: the machine may be loaded
        while 'starting real-time run' not in log.read_text() and proc.poll() is None and time.monotonic() < t_end:
            time.sleep(0.2)
        time.sleep(1.5)                              # the plant steps whether or not the graph keeps up
        assert proc.poll() is None, log.read_text()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = log.read_text()
    assert code == 0 and 'Traceback' not in text, text
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['interrupted'] is True
    stats = summary['realtime']['plant']
    assert 0 < stats['ticks'] < 600_000 and stats['ticks'] == summary['plant']['ticks']
    assert stats['ticks'] + stats['missed_deadlines'] == stats['deadlines_passed']
    assert summary['passivity']['max_created_J'] <= 1e-9
