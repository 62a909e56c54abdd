"""Scenario runner: brings up the graph, runs it in lockstep, writes the results.

In one process (default) every node is created in one rclpy context and spun
by rclpy's EventsExecutor (measured several times faster than the
SingleThreadedExecutor for this graph). With ``processes=True``
every node runs as its own process, started through its console script, and
this process only records.

Results go to ``out_dir``: ``summary.json``, ``bag/`` (rosbag2: metadata.yaml
+ MCAP), ``timeseries/*.csv``, ``*.png`` figures and, for a transport, the
plant's rendered ``snapshot_{start,middle,end}.png`` (the plant node's
``snapshot_dir`` parameter is set to ``out_dir``).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_slave.reflection import slave_arms

from . import analysis
from .recorder import Recorder


class Progress:
    """A one-line progress bar on stderr (silent when disabled)."""

    def __init__(self, total: int, label: str, enabled: bool = True) -> None:
        self.total, self.label, self.enabled = max(total, 1), label, enabled
        self._last = -1

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        pct = int(100 * done / self.total)
        if pct != self._last:
            self._last = pct
            bar = '#' * (pct // 4) + '.' * (25 - pct // 4)
            sys.stderr.write(f'\r{self.label} [{bar}] {pct:3d}%')
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write('\n')


def default_out_dir(scenario: dict) -> Path:
    stamp = datetime.now().strftime('%Y%m%d-%H%M%S')
    return Path('runs') / f'{scenario["scenario"]}-{stamp}'


def node_parameters(scenario_path: str, overrides: list[str], sim_time: bool = True) -> list[Parameter]:
    params = [Parameter('scenario_file', Parameter.Type.STRING, scenario_path),
              Parameter('scenario_overrides', Parameter.Type.STRING_ARRAY, list(overrides) or [''])]
    if sim_time:
        params.append(Parameter('use_sim_time', Parameter.Type.BOOL, True))
    return params


def create_graph(scenario_path: str, overrides: list[str], scenario: dict, context: Context,
                 snapshot_dir: str | Path | None = None) -> dict:
    """Every node of the scenario's graph, in one context (not yet spinning)."""
    from coop_teleop_channel.relay_node import RelayNode
    from coop_teleop_master.master_node import MasterNode
    from coop_teleop_sim.plant_node import PlantNode
    from coop_teleop_slave.arm_controller_node import ArmControllerNode
    from coop_teleop_slave.slave_tank_node import SlaveTankNode

    params = node_parameters(scenario_path, overrides)
    nodes = {
        'plant': PlantNode(context=context, parameter_overrides=node_parameters(scenario_path, overrides, False)
                           + [Parameter('snapshot_dir', Parameter.Type.STRING, str(snapshot_dir or ''))]),
        'relay': RelayNode(context=context, parameter_overrides=params),
        'master': MasterNode(context=context, parameter_overrides=params),
        'slave_tank': SlaveTankNode(context=context, parameter_overrides=params),
    }
    for arm, _ in slave_arms(scenario):
        nodes[f'arm_{arm}'] = ArmControllerNode(arm=arm, context=context, parameter_overrides=params
                                                + [Parameter('arm', Parameter.Type.STRING, arm)])
    return nodes


# In processes mode the plant waits for the recorder (in the runner's process) when it is more
# than this many ticks behind (topics.RECORDER_AT), well inside the 1000-sample DDS histories.
RECORDER_WINDOW_TICKS = 200
PROCESS_EXECUTABLES = [('plant', 'plant_node'), ('relay', 'relay_node'), ('master', 'master_node'),
                       ('slave_tank', 'slave_tank_node')]


def _executable(name: str) -> str:
    exe = shutil.which(name) or str(Path(sys.executable).with_name(name))
    if not Path(exe).exists():
        raise FileNotFoundError(f'console script {name!r} not found on PATH: is the package installed?')
    return exe


def private_domain_id() -> int:
    """A DDS domain for one run: derived from the process id, in the range ROS allows (1-101)."""
    return 1 + os.getpid() % 101


def start_processes(scenario_path: str, overrides: list[str], scenario: dict, log_dir: Path,
                    domain_id: int, snapshot_dir: str | Path | None = None, node_prefix: dict | None = None) -> dict:
    """Every node as its own process via its console script, all on ``domain_id``.

    ``node_prefix`` maps a node key ('plant', 'relay', 'master', 'slave_tank', 'arm_<name>')
    to a command its process is started under, e.g. ``['ip', 'netns', 'exec', 'master_host']``
    to put the master on another (network-namespace) host, or ``['taskset', '-c', '1']``.
    """
    node_prefix = dict(node_prefix or {})
    log_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    base = ['--ros-args', '-p', f'scenario_file:={scenario_path}']
    if overrides:
        base += ['-p', 'scenario_overrides:=[' + ','.join(f'"{o}"' for o in overrides) + ']']
    procs = {}
    specs = [(key, exe, []) for key, exe in PROCESS_EXECUTABLES]
    specs += [(f'arm_{arm}', 'arm_controller_node', ['-p', f'arm:={arm}', '-r', f'__node:=arm_controller_{arm}'])
              for arm, _ in slave_arms(scenario)]
    # the plant starts once every sim-time node and the recorder subscribe to /clock:
    # one time source per node, plus the relay's and the recorder's own subscriptions
    n_clock = (len(specs) - 1) + 1 + 2
    unknown = sorted(set(node_prefix) - {key for key, _, _ in specs})
    if unknown:
        raise ValueError(f'node_prefix: no node(s) {unknown}; nodes: {[key for key, _, _ in specs]}')
    for key, exe, extra in specs:
        args = list(node_prefix.get(key, [])) + [_executable(exe)] + base + extra
        if key == 'plant':
            # and a moment more, for discovery of every other topic to settle
            # and does not run further ahead of the recorder than RECORDER_WINDOW_TICKS
            args += ['-p', f'expected_clock_subscribers:={n_clock}', '-p', 'extra_sensor_subscribers:=1',
                     '-p', 'start_delay_s:=1.5', '-p', f'recorder_window_ticks:={RECORDER_WINDOW_TICKS}']
            if snapshot_dir:
                args += ['-p', f'snapshot_dir:={Path(snapshot_dir).resolve()}']
        if key != 'plant':
            args += ['-p', 'use_sim_time:=true']
        log = open(log_dir / f'{key}.log', 'w')
        procs[key] = (subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                       env=env), log)
    return procs


def stop_processes(procs: dict) -> dict:
    codes = {}
    for key, (proc, log) in procs.items():
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
    for key, (proc, log) in procs.items():
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        codes[key] = proc.returncode
        log.close()
    return codes


def check_scenario(scenario: dict) -> None:
    """Build the ROS-free part of every node once, so that a bad scenario stops the run before
    any node starts, with the reason (ScenarioError), instead of a node failing at start-up
    (with processes: in its own log). The plant's world is checked when the plant is built."""
    from coop_teleop_channel.relay_node import links_from_scenario
    from coop_teleop_master.master_side import MasterSide
    from coop_teleop_msgs.security import allowed_publishers
    from coop_teleop_slave.arm_control import build_arm_controller
    from coop_teleop_slave.slave_side import SlaveTankSide
    from coop_teleop_description.scenario import ScenarioError
    try:
        MasterSide(scenario)
        SlaveTankSide(scenario)
        links_from_scenario(scenario)
        for arm, _ in slave_arms(scenario):
            build_arm_controller(scenario, arm)
        allowed_publishers(scenario)
    except ScenarioError:
        raise
    except (ValueError, TypeError, KeyError) as exc:
        raise ScenarioError(f'{scenario.get("scenario", "scenario")}: {exc}') from exc


def run(scenario_name: str, out_dir: str | Path | None = None, overrides: list[str] | tuple = (),
        processes: bool = False, progress: bool = True, plots: bool = True, bag: bool = True,
        extra_nodes=None, domain_id: int | None = None, snapshots: bool = True,
        gui: bool = False, node_prefix: dict | None = None) -> dict:
    """Run one scenario to the end and write its results; returns the summary.

    ``node_prefix``: with ``processes``, a command to start some nodes under
    (:func:`start_processes`).

    ``extra_nodes(context)`` may return more nodes to spin with the graph
    (tests use it to inject faults and bad input). The graph talks on
    ``domain_id`` (default: a private domain, so that two runs on one machine
    never hear each other; pass the ROS_DOMAIN_ID of a shell to watch a run).
    ``snapshots``: the plant renders start/middle/end pictures into ``out_dir``
    (transport scenarios). ``gui``: open PyBullet's GUI (override ``plant.gui=true``;
    without a display the plant warns and stays headless).
    """
    overrides = list(overrides)
    scenario = load_scenario(scenario_name, overrides)
    if gui:
        if scenario['kind'] == 'transport':
            overrides.append('plant.gui=true')
            scenario = load_scenario(scenario_name, overrides)
        else:
            print(f'coop-teleop: --gui: the {scenario["kind"]} world has no PyBullet window; ignored',
                  file=sys.stderr)
    check_scenario(scenario)
    scenario_path = scenario['_source']
    out = Path(out_dir) if out_dir else default_out_dir(scenario)
    out.mkdir(parents=True, exist_ok=True)
    arms = [a for a, _ in slave_arms(scenario)]
    n_ticks = int(round(scenario['duration_s'] / scenario['dt_s']))

    domain = private_domain_id() if domain_id is None else int(domain_id)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    procs = {}
    try:
        from rclpy.experimental.events_executor import EventsExecutor
        executor = EventsExecutor(context=context)
        recorder = Recorder(topics.graph_topics(arms), context=context,
                            parameter_overrides=[Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        executor.add_node(recorder)
        if processes:
            nodes = {}
            procs = start_processes(scenario_path, overrides, scenario, out / 'logs', domain,
                                    snapshot_dir=out if snapshots else None, node_prefix=node_prefix)
        else:
            nodes = create_graph(scenario_path, overrides, scenario, context,
                                 snapshot_dir=out if snapshots else None)
            for node in nodes.values():
                executor.add_node(node)
        extras = list(extra_nodes(context)) if extra_nodes else []
        for node in extras:
            executor.add_node(node)
        bar = Progress(n_ticks, scenario['scenario'], progress)
        finished = []                    # set by the watcher: [True] done, [False] failed
        failure = []

        def watch() -> None:
            # wall-clock watcher: progress, end of the run, dead node processes
            if processes:
                if procs['plant'][0].poll() is not None:
                    finished.append(True)
                    return
                dead = [k for k, (p, _) in procs.items() if k != 'plant' and p.poll() is not None]
                if dead:
                    failure.append(f'node process(es) {dead} exited early; see {out / "logs"}')
                    finished.append(False)
                    return
                bar.update(len(recorder.data[topics.CLOCK]))
            elif nodes['plant'].done:
                finished.append(True)
            else:
                bar.update(nodes['plant'].k)

        monitor = rclpy.create_node('runner_monitor', context=context)
        monitor.create_timer(0.1, watch)
        executor.add_node(monitor)
        wall0 = time.monotonic()
        while not finished:
            executor.spin_once(timeout_sec=0.1)
        wall = time.monotonic() - wall0
        if failure:
            raise RuntimeError(failure[0])
        # let the last tick's telemetry reach the recorder; with processes on a loaded machine the
        # last samples may come late: wait (up to 5 s) until every tick's joint states are in
        def caught_up() -> bool:
            return all(len(recorder.data[topics.arm_topic(a, 'joint_states')]) >= n_ticks for a in arms)
        now = time.monotonic()
        t_min, t_end = now + (0.5 if processes else 0.1), now + (5.0 if processes else 0.1)
        while time.monotonic() < t_min or (not caught_up() and time.monotonic() < t_end):
            executor.spin_once(timeout_sec=0.02)
        bar.update(n_ticks)
        bar.close()
        plant_stats = nodes['plant'].stats() if not processes else None
        if plant_stats:
            wall = plant_stats['wall_time_s']
        elif recorder.clock_wall[0] is not None:
            # processes: from the first to the last tick the recorder heard (start-up excluded)
            first, last = recorder.clock_wall
            wall = (last - first) * n_ticks / max(len(recorder.data[topics.CLOCK]) - 1, 1)
        counters = {name: node.rejections.as_dict() for name, node in nodes.items()
                    if hasattr(node, 'rejections')}
        summary = summarize(recorder, scenario, wall, arms)
        summary['process_mode'] = 'processes' if processes else 'in_process'
        summary['out_dir'] = str(out)
        summary['domain_id'] = domain
        summary['scenario_overrides'] = overrides     # so 'coop-teleop plot' rebuilds the same scenario
        summary['rejections'] = counters
        if plant_stats:
            summary['plant'] = plant_stats
        if processes:
            summary['process_exit_codes'] = stop_processes(procs)
            procs = {}
        write_results(out, recorder, summary, scenario, arms, bag=bag, plots=plots)
    finally:
        if procs:
            stop_processes(procs)
        rclpy.try_shutdown(context=context)
    return summary


def summarize(recorder: Recorder, scenario: dict, wall_time_s: float, arms: list[str]) -> dict:
    tm = analysis.array_series(recorder.messages(topics.tank_topic('master')))
    ts = analysis.array_series(recorder.messages(topics.tank_topic('slave')))
    sim_time = scenario['duration_s']
    summary = {
        'scenario': scenario['scenario'],
        'description': scenario.get('description', ''),
        'scenario_file': scenario['_source'],
        'seed': scenario['seed'],
        'sim_time_s': float(sim_time),
        'wall_time_s': float(wall_time_s),
        'real_time_factor': float(sim_time / wall_time_s) if wall_time_s > 0 else None,
        'tanks_enabled': bool((scenario.get('tanks') or {}).get('enabled', True)),
        'passivity': analysis.passivity(tm, ts),
        'messages_recorded': recorder.count(),
    }
    if scenario['kind'] == 'onedof':
        series = {'slave_joints': analysis.joint_series(recorder.messages(topics.arm_topic('slave', 'joint_states'))),
                  'master_state': analysis.array_series(recorder.messages(topics.MASTER_STATE))}
        summary['metrics'] = analysis.onedof_metrics(series, scenario)
    else:
        summary['metrics'] = analysis.transport_metrics(
            analysis.transport_series(recorder.messages, scenario, arms), scenario)
    return summary


def write_results(out: Path, recorder: Recorder, summary: dict, scenario: dict, arms: list[str],
                  bag: bool = True, plots: bool = True) -> None:
    (out / 'summary.json').write_text(json.dumps(summary, indent=2, default=float) + '\n')
    ts_dir = out / 'timeseries'
    ts_dir.mkdir(exist_ok=True)
    _write_csvs(ts_dir, recorder, arms)
    if bag:
        bag_dir = out / 'bag'
        if bag_dir.exists():
            shutil.rmtree(bag_dir)
        recorder.write_bag(bag_dir)
    if plots:
        from .plots import plot_run
        plot_run(out, recorder, scenario, arms)


def _write_csvs(folder: Path, recorder: Recorder, arms: list[str]) -> None:
    def save(name, header, rows):
        if len(rows):
            np.savetxt(folder / f'{name}.csv', np.asarray(rows), delimiter=',', header=','.join(header),
                       comments='')
    for side in ('master', 'slave'):
        save(f'tank_{side}', topics.TANK_FIELDS,
             analysis.array_series(recorder.messages(topics.tank_topic(side))))
    ms = analysis.array_series(recorder.messages(topics.MASTER_STATE))
    if ms.size:
        n = (ms.shape[1] - 1) // 5
        header = ['t'] + [f'{g}{i}' for g in ('p', 'v', 'f_cmd', 'f_sat', 'f_lc') for i in range(n)]
        save('master_state', header, ms)
    t, p = analysis.vector_series(recorder.messages(topics.OBJECT_POSE), 'position')
    t_v, v = analysis.vector_series(recorder.messages(topics.OBJECT_TWIST), 'linear')
    if t.size and t.size == t_v.size:
        save('object', ['t', 'x', 'y', 'z', 'vx', 'vy', 'vz'], np.column_stack([t, p, v]))
    for arm in arms:
        t, q, dq, eff = analysis.joint_series(recorder.messages(topics.arm_topic(arm, 'joint_states')))
        if t.size:
            n = q.shape[1]
            header = ['t'] + [f'q{i}' for i in range(n)] + [f'dq{i}' for i in range(n)] + [f'tau{i}' for i in range(n)]
            save(f'arm_{arm}_joints', header, np.column_stack([t, q, dq, eff]))
        t, f = analysis.vector_series(recorder.messages(topics.arm_topic(arm, 'wrench')), 'force')
        if t.size:
            save(f'arm_{arm}_force', ['t', 'fx', 'fy', 'fz'], np.column_stack([t, f]))
        diag = analysis.array_series(recorder.messages(topics.arm_topic(arm, 'diagnostics')))
        if diag.size:
            save(f'arm_{arm}_diagnostics', ['t'] + [f'd{i}' for i in range(diag.shape[1] - 1)], diag)
