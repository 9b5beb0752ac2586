# Search space of `ssmr_tune` (ssmr_study/tune.py): the MiniTracker (config/minitracker.yaml) on 24
# goals and starts drawn at random, under drawn robot conditions; the mean settle time to be minimized.
#   .venv/bin/ssmr_tune --params config/minitracker.yaml --space config/tune_space.yaml \
#       --trials 100 --holdout 48 --out runs/tune
# Names as in --set: NODE.NAME, or NODE.NAME[i] for one element of a list parameter. Each takes
# {low, high} (a number's range, checked against the parameter's own), with log: true for a log
# scale or step: S for a grid; or {choices: [...]} (strings, booleans, or a few numbers).
# Do not search epsilon while the objective is settle_time: epsilon sets the bounds that
# "settled" is judged against (wider bounds settle sooner, and mean a worse stabilizer).
space:
  ssmr_controller.k1: {low: 8.0, high: 40.0, log: true}
  ssmr_controller.alpha[0]: {low: 4.0, high: 25.0, log: true}
  ssmr_controller.alpha[1]: {low: 2.0, high: 15.0, log: true}
  ssmr_controller.psi0[0]: {low: 0.6, high: 2.4}     # heading swing of a sweep (rad)
  ssmr_controller.psi0[1]: {low: 0.1, high: 0.6}     # largest psi2 of a sweep (m)
  ssmr_controller.z3_bandwidth: {low: 15.0, high: 120.0, log: true}
  ssmr_controller.z3_deadband: {low: 0.003, high: 0.015, log: true}
  # ssmr_controller.gamma: {low: 2.0, high: 8.8}      # (16): Gamma <= g mean(mu) = 8.83
  # ssmr_controller.scaling: {choices: [paper, sqrt]}

# The runs of each trial. A product: starts x seeds (x vary), e.g.
#   starts: [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]
#   seeds: 2                 # noise seeds 0, 1 (or a list: [0, 7])
#   vary: {ssmr_sim.mu: [[1.0, 1.0, 0.8, 0.8], [0.6, 0.6, 0.5, 0.5]]}   # any other parameter
# or drawn at random (draw): n runs, each a goal anywhere (X, Y in +-goal_range m, any heading),
# a start start_distance m from it at any heading, a noise seed and one value of each vary
# parameter, all from seed; the same draw for every trial. `--holdout N` then scores the best
# trial on a separate draw of N runs (best.json: train and holdout).
runs:
  draw: {n: 24, seed: 0, goal_range: 5.0, start_distance: [0.03, 2.0]}
  vary:
    ssmr_sim.mu: [[1.0, 1.0, 0.8, 0.8], [0.5, 0.5, 0.4, 0.4]]   # nominal, slippery
    ssmr_sim.cmd_delay: [0.02, 0.05]                             # s
    ssmr_sim.odom_noise_position: [0.001, 0.003]                 # m (1 sigma)
    ssmr_sim.mass: [1.0, 1.2]                                    # kg
  duration: 25.0           # s; the last 5 s judge "at rest"
  control_rate: null       # null: the simulator's odom_rate (50 Hz here)

# The objective: an aggregate (max, mean, median, min) of a metric over the runs. A run where it
# is undefined (settle_time: never settled) counts as the duration and makes the trial infeasible.
objective: {metric: settle_time, aggregate: mean, direction: minimize}

# Met in every run (METRIC <= B, METRIC >= B, or METRIC: true): Optuna constraints, not penalties.
constraints:
  - final_position_error <= 0.01    # m: ends within 1 cm of the goal
  - final_heading_error <= 0.01     # rad
  - icr_outside_fraction <= 0.01    # the ICR between the axles, (17): no excessive skid
  - rest_mean_abs_vx <= 0.005       # m/s, mean |v_x| command over the last 5 s: at rest
  - rest_mean_abs_omega <= 0.01     # rad/s, the same for omega
