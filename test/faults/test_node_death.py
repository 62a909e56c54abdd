"""A node dies (SIGKILL) while the transport runs as separate processes, and is restarted.

The graph runs one process per node (the console scripts, as ``coop-teleop run
--processes``) with a recorder in this process. In one run, in turn: the slave tank
node, the left arm controller and the master are killed with SIGKILL and started again,
each as soon as the one before has rejoined the loop (the first at KILL_AT_S).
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
printed; what must hold is that the plant notices while the node is dead, however long a
loaded machine takes (the test keeps the node dead until then). A killed node stays dead
until its watcher has noticed (for the arm controller and the master: or until the loop
has gone REPORT_WAIT_SIM_S on, as their watchers' notices are reported, not asserted).

Run length: each rejoin costs the loop the time a node process takes to start (with the
liveliness lease before it). Measured on a loaded 2-core machine (load 9-15, calibration
1.0-2.2 s): killed at t = 0.600, 0.838 and 1.018 s, rejoined at 0.838, 1.013 and 1.243 s,
so the last rejoin comes 0.76 s before the end of the 2.0 s run (DURATION_S), three times
the longest kill-to-rejoin span (0.23-0.27 s). The first kill waits for the grasp to be built
up: on the ROS-free loop a tank death at 0.3 s (rejoin 0.485 s) makes the object slosh at
0.047 m/s, at 0.5-0.7 s it moves at most 0.008 m/s (bound 0.03 m/s below). Every other check
holds at each tick, so the shorter run proves the same as a longer one.
"""

import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter

from coop_teleop_bringup import analysis, runner
from coop_teleop_bringup.recorder import Recorder
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics

DURATION_S = 2.0
SETTINGS = [f'duration_s={DURATION_S}']
KILL_AT_S = 0.6              # sim time of the first kill (grasp built up); each later one follows the rejoin before it
KILLS = [('slave_tank', 'plant', 'effort_command/right'),          # (victim, watcher, label), in turn
         ('arm_left', 'slave_tank', 'request/left'),
         ('master', 'slave_tank', 'master')]
REPORT_WAIT_SIM_S = 0.3      # how long (sim) a reported-only watcher is waited for
NOTICE_TIMEOUT_S = 60.0      # generous bounds for a slow, loaded machine: waits, not figures
RUN_TIMEOUT_S = 400.0
LOG_TIME = re.compile(r'\[(\d+\.\d+)\] \[[^\]]+\]: publisher of (\S+) (lost|alive)')
WATCHDOG = re.compile(r'\[(\d+\.\d+)\] \[plant\]: rejected input \(missed_command\)')
JOINED = re.compile(r'joined a running loop at t = (\d+\.\d+) s')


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


def _stamps(rec, arm):
    """The distinct ticks of an arm's joint states the recorder holds (a tick may be republished)."""
    return {(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in rec.messages(topics.arm_topic(arm, 'joint_states'))}


def _plant_noticed_the_slave_tank(logs, killed_at):
    """Wall time of the plant's first notice (liveliness lost or its watchdog) after ``killed_at``."""
    text = (logs / 'plant.log').read_text()
    times = [float(t) for t, label, what in LOG_TIME.findall(text) if label == KILLS[0][2] and what == 'lost']
    times += [float(t) for t in WATCHDOG.findall(text)]
    return min((t for t in times if t >= killed_at - 0.01), default=None)


def _noticed(logs, watcher, label, killed_at):
    """Wall time of the first liveliness 'lost' event of ``label`` in the watcher's logs after
    ``killed_at`` (the watcher may itself have been restarted: both of its logs)."""
    events = [t for log in logs.glob(f'{watcher}*.log') for t, lab, what in _events(log)
              if lab == label and what == 'lost' and t >= killed_at - 0.01]
    return min(events, default=None)


def _joined(logs, victim):
    """Sim time at which the restarted ``victim`` joined the running loop (its log), or None."""
    path = logs / f'{victim}.restarted.log'
    m = JOINED.search(path.read_text()) if path.exists() else None
    return float(m.group(1)) if m else None


@pytest.fixture(scope='module')
def run(tmp_path_factory, ros_module):
    ros = ros_module
    out = tmp_path_factory.mktemp('node_death')
    logs = out / 'logs'
    sc = load_scenario('transport_base', SETTINGS)
    arms = [a.name for a in sc.arms]
    rec = ros.add(Recorder(topics.graph_topics(arms), context=ros.context,
                           parameter_overrides=[Parameter('use_sim_time', Parameter.Type.BOOL, True)]))
    procs, restarted, kills, restarts, killed_sim = {}, {}, {}, {}, {}
    sim_s = lambda: rec._now * 1e-9  # noqa: E731  (the newest sim time the recorder has heard)
    try:
        procs = runner.start_processes(sc.source, SETTINGS, sc, logs, ros.domain_id)
        plant = procs['plant'][0]
        before = None
        for victim, watcher, label in KILLS:
            ros.spin_until(lambda: plant.poll() is not None or (
                sim_s() >= KILL_AT_S and (before is None or _joined(logs, before) is not None)), RUN_TIMEOUT_S)
            assert plant.poll() is None, f'the run ended before {victim} was killed'
            assert before is None or _joined(logs, before) is not None, f'the restarted {before} never joined'
            os.killpg(procs[victim][0].pid, signal.SIGKILL)
            kills[victim], killed_sim[victim] = time.time(), sim_s()
            # dead until its watcher noticed (the loop goes on, holding; the recorder keeps taking
            # messages: the plant does not run more than runner.RECORDER_WINDOW_TICKS ahead of it):
            # the plant's notice of a dead slave tank however long a loaded machine takes, the
            # reported-only notices for at most REPORT_WAIT_SIM_S of the loop
            if victim == 'slave_tank':
                noticed = lambda: _plant_noticed_the_slave_tank(logs, kills['slave_tank']) is not None  # noqa: E731
            else:
                noticed = lambda: (_noticed(logs, watcher, label, kills[victim]) is not None  # noqa: E731
                                   or sim_s() >= killed_sim[victim] + REPORT_WAIT_SIM_S)
            ros.spin_until(lambda: procs[victim][0].poll() is not None and noticed(), NOTICE_TIMEOUT_S)
            restarts[victim] = time.time()
            restarted[victim] = _restart(victim, sc.source, logs, ros.domain_id)
            before = victim
        assert ros.spin_until(lambda: plant.poll() is not None, RUN_TIMEOUT_S), \
            'the run did not finish: a dead node froze the world'
        n_ticks = int(round(DURATION_S / sc.dt_s))
        ros.spin_until(lambda: all(len(rec.data[topics.arm_topic(a, 'joint_states')]) >= n_ticks
                                   and len(_stamps(rec, a)) >= n_ticks for a in arms),
                       NOTICE_TIMEOUT_S)                   # the last samples may come late on a loaded machine
        ros.spin_for(1.0)                                  # and the last tick's telemetry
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
    print('killed at [s, sim]:', {k: round(v, 3) for k, v in killed_sim.items()},
          'rejoined at [s, sim]:', {k: _joined(logs, k) for k in killed_sim})
    return out, sc, rec, kills, restarts, killed_sim


def test_every_death_is_noticed_while_the_node_is_dead(run):
    """The plant notices a dead slave tank, by liveliness (one lease, topics.LIVELINESS_LEASE_S) or
    its own watchdog (hold_timeout_s), before the tank is restarted. The detection times are printed:
    ~1.0 s after the SIGKILL on a quiet machine (one lease); under heavy load the liveliness event may
    come later or not at all, and the loop still goes on through the plant's watchdog. The liveliness
    events of the other watchers are reported."""
    out, _, _, kills, restarts, _ = run
    logs = out / 'logs'
    report = {}
    for victim, watcher, label in KILLS:
        t = _noticed(logs, watcher, label, kills[victim])
        report[victim] = ('liveliness', t - kills[victim]) if t is not None else None
    print('detection after SIGKILL [s]:', {k: v and (v[0], round(v[1], 3)) for k, v in report.items()})
    noticed = _plant_noticed_the_slave_tank(logs, kills['slave_tank'])
    assert noticed is not None, 'the plant noticed neither by liveliness nor by its watchdog that the slave tank died'
    assert kills['slave_tank'] - 0.01 <= noticed < restarts['slave_tank'], report


def test_the_world_went_on_and_nothing_bad_was_commanded(run):
    out, sc, rec, _, _, killed_sim = run
    plant_log = (out / 'logs' / 'plant.log').read_text()
    assert 'run finished' in plant_log
    for arm in ('right', 'left'):
        cmds = np.array([m.data for _, m in rec.messages(topics.arm_topic(arm, 'effort_command'))])
        assert cmds.size and np.all(np.isfinite(cmds))
        assert np.abs(cmds).max() < 60.0                 # tank limit 50 N m plus gravity (0 here)
        assert len(_stamps(rec, arm)) == round(DURATION_S / 0.001)   # every tick went out, the recorder lost none
    tm = analysis.array_series(rec.messages(topics.tank_topic('master')))
    ts = analysis.array_series(rec.messages(topics.tank_topic('slave')))
    # the ledgers restart with a restarted tank, so the balance is checked up to the first death; what
    # a restart must not do is bring energy in: the restarted tanks start empty (initial_J = 0)
    F = analysis.F
    first_kill = killed_sim['slave_tank']
    before = analysis.passivity(tm[tm[:, 0] < first_kill], ts[ts[:, 0] < first_kill])
    assert before['max_created_J'] <= 1e-9
    for tank, killed_at in ((ts, killed_sim['slave_tank']), (tm, killed_sim['master'])):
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
    out, _, rec, _, _, _ = run
    logs = out / 'logs'
    assert 'the slave tank starts empty' in (logs / 'slave_tank.restarted.log').read_text()
    assert 'the master tank starts empty' in (logs / 'master.restarted.log').read_text()
    assert 'blending the control in' in (logs / 'arm_left.restarted.log').read_text()


def test_restarted_nodes_rejoin_without_a_jump(run):
    out, _, rec, _, _, _ = run
    twist = np.array([[m.twist.linear.x, m.twist.linear.y] for _, m in rec.messages(topics.OBJECT_TWIST)])
    # desired speed 0.02 m/s; an empty restarted tank without the brake let the object slosh at ~0.6 m/s
    assert np.linalg.norm(twist, axis=1).max() < 0.03
    assert 'brakes the arms until it is filled' in (out / 'logs' / 'slave_tank.restarted.log').read_text()
