# Search space of `ssmr_tune` (ssmr_study/tune.py): the MiniTracker (config/minitracker.yaml) from
# four starting poses with two noise seeds each, the worst-case settle time to be minimized.
#   .venv/bin/ssmr_tune --params config/minitracker.yaml --space config/tune_space.yaml \
#       --trials 100 --out runs/tune
# Names as in --set: NODE.NAME, or NODE.NAME[i] for one element of a list parameter. Each takes
# {low, high} (a number's range, checked against the parameter's own), with log: true for a log
# scale or step: S for a grid; or {choices: [...]} (strings, booleans, or a few numbers).
# Do not search epsilon while the objective is settle_time: epsilon sets the bounds that
# "settled" is judged against (wider bounds settle sooner, and mean a worse stabilizer).
space:
  ssmr_controller.gamma: {low: 2.0, high: 8.8}          # (16): Gamma <= g mean(mu) = 8.83
  ssmr_controller.k1: {low: 1.0, high: 20.0, log: true}
  ssmr_controller.k2: {low: 1.0, high: 20.0, log: true}
  ssmr_controller.alpha[0]: {low: 0.5, high: 8.0, log: true}
  ssmr_controller.alpha[1]: {low: 0.5, high: 8.0, log: true}
  ssmr_controller.psi0[1]: {low: 0.5, high: 4.0}
  ssmr_controller.z3_bandwidth: {low: 2.0, high: 40.0, log: true}
  # ssmr_controller.scaling: {choices: [paper, sqrt]}

# The runs of each trial: their product (here 4 x 2 = 8 runs).
runs:
  starts: [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [-0.7, -0.7, 1.57], [0.0, -1.0, 3.14]]
  seeds: 2                 # noise seeds 0, 1 (or a list: [0, 7])
  # vary: {ssmr_sim.mu: [[1.0, 1.0, 0.8, 0.8], [0.6, 0.6, 0.5, 0.5]]}   # any other parameter
  duration: 20.0           # s; the last 5 s judge "at rest"
  control_rate: null       # null: the simulator's odom_rate (50 Hz here)

# The objective: an aggregate (max, mean, median, min) of a metric over the runs. A run where it
# is undefined (settle_time: never settled) counts as the duration and makes the trial infeasible.
objective: {metric: settle_time, aggregate: max, direction: minimize}

# Met in every run (METRIC <= B, METRIC >= B, or METRIC: true): Optuna constraints, not penalties.
constraints:
  - converged                       # both errors inside their bounds at the end, (45)-(46)
  - icr_outside_fraction <= 0.01    # the ICR between the axles, (17): no excessive skid
  - rest_mean_abs_vx <= 0.02        # m/s, mean |v_x| command over the last 5 s: at rest
  - rest_mean_abs_omega <= 0.1      # rad/s, the same for omega
