"""Two robots in two namespaces, each a simulator and a controller, do not interfere."""

from nav_msgs.msg import Odometry
from patience import patience

from conftest import ROOT
from rosproc import Capture, start, stop

CONFIG = str(ROOT / "config" / "paper_gamma8.yaml")


def test_two_robots_in_two_namespaces(ros_env, tmp_path):
    cap = Capture({"/r1/odom": Odometry, "/r2/odom": Odometry})
    procs = []
    try:
        for ns, pose in (("r1", "[0.0, 1.0, 0.0]"), ("r2", "[3.0, -2.0, 1.0]")):
            common = ["--ros-args", "--params-file", CONFIG, "-r", f"__ns:=/{ns}"]
            procs.append(start("ssmr_control.controller_node", *common, "-p",
                               "odom_timeout:=10.0", env=ros_env,
                               log=tmp_path / f"{ns}_ctrl.log"))
            procs.append(start("ssmr_sim.sim_node", *common, "-p", "lockstep:=true", "-p",
                               "duration:=0.5", "-p", f"initial_pose:={pose}", "-p",
                               "wait_subscribers:=2", env=ros_env,
                               log=tmp_path / f"{ns}_sim.log"))
        for sim in procs[1::2]:
            assert sim.wait(timeout=patience(90)) == 0
        # Acknowledged before the simulators left; our callbacks may still be behind.
        assert cap.wait_for(lambda: all(len(v) >= 1001 for v in cap.msgs.values()), 30)
    finally:
        for p in procs:
            stop(p)
        cap.close()
    r1, r2 = cap.msgs["/r1/odom"], cap.msgs["/r2/odom"]
    assert len(r1) == len(r2) == 1001
    assert (r1[0].pose.pose.position.x, r1[0].pose.pose.position.y) == (0.0, 1.0)
    assert (r2[0].pose.pose.position.x, r2[0].pose.pose.position.y) == (3.0, -2.0)
    for ns in ("r1", "r2"):
        log = (tmp_path / f"{ns}_sim.log").read_text()
        # every odometry was answered by exactly its own controller, within the wait
        assert "1001 odometry, 1000 commands, 0 lock-step timeouts" in log, log
