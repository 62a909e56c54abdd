# One-degree-of-freedom manipulator of thesis 4.1.3, eq. (4.18), Table 4.1.
#
# Units: metres, kilograms.  A single prismatic DH row (q adds to d): the joint
# slides along z of the base frame; the base is rotated by pitch = +pi/2 so that
# this axis is the world x axis (the horizontal direction of Fig. 4.7).
# Mass m_t = 1 kg (Table 4.1) as a compact body: solid sphere of radius 5 cm,
# I = 2/5 m r^2 = 1e-3 kg m^2 (irrelevant for a slider, given only so that the
# URDF is physical).  The viscous damping b_t = 1 kg/s of (4.18) is NOT in this
# file (joint damping is 0 in every URDF here): the plant model adds it.
# There are no kinematic parameters: b is empty (d1 = a1 = 0 are known exactly).
# Schema: see planar3.yaml.
name: onedof
description: 1-DOF mass (m_t = 1 kg) sliding along world x, thesis 4.1.3
base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 1.5707963267948966, 0.0]}
ee_link: ee
visual_radius: 0.05
joints:
  - name: slider
    kind: prismatic
    d: 0.0
    a: 0.0
    alpha: 0.0
    limits: {lower: -1.0, upper: 1.0, velocity: 5.0, effort: 1000.0}
    link:
      mass: 1.0
      com: [0.0, 0.0, 0.0]
      inertia: [0.001, 0.001, 0.001]
