# Motoman DIA10, right arm incl. the shared torso joint (thesis Appendix D, Table D.1).
#
# Units: metres, radians, kilograms, kg*m^2.  Standard DH:
#   T_{i-1,i} = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
# Joint names follow the thesis numbering q1..q8 of the right arm (q1 = torso, shared
# with motoman_dia10_left.yaml).  Zero angles = the "arms wide open" pose of Table D.1.
# Kinematic parameters b = (d1, d2, d4, d6, d8) = (1.337, 0.380, -0.390, 0.330, 0.210) m
# (all a_i and d3, d5, d7 are zero and thus known exactly).
#
# Inertia choices (the thesis gives none; plausible values for a 7-axis arm of 10 kg
# rated payload, i.e. each arm carries a 10 kg payload at the end-effector; the
# payload itself is NOT part of this file, it is the grasped object):
#   every link is a uniform solid cylinder ("rod") from joint i to joint i+1; links of
#   zero length (3, 5, 7) become discs (joint housings) of the given radius.
#   link 1 torso column 40 kg r 0.15 | link 2 shoulder offset 6 kg r 0.08 |
#   link 3 shoulder housing 5 kg r 0.08 | link 4 upper arm 5 kg r 0.06 |
#   link 5 elbow housing 3.5 kg r 0.06 | link 6 forearm 3 kg r 0.05 |
#   link 7 wrist housing 2 kg r 0.05 | link 8 wrist + flange + sensor 1.5 kg r 0.04.
#   Arm (links 2-8) 26 kg, torso 40 kg.  When the two arm files are simulated as two
#   separate chains each carries the full torso link; the torso joint q1 must then be
#   driven identically for both (or kept locked), as on the real robot.
# Schema: see planar3.yaml.
name: motoman_dia10_right
description: Motoman DIA10 right arm with shared torso, 8 DH rows (Table D.1)
base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
ee_link: ee
visual_radius: 0.05
joints:
  - {name: joint_1, d: 1.337,  a: 0.0, alpha: -1.5707963267948966, link: {rod: {mass: 40.0, radius: 0.15}}}
  - {name: joint_2, d: 0.380,  a: 0.0, alpha: -1.5707963267948966, link: {rod: {mass: 6.0, radius: 0.08}}}
  - {name: joint_3, d: 0.0,    a: 0.0, alpha: -1.5707963267948966, link: {rod: {mass: 5.0, radius: 0.08}}}
  - {name: joint_4, d: -0.390, a: 0.0, alpha: -1.5707963267948966, link: {rod: {mass: 5.0, radius: 0.06}}}
  - {name: joint_5, d: 0.0,    a: 0.0, alpha: -1.5707963267948966, link: {rod: {mass: 3.5, radius: 0.06}}}
  - {name: joint_6, d: 0.330,  a: 0.0, alpha: 1.5707963267948966,  link: {rod: {mass: 3.0, radius: 0.05}}}
  - {name: joint_7, d: 0.0,    a: 0.0, alpha: -1.5707963267948966, link: {rod: {mass: 2.0, radius: 0.05}}}
  - {name: joint_8, d: 0.210,  a: 0.0, alpha: 0.0,                 link: {rod: {mass: 1.5, radius: 0.04}}}
