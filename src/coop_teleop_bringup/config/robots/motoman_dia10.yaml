# Motoman DIA10, the whole robot: 15 revolute joints in one tree (thesis Appendix D, Table D.1).
#
# Built from the two arm files, which hold Table D.1 row by row and document the link
# masses and inertias: motoman_dia10_right.yaml (q1, q2..q8) and motoman_dia10_left.yaml
# (q1, q9..q15).  Their first row (joint_1, the rotating torso, d = 1.337 m, alpha = -pi/2)
# is the same joint on the real robot; here it appears ONCE: base -> joint_1 -> torso link
# -> right branch joint_2..joint_8 -> right_ee, and torso link -> left branch
# joint_9..joint_15 -> left_ee.  The loader (coop_teleop_description.tree) checks that the
# shared rows of the two files are identical (DH values, name, inertia), so the tree cannot
# drift from the per-arm files.  Joint order of the tree = q_M of (D.3a):
# [q1 (torso), q2..q8 (right), q9..q15 (left)].
#
# Masses (from the arm files): torso link 40 kg, each arm (links 2-8) 26 kg, total 92 kg.
# Payload: each arm is rated for 10 kg at its end-effector (D.1); the payload is NOT a
# link here, it is the grasped object of a scenario (transport_dia10: a 10 kg box shared
# by the two arms, i.e. 5 kg of weight per arm, well inside the rating).
#
# Schema: name, description, base {xyz, rpy} (world <- DH frame 0 of the shared rows),
# shared_joints (number of leading rows both branches share), branches {name: robot file}.
name: motoman_dia10
description: Motoman DIA10, torso + two 7-joint arms, 15 joints (Table D.1)
base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
shared_joints: 1
branches:
  right: motoman_dia10_right
  left: motoman_dia10_left
