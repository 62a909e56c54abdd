# The bridge transport of transport_rr_planar on the two Motoman DIA10 arms of
# Table D.1 (config/robots/motoman_dia10_right.yaml / _left.yaml, 8 joints each),
# through the standard com.robotraconteur.robotics.robot.Robot service type
# (robot_state / position_command wires), as an RR driver of a real robot offers it.
#
# The arms hold the object between their end-effectors along y, in front of the
# torso (the object centre near (0.45, 0, 1.2) m); q0 was found by damped least
# squares with the torso joint q_1 at 0. Only the end-effector POSITION is
# controlled (task axes x, y, z; 5 redundant joints, Ĵ† damped); the orientation
# is left to drift. Deviation: each arm is its own 8-joint robot here, so the
# torso joint q_1 the two real arms share is not coupled (the real DIA10 needs one
# 15-joint robot; see docs/hardware.md).
extends: transport_rr_planar.yaml
scenario: transport_rr_motoman
description: transport on the two Motoman DIA10 arms (Table D.1) over Robot Raconteur, standard robot type
arms:
  - name: right
    robot: motoman_dia10_right
    q0: [0.0, 0.271184, 2.016371, 0.640777, 0.285265, 0.479135, 3.553272, 0.3]
    grasp_normal: [0.0, -1.0, 0.0]
    task_axes: [0, 1, 2]
  - name: left
    robot: motoman_dia10_left
    q0: [0.0, 3.322263, 4.042012, 0.388567, 0.103809, 0.899978, 3.618847, 0.3]
    grasp_normal: [0.0, 1.0, 0.0]
    task_axes: [0, 1, 2]
object:
  position: [0.45, 0.0, 1.2]
controller:
  gains:
    damping: 0.05           # damped Ĵ† (the 8-joint arms pass near singular configurations)
hardware:
  arms:
    right: {url: 'rr+tcp://127.0.0.1:62222?service=right_robot', style: robot}
    left: {url: 'rr+tcp://127.0.0.1:62222?service=left_robot', style: robot}
