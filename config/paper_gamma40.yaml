# Section IV of Kozlowski & Pazderski, case A: Gamma = 40 violates (16) (Gamma <= g mean(mu) = 8.83):
# the ICR leaves the axles (excessive skid), yet the errors converge. Start (0, 1, 0), goal at the origin, 10 s.
# Used unchanged by `ros2 run/launch ... --params-file` (keys /**/NODE: any namespace) and by
# `ssmr_experiment --params`.
/**/ssmr_controller:
  ros__parameters:
    goal: [0.0, 0.0, 0.0]        # [X, Y, theta] in odom (m, m, rad)
    gamma: 40.0                  # Gamma (18), bound on |v_x omega| (m/s^2)
    rho: 10.0                    # bound on the skid disturbance |d| = 2|v_y| (m/s)
    k1: 5.0
    k2: 5.0
    epsilon: [0.05, 0.05, 0.05]  # [eps1, eps2, eps3]
    psi0: [1.5707963267948966, 2.0]  # [psi10, psi20] = [pi/2, 2]
    alpha: [2.0, 2.0]
    xi0: [0.0, -1.0]
    scaling: paper               # eta / s, (47)
    v_max: 0.0                   # 0 = no limit (the paper limits only |v_x omega|)
    omega_max: 0.0
    discretization: continuous   # the paper's law; needs a control rate of about 2 kHz
/**/ssmr_sim:
  ros__parameters:
    initial_pose: [0.0, 1.0, 0.0]
    a: 0.039
    b: 0.039
    mass: 1.0
    g: 9.81
    mu: [1.0, 1.0, 0.8, 0.8]
    friction: coulomb            # exact set-valued Coulomb; 'tanh' is the paper's approximation
    tanh_slope: 1000000.0
    step_rate: 2000.0
