# Harness scenario: Theorem 2 (adaptive cooperative KINEMATIC control, Table 3.1).
#
# Two planar 3R arms (config/robots/planar3.yaml) squeeze a 0.5 kg object with
# 500 N/m contact springs in the horizontal plane (gravity off) and carry it at a
# constant velocity; u = qdot is imposed (3.10), w1 = 0, nominal kinematics 10 %
# high.  Constant desired velocity => constant f^d satisfying (3.21).  Expected:
# f~ -> 0, delta~ -> 0, eps -> 0, object velocity error -> 0, V_k (3.27)
# non-increasing.  Run: run_harness('harness_kinematic') (coop_teleop_bringup.harness).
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
scenario: harness_kinematic
kind: harness
description: Theorem 2, two planar arms, constant velocity, kinematics 10 % off
duration_s: 30.0
dt_s: 0.001
seed: 0
log_every: 10
plant:
  gravity: [0.0, 0.0, 0.0]
  force_noise_std: 0.0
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
  mode: velocity
  nominal_error: {kinematic: 0.10, dynamic: 0.10}
  gains:
    K_v: 0.01          # Table 4.2
    lambda_k: 20.0     # 4 k K_v: critically damped force loop (Table 4.2's 1 rad/s rings for ~10 s)
    Gamma_k: 1.0       # Table 4.2 has 100 (a gain of the cascade's (3.42)): here, with the 8 N initial force
                       #   error, the Wᵀf̃ term of (3.15) throws b̂ through estimates where Ĵ(q; b̂) is singular and
                       #   the sampled V_k jumps by 2-20 x V_k(0) at every dt; with f̃(0) = 0 it stays non-increasing
                       #   (python tools/thesis_gains.py --harness; docs/deviations.md)
    kinematic_law: composite
desired:
  velocity: {type: constant, value: [0.0, 0.004, 0.0]}
  grasp_force_N: 10.0
checks:
  storage: V_k
  storage_rel_tol: 1.0e-3
  final_window_s: 2.0
  f_tilde_max: 0.01
  delta_tilde_max: 2.0e-5
  eps_max: 1.0e-4
  velocity_error_max: 1.0e-4
