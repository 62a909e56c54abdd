"""The node graph of a scenario, described once.

:func:`graph_specs` lists the nodes a scenario's graph is made of, as :class:`NodeSpec`
(key, ROS node name, package, executable, parameters, remappings, the topics it guards and
its role in the lockstep); :class:`GraphSpec` holds them with the counts derived from them
(the /clock subscriptions the plant waits for, the extra readers of its sensors). Every
way of starting the graph reads this one description:

* the in-process runner (``runner.create_graph``: :meth:`NodeSpec.build`),
* the process runner (``runner.start_processes``: :meth:`NodeSpec.command`),
* the launch files in ``launch/`` (:meth:`NodeSpec.launch_parameters`),
* the hardware graph of the tests (``test/bridge/rr_graph.py``).

Adding a node is one entry in :func:`graph_specs`; adding an arm is one entry in the
scenario's ``arms`` (one arm controller per slave arm,
:func:`coop_teleop_msgs.security.scenario_arms`).

Lockstep roles (README, "lockstep"):

* ``clock``: the plant; owns simulated time, publishes /clock, steps when the tick's
  commands are in. Its start waits for :attr:`GraphSpec.clock_subscribers` and for the
  ready report of every node in :attr:`GraphSpec.ready_nodes`.
* ``relay``: the channel relay; on sim time, with one /clock subscription of its own
  besides its time source, through which it delivers what is due at the tick.
* ``sim_time``: every other node of a simulated graph (use_sim_time).
* ``wall_source`` / ``wall``: the hardware graph: the bridge samples the robots on wall
  time, every node runs on wall time (no /clock anywhere).

Real time (``real_time``, the simulated graph for a person at the master): the same roles,
but nobody waits on a lockstep trigger. The plant steps on wall-clock deadlines
(``real_time``, coop_teleop_sim.plant_node), the relay books what comes as it comes and
delivers on a timer of sim time (``poll_period_s`` = dt_s), the master samples on every
/clock (``trigger_topic``; one master sample per plant step, stamped in the one time base
every node and the tanks' packets use), the other nodes run on arrival. The start gate only
waits for the /clock readers and the plant's own endpoints (the ready reports are for the
lockstep path, which is not there).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field, replace
from pathlib import Path

from coop_teleop_description.scenario_model import Scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.security import GUARDED_ARM, GUARDED_CHANNEL, scenario_arms

# The hardware bridge node, as (package, executable, class): its module is package.executable.
BRIDGE = ('coop_teleop_hardware', 'rr_bridge_node', 'RRBridgeNode')

# With the plant in a process of its own: no pause after the start gate opens. The gate already
# waits for every endpoint tick 0 travels through to have matched on both sides (the nodes'
# ready reports, the plant's own writers, the recorder's report), so a settle would only add
# wall time.
PROCESS_START_DELAY_S = 0.0
# In processes mode the plant waits for the recorder (in the runner's process) when it is more
# than this many ticks behind (topics.RECORDER_AT), well inside the 1000-sample DDS histories.
RECORDER_WINDOW_TICKS = 200
# Hardware graph: the relay polls its links at this period (wall time), s.
HARDWARE_RELAY_POLL_S = 0.002

SIM_ROLES = ('clock', 'relay', 'sim_time')


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: what every way of starting it needs."""

    key: str                      # runner's key: 'plant', 'relay', 'master', 'slave_tank', 'arm_<name>', 'bridge'
    name: str                     # ROS node name
    package: str
    executable: str               # console script; its module is ``package.executable``
    node_class: str               # the rclpy Node subclass in that module
    role: str                     # lockstep role (module docstring)
    parameters: dict = field(default_factory=dict)      # ROS parameters besides the scenario's
    remappings: tuple = ()                              # (from, to) topic remappings
    guards: tuple = ()                                  # guarded topics it subscribes to (security.py)

    @property
    def sim_time(self) -> bool:
        """The node takes its time from /clock (the plant makes it)."""
        return self.role in ('relay', 'sim_time')

    def all_parameters(self, scenario_file: str, overrides: list[str]) -> dict:
        """Every ROS parameter of the node: the scenario's, use_sim_time and its own."""
        out = {'scenario_file': str(scenario_file)}
        if overrides:
            out['scenario_overrides'] = list(overrides)
        if self.sim_time:
            out['use_sim_time'] = True
        out.update(self.parameters)
        return out

    def build(self, context, scenario_file: str, overrides: list[str]):
        """The node in this process, in ``context`` (the in-process runner)."""
        from rclpy.parameter import Parameter
        cls = getattr(importlib.import_module(f'{self.package}.{self.executable}'), self.node_class)
        params = [Parameter(k, value=v) for k, v in self.all_parameters(scenario_file, overrides).items()]
        cli = ['--ros-args', '-r', f'__node:={self.name}'] + [a for f, t in self.remappings for a in ('-r', f'{f}:={t}')]
        return cls(context=context, parameter_overrides=params, cli_args=cli)

    def command(self, executable_path: str, scenario_file: str, overrides: list[str]) -> list[str]:
        """The node's process command line (the process runner)."""
        args = [executable_path, '--ros-args', '-r', f'__node:={self.name}']
        for f, t in self.remappings:
            args += ['-r', f'{f}:={t}']
        for k, v in self.all_parameters(scenario_file, overrides).items():
            args += ['-p', f'{k}:={_cli_value(v)}']
        return args

    def launch_parameters(self, scenario_file: str, overrides: list[str]) -> list[dict]:
        """``parameters=`` of the node's launch_ros ``Node`` action."""
        return [self.all_parameters(scenario_file, overrides)]


def _cli_value(v) -> str:
    """A parameter value as ``--ros-args -p name:=value`` takes it (YAML)."""
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, (list, tuple)):
        return '[' + ','.join(f'"{s}"' for s in v) + ']'
    return str(v)


@dataclass(frozen=True)
class GraphSpec:
    """The nodes of one graph and the counts derived from them."""

    nodes: tuple
    arms: tuple
    recorder: bool                # a recorder in another process reads the graph (processes mode)
    real_time: bool = False       # the plant on wall-clock deadlines, nobody waits (module docstring)

    def __iter__(self):
        return iter(self.nodes)

    def __getitem__(self, key: str) -> NodeSpec:
        for spec in self.nodes:
            if spec.key == key:
                return spec
        raise KeyError(f'no node {key!r} in the graph; nodes: {self.keys()}')

    def keys(self) -> list[str]:
        return [spec.key for spec in self.nodes]

    @property
    def clock_subscribers(self) -> int:
        """/clock subscriptions that exist once every node listens: one time source per
        sim-time node, the relay's own (real time: the master's trigger instead), and (with a
        recorder) the recorder's own and its time source."""
        own = 'master' if self.real_time else 'relay'
        n = sum(spec.sim_time for spec in self.nodes) + sum(spec.key == own for spec in self.nodes)
        return n + (2 if self.recorder else 0)

    @property
    def ready_nodes(self) -> list[str]:
        """ROS names of the nodes on the lockstep path between /clock and the plant's command
        input (relay and sim-time roles): each reports on ``topics.READY`` once its endpoints
        matched their peers, and the plant's first tick waits for all of them."""
        return [spec.name for spec in self.nodes if spec.role in ('relay', 'sim_time')]

    @property
    def extra_sensor_readers(self) -> int:
        """Readers of the plant's sensor topics besides the graph's own nodes."""
        return 1 if self.recorder else 0

    @property
    def guarded_topics(self) -> set[str]:
        return {t for spec in self.nodes for t in spec.guards}


def _channel(side: str, names) -> tuple:
    return tuple(topics.channel_topic(side, n) for n in names)


def _guards_of(side: str) -> tuple:
    return next(names for s, names in GUARDED_CHANNEL if s == side)


def graph_specs(scenario: Scenario, *, separate_processes: bool = False, recorder: bool = False,
                hardware: bool = False, snapshot_dir: str | Path | None = None,
                real_time: bool = False) -> GraphSpec:
    """The node graph of ``scenario``.

    ``separate_processes``: every node in a process of its own (process runner, launch
    files): the plant starts once :attr:`GraphSpec.clock_subscribers` /clock subscriptions
    exist and every node of :attr:`GraphSpec.ready_nodes` has reported ready (no settle pause:
    :data:`PROCESS_START_DELAY_S`). ``recorder``: a recorder in another process reads the graph
    (the process runner): the plant also waits for it and does not run more than
    :data:`RECORDER_WINDOW_TICKS` ahead of it. ``hardware``: the bridge in place of the plant,
    everything on wall time. ``snapshot_dir``: the plant renders its pictures there.
    ``real_time``: the simulated graph on wall-clock deadlines (module docstring).
    """
    if real_time and hardware:
        raise ValueError('real_time is for the simulated graph; the hardware graph runs on wall time anyway')
    arms = tuple(scenario_arms(scenario))
    slave_rx = _guards_of(topics.SLAVE_RX)
    tank_guards = (_channel(topics.SLAVE_RX, [n for n in slave_rx if n == 'energy'])
                   + tuple(topics.arm_topic(a, n) for a in arms for n in GUARDED_ARM if n.endswith('_request')))
    sim = 'wall' if hardware else 'sim_time'
    relay = {'poll_period_s': HARDWARE_RELAY_POLL_S} if hardware else {'poll_period_s': scenario.dt_s} \
        if real_time else {}
    master = {'real_time': True} if hardware else {'trigger_topic': topics.CLOCK} if real_time else {}
    nodes = [
        NodeSpec('relay', 'relay', 'coop_teleop_channel', 'relay_node', 'RelayNode', 'wall' if hardware else 'relay',
                 relay),
        NodeSpec('master', 'master', 'coop_teleop_master', 'master_node', 'MasterNode', sim,
                 master, guards=_channel(topics.MASTER_RX, _guards_of(topics.MASTER_RX))),
        NodeSpec('slave_tank', 'slave_tank', 'coop_teleop_slave', 'slave_tank_node', 'SlaveTankNode', sim,
                 guards=tank_guards),
    ]
    nodes += [NodeSpec(f'arm_{arm}', f'arm_controller_{arm}', 'coop_teleop_slave', 'arm_controller_node',
                       'ArmControllerNode', sim, {'arm': arm},
                       guards=_channel(topics.SLAVE_RX, [n for n in slave_rx if n != 'energy']))
              for arm in arms]
    if hardware:
        package, executable, cls = BRIDGE
        source = NodeSpec('bridge', 'rr_bridge', package, executable, cls, 'wall_source',
                          guards=tuple(topics.arm_topic(a, 'position_command') for a in arms))
    else:
        source = NodeSpec('plant', 'plant', 'coop_teleop_sim', 'plant_node', 'PlantNode', 'clock',
                          guards=tuple(topics.arm_topic(a, 'effort_command') for a in arms))
    graph = GraphSpec((source, *nodes), arms, recorder, real_time)
    if hardware:
        return graph
    plant = {'snapshot_dir': str(Path(snapshot_dir).resolve())} if snapshot_dir else {}
    if real_time:
        plant['real_time'] = True
    if separate_processes:
        plant.update(expected_clock_subscribers=graph.clock_subscribers, start_delay_s=PROCESS_START_DELAY_S)
        if not real_time:
            plant['expected_ready'] = graph.ready_nodes
        if recorder:
            plant['extra_sensor_subscribers'] = graph.extra_sensor_readers
            if not real_time:           # real time waits for nobody: a recorder that falls behind loses samples
                plant['recorder_window_ticks'] = RECORDER_WINDOW_TICKS
            nodes = [replace(spec, parameters={**spec.parameters, 'extra_readers': graph.extra_sensor_readers})
                     for spec in nodes]
    return GraphSpec((replace(source, parameters=plant), *nodes), arms, recorder, real_time)


def launch_nodes(graph: GraphSpec, scenario_file: str, overrides: list[str], end_reason: str) -> list:
    """launch_ros ``Node`` actions of ``graph``, with the exit handlers that make a launch end
    when its run ends and fail loudly when a node dies (:func:`on_node_exit`)."""
    from launch.actions import RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch_ros.actions import Node

    actions, source = [], graph.nodes[0]
    for spec in graph:
        node = Node(package=spec.package, executable=spec.executable, name=spec.name, output='screen',
                    parameters=spec.launch_parameters(scenario_file, overrides),
                    remappings=list(spec.remappings))
        actions += [node, RegisterEventHandler(OnProcessExit(
            target_action=node, on_exit=on_node_exit(spec.executable, spec is source, end_reason)))]
    return actions


def on_node_exit(what: str, is_source: bool, end_reason: str):
    """An ``OnProcessExit`` handler. Once the launch is shutting down, nodes exiting is
    expected. Before: the graph's source (plant or bridge) exiting with 0 ends the run
    (Shutdown, ``end_reason``); any other exit shuts the launch down with the reason and
    makes it fail (``ros2 launch`` exits 1: a Shutdown alone would give 0)."""
    from launch.actions import OpaqueFunction, Shutdown

    def handler(event, context):
        if context.is_shutdown:
            return None
        if is_source and event.returncode == 0:
            return [Shutdown(reason=f'{what} {end_reason}')]
        reason = f'{what} exited with code {event.returncode} before the run ended (see its output above)'
        return [Shutdown(reason=reason), OpaqueFunction(function=_fail, args=[reason])]
    return handler


class LaunchFailure(RuntimeError):
    """Raised inside a launch so that it ends with a non-zero exit code."""


def _fail(context, reason: str):
    raise LaunchFailure(reason)


__all__ = ['NodeSpec', 'GraphSpec', 'graph_specs', 'launch_nodes', 'on_node_exit', 'LaunchFailure', 'BRIDGE',
           'RECORDER_WINDOW_TICKS']
