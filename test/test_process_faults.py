"""Faults of the simulator's input and of the processes: NaN commands, silence, kills, signals."""

import math
import signal
import time

import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from patience import patience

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


def stamp_of(m) -> float:
    return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec


def runs(values):
    """``values`` with each run of equal neighbours kept once: A A B B B C -> A B C."""
    out = []
    for v in values:
        if not out or out[-1] != v:
            out.append(v)
    return out


def publish_until(pub, msgs, cond, timeout: float) -> bool:
    """Publish ``msgs`` in turn, 10 ms apart, until ``cond()`` holds (at most ``timeout`` s)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for m in msgs:
            pub.publish(m)
            time.sleep(0.01)
        if cond():
            return True
    return cond()


def twist(v_x, omega):
    t = Twist()
    t.linear.x, t.angular.z = v_x, omega
    return t


def test_nan_commands_are_refused_and_silence_stops_the_robot(ros_env, tmp_path):
    # cmd_timeout 1 s (sim time = wall time here): a process stalled by a loaded machine is
    # not taken for silence.
    timeout = 1.0
    cap = Capture({"odom": Odometry})
    pub = cap.publisher(Twist, "cmd_vel")
    sim = sim_proc(ros_env, tmp_path, "-p", f"cmd_timeout:={timeout}")
    log = tmp_path / "sim.log"
    A, B, Z = (0.2, 0.5), (0.1, -0.3), (0.0, 0.0)
    odom = cap.msgs["odom"]
    try:
        assert cap.wait_for(lambda: odom and pub.get_subscription_count() > 0, 30)
        assert publish_until(pub, [twist(*A)], lambda: twist_of(odom[-1]) == A, 30)
        # NaN and Inf commands between valid ones (the simulator keeps only the newest), until
        # it refused one; then one last valid command, B, and silence.
        assert publish_until(pub, [twist(*A), twist(math.nan, math.inf)],
                             lambda: "refused" in log.read_text(), 30)
        # B until the simulator has it (one message can come later than the commands'
        # lifespan on a busy machine, and is then dropped, as it should be), then silence.
        b_start = time.monotonic()
        assert publish_until(pub, [twist(*B)], lambda: B in map(twist_of, odom), 30)
        span = time.monotonic() - b_start  # wall time B was sent, 10 ms apart
        assert cap.wait_for(lambda: twist_of(odom[-1]) == Z, 30)
    finally:
        rc = stop(sim)
        cap.close()
    assert rc == 0
    for m in odom:
        p = m.pose.pose.position
        assert all(math.isfinite(v) for v in (p.x, p.y, m.twist.twist.linear.y))
    twists = [twist_of(m) for m in odom]
    first_a = twists.index(A)
    # The refused commands changed nothing: A held until B came, B until the timeout.
    assert runs(twists[first_a:]) == [A, B, Z]
    # Stopped cmd_timeout after the last B was taken, in sim time (the stamps): load cannot
    # move it. The last B came at most ``span`` (+ its lifespan) after the first.
    period = 0.01
    t_b = stamp_of(odom[twists.index(B)])
    t_z = stamp_of(odom[twists.index(Z, first_a)])
    assert timeout - 2 * period <= t_z - t_b <= timeout + span + 3 * period, (t_z - t_b, span)
    text = log.read_text()
    assert "linear.x=nan" in text and "refused" in text and "cmd_timeout" in text
    assert "Traceback" not in text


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
        last_is_stop = cap.wait_for(lambda: twist_of_cmd(cap.msgs["cmd_vel"][-1]) == (0.0, 0.0),
                                    15)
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
    odom = cap.msgs["odom"]
    try:
        # The robot moves on the controller's commands (both topics, as asserted).
        assert cap.wait_for(lambda: len(cap.msgs["cmd_vel"]) > 20 and odom
                            and twist_of(odom[-1]) != (0.0, 0.0), 30)
        stop(ctrl, signal.SIGKILL)
        n_kill = len(odom)
        assert cap.wait_for(lambda: twist_of(odom[-1]) == (0.0, 0.0), 30)
    finally:
        stop(sim)
        stop(ctrl)
        cap.close()
    # The last command the simulator took is the last change of twist before the stop (the
    # law's commands change every sample); the stop came cmd_timeout (0.3 sim s) after it.
    twists = [twist_of(m) for m in odom]
    k_stop = twists.index((0.0, 0.0), n_kill - 1)
    k_last = k_stop - 1
    while twists[k_last - 1] == twists[k_last]:
        k_last -= 1
    period = 0.01
    dt = stamp_of(odom[k_stop]) - stamp_of(odom[k_last])
    assert 0.3 - 2 * period <= dt <= 0.3 + 3 * period, dt


def test_killed_simulator_makes_the_controller_stop_commanding(ros_env, tmp_path):
    ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG, "-p",
                 "odom_timeout:=0.2", env=ros_env, log=tmp_path / "ctrl.log")
    sim = sim_proc(ros_env, tmp_path)
    cap = Capture({"cmd_vel": Twist})
    cmds = cap.msgs["cmd_vel"]

    def is_stop(m):
        return (m.linear.x, m.angular.z) == (0.0, 0.0)

    try:
        assert cap.wait_for(lambda: len(cmds) > 20, 30)
        stop(sim, signal.SIGKILL)
        n_kill = len(cmds)
        # One stop after odom_timeout (wall clock)...
        assert cap.wait_for(lambda: len(cmds) > n_kill and is_stop(cmds[-1]), 30)
        # ...then nothing (an absence: there is no event to wait for but time).
        time.sleep(1.0)
    finally:
        stop(ctrl)
        stop(sim)
        cap.close()
    assert is_stop(cmds[-1]) and not is_stop(cmds[-2])
    assert "no odometry for" in (tmp_path / "ctrl.log").read_text()


def test_lockstep_without_controller_stops_the_robot_and_finishes(ros_env, tmp_path):
    ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG,
                 env=ros_env, log=tmp_path / "ctrl.log")
    cap = Capture({"odom": Odometry})
    assert cap.wait_for(lambda: cap.node.count_publishers("cmd_vel") >= 1, 30)
    # 3000 lock-step periods (1 kHz): some 3 s of wall clock with the controller, so that
    # the kill lands in the middle of the run even when this process is slow to see the
    # first 100 (at 200 Hz a busy machine ran all 600 before the kill).
    sim = start("ssmr_sim.sim_node", "--ros-args", "--params-file", CONFIG, "-p",
                "lockstep:=true", "-p", "duration:=3.0", "-p", "lockstep_timeout:=0.2",
                "-p", "wait_subscribers:=2", "-p", "odom_rate:=1000.0", env=ros_env,
                log=tmp_path / "sim.log")
    try:
        assert cap.wait_for(lambda: len(cap.msgs["odom"]) > 100, 30)
        stop(ctrl, signal.SIGKILL)
        # Free-runs to the end in real time (3 s); then waits up to 10 s for the dead
        # controller's reader to acknowledge the last odometry.
        assert sim.wait(timeout=patience(60)) == 0
        # Our reader acknowledged everything before the simulator left; its callbacks may
        # still be behind.
        assert cap.wait_for(lambda: stamp_of(cap.msgs["odom"][-1]) >= 3.0 - 1e-9, 30)
    finally:
        stop(sim)
        stop(ctrl)
        cap.close()
    log = (tmp_path / "sim.log").read_text()
    assert "0 lock-step timeouts" not in log, log  # the controller was gone before the end
    assert twist_of(cap.msgs["odom"][-1]) == (0.0, 0.0)
    assert "stopping the robot" in log
