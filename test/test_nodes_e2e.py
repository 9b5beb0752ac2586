"""End to end over DDS: the simulator and the controller as two real processes."""

import math
import signal

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from patience import patience
from visualization_msgs.msg import MarkerArray

from ssmr_control.params import ControllerParams
from ssmr_study.metrics import RunData, compute_metrics, converged

from conftest import ROOT
from rosproc import Capture, start, stop

CONFIG = str(ROOT / "config" / "paper_gamma8.yaml")


def odom_arrays(msgs):
    rows = []
    for m in msgs:
        q = m.pose.pose.orientation
        rows.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                     m.pose.pose.position.x, m.pose.pose.position.y,
                     2 * math.atan2(q.z, q.w), m.twist.twist.linear.x,
                     m.twist.twist.linear.y, m.twist.twist.angular.z))
    return np.array(rows)


def run_lockstep(env, tmp_path, duration, *extra):
    cap = Capture({"odom": Odometry, "cmd_vel": Twist, "markers": MarkerArray})
    # odom_timeout is wall clock: a lock-step stall behind a slow reader is no fault.
    ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG,
                 "-p", "odom_timeout:=10.0",
                 env=env, log=tmp_path / "ctrl.log")
    # Our capture must be matched with the controller before the run starts.
    assert cap.wait_for(lambda: cap.node.count_publishers("cmd_vel") >= 1, 30.0)
    sim = start("ssmr_sim.sim_node", "--ros-args", "--params-file", CONFIG, "-p",
                "lockstep:=true", "-p", f"duration:={duration}", "-p", "wait_subscribers:=2",
                *extra,
                env=env, log=tmp_path / "sim.log")
    try:
        sim_rc = sim.wait(timeout=patience(60 + 3 * duration))
        # The simulator left once every reader acknowledged the last odometry; our reader's
        # callbacks may still be behind.
        n = round(duration * 2000) + 1
        assert cap.wait_for(lambda: len(cap.msgs["odom"]) >= n, 30.0), len(cap.msgs["odom"])
    finally:
        sim_rc = stop(sim)
        ctrl_rc = stop(ctrl, signal.SIGINT)
        cap.close()
    return sim_rc, ctrl_rc, cap.msgs


E2E_DURATION = 5.0  # s: settled at 3.97 s (paper_gamma8.yaml offline)


def test_lockstep_gamma8_converges_over_dds(ros_env, tmp_path):
    sim_rc, ctrl_rc, msgs = run_lockstep(ros_env, tmp_path, E2E_DURATION)
    assert sim_rc == 0, (tmp_path / "sim.log").read_text()
    assert ctrl_rc == 0, (tmp_path / "ctrl.log").read_text()
    assert "Traceback" not in (tmp_path / "ctrl.log").read_text()
    od = odom_arrays(msgs["odom"])
    steps = round(E2E_DURATION * 2000)
    assert len(od) == steps + 1  # every step published, none lost
    # Every command reached the simulator (lock-step waits for each, and counts them)...
    assert f"{steps + 1} odometry, {steps} commands, 0 lock-step timeouts" in (
        tmp_path / "sim.log").read_text()
    # ...and the twist of odometry k + 1 is the command that answered odometry k (the
    # kinematic plant realises (v_x, omega) at once): the commands as the robot took them.
    cmd = od[1:, [4, 6]]
    # What this test's own reader of cmd_vel kept of them (a busy machine can starve it
    # past the writer's history; the simulator's count above is the guarantee) is the same.
    taken = set(map(tuple, cmd.tolist()))
    got = [(m.linear.x, m.angular.z) for m in msgs["cmd_vel"]]
    if got and got[-1] == (0.0, 0.0):
        got.pop()  # the controller's last stop, sent when it was told to end
    # The last one may answer the last odometry, which came after the last step.
    missing = [(i, g) for i, g in enumerate(got[:-1]) if g not in taken]
    assert len(got) > 1000 and not missing, (len(got), missing[:5])
    p = ControllerParams(gamma=8.0)
    run = RunData(od[:, 0], od[:, 1], od[:, 2], od[:, 3], od[:, 4], od[:, 5], od[:, 6],
                  od[:-1, 0], cmd[:, 0], cmd[:, 1])
    m = compute_metrics(run, (0, 0, 0), epsilon=p.epsilon, k2=p.k2, gamma=8.0, a=0.039,
                        b=0.039, control_rate=2000.0)
    assert converged(m, 0.05), m
    assert m["max_abs_vx_omega"] <= 8.0
    assert m["icr_outside_fraction"] < 0.01
    # The same numbers as the offline closed loop: same core, same sampling.
    from ssmr_study.experiment import load_params, simulate

    off = simulate(*load_params([CONFIG]), E2E_DURATION, 2000.0).metrics
    assert m["final_position_error"] == pytest.approx(off["final_position_error"], abs=1e-9)
    check_markers(msgs, od, tmp_path)


def check_markers(msgs, od, tmp_path):
    """The simulator's markers sit at the odometry of their stamp; the controller's at the goal."""
    by_stamp = {round(t, 6): row for t, *row in od.tolist()}
    robot = [a for a in msgs["markers"] if a.markers[0].ns == "footprint"]
    goal = [a for a in msgs["markers"] if a.markers[0].ns == "goal"]
    assert len(robot) == round(10 * E2E_DURATION) + 1  # marker_rate 10 Hz of sim time, from t = 0
    for arr in robot:
        fp, head, trail = arr.markers
        assert (head.ns, trail.ns) == ("heading", "trail")
        st = fp.header.stamp
        X, Y, theta = by_stamp[round(st.sec + 1e-9 * st.nanosec, 6)][:3]
        assert (fp.pose.position.x, fp.pose.position.y) == (X, Y)
        assert 2 * math.atan2(fp.pose.orientation.z, fp.pose.orientation.w) == \
            pytest.approx(theta, abs=1e-9) or abs(theta) > math.pi
        assert fp.header.frame_id == trail.header.frame_id == "odom"
        assert (trail.points[-1].x, trail.points[-1].y) == (X, Y)
    # the footprint: the wheels' rectangle, 2 (a + r) by 2 c (paper_gamma8: the defaults)
    xs = [q.x for q in robot[0].markers[0].points]
    ys = [q.y for q in robot[0].markers[0].points]
    assert max(xs) - min(xs) == pytest.approx(2 * (0.039 + 0.025))
    assert max(ys) - min(ys) == pytest.approx(2 * 0.065)
    trail = robot[-1].markers[2].points
    steps = [math.hypot(b.x - a.x, b.y - a.y) for a, b in zip(trail, trail[1:])]
    assert len(trail) > 100 and min(steps[:-1]) >= 0.01 - 1e-12  # the last: to the robot
    assert goal, "no goal marker from the controller"
    arrow, disc = goal[-1].markers
    assert (arrow.pose.position.x, arrow.pose.position.y) == (0.0, 0.0)
    assert disc.ns == "goal_bound" and disc.scale.x == pytest.approx(2 * 0.0716, abs=1e-4)
    # /tf: published when tf2_msgs is there, else said once
    log = (tmp_path / "sim.log").read_text()
    try:
        import tf2_msgs  # noqa: F401
    except ImportError:
        assert log.count("tf2_msgs is not installed") == 1, log


def test_two_lockstep_runs_are_identical(ros_env, tmp_path):
    a = odom_arrays(run_lockstep(ros_env, tmp_path, 1.0)[2]["odom"])
    b = odom_arrays(run_lockstep(ros_env, tmp_path, 1.0)[2]["odom"])
    assert len(a) == len(b) == 2001
    assert np.array_equal(a, b)
    assert np.ptp(a[:, 1]) > 0.01  # and the robot did move
