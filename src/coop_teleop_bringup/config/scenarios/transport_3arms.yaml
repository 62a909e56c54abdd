# Three planar 3R arms carry one object (thesis 4.1.4 generalised to N = 3).
#
# Everything as in transport_base (horizontal plane, 500 N/m contacts, 1 kg object,
# the 4.1.4 circle, 50 ms delay each way, tanks on, ONE slave tank for all arms),
# except the arms: three planar3 arms spaced 120 deg around the object (arm_ring, see
# coop_teleop_description/formations.py): end-effector i 0.1 m from the object centre
# along u_i = (cos 120i, sin 120i), grasp normal -u_i, base on the same ray 0.66 m
# further out, last link pointing at the object, elbows alternately left and right.
# The normals sum to zero, so the squeeze f_g d_i of (3.21) is internal (sum f_d = 0)
# and every contact is squeezed by f_g.
scenario: transport_3arms
extends: transport_base.yaml
description: three planar 3R arms 120 deg apart carry a 500 N/m object, 50 ms delay, one slave tank
arms: []                    # replaced by the ring below (arms and arm_ring are exclusive)
arm_ring:
  n: 3
  robot: planar3
  contact_radius_m: 0.1
  first_angle_deg: 0.0
  elbows: alternate
