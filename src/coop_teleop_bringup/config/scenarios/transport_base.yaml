# Single-master / multi-slave teleoperated load transport, thesis 4.1.4 / 4.2.2.
#
# Two planar 3R arms (config/robots/planar3.yaml, b = 0.39, 0.33, 0.21 m) face
# each other across a deformable object in the horizontal plane (gravity off:
# the arms and the object move in x-y). The master follows the desired object
# velocity pdot_o^d = (0.1 pi / 16)[-sin(pi t / 16), cos(pi t / 16)] while
# pressing into its virtual plane; the penetration sets the desired grasp
# force (2.2.1). Units: SI.
scenario: transport_base
kind: transport
description: two planar 3R arms carry a 500 N/m object, 50 ms delay, tanks on
duration_s: 80.0
dt_s: 0.001
seed: 7
plant:
  engine: pybullet          # pybullet | rigid (Pinocchio ABA)
  gravity: [0.0, 0.0, 0.0]  # horizontal plane
  force_noise_std: 0.1      # force-sensor noise, N (Gaussian, per axis)
object:
  mass: 1.0                 # m_o [kg]
  stiffness: 500.0          # contact spring [N/m], (3.4) with P = k |delta|^2 / 2
  position: [0.0, 0.5, 0.0] # initial p_o; the contacts are set from the arms' initial poses
  initial_squeeze_N: 2.0    # grasp force at t = 0 (below the desired one: a transient to see)
arms:                       # one entry per slave arm; N >= 3 arms are written the same way
  - name: right
    robot: planar3
    base_xyz: [0.45, 0.0, 0.0]
    base_rpy: [0.0, 0.0, 0.0]
    q0: [1.155536, 1.537379, 0.448678]   # end-effector at (0.1, 0.5), last link along -x
    grasp_normal: [-1.0, 0.0, 0.0]   # d_i, from the end-effector into the object
    task_axes: [0, 1]
  - name: left
    robot: planar3
    base_xyz: [-0.45, 0.0, 0.0]
    base_rpy: [0.0, 0.0, 0.0]
    q0: [1.986057, -1.537379, -0.448678] # end-effector at (-0.1, 0.5), last link along +x
    grasp_normal: [1.0, 0.0, 0.0]
    task_axes: [0, 1]
controller:                 # per-arm adaptive cascade controller (Table 3.2 + 3.4.2)
  mode: torque
  nominal_error: {kinematic: 0.10, dynamic: 0.10}   # nominal model 10 % high (4.1.4)
  gains:                    # Table 4.2 names: K_v, lambda_k, K_d, Lambda_d = Gamma_d, Lambda_k = Gamma_k
    K_v: 0.01               # Table 4.2
    lambda_k: 20.0          # Table 4.2 has 1 rad/s: the force loop rings; 4 k K_v is critically damped
    K_d: 5.0                # Table 4.2 has 20: a sampled damper needs dt K_d / min eig(M) < 2, and
                            #   min eig(M) of planar3 is ~0.010 kg m^2, so 20 at 1 kHz diverges. (10
                            #   damps the object's ~5 Hz mode on its contact springs better, last-10 s
                            #   velocity error 0.92 -> 0.58 mm/s, but makes the return from a link
                            #   outage rougher than normal operation: see coop-teleop faults)
    lambda_d: 1.0           # only the q_d diagnostic of the cascade (3.49)
    Gamma_k: 0.2            # Table 4.2 has 100: with the 0.1 N sensor noise the F^T sigma term of (3.42)
                            #   then shakes b^ and ||eps|| stays ~6 mm; the prediction loop keeps its
                            #   Table 4.2 speed through Gamma_eps (Gamma_k Gamma_eps = 200)
    Gamma_eps: 1000.0       # weight of Z^T eps in (3.42) (1 = as printed); eps is noise-free (q and b^ only)
    Gamma_d: 100.0          # Table 4.2
    kinematic_law: composite
  command_timeout_s: 0.5    # no master command for this long (lost link): desired velocity -> 0
  resume_ramp_s: 2.0        # when commands come again, the velocity blends back in over this time
  max_velocity: 0.2         # bound on the commanded object speed [m/s] (the slaves never trust the wire)
  max_grasp_force_N: 40.0   # bound on the commanded grasp force
  hold_damping: 5.0         # joint damping of the hold request when inputs are unusable [N m s/rad]
operator:                   # master <-> slave scaling
  velocity_scale: 1.0       # slave object velocity = scale x master in-plane velocity
  grasp_scale: 1.0          # slave grasp force = scale x f_h
  force_scale: 1.0          # force on the operator = scale x reflected f_e
master:                     # simulated haptic master (coop_teleop_master.haptic)
  mass: 0.5
  damping: 2.0
  plane_point: [0.0, 0.0, 0.0]
  plane_normal: [0.0, 0.0, 1.0]
  plane_stiffness: 500.0    # f_h = k x penetration [N/m]
  operator:                 # PI(D) hand tracking the 4.1.4 circle while pressing
    kp: 2000.0
    kd: 100.0
    ki: 4000.0
    grasp_force_N: 10.0     # what the operator asks for, from t = 0 (a step: the grasp starts at 2 N)
    grasp_ramp_s: 0.0
channel:
  master_to_slave: {delay_s: 0.05}
  slave_to_master: {delay_s: 0.05}
tanks:
  enabled: true
  # H_d, beta, alpha of Table 4.2; SETP every 10 samples (100 Hz) so that with 50 ms of
  # delay 5 % of the energy is in flight instead of half of it (see TankConfig.exchange_every)
  # SETP pauses (0 J heartbeats only) while the other tank has been silent for 0.25 s: during an
  # outage the energy stays in the tanks instead of being sent into the dead link
  master: {initial_J: 5.0, desired_J: 2.0, beta: 0.01, alpha: 20.0, limit: 20.0, exchange_every: 10,
           peer_timeout_s: 0.25}
  # the slave tank starts at its desired level too (the thesis gives only the master's 5 J):
  # an empty slave tank would leave the arms torque-free until energy arrives, and the
  # preloaded grasp would open in that time
  slave:  {initial_J: 2.0, desired_J: 2.0, beta: 0.01, limit: 50.0, exchange_every: 10,   # limit [N m]
           peer_timeout_s: 0.25}
