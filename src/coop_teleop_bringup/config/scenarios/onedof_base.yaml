# 1-DOF teleoperation testbed of thesis section 4.1.3 (P-F architecture),
# parameters of Table 4.1. The four cases of the thesis extend this file.
#
# Units: SI (m, s, kg, N, J). Time step dt_s is the plant, controller and
# tank sample period (lockstep: every node runs once per tick).
scenario: onedof_base
kind: onedof
description: 1-DOF master/slave with compliant wall, Table 4.1
duration_s: 60.0
dt_s: 0.001
seed: 1
plant:                    # slave device (4.18b) and wall (4.21)
  mass: 1.0               # m_t [kg]
  damping: 1.0            # b_t [kg/s]
  p0: 0.0                 # initial slave position [m]
  wall_position: 0.15     # p_ws [m]
  wall_stiffness: 25.0    # k_e [N/m]
  wall_damping: 10.0      # b_e [N s/m^2] (multiplies |p_u| pdot_u)
  force_noise_std: 0.0    # force-sensor noise [N]
master:                   # master device (4.18a) and operator (4.20)
  mass: 1.0               # m_t
  damping: 1.0            # b_t
  p0: 0.0
  k_h: 5.0                # operator stiffness
  b_h: 1.0                # operator damping
  p_d: 0.20               # operator target inside the virtual wall, p_m^d [m]
slave:                    # slave controller (4.19b)
  k_p: 1.0
  k_v: 10.0
channel:                  # one link model per direction (coop_teleop_channel.link.LinkConfig)
  master_to_slave: {delay_s: 0.0}
  slave_to_master: {delay_s: 0.0}
tanks:
  enabled: true
  master: {initial_J: 0.0, desired_J: 0.1, beta: 0.01, alpha: 50.0, limit: 5.0}   # H_d, beta_m, alpha, f_lm
  slave:  {initial_J: 0.0, desired_J: 0.1, beta: 0.02, limit: 5.0}                # H_d, beta_s, f_ls
