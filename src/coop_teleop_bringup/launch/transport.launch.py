"""Cooperative load transport (thesis 4.1.4 / 4.2.2): the whole node graph, one process per node.

    ros2 launch coop_teleop_bringup transport.launch.py
    ros2 launch coop_teleop_bringup transport.launch.py scenario:=transport_thesis_gains
    ros2 launch coop_teleop_bringup transport.launch.py scenario:=transport_3arms overrides:='seed=3;tanks.enabled=false'
    ros2 launch coop_teleop_bringup transport.launch.py real_time:=true

Starts the nodes ``coop-teleop run --processes`` starts (coop_teleop_bringup.graph.graph_specs),
with the same parameters, except the recorder: plant_node (owns simulated time, publishes
/clock), relay_node, master_node, slave_tank_node and one arm_controller_node per arm of the
scenario, all but the plant with use_sim_time:=true.

The plant starts stepping once every sim-time node listens to /clock
(``expected_clock_subscribers``) and every node between /clock and its command input has
reported on lockstep/ready that its endpoints matched their peers (``expected_ready``, from
GraphSpec.ready_nodes), so the lockstep run does not begin early.
With ``real_time:=true`` the plant steps on wall-clock deadlines and waits for no lockstep
trigger (docs/realtime.md); the start then waits for the /clock readers only. The launch shuts
down when the plant ends the run; a scenario that does not load, or a node that exits
before the run ends, shuts it down with the reason (launch_args.graph_actions).
"""

from launch import LaunchDescription
from launch.actions import OpaqueFunction

from coop_teleop_bringup.launch_args import declare_arguments, graph_actions


def generate_launch_description():
    return LaunchDescription(declare_arguments('transport_base', 'scenario YAML')
                             + [OpaqueFunction(function=graph_actions, kwargs={'kind': 'transport'})])
