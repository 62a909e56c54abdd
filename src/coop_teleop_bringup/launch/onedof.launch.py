"""1-DOF master/slave with a compliant wall (thesis 4.1.3): the whole node graph, one process per node.

    ros2 launch coop_teleop_bringup onedof.launch.py
    ros2 launch coop_teleop_bringup onedof.launch.py scenario:=onedof_case2

Starts what ``coop-teleop run --processes`` starts (coop_teleop_bringup.runner.start_processes),
with the same parameters, except the recorder: plant_node (owns simulated time, publishes
/clock), relay_node, master_node, slave_tank_node and the one arm controller of a 1-DOF
scenario (arm ``slave``, see coop_teleop_slave.reflection.slave_arms), all but the plant with
use_sim_time:=true.

The plant starts stepping once ``expected_clock_subscribers`` /clock subscriptions exist (one
time source per sim-time node plus the relay's own /clock subscription). The launch shuts
down when the plant ends the run.
"""

from launch import LaunchDescription
from launch.actions import OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from coop_teleop_bringup.launch_args import declare_arguments, split_list

DEFAULT_SCENARIO = 'onedof_case4'
ARM = 'slave'   # the only arm of a 1-DOF scenario


def _graph(context, *args, **kwargs):
    scenario = LaunchConfiguration('scenario').perform(context)
    overrides = split_list(LaunchConfiguration('overrides').perform(context), ';')

    scenario_params = {'scenario_file': scenario}
    if overrides:
        scenario_params['scenario_overrides'] = overrides
    sim_time = dict(scenario_params, use_sim_time=True)
    # sim-time nodes: relay, master, slave_tank, the arm; +1 for the relay's own /clock subscription
    n_clock = 4 + 1

    return [
        Node(package='coop_teleop_sim', executable='plant_node', output='screen',
             parameters=[dict(scenario_params, expected_clock_subscribers=n_clock, start_delay_s=1.5)],
             on_exit=[Shutdown(reason='plant_node ended the run')]),
        Node(package='coop_teleop_channel', executable='relay_node', output='screen', parameters=[sim_time]),
        Node(package='coop_teleop_master', executable='master_node', output='screen', parameters=[sim_time]),
        Node(package='coop_teleop_slave', executable='slave_tank_node', output='screen', parameters=[sim_time]),
        Node(package='coop_teleop_slave', executable='arm_controller_node', name=f'arm_controller_{ARM}',
             output='screen', parameters=[dict(sim_time, arm=ARM)]),
    ]


def generate_launch_description():
    return LaunchDescription(declare_arguments(DEFAULT_SCENARIO, '1-DOF scenario YAML')
                             + [OpaqueFunction(function=_graph)])
