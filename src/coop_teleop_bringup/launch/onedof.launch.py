"""1-DOF master/slave with a compliant wall (thesis 4.1.3): the whole node graph, one process per node.

    ros2 launch coop_teleop_bringup onedof.launch.py
    ros2 launch coop_teleop_bringup onedof.launch.py scenario:=onedof_case2
    ros2 launch coop_teleop_bringup onedof.launch.py real_time:=true

Starts the nodes ``coop-teleop run --processes`` starts (coop_teleop_bringup.graph.graph_specs),
with the same parameters, except the recorder: plant_node (owns simulated time, publishes
/clock), relay_node, master_node, slave_tank_node and the one arm controller of a 1-DOF
scenario (arm ``slave``), all but the plant with use_sim_time:=true.

The plant starts stepping once every sim-time node listens to /clock
(``expected_clock_subscribers``) and every node between /clock and its command input has
reported on lockstep/ready that its endpoints matched their peers (``expected_ready``, from
GraphSpec.ready_nodes). With ``real_time:=true`` the plant steps on wall-clock deadlines and waits
for no lockstep trigger (docs/realtime.md); the start then waits for the /clock readers only.
The launch shuts down when the plant ends the run; a
scenario that does not load, or a node that exits before the run ends, shuts it down with
the reason (launch_args.graph_actions).
"""

from launch import LaunchDescription
from launch.actions import OpaqueFunction

from coop_teleop_bringup.launch_args import declare_arguments, graph_actions


def generate_launch_description():
    return LaunchDescription(declare_arguments('onedof_case4', '1-DOF scenario YAML')
                             + [OpaqueFunction(function=graph_actions, kwargs={'kind': 'onedof'})])
