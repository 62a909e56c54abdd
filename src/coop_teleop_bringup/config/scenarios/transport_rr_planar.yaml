# The transport of 4.1.4 / 4.2.2 on position-controlled arms behind the Robot Raconteur
# hardware bridge (coop_teleop_hardware.rr_bridge_node) instead of the PyBullet plant, in
# real time (wall clock, no /clock).
#
# The arms are the two planar 3R arms of transport_base, served here by the test
# robot (python -m coop_teleop_hardware.rr_test_robot: a first-order servo at 500 Hz, Motoman HSC-style
# properties on 127.0.0.1:62222). On a real robot only hardware.arms.<arm>.url
# (and style) change, e.g.
#   --set hardware.arms.right.url='rr+tcp://192.168.1.10:52511?service=robot'
# The controllers run the kinematic cooperative control of Theorem 2
# (controller.mode: velocity; q_ref = integral of u), and the slave tank meters the
# position loop as a servo spring (hardware.servo.stiffness, see slave_side.py).
# The contact force is computed from the end-effector positions as in 4.2.2, (4.30).
extends: transport_base.yaml
scenario: transport_rr_planar
description: planar transport on position-controlled arms over Robot Raconteur, real time, force by (4.30)
duration_s: 20.0
dt_s: 0.01                  # the ROS control period (100 Hz); the bridge writes references at 500 Hz
controller:
  mode: velocity            # Table 3.1 / Theorem 2: qdot_ref = u, q_ref = integral of u dt
  gains:
    K_v: 0.01               # Table 4.2; with k = 500 N/m the grasp loop has a 0.2 s time constant
    lambda_k: 20.0
    Gamma_k: 0.01           # (3.15): the W^T f~ term is driven by the whole grasp-force error (8 N at the start)
    Gamma_eps: 100.0        #   and the sampled Z^T eps loop needs Gamma_k Gamma_eps |Z|^2 dt << 2 at 100 Hz
    kinematic_law: composite
master:
  operator:                 # the simulated operator's hand at the 100 Hz master sample: transport_base's
    kp: 2000.0              #   kd = 100 is tuned for 1 kHz (kd dt / m = 2 at 100 Hz: unstable); kd = 30 gives
    kd: 30.0                #   a damping ratio ~0.5 with kp = 2000 and m = 0.5 kg, omega_n dt = 0.63
    ki: 2000.0
tanks:
  # SETP every sample (100 Hz) instead of every 10th 1 kHz sample
  master: {exchange_every: 1}
  # the slave tank meters the position loop: limit is on the virtual servo torque
  # K_s (q_ref - q) [N m], i.e. at most limit / K_s = 0.1 rad of reference offset
  slave: {exchange_every: 1, limit: 2.0}
hardware:
  rate_hz: 500.0            # reference writing loop (the Motoman HSC's position loop runs at 500 Hz)
  connect_timeout_s: 2.0
  stale_timeout_s: 1.0      # no fresh joint angles for this long: the service is treated as lost
  retry: {initial_s: 0.2, max_s: 1.0, factor: 2.0}     # reconnection back-off: 0.2, 0.4, 0.8, 1, 1, ... s
  max_reference_speed: 1.0  # rad/s: the written reference never moves faster (no jump, ever)
  extrapolate_max_s: 0.02   # q_ref + qdot (t - t_ref) between commands, at most this far ahead
  servo:
    stiffness: 20.0         # K_s [N m/rad]: the position loop as a joint spring, for the tank (2.11)
    time_constant_s: 0.02   # T_s of the servo model (budget guard); the test robot's servo uses 0.02 s too
  force:
    source: deformation     # (4.30) from the end-effector positions; or service (WrenchSensor per arm)
    noise_std_N: 0.1        # like transport_base's force sensor
  arms:
    right: {url: 'rr+tcp://127.0.0.1:62222?service=right', style: hsc}
    left: {url: 'rr+tcp://127.0.0.1:62222?service=left', style: hsc}
