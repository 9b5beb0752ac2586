"""Offline studies without ROS: one experiment, the compiled closed loop, metrics, plots,
sweeps on Dask, results tables, tuning, and the baseline (peer) controllers."""
