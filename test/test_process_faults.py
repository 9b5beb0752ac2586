"""Faults of the simulator's input and of the processes: NaN commands, silence, kills, signals."""

import math
import signal
import time

import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry

from conftest import ROOT
from rosproc import Capture, start, stop

CONFIG = str(ROOT / "config" / "paper_gamma8.yaml")
LIGHT = ["-p", "odom_rate:=100.0", "-p", "step_rate:=100.0", "-p", "cmd_timeout:=0.3"]


def sim_proc(env, tmp_path, *extra):
    return start("ssmr_sim.sim_node", "--ros-args", "--params-file", CONFIG, *LIGHT, *extra,
                 env=env, log=tmp_path / "sim.log")


def twist_of(m):
    return m.twist.twist.linear.x, m.twist.twist.angular.z


def twist_of_cmd(m):
    return m.linear.x, m.angular.z


def test_nan_commands_are_refused_and_silence_stops_the_robot(ros_env, tmp_path):
    cap = Capture({"odom": Odometry})
    pub = cap.publisher(Twist, "cmd_vel")
    sim = sim_proc(ros_env, tmp_path)
    try:
        assert cap.wait_for(lambda: len(cap.msgs["odom"]) > 5 and
                            pub.get_subscription_count() > 0, 30)
        good = Twist()
        good.linear.x, good.angular.z = 0.2, 0.5
        for _ in range(10):
            pub.publish(good)
            time.sleep(0.02)
        bad = Twist()
        bad.linear.x, bad.angular.z = math.nan, math.inf
        for _ in range(10):
            pub.publish(good)
            time.sleep(0.01)  # the simulator keeps only the newest command: let it take each
            pub.publish(bad)
            time.sleep(0.01)
        time.sleep(0.05)
        assert twist_of(cap.msgs["odom"][-1]) == (0.2, 0.5)  # the last valid command
        t_silent = time.monotonic()
        n0 = len(cap.msgs["odom"])
        # no more commands: stopped within cmd_timeout (0.3 s of sim time = wall here)
        assert cap.wait_for(lambda: twist_of(cap.msgs["odom"][-1]) == (0.0, 0.0), 2.0)
        assert time.monotonic() - t_silent < 0.3 + 0.25
        for m in cap.msgs["odom"]:
            p = m.pose.pose.position
            assert all(math.isfinite(v) for v in (p.x, p.y, m.twist.twist.linear.y))
        assert len(cap.msgs["odom"]) > n0
    finally:
        rc = stop(sim)
        cap.close()
    assert rc == 0
    log = (tmp_path / "sim.log").read_text()
    assert "linear.x=nan" in log and "refused" in log and "cmd_timeout" in log
    assert "Traceback" not in log


@pytest.mark.parametrize("sig,lockstep", [(signal.SIGINT, False), (signal.SIGTERM, False),
                                          (signal.SIGINT, True)])
def test_signals_end_both_nodes_cleanly(ros_env, tmp_path, sig, lockstep):
    ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG,
                 env=ros_env, log=tmp_path / "ctrl.log")
    # Lock-step: the simulator is inside its wait for the answer when the signal comes.
    sim = sim_proc(ros_env, tmp_path, *(["-p", "lockstep:=true", "-p", "wait_subscribers:=1"]
                                        if lockstep else []))
    cap = Capture({"odom": Odometry, "cmd_vel": Twist})
    try:
        assert cap.wait_for(lambda: len(cap.msgs["cmd_vel"]) > 20, 30)
    finally:
        # The controller first, while odometry still flows: its last word is a stop, so the
        # robot does not coast on its last command until the driver's timeout.
        code_ctrl = stop(ctrl, sig)
        last_is_stop = cap.wait_for(lambda: twist_of_cmd(cap.msgs["cmd_vel"][-1]) == (0.0, 0.0), 2)
        codes = (stop(sim, sig), code_ctrl)
        cap.close()
    assert codes == (0, 0)
    assert last_is_stop
    for name in ("sim.log", "ctrl.log"):
        log = (tmp_path / name).read_text()
        assert "Traceback" not in log
        assert f"stopped by {signal.Signals(sig).name}" in log


def test_killed_controller_stops_the_robot(ros_env, tmp_path):
    ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG,
                 env=ros_env, log=tmp_path / "ctrl.log")
    sim = sim_proc(ros_env, tmp_path)
    cap = Capture({"odom": Odometry, "cmd_vel": Twist})
    try:
        # Wait for what is asserted: under load the odometry can reach this reader later than
        # the commands do (an IndexError here before).
        assert cap.wait_for(lambda: len(cap.msgs["cmd_vel"]) > 20 and cap.msgs["odom"]
                            and twist_of(cap.msgs["odom"][-1]) != (0.0, 0.0), 30)
        stop(ctrl, signal.SIGKILL)
        t = time.monotonic()
        assert cap.wait_for(lambda: twist_of(cap.msgs["odom"][-1]) == (0.0, 0.0), 3.0)
        assert time.monotonic() - t < 0.3 + 0.3
    finally:
        stop(sim)
        stop(ctrl)
        cap.close()


def test_killed_simulator_makes_the_controller_stop_commanding(ros_env, tmp_path):
    ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG, "-p",
                 "odom_timeout:=0.2", env=ros_env, log=tmp_path / "ctrl.log")
    sim = sim_proc(ros_env, tmp_path)
    cap = Capture({"cmd_vel": Twist})
    try:
        assert cap.wait_for(lambda: len(cap.msgs["cmd_vel"]) > 20, 30)
        stop(sim, signal.SIGKILL)
        time.sleep(1.0)
        n = len(cap.msgs["cmd_vel"])
        last = cap.msgs["cmd_vel"][-1]
        assert (last.linear.x, last.angular.z) == (0.0, 0.0)  # the stop, after odom_timeout
        time.sleep(0.5)
        assert len(cap.msgs["cmd_vel"]) == n  # then nothing
    finally:
        stop(ctrl)
        stop(sim)
        cap.close()
    assert "no odometry for" in (tmp_path / "ctrl.log").read_text()


def test_lockstep_without_controller_stops_the_robot_and_finishes(ros_env, tmp_path):
    ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG,
                 env=ros_env, log=tmp_path / "ctrl.log")
    cap = Capture({"odom": Odometry})
    assert cap.wait_for(lambda: cap.node.count_publishers("cmd_vel") >= 1, 30)
    sim = start("ssmr_sim.sim_node", "--ros-args", "--params-file", CONFIG, "-p",
                "lockstep:=true", "-p", "duration:=3.0", "-p", "lockstep_timeout:=0.2",
                "-p", "wait_subscribers:=2", "-p", "odom_rate:=200.0", env=ros_env,
                log=tmp_path / "sim.log")
    try:
        assert cap.wait_for(lambda: len(cap.msgs["odom"]) > 100, 30)
        stop(ctrl, signal.SIGKILL)
        assert sim.wait(timeout=30) == 0  # free-runs to the end in real time
    finally:
        stop(sim)
        stop(ctrl)
        cap.close()
    assert twist_of(cap.msgs["odom"][-1]) == (0.0, 0.0)
    assert "stopping the robot" in (tmp_path / "sim.log").read_text()
