"""The teleoperated transport in real time with the hardware bridge and the RR test robot.

Used by test_rr_transport_graph.py, and runnable on its own to print the figures:

    python test/bridge/rr_graph.py --duration 20 [--restart-at 12] [--style hsc|robot]

Builds the real nodes of the hardware graph (coop_teleop_bringup.graph.graph_specs with
``hardware``) in one process (one rclpy context, EventsExecutor), like the runner does in
lockstep, but on wall-clock time: the bridge instead of the plant, the relay polling every
2 ms, the master on a 100 Hz wall timer; no /clock anywhere.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parent.parent))
from conftest import RobotService, port_for  # noqa: E402
from ros_spin import RosSpin  # noqa: E402
import worker_resources  # noqa: E402

SCENARIO = 'transport_rr_planar'


def run_rr_graph(duration_s: float, restart_at_s: float | None = None, outage_s: float = 1.5,
                 style: str | None = None, port: int | None = None, state_dir: str | None = None,
                 scenario_name: str = SCENARIO, after_reconnect_s: float = 4.0, max_extra_s: float = 60.0) -> dict:
    """The graph for ``duration_s`` s; with a restart, at least ``after_reconnect_s`` s more once the
    bridge is connected again (a slow machine starts the service and reconnects later), at most
    ``max_extra_s`` s beyond ``duration_s``."""
    import dataclasses

    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from coop_teleop_bringup.graph import graph_specs
    from coop_teleop_description.scenario import load_scenario
    from coop_teleop_msgs import topics

    port = port or port_for(5)
    state_dir = state_dir or tempfile.mkdtemp(prefix='rr_graph_')
    base = load_scenario(scenario_name)
    arms = {a.name: a for a in base.arms}
    overrides = []
    for a in arms:
        st = style or base.hardware.arms[a].style
        suffix = '_robot' if st == 'robot' else ''
        overrides += [f'hardware.arms.{a}.url=rr+tcp://127.0.0.1:{port}?service={a}{suffix}',
                      f'hardware.arms.{a}.style={st}']
    scenario = load_scenario(scenario_name, overrides)
    dt = scenario.dt_s
    robot = RobotService(port, {a: spec.q0 for a, spec in arms.items()},
                         robot={a: spec.robot for a, spec in arms.items()},
                         state_file=os.path.join(state_dir, 'state.json')).start()
    ros = RosSpin(int(os.environ.get('ROS_DOMAIN_ID', '0')))
    ctx = ros.context
    nodes = []
    try:
        graph = graph_specs(scenario, hardware=True)
        quiet = dataclasses.replace(graph['bridge'], parameters={**graph['bridge'].parameters, 'stats_period_s': 0.0})
        nodes = [(quiet if spec.key == 'bridge' else spec).build(ctx, scenario_name, overrides) for spec in graph]
        bridge = nodes[graph.keys().index('bridge')]
        rec = {'diag': {a: [] for a in arms}, 'joints': {a: [] for a in arms},
               'command': {a: [] for a in arms}, 'tank_slave': [], 'tank_master': []}
        listener = rclpy.create_node('rr_graph_listener', context=ctx)
        for a in arms:
            listener.create_subscription(Float64MultiArray, topics.arm_topic(a, 'diagnostics'),
                                         lambda m, a=a: rec['diag'][a].append(list(m.data)), topics.PUBLISH_QOS)
            listener.create_subscription(JointState, topics.arm_topic(a, 'joint_states'), lambda m, a=a: rec[
                'joints'][a].append([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9] + list(m.position)),
                topics.PUBLISH_QOS)
            listener.create_subscription(Float64MultiArray, topics.arm_topic(a, 'position_command'),
                                         lambda m, a=a: rec['command'][a].append([time.time()] + list(m.data)),
                                         topics.PUBLISH_QOS)
        for side in ('slave', 'master'):
            listener.create_subscription(Float64MultiArray, topics.tank_topic(side),
                                         lambda m, s=side: rec[f'tank_{s}'].append(list(m.data)), topics.PUBLISH_QOS)
        ros.add(*nodes, listener)
        t0 = time.time()
        events = {}
        stopped = False
        end_s = duration_s
        while time.time() - t0 < end_s:
            ros.executor.spin_once(timeout_sec=0.01)
            now = time.time() - t0
            if stopped:                             # run on until the bridge is back, then after_reconnect_s more
                if 'reconnected_at' not in events and 'restarted_at' in events and bridge.bridge.all_connected:
                    events['reconnected_at'] = time.time()
                end_s = (min(max(duration_s, events['reconnected_at'] - t0 + after_reconnect_s),
                             duration_s + max_extra_s) if 'reconnected_at' in events else duration_s + max_extra_s)
            if restart_at_s is not None and not stopped and now >= restart_at_s:
                robot.stop()
                events['stopped_at'] = time.time()
                stopped = True
            if stopped and 'restart_requested_at' not in events and now >= restart_at_s + outage_s:
                events['restart_requested_at'] = time.time()

                def restart():                     # in a thread: the executor keeps spinning meanwhile
                    robot.start()
                    events['restarted_at'] = time.time()     # the service is up again
                threading.Thread(target=restart, daemon=True).start()
        stats = bridge.stats()
        from coop_teleop_description import load_arm
        result = {'stats': stats, 'events': events, 't0': t0, 'dt': dt,
                  'task_dims': {a: len(spec.task_axes or (0, 1, 2)) for a, spec in arms.items()},
                  'joint_dims': {a: load_arm(spec.robot).n for a, spec in arms.items()},
                  'rejections': {n.get_name(): n.rejections.as_dict() for n in nodes if hasattr(n, 'rejections')},
                  'diag': {a: np.array(v) for a, v in rec['diag'].items()},
                  'joints': {a: np.array(v) for a, v in rec['joints'].items()},
                  'command': {a: np.array(v) for a, v in rec['command'].items()},
                  'tank_slave': np.array(rec['tank_slave']), 'tank_master': np.array(rec['tank_master'])}
        listener.destroy_node()
    finally:
        for n in nodes:
            n.destroy_node()
        ros.close()
        robot.stop()
    return result


def figures(r: dict) -> dict:
    """Settling of the grasp-force error, its level, the bridge's timing, the reconnection."""
    out = {}
    for a, d in r['diag'].items():
        t = d[:, 0]
        age = d[:, -1]
        first = t[np.argmax(age >= 0)]                    # first tick with a master command
        m = r['task_dims'][a]
        n = r['joint_dims'][a]
        f_tilde = np.linalg.norm(d[:, 1 + n + m:1 + n + 2 * m], axis=1)   # blocks: sigma n, eps m, f~ m, ...
        stop = r['events'].get('stopped_at', np.inf)
        window = (t >= first + 5.0) & (t < stop)
        above = np.nonzero((f_tilde > 1.0) & (t < stop))[0]
        settle = (t[above[-1]] - first) if above.size else 0.0
        out[a] = {'first_command_s': float(first - r['t0']),
                  'settle_time_s (|f~| <= 1 N from then on, before any outage)': float(settle),
                  'f_tilde_rms_after_5s_N': float(np.sqrt(np.mean(f_tilde[window] ** 2))),
                  'f_tilde_max_after_5s_N': float(f_tilde[window].max()),
                  'f_tilde_rms_last_2s_N': float(np.sqrt(np.mean(f_tilde[t >= t[-1] - 2.0] ** 2)))}
    s = r['stats']
    out['bridge'] = {k: s[k] for k in ('rate_hz_nominal', 'rate_hz_achieved', 'period_ms_p50', 'period_ms_p99',
                                       'jitter_ms_p50', 'jitter_ms_p99', 'missed_cycles', 'cycles')}
    out['bridge']['arms'] = {a: dict(arm) for a, arm in s['arms'].items()}
    out['bridge']['samples_published'] = s['samples_published']
    out['bridge']['samples_skipped'] = s['samples_skipped']
    out['tank_min_J'] = {'slave': float(r['tank_slave'][:, 1].min()), 'master': float(r['tank_master'][:, 1].min())}
    return out


if __name__ == '__main__':
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument('--duration', type=float, default=20.0,
                    help='wall seconds (at least 8: the figures are taken from 5 s after the first command)')
    ap.add_argument('--restart-at', type=float, default=None)
    ap.add_argument('--style', default=None, choices=('hsc', 'robot'), help='default: as in the scenario')
    ap.add_argument('--scenario', default=SCENARIO)
    args = ap.parse_args()
    if args.duration < 8.0:
        ap.error('--duration: at least 8 s (the figures are taken from 5 s after the first command)')
    os.environ.setdefault('ROS_DOMAIN_ID', str(worker_resources.domain(60 + os.getpid() % 10)))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    print(json.dumps(figures(run_rr_graph(args.duration, args.restart_at, style=args.style,
                                          scenario_name=args.scenario)), indent=1))
