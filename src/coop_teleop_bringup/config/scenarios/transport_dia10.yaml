# 3-D transport with the Motoman DIA10 (thesis Appendix D): both 7-joint arms
# of the DIA10 hold a 10 kg box and carry it under gravity along a 3-D path.
#
# Robot: config/robots/motoman_dia10.yaml (15 joints, Table D.1).  Each arm is its own chain
# for the slave side: robot "motoman_dia10:right" = joints 2-8, "motoman_dia10:left" = joints
# 9-15, both placed at the torso's DH frame 1.  The torso joint q1 is held at 0 by its own
# controller and simulated as held rigidly (an ideal position hold, not a dynamic joint): with
# q1 fixed, T_01 = Rz(q1) Tz(1.337) Rx(-pi/2) is constant, i.e. base_xyz = [0, 0, 1.337],
# base_rpy = [-pi/2, 0, q1] (RobotTree.branch_base gives it).  Turning the torso = another yaw.
#
# Grasp: hands 0.3 m apart at (0.55, +-0.15, 1.1) m, last links along the grasp axis y into the
# box (q0 from a numerical IK maximising the position manipulability: w = 0.185 for each arm,
# inside the 0.1-0.2 band of the thesis).  Weight sharing (3.21), Fig. 2.3: f_d,i = f_g d_i +
# (1/2) m_o (pddot_o^d - g): each hand pushes 49 N up and squeezes with f_g along y.
# Contacts 5000 N/m in all directions (a 500 N/m spring would sag 10 cm under 49 N).
#
# Master: the virtual plane is tilted (normal (1, 0, 1)/sqrt 2), so the operator's 4.1.4
# circle in that plane is a 3-D path: x, y and z of the box all move (radius 0.1 m, 32 s).
scenario: transport_dia10
extends: transport_base.yaml
description: Motoman DIA10, two 7-joint arms carry a 10 kg box under gravity along a 3-D circle
plant:
  gravity: [0.0, 0.0, -9.81]
  force_noise_std: 0.1
  hold_damping: 0.5         # the hold's sampled damper needs dt D / min eig(M) < 2 (min eig 0.0011)
object:
  mass: 10.0
  stiffness: 5000.0
  tangential_stiffness: 5000.0
  position: [0.55, 0.0, 1.1]
  initial_squeeze_N: 10.0   # (20 N, = the operator's grasp, diverges in the start transient: docs/more_arms.md)
  half_extents: [0.08, 0.12, 0.08]
arms:
  - name: right
    robot: motoman_dia10:right
    base_xyz: [0.0, 0.0, 1.337]
    base_rpy: [-1.5707963267948966, 0.0, 0.0]
    q0: [-2.682609, -1.072298, 0.102435, 1.17992, -3.02621, -0.894843, -0.712522]
    grasp_normal: [0.0, -1.0, 0.0]
    task_axes: [0, 1, 2]
  - name: left
    robot: motoman_dia10:left
    base_xyz: [0.0, 0.0, 1.337]
    base_rpy: [-1.5707963267948966, 0.0, 0.0]
    q0: [0.437927, 1.070784, -0.060998, -1.17992, -0.068742, -0.892827, 0.843519]
    grasp_normal: [0.0, 1.0, 0.0]
    task_axes: [0, 1, 2]
controller:
  gains:
    # joints 2..8: the wrist roll (joint 8, about the last link) has min eig M ~ 0.0011 kg m^2,
    # so dt K_d / M < 2 needs K_d < 2.2 there; the shoulder and elbow carry ~3 kg m^2
    K_d: [20.0, 20.0, 10.0, 5.0, 2.0, 1.0, 0.5]
    damping: 0.01           # mu of the damped pseudo-inverse (3.16): 7 joints, 3 task axes
    Gamma_d: 1.0            # 100 (Table 4.2) diverges within 50 ms with the DIA10's gravity regressor;
                            #   1 removes the 10 % gravity-model error in ~1 s
  max_grasp_force_N: 60.0
  hold_damping: 0.5         # as plant.hold_damping: 5 N m s/rad makes the wrist's sampled damper diverge
master:
  device: phantom3r         # Phantom-like 3R device (coop_teleop_master.haptic.Phantom3RMaster)
  plane_normal: [0.7071067811865476, 0.0, 0.7071067811865476]
  operator:
    grasp_force_N: 20.0
tanks:
  # a 10 kg box lifted ±7 cm along the tilted circle: ~7 J of potential energy goes in and out
  # through the tanks (only the arms' estimated gravity bypasses them, Remark 4), so the
  # levels are ten times transport_base's (with 2 J the slave tank saturates 37 % of the time)
  master: {initial_J: 40.0, desired_J: 20.0}
  slave: {initial_J: 20.0, desired_J: 20.0, limit: 100.0}
