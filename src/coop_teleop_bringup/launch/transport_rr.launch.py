"""Teleoperated transport on position-controlled arms: the Robot Raconteur bridge in place of the plant.

    ros2 launch coop_teleop_bringup transport_rr.launch.py
    ros2 launch coop_teleop_bringup transport_rr.launch.py scenario:=my_cell.yaml arms:=right,left

Real-time graph (docs/hardware.md): rr_bridge_node talks to the
robots' Robot Raconteur services named in the scenario's ``hardware.arms`` and publishes the
arms' sensors on wall time; relay_node polls its links every ``poll_period_s``, master_node
samples on a wall timer of the scenario's ``dt_s`` (``real_time``), slave_tank_node and one
arm_controller_node per arm run on the bridge's samples. No node uses /clock
(use_sim_time false). The scenario must be a position-mode one (``controller.mode:
velocity``, e.g. transport_rr_planar); start the robots' services (or
``python -m coop_teleop_hardware.rr_test_robot``) first. The launch shuts down when the bridge exits.
"""

from launch import LaunchDescription
from launch.actions import OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from coop_teleop_bringup.launch_args import arm_names, declare_arguments, split_list

DEFAULT_SCENARIO = 'transport_rr_planar'
DEFAULT_ARMS = 'right,left'


def _graph(context, *args, **kwargs):
    scenario = LaunchConfiguration('scenario').perform(context)
    overrides = split_list(LaunchConfiguration('overrides').perform(context), ';')
    arms = arm_names(LaunchConfiguration('arms').perform(context))
    params = {'scenario_file': scenario}
    if overrides:
        params['scenario_overrides'] = overrides
    nodes = [
        Node(package='coop_teleop_hardware', executable='rr_bridge_node', output='screen', parameters=[params],
             on_exit=[Shutdown(reason='rr_bridge_node exited')]),
        Node(package='coop_teleop_channel', executable='relay_node', output='screen',
             parameters=[dict(params, poll_period_s=0.002)]),
        Node(package='coop_teleop_master', executable='master_node', output='screen',
             parameters=[dict(params, real_time=True)]),
        Node(package='coop_teleop_slave', executable='slave_tank_node', output='screen', parameters=[params]),
    ]
    nodes += [Node(package='coop_teleop_slave', executable='arm_controller_node', name=f'arm_controller_{arm}',
                   output='screen', parameters=[dict(params, arm=arm)])
              for arm in arms]
    return nodes


def generate_launch_description():
    return LaunchDescription(declare_arguments(DEFAULT_SCENARIO, 'position-mode scenario YAML', DEFAULT_ARMS)
                             + [OpaqueFunction(function=_graph)])
