# Four planar 3R arms carry one object (thesis 4.1.4 generalised to N = 4).
#
# As transport_3arms, with four arms 90 deg apart (arm_ring n = 4): two opposed pairs,
# the squeeze of (3.21) internal, one slave tank for all four arms.
# `--set arm_ring.n=N` gives N arms from this file (tools/bench_scaling.py uses 2, 4, 8).
scenario: transport_4arms
extends: transport_3arms.yaml
description: four planar 3R arms 90 deg apart carry a 500 N/m object, 50 ms delay, one slave tank
arm_ring:
  n: 4
