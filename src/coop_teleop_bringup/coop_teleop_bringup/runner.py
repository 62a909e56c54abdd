"""Scenario runner: brings up the graph, runs it in lockstep (or in real time), writes the results.

The graph's nodes are those of :func:`coop_teleop_bringup.graph.graph_specs`. In one
process (default, :class:`InProcessGraph`) every node is created in one rclpy context
and spun by rclpy's EventsExecutor (measured several times faster than the
SingleThreadedExecutor for this graph); that context discovers nothing outside itself.
With ``processes=True`` (:class:`ProcessGraph`) every node runs as its own process,
started through its console script, on a DDS domain nobody else uses, and this
process only records. Both are driven through one small interface by :func:`run`.
``engine='floor'`` (:func:`run_floor_engine`) runs the same cores in the ROS-free loop
instead (floor.py) and writes the same results from the messages the graph would record.
SIGINT and SIGTERM end a graph run early and keep what ran (``"interrupted": true``).
``real_time=True`` runs the graph on wall-clock deadlines instead of lockstep (graph.py,
docs/realtime.md); ``summary.json`` then has a ``realtime`` section: per node that keeps
them, its deadline statistics (in one process from the node, with processes from its last
status on ``/diagnostics``).

Results go to ``out_dir``: ``summary.json``, ``bag/`` (rosbag2: metadata.yaml
+ MCAP, written while the run goes: recorder.BagStream; only the topics the analysis
reads, :func:`analysis_topics`, stay in memory), ``timeseries/*.csv``, ``*.png``
figures and, for a transport, the plant's rendered ``snapshot_{start,middle,end}.png``
(the plant node's ``snapshot_dir`` parameter is set to ``out_dir``).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from coop_teleop_description.scenario import load_scenario
from coop_teleop_description.scenario_model import Scenario
from coop_teleop_msgs import topics
from coop_teleop_runtime.node_support import StopSignals, shut_down
from coop_teleop_slave.reflection import slave_arms
from coop_teleop_slave.sampling import warn_sampling

from . import analysis
from .floor import FloorObserver, run_floor
from .floor_recording import FloorRecording
from .graph import RECORDER_WINDOW_TICKS, graph_specs  # noqa: F401  (RECORDER_WINDOW_TICKS: tests read it here)
from .isolation import DomainClaim, claim_domain, discovery_off, environment, run_key_override, run_key_scenario
from .recorder import Recorder


def default_out_dir(scenario: Scenario) -> Path:
    stamp = datetime.now().strftime('%Y%m%d-%H%M%S')
    return Path('runs') / f'{scenario.scenario}-{stamp}'


def node_parameters(scenario_path: str, overrides: list[str], sim_time: bool = True) -> list[Parameter]:
    """The scenario parameters of a node built by hand beside :func:`create_graph`'s."""
    params = [Parameter('scenario_file', Parameter.Type.STRING, scenario_path),
              Parameter('scenario_overrides', Parameter.Type.STRING_ARRAY, list(overrides) or [''])]
    if sim_time:
        params.append(Parameter('use_sim_time', Parameter.Type.BOOL, True))
    return params


def create_graph(scenario_path: str, overrides: list[str], scenario: Scenario, context: Context,
                 snapshot_dir: str | Path | None = None, real_time: bool = False) -> dict:
    """Every node of the scenario's graph (:func:`graph.graph_specs`), in one context (not yet spinning)."""
    return {spec.key: spec.build(context, scenario_path, overrides)
            for spec in graph_specs(scenario, snapshot_dir=snapshot_dir, real_time=real_time)}


def _executable(name: str) -> str:
    exe = shutil.which(name) or str(Path(sys.executable).with_name(name))
    if not Path(exe).exists():
        raise FileNotFoundError(f'console script {name!r} not found on PATH: is the package installed?')
    return exe


def private_domain_id() -> int:
    """A DDS domain derived from the process id, in the range ROS allows (1-101); for graphs in
    one process, which the runner also keeps from discovering anything (isolation.discovery_off)."""
    return 1 + os.getpid() % 101


def start_processes(scenario_path: str, overrides: list[str], scenario: Scenario, log_dir: Path,
                    domain_id: int, snapshot_dir: str | Path | None = None, node_prefix: dict | None = None,
                    env: dict | None = None, real_time: bool = False) -> dict:
    """Every node as its own process via its console script, all on ``domain_id``, with a
    recorder in this process (:func:`graph.graph_specs` with ``recorder``; ``real_time``: on
    wall-clock deadlines).

    ``node_prefix`` maps a node key ('plant', 'relay', 'master', 'slave_tank', 'arm_<name>')
    to a command its process is started under, e.g. ``['ip', 'netns', 'exec', 'master_host']``
    to put the master on another (network-namespace) host, or ``['taskset', '-c', '1']``.
    ``env``: more environment variables for the node processes.
    """
    node_prefix = dict(node_prefix or {})
    graph = graph_specs(scenario, separate_processes=True, recorder=True, snapshot_dir=snapshot_dir,
                        real_time=real_time)
    unknown = sorted(set(node_prefix) - set(graph.keys()))
    if unknown:
        raise ValueError(f'node_prefix: no node(s) {unknown}; nodes: {graph.keys()}')
    log_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, **(env or {}), ROS_DOMAIN_ID=str(domain_id))
    procs = {}
    for spec in graph:
        args = list(node_prefix.get(spec.key, [])) + spec.command(_executable(spec.executable), scenario_path,
                                                                  overrides)
        log = open(log_dir / f'{spec.key}.log', 'w')
        procs[spec.key] = (subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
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


def check_scenario(scenario: Scenario) -> None:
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
        raise ScenarioError(f'{scenario.scenario}: {exc}') from exc


class Session:
    """The runner's own rclpy context: its executor and the recorder, on ``domain_id``.

    ``isolated``: the context discovers nothing and is discovered by nobody
    (isolation.discovery_off): for a graph whose every node is in this context. Signals
    are left to the runner (:class:`coop_teleop_runtime.node_support.StopSignals`), not to rclpy.
    """

    def __init__(self, domain_id: int, arms: list[str], isolated: bool) -> None:
        from rclpy.experimental.events_executor import EventsExecutor
        from rclpy.signals import SignalHandlerOptions
        self.domain_id = domain_id
        self.context = Context()
        with discovery_off() if isolated else contextlib.nullcontext():
            rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.executor = EventsExecutor(context=self.context)
        self.recorder = Recorder(topics.graph_topics(arms), context=self.context,
                                 parameter_overrides=[Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        self.executor.add_node(self.recorder)

    def add(self, nodes) -> None:
        for node in nodes:
            self.executor.add_node(node)

    def close(self) -> None:
        shut_down(self.context, self.executor.get_nodes())


class InProcessGraph:
    """Every node in the runner's context, spun by its executor.

    The interface the runner drives (shared with :class:`ProcessGraph`): ``start()``,
    ``ended()`` (raises when the graph broke), ``progress()`` (ticks done), ``stats()``
    (summary entries) and ``stop()`` (summary entries)."""

    mode = 'in_process'
    settle_s = (0.1, 0.1)     # after the last tick: spin at least, and at most, this long (wall)

    def __init__(self, session: Session, run: RunSetup, extra_nodes=None) -> None:
        self.session, self.run, self.extra_nodes = session, run, extra_nodes
        self.nodes: dict = {}

    def start(self) -> None:
        with environment(self.run.env):      # the nodes read the run's key while they are built
            self.nodes = create_graph(self.run.scenario_path, self.run.node_overrides, self.run.scenario,
                                      self.session.context, snapshot_dir=self.run.snapshot_dir,
                                      real_time=self.run.real_time)
        self.session.add(self.nodes.values())
        self.session.add(list(self.extra_nodes(self.session.context)) if self.extra_nodes else [])

    def ended(self) -> bool:
        return self.nodes['plant'].done

    def progress(self) -> int:
        return self.nodes['plant'].k

    def stats(self) -> dict:
        plant = self.nodes['plant'].stats()
        out = {'wall_time_s': plant['wall_time_s'], 'plant': plant,
               'rejections': {name: node.rejections.as_dict() for name, node in self.nodes.items()
                              if hasattr(node, 'rejections')}}
        if self.run.real_time:
            out['realtime'] = {name: node.realtime_stats() for name, node in self.nodes.items()
                               if hasattr(node, 'realtime_stats')}
        device = self.nodes['master'].device_stats()
        if device is not None:
            out['operator_device'] = device
        return out

    def stop(self) -> dict:
        return {}


class ProcessGraph:
    """Every node a process of its own (:func:`start_processes`); this process records.
    The same interface as :class:`InProcessGraph`."""

    mode = 'processes'
    settle_s = (0.5, 5.0)     # late samples of a loaded machine: wait until every tick's are in

    def __init__(self, session: Session, run: RunSetup, node_prefix: dict | None = None) -> None:
        self.session, self.run, self.node_prefix = session, run, node_prefix
        self.procs: dict = {}

    def start(self) -> None:
        self.procs = start_processes(self.run.scenario_path, self.run.node_overrides, self.run.scenario,
                                     self.run.out / 'logs', self.session.domain_id,
                                     snapshot_dir=self.run.snapshot_dir, node_prefix=self.node_prefix,
                                     env=self.run.env, real_time=self.run.real_time)

    def ended(self) -> bool:
        if self.procs['plant'][0].poll() is not None:
            return True
        dead = [k for k, (p, _) in self.procs.items() if k != 'plant' and p.poll() is not None]
        if dead:
            raise RuntimeError(f'node process(es) {dead} exited early; see {self.run.out / "logs"}')
        return False

    def progress(self) -> int:
        return len(self.session.recorder.data[topics.CLOCK])

    def stats(self) -> dict:
        recorder, wall = self.session.recorder, 0.0
        if recorder.clock_wall[0] is not None:
            # from the first to the last tick the recorder heard (start-up excluded)
            first, last = recorder.clock_wall
            wall = (last - first) * self.progress() / max(self.progress() - 1, 1)
        out = {'wall_time_s': wall, 'rejections': {}}
        from coop_teleop_master.master_node import DEVICE_STATUS
        from coop_teleop_sim.plant_node import REALTIME_STATUS
        diagnostics = self.session.recorder.messages(topics.DIAGNOSTICS)
        if self.run.real_time:
            out['realtime'] = statuses_from_diagnostics(diagnostics, REALTIME_STATUS)
        device = statuses_from_diagnostics(diagnostics, DEVICE_STATUS).get('master')
        if device is not None:
            out['operator_device'] = device
        return out

    def stop(self) -> dict:
        procs, self.procs = self.procs, {}
        return {'process_exit_codes': stop_processes(procs)} if procs else {}


@dataclass
class RunSetup:
    """What one run is: its scenario, where its results go, how its nodes are configured."""

    scenario: Scenario
    scenario_path: str
    overrides: list            # the user's (kept in summary.json, so 'coop-teleop plot' rebuilds the scenario)
    node_overrides: list       # the user's and the run's own (the run's energy key)
    env: dict                  # environment the nodes need (the run's key)
    out: Path
    snapshot_dir: Path | None
    real_time: bool = False    # wall-clock deadlines instead of lockstep

    @property
    def n_ticks(self) -> int:
        return int(round(self.scenario.duration_s / self.scenario.dt_s))

    @property
    def arms(self) -> list[str]:
        return [a for a, _ in slave_arms(self.scenario)]


class ProgressBar:
    """Sim time, real-time factor and ETA on stderr (tqdm); silent when disabled."""

    def __init__(self, label: str, sim_total_s: float, dt_s: float, enabled: bool) -> None:
        from tqdm import tqdm
        self.dt_s = dt_s
        self.bar = tqdm(total=round(sim_total_s, 6), desc=label, disable=not enabled, leave=True,
                        bar_format='{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s sim'
                                   '{postfix} [{elapsed}<{remaining}]')
        self.wall0 = time.monotonic()

    def update(self, ticks: int) -> None:
        sim = ticks * self.dt_s
        wall = time.monotonic() - self.wall0
        self.bar.set_postfix_str(f'{sim / wall:.2f}x real time' if wall > 0 else '', refresh=False)
        self.bar.update(round(sim - self.bar.n, 6))

    def close(self) -> None:
        self.bar.close()


def _drive(graph, session: Session, bar: ProgressBar, stop: StopSignals) -> bool:
    """Spin until the graph's run ends or a stop is asked for; True when it ended."""
    next_check = 0.0
    while stop.received is None:
        session.executor.spin_once(timeout_sec=0.1)
        now = time.monotonic()
        if now >= next_check:              # wall-clock checks: progress, end of the run, dead nodes
            next_check = now + 0.1
            if graph.ended():
                return True
            bar.update(graph.progress())
    return False


def _settle(graph, session: Session, run: RunSetup) -> None:
    """Let the last tick's telemetry reach the recorder: spin at least ``settle_s[0]`` and, until
    every tick's joint states are in, at most ``settle_s[1]``."""
    data = session.recorder.data
    t0 = time.monotonic()
    t_min, t_end = t0 + graph.settle_s[0], t0 + graph.settle_s[1]
    while time.monotonic() < t_min or (
            time.monotonic() < t_end
            and not all(len(data[topics.arm_topic(a, 'joint_states')]) >= run.n_ticks for a in run.arms)):
        session.executor.spin_once(timeout_sec=0.02)


def _setup(scenario_name: str, out_dir, overrides, gui: bool, snapshots: bool, real_time: bool = False) -> RunSetup:
    """Load and check the scenario (ScenarioError before anything starts) and name the run."""
    overrides = list(overrides)
    scenario = load_scenario(scenario_name, overrides)
    if gui:
        if scenario.kind == 'transport':
            overrides.append('plant.gui=true')
            scenario = load_scenario(scenario_name, overrides)
        else:
            print(f'coop-teleop: --gui: the {scenario.kind} world has no PyBullet window; ignored',
                  file=sys.stderr)
    check_scenario(scenario)
    out = Path(out_dir) if out_dir else default_out_dir(scenario)
    out.mkdir(parents=True, exist_ok=True)
    key_overrides, env = run_key_override(scenario)
    warn_sampling(scenario)                        # dt K_d / min eig M(q0) near the limit 2, either engine
    return RunSetup(scenario, scenario.source, overrides, overrides + key_overrides, env, out,
                    out if snapshots else None, real_time)


def _device_domain(scenario: Scenario, domain_id: int | None) -> int | None:
    """The run's DDS domain when an operator device drives it (``master.operator.device`` joy or
    twist) and none is given: the shell's ``ROS_DOMAIN_ID`` (default 0), where a driver started
    with ``ros2 run`` publishes, said on stderr; otherwise ``domain_id`` (None: a private domain,
    discovering nothing in one process, a free one with processes)."""
    device = scenario.master.operator.device if scenario.kind == 'transport' else 'model'
    if domain_id is not None or device == 'model':
        return domain_id
    domain_id = int(os.environ.get('ROS_DOMAIN_ID') or 0)
    print(f'coop-teleop: operator device {device}: the run is on DDS domain {domain_id} (ROS_DOMAIN_ID), '
          'where the device driver must publish (docs/operator-devices.md)', file=sys.stderr)
    return domain_id


def run(scenario_name: str, out_dir: str | Path | None = None, overrides: list[str] | tuple = (),
        processes: bool = False, progress: bool = True, plots: bool = True, bag: bool = True,
        extra_nodes=None, domain_id: int | None = None, snapshots: bool = True,
        gui: bool = False, node_prefix: dict | None = None, engine: str = 'graph', real_time: bool = False) -> dict:
    """Run one scenario to the end (or until SIGINT/SIGTERM) and write its results; returns the summary.

    ``engine``: ``'graph'`` runs the ROS 2 node graph; ``'floor'`` runs the same cores in the
    ROS-free loop (:func:`run_floor_engine`: the same numbers, the same results folder).

    ``processes``: one process per node (``node_prefix``: a command to start some of them
    under, :func:`start_processes`); else every node in this process, with ``extra_nodes(context)``
    returning more nodes to spin with them (tests inject faults and bad input so).
    ``domain_id``: the DDS domain (default: with processes, one nobody else uses
    (isolation.claim_domain); in one process, a graph that discovers nothing; with an operator
    device, the shell's ROS_DOMAIN_ID: :func:`_device_domain`; pass the ROS_DOMAIN_ID of a
    shell to watch a run). ``snapshots``: the plant renders
    start/middle/end pictures into the results folder (transport). ``gui``: open PyBullet's
    GUI (``plant.gui=true``; without a display the plant warns and stays headless).
    An interrupted run keeps what ran: ``summary.json`` with ``"interrupted": true``.
    ``real_time``: the graph on wall-clock deadlines, nobody waiting on a lockstep trigger
    (graph.py; the figures then depend on the machine's speed: docs/realtime.md).
    """
    if engine not in ENGINES:
        raise ValueError(f'engine {engine!r}: one of {ENGINES}')
    if engine == 'floor':
        unused = [name for name, given in (('processes', processes), ('extra_nodes', extra_nodes is not None),
                                           ('domain_id', domain_id is not None), ('gui', gui),
                                           ('node_prefix', node_prefix is not None),
                                           ('real_time', real_time)) if given]
        if unused:
            raise ValueError(f'{", ".join(unused)}: only for the node graph (engine graph), '
                             'the floor engine has no nodes')
        return run_floor_engine(scenario_name, out_dir, overrides, progress=progress, plots=plots, bag=bag,
                                snapshots=snapshots)
    setup = _setup(scenario_name, out_dir, overrides, gui, snapshots, real_time)
    domain_id = _device_domain(setup.scenario, domain_id)
    claim = claim_domain(domain_id) if processes else DomainClaim(
        private_domain_id() if domain_id is None else int(domain_id), None)
    with claim, StopSignals() as stop:
        session = Session(claim.domain_id, setup.arms, isolated=not processes and domain_id is None)
        graph = (ProcessGraph(session, setup, node_prefix) if processes
                 else InProcessGraph(session, setup, extra_nodes))
        try:
            if bag:
                session.recorder.stream_to(setup.out / 'bag', analysis_topics(setup.arms))
            graph.start()
            bar = ProgressBar(setup.scenario.scenario, setup.scenario.duration_s, setup.scenario.dt_s,
                              progress)
            ended = _drive(graph, session, bar, stop)
            if ended:
                _settle(graph, session, setup)
            bar.update(graph.progress())
            bar.close()
            summary = _summary(graph, session, setup, ended, stop.received)
            summary.update(graph.stop())
            write_results(setup.out, session.recorder, summary, setup.scenario, setup.arms, bag=bag,
                          plots=plots and 'missing' not in summary)
        finally:
            if session.recorder.bag is not None:
                session.recorder.bag.close()
            graph.stop()
            session.close()
    return summary


ENGINES = ('graph', 'floor')


class _FloorProgress(FloorObserver):
    """A floor observer that moves the progress bar every 100 ticks."""

    def __init__(self, bar: ProgressBar, dt_ns: int) -> None:
        self.bar, self.dt_ns = bar, dt_ns

    def after_plant_step(self, t_ns: int, world) -> None:
        k = t_ns // self.dt_ns + 1
        if k % 100 == 0:
            self.bar.update(k)


def run_floor_engine(scenario_name: str, out_dir: str | Path | None = None, overrides: list[str] | tuple = (),
                     progress: bool = True, plots: bool = True, bag: bool = True, snapshots: bool = True) -> dict:
    """Run one scenario in the ROS-free loop (floor.run_floor: the graph's cores, in the graph's
    order, the same numbers) and write the results folder the graph run writes, from the
    messages the graph would have recorded (floor_recording.FloorRecording; what differs is
    said there). Returns the summary (``"engine": "floor"``). SIGINT or SIGTERM ends the loop
    after the tick it is in, and what ran is written as for the graph (``"interrupted": true``)."""
    setup = _setup(scenario_name, out_dir, overrides, False, snapshots)
    sc = setup.scenario
    recording = FloorRecording(sc, setup.arms, snapshot_dir=setup.snapshot_dir)
    if bag:
        recording.stream_to(setup.out / 'bag', analysis_topics(setup.arms))
    bar = ProgressBar(sc.scenario, sc.duration_s, sc.dt_s, progress)
    try:
        with environment(setup.env), StopSignals() as stop:   # the run's energy key, as the nodes sign with it
            keyed = run_key_scenario(sc) if setup.env else sc
            floor = run_floor(keyed, observers=(recording, _FloorProgress(bar, recording.dt_ns)),
                              stop=lambda: stop.received is not None)
        recording.finish(floor)
    finally:
        bar.close()
        if recording.bag is not None:
            recording.bag.close()
    interrupted = floor['ticks'] < setup.n_ticks
    summary = summarize(recording, sc, floor['wall_time_s'], setup.arms,
                        sim_time_s=floor['ticks'] * sc.dt_s if interrupted else None)
    if stop.received is not None:
        summary['stopped_by'] = stop.received
    summary.update(engine='floor', out_dir=str(setup.out), scenario_overrides=setup.overrides, interrupted=interrupted,
                   rejections={'floor': {**floor['rejected'], **recording.rejected}}, cost_per_tick_us=floor['cost_per_tick_us'],
                   snapshots=recording.snapshots)
    write_results(setup.out, recording, summary, sc, setup.arms, bag=bag, plots=plots)
    return summary


def _summary(graph, session: Session, setup: RunSetup, ended: bool, stopped_by: str | None) -> dict:
    stats = graph.stats()
    ran = None if ended else min(graph.progress(), setup.n_ticks) * setup.scenario.dt_s
    summary = summarize(session.recorder, setup.scenario, stats.pop('wall_time_s'), setup.arms, sim_time_s=ran)
    summary.update(engine='graph', process_mode=graph.mode, out_dir=str(setup.out), domain_id=session.domain_id,
                   scenario_overrides=setup.overrides, interrupted=not ended, **stats)
    if setup.real_time:
        summary['real_time'] = True
    if stopped_by is not None:
        summary['stopped_by'] = stopped_by
    return summary


def statuses_from_diagnostics(messages, name: str) -> dict:
    """Per node, the values of its newest status ``name`` on /diagnostics (``(t, msg)`` as the
    recorder gives them), e.g. of ``REALTIME_STATUS``: ``{'plant': {'ticks': ..., 'period_p99_s': ...}}``."""
    import ast
    out = {}
    for _, msg in messages:
        for status in msg.status:
            if status.name == name:
                out[status.hardware_id] = {kv.key: ast.literal_eval(kv.value) for kv in status.values}
    return out


def analysis_topics(arms: list[str]) -> set[str]:
    """The topics the summary (with the energy packets each tank sent, for the passivity
    check), the CSVs, the figures (plots.plot_run) and the real-time statistics read: what a
    run whose bag is written while it goes keeps in memory."""
    out = {topics.OBJECT_POSE, topics.OBJECT_TWIST, topics.MASTER_STATE, topics.tank_topic('master'),
           topics.tank_topic('slave'), topics.DIAGNOSTICS, topics.channel_topic(topics.SLAVE_RX, 'twist'),
           topics.channel_topic(topics.MASTER_TX, 'grasp_force'),
           topics.channel_topic(topics.MASTER_RX, 'reflected_force'),
           topics.channel_topic(topics.MASTER_TX, 'energy'), topics.channel_topic(topics.SLAVE_TX, 'energy')}
    return out | {topics.arm_topic(a, name) for a in arms for name in ('joint_states', 'wrench', 'ee_position',
                                                                       'diagnostics')}


def summarize(recorder: Recorder, scenario: Scenario, wall_time_s: float, arms: list[str],
              sim_time_s: float | None = None) -> dict:
    """Figures of what the recorder holds; ``sim_time_s``: how much of the scenario ran (default
    all). Of a run stopped before its first samples, the figures that need them are None, with
    the reason in ``missing``."""
    sim_time = scenario.duration_s if sim_time_s is None else sim_time_s
    summary = {
        'scenario': scenario.scenario,
        'description': scenario.description,
        'scenario_file': scenario.source,
        'seed': scenario.seed,
        'sim_time_s': float(sim_time),
        'wall_time_s': float(wall_time_s),
        'real_time_factor': float(sim_time / wall_time_s) if wall_time_s > 0 else None,
        'tanks_enabled': scenario.tanks.enabled,
    }

    def sent(side):   # the energy packets a tank published (None where the engine records none)
        topic = topics.channel_topic(side, 'energy')
        return analysis.sent_packets(recorder.messages(topic)) if topic in recorder.data else None
    figures = {'passivity': lambda: analysis.passivity(
                   analysis.array_series(recorder.messages(topics.tank_topic('master'))),
                   analysis.array_series(recorder.messages(topics.tank_topic('slave'))),
                   sent(topics.MASTER_TX), sent(topics.SLAVE_TX)),
               'messages_recorded': recorder.count,
               'metrics': lambda: _metrics(recorder, scenario, arms, partial=sim_time_s is not None)}
    for key, compute in figures.items():
        try:
            summary[key] = compute()
        except ValueError as exc:
            if sim_time_s is None:
                raise
            summary[key] = None
            summary.setdefault('missing', {})[key] = str(exc)
    return summary


def _metrics(recorder: Recorder, scenario: Scenario, arms: list[str], partial: bool = False) -> dict:
    if scenario.kind == 'onedof':
        series = {'slave_joints': analysis.joint_series(recorder.messages(topics.arm_topic('slave', 'joint_states'))),
                  'master_state': analysis.array_series(recorder.messages(topics.MASTER_STATE))}
        return analysis.onedof_metrics(series, scenario)
    messages = recorder.messages
    if partial:
        # a stopped run may end with the last tick's diagnostics in for some arms only:
        # the figures are over the ticks every arm reached
        diag = {topics.arm_topic(a, 'diagnostics') for a in arms}
        n = min(len(recorder.data[t]) for t in diag)

        def messages(topic):
            return recorder.messages(topic)[:n] if topic in diag else recorder.messages(topic)
    return analysis.transport_metrics(analysis.transport_series(messages, scenario, arms), scenario)


def write_results(out: Path, recorder: Recorder, summary: dict, scenario: Scenario, arms: list[str],
                  bag: bool = True, plots: bool = True) -> None:
    (out / 'summary.json').write_text(json.dumps(summary, indent=2, default=float) + '\n')
    ts_dir = out / 'timeseries'
    ts_dir.mkdir(exist_ok=True)
    _write_csvs(ts_dir, recorder, arms)
    if bag:       # written while the run went (RecordedTopics.stream_to), else from memory now
        recorder.bag.close() if recorder.bag is not None else recorder.write_bag(out / 'bag')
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
