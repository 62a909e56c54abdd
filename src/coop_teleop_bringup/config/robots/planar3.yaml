# Planar 3-link arm of thesis section 4.2.2, eqs. (4.32)-(4.35).
#
# Units: metres, radians, kilograms, kg*m^2.  Standard DH (thesis convention):
#   T_{i-1,i} = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
# All three joints are revolute about z (alpha = 0, d = 0), so with the base z axis
# vertical the arm moves in the horizontal plane and gravity gives no joint torque.
# Kinematic parameters b = (a1, a2, a3) = (0.39, 0.33, 0.21) m (the d_i are zero and
# therefore known exactly, they are not in b).
#
# Inertia choices (not given in the thesis): each link is a uniform solid cylinder
# ("rod") from joint i to joint i+1, radius 2.5 cm, masses 3.0 / 2.0 / 1.0 kg
# (I_perp = m (3 r^2 + L^2)/12 about the centre of mass, I_axial = m r^2 / 2), plus a
# 0.5 kg end-effector (gripper / force sensor) modelled as a point mass at the tip
# (origin of DH frame 3).  The loader combines rod and point mass (parallel axis).
# Total mass 6.5 kg.  Link i's inertia is given in DH frame i (the distal frame).
#
# Schema (shared by all files in this folder):
#   name, description, units, notes: free text (name defaults to the file name)
#   base: {xyz: [m], rpy: [rad]}   world <- base (DH frame 0); URDF rpy = Rz(y) Ry(p) Rx(r)
#   ee_link: name of the fixed end-effector link at DH frame n (default ee)
#   visual_radius: radius of the drawn link cylinders [m]
#   joints: list of DH rows, each with
#     name, d, a, alpha, theta (default 0), kind (revolute | prismatic; default revolute)
#     limits: {lower, upper, velocity, effort} (optional; default +-2 pi, 10 rad/s, 1000 N m)
#     link: the inertia of link i, in DH frame i, as one of
#       rod: {mass, radius}                 uniform cylinder from frame i-1 origin to frame i origin
#       mass, com: [x y z], inertia: 3x3 | [ixx iyy izz ixy ixz iyz] | [ixx iyy izz]  (about the com)
#     optionally plus point_masses: [{mass, at: [x y z]}, ...]
name: planar3
description: planar 3R arm of thesis 4.2.2 (b = 0.39, 0.33, 0.21 m), horizontal plane
base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
ee_link: ee
visual_radius: 0.025
joints:
  - name: joint1
    d: 0.0
    a: 0.39
    alpha: 0.0
    link:
      rod: {mass: 3.0, radius: 0.025}
  - name: joint2
    d: 0.0
    a: 0.33
    alpha: 0.0
    link:
      rod: {mass: 2.0, radius: 0.025}
  - name: joint3
    d: 0.0
    a: 0.21
    alpha: 0.0
    link:
      rod: {mass: 1.0, radius: 0.025}
      point_masses:
        - {mass: 0.5, at: [0.0, 0.0, 0.0]}   # end-effector / force sensor at the tip
