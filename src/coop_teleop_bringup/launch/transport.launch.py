"""Cooperative load transport (thesis 4.1.4 / 4.2.2): the whole node graph, one process per node.

    ros2 launch coop_teleop_bringup transport.launch.py
    ros2 launch coop_teleop_bringup transport.launch.py scenario:=transport_thesis_gains
    ros2 launch coop_teleop_bringup transport.launch.py arms:=right,left,third scenario:=my_three_arms.yaml

Starts what ``coop-teleop run --processes`` starts (coop_teleop_bringup.runner.start_processes),
with the same parameters, except the recorder: plant_node (owns simulated time, publishes
/clock), relay_node, master_node, slave_tank_node and one arm_controller_node per arm, all but
the plant with use_sim_time:=true. ``arms`` must name the scenario's arms (its ``arms[].name``
list); the arm nodes are built in an OpaqueFunction because their number depends on it.

The plant starts stepping once ``expected_clock_subscribers`` /clock subscriptions exist (one
time source per sim-time node plus the relay's own /clock subscription), so the lockstep run
does not begin before every node listens. The launch shuts down when the plant ends the run.
"""

from launch import LaunchDescription
from launch.actions import OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from coop_teleop_bringup.launch_args import arm_names, declare_arguments, split_list

DEFAULT_SCENARIO = 'transport_base'
DEFAULT_ARMS = 'right,left'


def _graph(context, *args, **kwargs):
    scenario = LaunchConfiguration('scenario').perform(context)
    overrides = split_list(LaunchConfiguration('overrides').perform(context), ';')
    arms = arm_names(LaunchConfiguration('arms').perform(context))

    scenario_params = {'scenario_file': scenario}
    if overrides:
        scenario_params['scenario_overrides'] = overrides
    sim_time = dict(scenario_params, use_sim_time=True)
    # sim-time nodes: relay, master, slave_tank and the arms; +1 for the relay's own /clock subscription
    n_clock = (3 + len(arms)) + 1

    plant = Node(package='coop_teleop_sim', executable='plant_node', output='screen',
                 parameters=[dict(scenario_params, expected_clock_subscribers=n_clock, start_delay_s=1.5)],
                 on_exit=[Shutdown(reason='plant_node ended the run')])
    nodes = [
        plant,
        Node(package='coop_teleop_channel', executable='relay_node', output='screen', parameters=[sim_time]),
        Node(package='coop_teleop_master', executable='master_node', output='screen', parameters=[sim_time]),
        Node(package='coop_teleop_slave', executable='slave_tank_node', output='screen', parameters=[sim_time]),
    ]
    nodes += [Node(package='coop_teleop_slave', executable='arm_controller_node', name=f'arm_controller_{arm}',
                   output='screen', parameters=[dict(sim_time, arm=arm)])
              for arm in arms]
    return nodes


def generate_launch_description():
    return LaunchDescription(declare_arguments(DEFAULT_SCENARIO, 'scenario YAML', DEFAULT_ARMS)
                             + [OpaqueFunction(function=_graph)])
