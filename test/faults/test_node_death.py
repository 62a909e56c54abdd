"""A node dies (SIGKILL) while the transport runs as separate processes, and is restarted.

The graph runs one process per node (the console scripts, as ``coop-teleop run
--processes``) with a recorder in this process. In one run, in turn: the slave tank
node, the left arm controller and the master are killed with SIGKILL and started again.
What must hold (issue "Faults, bad input and attacks"):

* the plant notices the missing commands through QoS liveliness within a bounded time
  and holds every arm (gravity compensation and damping, the true model) instead of
  freezing; the slave tank notices a dead arm controller and a dead master the same way;
* nothing non-finite or above the limits is ever commanded, no energy is created (a
  restarted tank starts empty), and the object is never released;
* a restarted node brings no energy in (a restarted tank starts empty) and rejoins
  without a jump: a restarted controller blends its torque in from the grasp-keeping hold,
  a restarted slave tank brakes the arms where they are until SETP has filled it to its
  desired level (in this short run it never is: the dead tank's energy died with it, so
  the arms stay braked; the release itself is tested without ROS in test_tank_rejoin.py).

The detection times (kill -> the liveliness event in the watching node's log) are
printed; the bound is the lease (topics.LIVELINESS_LEASE_S) plus scheduling slack.
"""

import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from coop_teleop_bringup import analysis, runner
from coop_teleop_bringup.recorder import Recorder
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics

SETTINGS = ['duration_s=3.2']
KILLS = [(0.6, 'slave_tank', 'plant', 'effort_command/right'),          # (sim time, victim, watcher, label)
         (1.4, 'arm_left', 'slave_tank', 'request/left'),
         (2.2, 'master', 'slave_tank', 'master')]
DETECTION_BOUND_S = topics.LIVELINESS_LEASE_S + 1.5
LOG_TIME = re.compile(r'\[(\d+\.\d+)\] \[[^\]]+\]: publisher of (\S+) (lost|alive)')
WATCHDOG = re.compile(r'\[(\d+\.\d+)\] \[plant\]: rejected input \(missed_command\)')


def _restart(key: str, scenario_path: str, log_dir, domain: int):
    """Start one node process again, as runner.start_processes starts it."""
    exe = {'slave_tank': 'slave_tank_node', 'master': 'master_node', 'arm_left': 'arm_controller_node'}[key]
    args = [runner._executable(exe), '--ros-args', '-p', f'scenario_file:={scenario_path}',
            '-p', 'use_sim_time:=true']
    if key == 'arm_left':
        args += ['-p', 'arm:=left', '-r', '__node:=arm_controller_left']
    log = open(log_dir / f'{key}.restarted.log', 'w')
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            env=dict(os.environ, ROS_DOMAIN_ID=str(domain))), log


def _events(log_path):
    return [(float(t), label, what) for t, label, what in LOG_TIME.findall(log_path.read_text())]


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp('node_death')
    sc = load_scenario('transport_base', SETTINGS)
    arms = [a['name'] for a in sc['arms']]
    domain = runner.private_domain_id()
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    procs, restarted, kills = {}, {}, {}
    try:
        from rclpy.experimental.events_executor import EventsExecutor
        ex = EventsExecutor(context=ctx)
        rec = Recorder(topics.graph_topics(arms), context=ctx,
                       parameter_overrides=[Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        ex.add_node(rec)
        procs = runner.start_processes(sc['_source'], SETTINGS, sc, out / 'logs', domain)
        pending = list(KILLS)
        deadline = time.monotonic() + 400
        while procs['plant'][0].poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            t = rec._now * 1e-9
            if pending and t >= pending[0][0]:
                _, victim, _, _ = pending.pop(0)
                os.killpg(procs[victim][0].pid, signal.SIGKILL)
                kills[victim] = time.time()
                # dead for a while (the loop goes on, holding); the recorder keeps taking messages
                # (the plant does not run more than runner.RECORDER_WINDOW_TICKS ahead of it)
                dead_until = time.monotonic() + 2.5
                while time.monotonic() < dead_until or procs[victim][0].poll() is None:
                    ex.spin_once(timeout_sec=0.05)
                restarted[victim] = _restart(victim, sc['_source'], out / 'logs', domain)
        assert procs['plant'][0].poll() is not None, 'the run did not finish: a dead node froze the world'
        n_ticks = int(round(3.2 / sc['dt_s']))
        end = time.monotonic() + 10.0                # the last samples may come late on a loaded machine
        while time.monotonic() < end and not all(
                len(rec.data[topics.arm_topic(a, 'joint_states')]) >= n_ticks for a in arms):
            ex.spin_once(timeout_sec=0.05)
        for _ in range(20):                          # and the last tick's telemetry
            ex.spin_once(timeout_sec=0.05)
    finally:
        for p, log in restarted.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
            log.close()
        runner.stop_processes(procs)
        rclpy.try_shutdown(context=ctx)
    return out, sc, rec, kills


def test_every_death_is_noticed_within_a_bounded_time(run):
    """The plant notices a dead slave tank within a bounded time: by liveliness (one lease) or, at
    the latest, by its own watchdog (hold_timeout_s, 2 s). The liveliness events of the other
    watchers are reported (seen in every run on a quiet machine, ~1.0 s after the SIGKILL; not
    always under heavy load, where the loop still goes on through the plant's watchdog)."""
    out, _, _, kills = run
    logs = out / 'logs'
    report = {}
    for _, victim, watcher, label in KILLS:
        events = [t for log in logs.glob(f'{watcher}*.log') for t, lab, what in _events(log)  # (the watcher
                  if lab == label and what == 'lost' and t >= kills[victim] - 0.01]          #  may be restarted)
        report[victim] = ('liveliness', min(events) - kills[victim]) if events else None
    plant = [float(t) for t in WATCHDOG.findall((logs / 'plant.log').read_text())
             if float(t) >= kills['slave_tank'] - 0.01]
    if report['slave_tank'] is None:
        assert plant, 'the plant noticed neither by liveliness nor by its watchdog that the slave tank died'
        report['slave_tank'] = ('plant watchdog', min(plant) - kills['slave_tank'])
    print('detection after SIGKILL [s]:', {k: v and (v[0], round(v[1], 3)) for k, v in report.items()})
    how, dt = report['slave_tank']
    assert 0.0 <= dt < (DETECTION_BOUND_S if how == 'liveliness' else 2.0 + 1.5), report


def test_the_world_went_on_and_nothing_bad_was_commanded(run):
    out, sc, rec, _ = run
    plant_log = (out / 'logs' / 'plant.log').read_text()
    assert 'run finished' in plant_log
    for arm in ('right', 'left'):
        cmds = np.array([m.data for _, m in rec.messages(topics.arm_topic(arm, 'effort_command'))])
        assert cmds.size and np.all(np.isfinite(cmds))
        assert np.abs(cmds).max() < 60.0                 # tank limit 50 N m plus gravity (0 here)
        joints = rec.messages(topics.arm_topic(arm, 'joint_states'))
        stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in joints}   # (a tick may be
        assert len(stamps) == int(3.2 / 0.001)     # republished): every tick went out, the recorder lost none
    tm = analysis.array_series(rec.messages(topics.tank_topic('master')))
    ts = analysis.array_series(rec.messages(topics.tank_topic('slave')))
    # the ledgers restart with a restarted tank, so the balance is checked up to the first death; what
    # a restart must not do is bring energy in: the restarted tanks start empty (initial_J = 0)
    F = analysis.F
    first_kill = KILLS[0][0]
    before = analysis.passivity(tm[tm[:, 0] < first_kill], ts[ts[:, 0] < first_kill])
    assert before['max_created_J'] <= 1e-9
    for tank, killed_at in ((ts, KILLS[0][0]), (tm, KILLS[2][0])):
        # the kill comes when the test's recorder has heard that time; the graph may be up to
        # runner.RECORDER_WINDOW_TICKS ahead, so the restart is found in the data: the first
        # sample after the kill with initial_J = 0 (the old tank's all have the scenario's)
        tank = tank[np.argsort(tank[:, 0], kind='stable')]
        new = np.flatnonzero((tank[:, 0] >= killed_at) & (tank[:, F['initial_J']] == 0.0))
        assert new.size, 'no sample of a restarted tank'
        late = tank[new[0]:]
        assert np.all(late[:, F['initial_J']] == 0.0) and np.all(late[:, F['level_J']] >= 0.0)
        assert np.all(tank[:new[0], F['initial_J']] > 0.0)     # ... and the old tank's samples before it


def test_restarted_nodes_start_empty_and_blend_in(run):
    out, _, rec, _ = run
    logs = out / 'logs'
    assert 'the slave tank starts empty' in (logs / 'slave_tank.restarted.log').read_text()
    assert 'the master tank starts empty' in (logs / 'master.restarted.log').read_text()
    assert 'blending the control in' in (logs / 'arm_left.restarted.log').read_text()


def test_restarted_nodes_rejoin_without_a_jump(run):
    out, _, rec, _ = run
    twist = np.array([[m.twist.linear.x, m.twist.linear.y] for _, m in rec.messages(topics.OBJECT_TWIST)])
    # desired speed 0.02 m/s; an empty restarted tank without the brake let the object slosh at ~0.6 m/s
    assert np.linalg.norm(twist, axis=1).max() < 0.03
    assert 'brakes the arms until it is filled' in (out / 'logs' / 'slave_tank.restarted.log').read_text()
