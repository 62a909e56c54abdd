"""Teleoperated transport on position-controlled arms: the Robot Raconteur bridge in place of the plant.

    ros2 launch coop_teleop_bringup transport_rr.launch.py
    ros2 launch coop_teleop_bringup transport_rr.launch.py scenario:=my_cell.yaml

Real-time graph (coop_teleop_bringup.graph.graph_specs with ``hardware``): rr_bridge_node
talks to the robots' Robot Raconteur services named in the scenario's ``hardware.arms`` and
publishes the arms' sensors on wall time; relay_node polls its links every
``poll_period_s``, master_node samples on a wall timer of the scenario's ``dt_s``
(``real_time``), slave_tank_node and one arm_controller_node per arm of the scenario run on
the bridge's samples. No node uses /clock (use_sim_time false). The scenario must be a
position-mode one (``controller.mode: velocity``, e.g. transport_rr_planar); start the
robots' services (or ``python -m coop_teleop_hardware.rr_test_robot``) first. The launch shuts down when the bridge
exits, or with the reason when any other node exits first.
"""

from launch import LaunchDescription
from launch.actions import OpaqueFunction

from coop_teleop_bringup.launch_args import declare_arguments, graph_actions


def generate_launch_description():
    return LaunchDescription(declare_arguments('transport_rr_planar', 'position-mode scenario YAML', real_time=False)
                             + [OpaqueFunction(function=graph_actions, kwargs={'kind': 'transport', 'hardware': True})])
