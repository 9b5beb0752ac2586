# Starting poses [X, Y, theta] (m, m, rad) for `ssmr_experiment --starts config/starts.yaml` (a sweep
# over ssmr_sim.initial_pose) and for the `starts:` of a tuning space; the goal is at the origin.
- [0.0, 1.0, 0.0]       # Section IV: beside the goal, parallel to it
- [1.0, 0.0, 0.0]       # ahead of it, on its axis
- [-0.7, -0.7, 1.57]    # behind and aside, turned 90 degrees
- [0.0, -1.0, 3.14]     # beside it, facing the other way
