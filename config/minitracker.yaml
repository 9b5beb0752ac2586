# The real MiniTracker 4WD (m = 1 kg, a = b = 0.039 m): a small robot, well under 1 m/s, behind a
# real motor driver (docs/robot_model.md gives the reasons for each value). Start (0, 1, 0), goal
# at the origin as in Section IV; a run settles in about 12 s at these speeds.
# Used unchanged by `ros2 run/launch ... --params-file` (keys /**/NODE: any namespace) and by
# `ssmr_experiment --params`.
/**/ssmr_controller:
  ros__parameters:
    goal: [0.0, 0.0, 0.0]        # [X, Y, theta] in odom (m, m, rad)
    gamma: 8.0                   # Gamma (18) <= g mean(mu) = 8.83 (16); not binding below v_max omega_max
    rho: 10.0                    # bound on the skid disturbance |d| = 2|v_y| (m/s)
    k1: 23.5
    k2: 5.0
    epsilon: [0.0037, 0.0037, 0.05]
    psi0: [1.48, 0.27]
    alpha: [12.8, 6.5]
    xi0: [0.0, -1.0]
    scaling: sqrt
    v_max: 0.3                   # m/s: a safe speed for a 15 cm robot indoors
    omega_max: 3.0               # rad/s: a wheel rim speed of c omega = 0.2 m/s
    discretization: sampled      # the sampled-data law, for 50-100 Hz odometry
    z3_bandwidth: 55.0           # 1/s: a cap on the z3 loop gain, so that odometry noise and delay do not
                                 # drive the oscillator (docs/control_law.md, "Under a real driver's conditions")
    psi0_from_error: true
    z3_deadband: 0.0071
    initial_rotation_tolerance: 0.12
    goal_tolerance: [0.005, 0.005]
    reengage_tolerance: [0.048, 0.05]
    accel_max: [8.0, 45.0]       # m/s^2, rad/s^2: about what torque_max gives this plant from rest (8 m/s^2,
                                 # 47 rad/s^2 measured): a faster change only saturates the wheel loop. Behind a
                                 # velocity smoother or a ramping driver, set the drive stack's limits here.
    progress_timeout: 3.0        # s: no progress this long (the error not 2 cm smaller, or 0.2 rad): stop, mode
    progress_distance: 0.02      # m  'failed', diagnostics ERROR (a blocked or stalled robot)
    latency: 0.0                 # s: a lag beyond the 20 ms these gains were tuned with (docs/control_law.md)
/**/ssmr_sim:
  ros__parameters:
    initial_pose: [0.0, 1.0, 0.0]
    a: 0.039
    b: 0.039
    mass: 1.0
    g: 9.81
    mu: [1.0, 1.0, 0.8, 0.8]
    step_rate: 2000.0            # plant and wheel-loop rate (Hz); 40 steps per odometry period
    model: dynamic               # (5)-(7) behind a PI wheel velocity loop
    inertia: 0.00375             # I (kg m^2): homogeneous 1 kg box, 0.15 m x 0.15 m
    half_track: 0.065            # c (m): track 0.13 m
    wheel_radius: 0.025          # r (m)
    torque_max: 0.1              # per side (N m): 4 N of traction, about mu N of a side's two wheels
    wheel_kp: 0.05               # wheel loop crossover about 170 rad/s (27 Hz)
    wheel_ki: 2.0                # PI zero at 40 rad/s: breaks away from sticking within 40 ms
    odom_rate: 50.0              # Hz; the controller runs on each odometry message
    odometry_source: ground_truth  # an external pose (mocap/camera); 'encoders' would hide the skid
    odom_noise_position: 0.001   # m (1 sigma)
    odom_noise_heading: 0.002    # rad (0.11 deg)
    odom_noise_linear: 0.005     # m/s
    odom_noise_angular: 0.02     # rad/s
    seed: 0
    cmd_delay: 0.02              # s: serial link and driver cycle
    odom_delay: 0.0              # s
    # diff_drive_controller-like limits (0 = none): above the controller's v_max, omega_max so
    # they clip only what the law would not send; no acceleration limits (see docs/robot_model.md).
    linear_max_velocity: 0.4
    linear_max_acceleration: 0.0
    angular_max_velocity: 4.0
    angular_max_acceleration: 0.0
