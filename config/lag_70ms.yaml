# An overlay on config/minitracker.yaml for a drive about 70 ms behind: the time from a pose
# being taken to the wheels acting on the command that answers it (for example a 50 ms driver
# delay and 20 ms of odometry delay). Give it after minitracker.yaml:
#
#   ssmr_experiment --params config/minitracker.yaml config/lag_70ms.yaml ...
#   ros2 run ssmr_stabilizer ssmr_controller --ros-args --params-file $CFG/minitracker.yaml \
#       --params-file $CFG/lag_70ms.yaml
#
# k1 (32) sets the bandwidth of the z* loop. Behind a delay d that loop, z' = -k1 z(t - d),
# is stable only while k1 d < pi/2: at minitracker.yaml's k1 = 23.5 1/s and d = 0.08 s (70 ms
# and half a 50 Hz period) it is not, and the sweeps grow into a limit cycle at the speed
# limits. 12 1/s leaves 0.6 rad of phase margin. latency carries the pose ahead by the last
# command (the Smith predictor of docs/control_law.md); over the whole 70 ms a single command
# predicts the pose worse than over part of it. Measured on bench/bench_robustness.py's lag
# condition (bench/README.md, docs/peers.md): every criterion in 78 of 128 runs without this
# file, 108 with it; on another draw of goals and starts, see docs/peers.md.
/**/ssmr_controller:
  ros__parameters:
    k1: 12.0        # 1/s
    latency: 0.04   # s
