"""The managed controller (``managed:=true``) through the real ``ros2 lifecycle`` CLI.

The package is built into a colcon workspace and run with ``ros2 run`` / ``ros2 launch``
(``test/ros2cli.py``: the bundle of ``SSMR_ROS2CLI`` or a Jazzy install; else skipped). The
commands and odometry are watched by an in-process subscriber on the test's own domain.
"""

from __future__ import annotations

import math
import re

from patience import patience

from conftest import release_domain, unique_domain_id  # noqa: F401 - the ros_env fixture's
from ros2cli import Session
from rosproc import Capture

SHARE = "$(ros2 pkg prefix ssmr_stabilizer)/share/ssmr_stabilizer"
NODE = "/ssmr_controller"



def lifecycle_state(s: Session) -> str:
    """The node's state label from ``ros2 lifecycle get`` (retried while it is not found)."""
    def ask():
        r = s.run(f"ros2 lifecycle get {NODE}")
        m = re.search(r"^(\w+) \[\d+\]$", r.stdout, re.M)
        return m.group(1) if m else ""
    return s.wait_for(ask, 60, poll=0.5) or "(not found)"


def lifecycle_set(s: Session, transition: str) -> str:
    """``ros2 lifecycle set``'s answer; asked again while the CLI has not discovered the node
    yet ("Node not found": no transition was requested)."""
    def ask():
        r = s.run(f"ros2 lifecycle set {NODE} {transition}")
        out = r.stdout + r.stderr
        return "" if out.strip() == "Node not found" else out
    return s.wait_for(ask, 60, poll=0.5) or "Node not found"


def wait_for_node(s: Session) -> None:
    assert s.wait_for(lambda: NODE in s.run("ros2 lifecycle nodes").stdout.split(), 60), \
        "ros2 lifecycle nodes never listed the controller"


def test_managed_controller_configure_activate_deactivate_cleanup_shutdown(ros2):
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry

    cap = Capture({"cmd_vel": Twist, "odom": Odometry, "ground_truth": Odometry})
    try:
        sim = ros2.start(f"ros2 run ssmr_stabilizer ssmr_sim --ros-args --params-file"
                         f" {SHARE}/config/minitracker.yaml", "sim")
        ctrl = ros2.start(f"ros2 run ssmr_stabilizer ssmr_controller --ros-args --params-file"
                          f" {SHARE}/config/minitracker.yaml -p managed:=true", "ctrl")
        wait_for_node(ros2)
        assert lifecycle_state(ros2) == "unconfigured"
        # rclpy itself refuses a transition the state does not allow (the CLI checks too).
        r = ros2.run(f"ros2 service call {NODE}/change_state lifecycle_msgs/srv/ChangeState"
                     " '{transition: {id: 3}}'")  # activate, from unconfigured
        assert "success=False" in r.stdout, r.stdout + r.stderr
        assert "Unknown transition" in lifecycle_set(ros2, "activate")
        assert cap.node.count_publishers("/cmd_vel") == 0  # unconfigured: nothing commands

        assert "Transitioning successful" in lifecycle_set(ros2, "configure")
        assert lifecycle_state(ros2) == "inactive"
        assert cap.wait_for(lambda: len(cap.msgs["ground_truth"]) > 20, 60), "no odometry"
        assert not cap.msgs["cmd_vel"]  # inactive: no command yet

        assert "Transitioning successful" in lifecycle_set(ros2, "activate")
        assert lifecycle_state(ros2) == "active"
        start = cap.msgs["ground_truth"][0].pose.pose.position

        def moved() -> float:
            p = cap.msgs["ground_truth"][-1].pose.pose.position
            return math.hypot(p.x - start.x, p.y - start.y)
        moving = cap.wait_for(lambda: any(abs(m.linear.x) + abs(m.angular.z) > 1e-3
                                          for m in cap.msgs["cmd_vel"]) and moved() > 0.05, 60)
        assert moving, "active, but the robot did not move"

        # Deactivate mid-run: one stop, then no command; the robot comes to rest.
        assert "Transitioning successful" in lifecycle_set(ros2, "deactivate")
        assert lifecycle_state(ros2) == "inactive"
        last = cap.msgs["cmd_vel"][-1]
        assert (last.linear.x, last.angular.z) == (0.0, 0.0)
        sent = len(cap.msgs["cmd_vel"])
        n_truth = len(cap.msgs["ground_truth"])

        def at_rest():  # the plant's own twist: the odometry's is noisy
            tw = cap.msgs["ground_truth"][-1].twist.twist
            return (len(cap.msgs["ground_truth"]) > n_truth + 50
                    and math.hypot(tw.linear.x, tw.angular.z) < 1e-3)
        assert cap.wait_for(at_rest, 60), cap.msgs["ground_truth"][-1].twist.twist
        assert len(cap.msgs["cmd_vel"]) == sent  # nothing commanded while inactive

        # cleanup: unconfigured; a value configure refuses (gamma > 0), set meanwhile.
        assert "Transitioning successful" in lifecycle_set(ros2, "cleanup")
        assert lifecycle_state(ros2) == "unconfigured"
        r = ros2.run(f"ros2 param set {NODE} gamma 0.0")
        assert "Set parameter successful" in r.stdout, r.stdout + r.stderr
        assert "Transitioning failed" in lifecycle_set(ros2, "configure")
        assert lifecycle_state(ros2) == "unconfigured"
        refused = re.compile(r"configure refused: .*gamma.*> 0")
        assert ros2.wait_for(lambda: refused.search(ros2.log(ctrl)), 30), ros2.log(ctrl)
        r = ros2.run(f"ros2 param set {NODE} gamma 8.0")
        assert "Transitioning successful" in lifecycle_set(ros2, "configure")

        assert "Transitioning successful" in lifecycle_set(ros2, "shutdown")
        assert ctrl.wait(patience(30)) == 0, ros2.log(ctrl)  # finalized: the process ends by itself
        assert "Traceback" not in ros2.log(ctrl)
        assert ros2.stop(sim) == 0
    finally:
        cap.close()


def test_configure_refuses_a_bad_parameter_with_the_reason(ros2):
    ctrl = ros2.start("ros2 run ssmr_stabilizer ssmr_controller --ros-args -p managed:=true"
                      " -p gamma:=-1.0", "ctrl")
    wait_for_node(ros2)
    assert "Transitioning failed" in lifecycle_set(ros2, "configure")
    assert lifecycle_state(ros2) == "unconfigured"
    log = ros2.wait_for(lambda: ros2.log(ctrl) if "configure refused" in ros2.log(ctrl)
                        else "", 30)
    assert re.search(r"configure refused: .*gamma.*-1", log), ros2.log(ctrl)
    assert ros2.stop(ctrl) == 0


def _commands(out: str) -> int:
    """What the simulator's summary says it took from the controller."""
    m = re.search(r"\[ssmr_sim\]: sim time .*? (\d+) commands", out)
    assert m, out[-3000:]
    return int(m.group(1))


def test_launch_managed_autostart_brings_the_controller_to_active(ros2):
    r = ros2.run("ros2 launch ssmr_stabilizer stabilize.launch.py managed:=true"
                 " autostart:=true duration:=3.0", timeout=180)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert "Traceback" not in out and "has died" not in out, out[-3000:]
    # configure, then activate, by the launch's lifecycle events; then it commands the run.
    assert out.index("gamma=") < out.index("active: commanding"), out[-3000:]
    # Commands reached the simulator (how many of the 151 odometry periods got one in real
    # time depends on the machine's load: not asserted).
    assert _commands(out) >= 1


def test_launch_managed_without_autostart_stays_unconfigured(ros2):
    r = ros2.run("ros2 launch ssmr_stabilizer stabilize.launch.py managed:=true"
                 " duration:=2.0", timeout=180)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert "managed: unconfigured" in out and "active: commanding" not in out, out[-3000:]
    assert _commands(out) == 0
