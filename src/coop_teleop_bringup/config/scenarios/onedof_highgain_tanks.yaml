# High-gain variant of 4.1.3 with 0.2 s delay: without tanks the delayed P-F
# loop is unstable (peak-to-peak slave motion grows window after window);
# with tanks the same gains settle near the wall and stay passive.
extends: onedof_base.yaml
scenario: onedof_highgain_tanks
description: "high gain (k_p 50, k_v 1, k_e 500, limits 50 N), 0.2 s delay, tanks on"
plant: {wall_stiffness: 500.0}
slave: {k_p: 50.0, k_v: 1.0}
channel:
  master_to_slave: {delay_s: 0.2}
  slave_to_master: {delay_s: 0.2}
tanks:
  enabled: true
  master: {limit: 50.0}
  slave: {limit: 50.0}
