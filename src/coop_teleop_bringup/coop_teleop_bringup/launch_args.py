"""What every launch file in launch/ shares: its arguments, and the graph they describe.

The nodes are those of :func:`coop_teleop_bringup.graph.graph_specs` for the scenario named
by the ``scenario`` argument (so the arms are the scenario's ``arms``), each in a process of
its own; the scenario is loaded and checked before any node starts, and a node that exits
before the run ends shuts the launch down with the reason (:func:`graph.launch_nodes`).
"""

from __future__ import annotations


def split_list(text: str, sep: str) -> list[str]:
    """The non-empty, stripped items of ``text`` split at ``sep``."""
    return [s.strip() for s in text.split(sep) if s.strip()]


def declare_arguments(default_scenario: str, what: str, real_time: bool = True) -> list:
    """The launch arguments every launch file declares: ``scenario`` (``what``: which kind of
    scenario YAML) and ``overrides``; and ``real_time`` (simulated graphs: ``real_time``)."""
    from launch.actions import DeclareLaunchArgument
    args = [DeclareLaunchArgument('scenario', default_value=default_scenario,
                                  description=f'{what}: a name under config/scenarios or a path'),
            DeclareLaunchArgument('overrides', default_value='',
                                  description="';'-separated key.sub=value scenario overrides (optional)")]
    if real_time:
        args.append(DeclareLaunchArgument('real_time', default_value='false', choices=['true', 'false'],
                                          description='true: the plant steps on wall-clock deadlines, nobody '
                                                      'waits (docs/realtime.md); false: lockstep'))
    return args


def graph_actions(context, kind: str, hardware: bool = False) -> list:
    """The launch actions of the graph the arguments name (an OpaqueFunction's function).

    ``kind``: the scenario kind the launch file is for ('onedof' or 'transport'); any other
    scenario, or one that does not load or check, raises with the reason before any node
    starts. ``hardware``: the bridge in place of the plant, everything on wall time.
    """
    from launch.substitutions import LaunchConfiguration

    from coop_teleop_description.scenario import ScenarioError, load_scenario

    from .graph import graph_specs, launch_nodes
    from .runner import check_scenario
    name = LaunchConfiguration('scenario').perform(context)
    overrides = split_list(LaunchConfiguration('overrides').perform(context), ';')
    scenario = load_scenario(name, overrides)
    if scenario.kind != kind:
        raise ScenarioError(f'{name}: a {scenario.kind} scenario; this launch file starts {kind} graphs')
    check_scenario(scenario)
    real_time = not hardware and LaunchConfiguration('real_time').perform(context) == 'true'
    graph = graph_specs(scenario, separate_processes=True, hardware=hardware, real_time=real_time)
    return launch_nodes(graph, name, overrides, 'ended the run' if not hardware else 'exited')
