# Harness scenario: the 4.1.4 load transport on the slave side, with sensor noise.
#
# The torque-controlled planar arms of harness_dynamic.yaml carry the object along
# the 4.1.4 circle pdot_o^d = (0.1 pi/16)[-sin(pi t/16), cos(pi t/16)] (radius 0.1 m,
# period 32 s) while squeezing with 10 N; the force sensors add Gaussian noise
# (0.1 N per axis, as transport_base.yaml); estimates start 10 % high.  The desired
# forces carry the object's share of m_o pddot_o^d, so (3.21) holds but f^d is not
# constant: no storage check, the figures of interest are the bounded errors
# (second-half RMS and final-window maxima in the summary).
#
# Keys (all checked; SI units; see coop_teleop_bringup/harness.py for the full schema):
#   scenario, kind (harness), description, duration_s, dt_s, seed, log_every
#   plant:      gravity [m/s^2], force_noise_std [N, per axis]
#   object:     mass [kg], stiffness [N/m], tangential_stiffness (default = stiffness),
#               position p_o(0) [m], initial_squeeze_N (spring force at t = 0; the
#               contact offsets r_i follow from the arms' initial poses, or give
#               arms[i].contact_offset for every arm)
#   arms[i]:    name, robot, base_xyz, base_rpy, q0 (or p0 + q_guess for IK),
#               grasp_normal d_i (end-effector -> object), contact_offset r_i, task_axes
#   controller: mode (velocity | torque), nominal_error {kinematic, dynamic} (fractions:
#               0.10 = estimates start 10 % high), regressor_geometry (true | nominal),
#               gains {K_v, lambda_k, K_d, lambda_d, Gamma_k, Gamma_d, damping,
#               kinematic_law (composite | combined | gradient | none), adapt_dynamics}
#   desired:    velocity {type: zero | constant (value) | circle (radius, period, axes)},
#               grasp_force_N (f_g; f_i^d = f_g d_i + share of m_o pddot_o^d)
#   checks:     storage (V_k | V_d | none), storage_rel_tol (sum of increases / V(0)),
#               final_window_s, f_tilde_max, delta_tilde_max, eps_max,
#               velocity_error_max, sigma_max  (max over the final window)
scenario: harness_circle_noise
kind: harness
description: 4.1.4 circle, torque control, 0.1 N force noise, estimates 10 % off
duration_s: 40.0
dt_s: 0.001
seed: 0
log_every: 10
plant:
  gravity: [0.0, 0.0, 0.0]
  force_noise_std: 0.1
object:
  mass: 0.5
  stiffness: 500.0
  position: [0.0, 0.5, 0.0]
  initial_squeeze_N: 2.0
arms:
  - name: right
    robot: planar3
    base_xyz: [0.45, 0.0, 0.0]
    base_rpy: [0.0, 0.0, 0.0]
    q0: [1.155536, 1.537379, 0.448678]     # end-effector at (0.1, 0.5)
    grasp_normal: [-1.0, 0.0, 0.0]
    task_axes: [0, 1]
  - name: left
    robot: planar3
    base_xyz: [-0.45, 0.0, 0.0]
    base_rpy: [0.0, 0.0, 0.0]
    q0: [1.986057, -1.537379, -0.448678]   # mirror image, end-effector at (-0.1, 0.5)
    grasp_normal: [1.0, 0.0, 0.0]
    task_axes: [0, 1]
controller:
  mode: torque
  regressor_geometry: true   # Y on the true link lengths: Theorem 4 assumes Y "measured from system signals"
  nominal_error: {kinematic: 0.10, dynamic: 0.10}
  gains:
    K_v: 0.01          # Table 4.2
    lambda_k: 20.0     # 4 k K_v: critically damped force loop (Table 4.2's 1 rad/s rings for ~10 s)
    Gamma_k: 100.0     # Table 4.2 (law (3.42) has no Wᵀf̃ term, so the large gain is fine here)
    K_d: 5.0           # Table 4.2 has 20: see the note at the top
    lambda_d: 1.0      # only for the q_d diagnostic of the cascade
    Gamma_d: 100.0     # Table 4.2
    kinematic_law: composite   # (3.42): the law for which V_d (3.44) is non-increasing
desired:
  velocity: {type: circle, radius: 0.1, period: 32.0, axes: [0, 1]}
  grasp_force_N: 10.0
checks:
  storage: none
  final_window_s: 8.0
  f_tilde_max: 0.1          # [N], true force error (the noise itself is 0.1 N per axis)
  velocity_error_max: 0.005  # [m/s], the desired speed is 0.0196 m/s
