"""Over DDS, lock-step, with config/minitracker.yaml: from S1-S4 the nodes end at rest.

The simulator and the controller as two processes, as a user runs them: each start of
issue 10's benchmark ends holding (mode 1 in ``controller_state``, commands exactly zero)
within 1 cm and 0.01 rad of the goal on the odometry, and stays there.
"""

import math
import signal

import pytest
from nav_msgs.msg import Odometry
from patience import patience
from std_msgs.msg import Float64MultiArray

from ssmr_control.controller_node import STATE_FIELDS
from ssmr_control.law_types import HOLDING

from conftest import ROOT
from rosproc import Capture, start, stop

CONFIG = str(ROOT / "config" / "minitracker.yaml")
DURATION = 10.0  # s of sim time, 50 Hz: 501 odometry messages
STARTS = {"S1": (0.0, 1.0, 0.0), "S2": (0.0, 0.3, 0.0), "S3": (1.0, 0.0, 0.0),
          "S4": (0.0, 0.0, math.pi / 2)}
MODE, V_X, OMEGA = (STATE_FIELDS.index(k) for k in ("mode", "v_x", "omega"))


@pytest.mark.parametrize("name", list(STARTS))
def test_minitracker_lockstep_ends_holding_within_the_tolerances(name, ros_env, tmp_path):
    pose = list(STARTS[name])
    cap = Capture({"odom": Odometry, "controller_state": Float64MultiArray})
    # odom_timeout is wall clock: a lock-step stall behind a slow reader is no fault.
    ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG,
                 "-p", "odom_timeout:=10.0", "-p", "lockstep:=true",
                 env=ros_env, log=tmp_path / "ctrl.log")
    sim = None
    try:
        assert cap.wait_for(lambda: cap.node.count_publishers("controller_state") >= 1, 30.0)
        sim = start("ssmr_sim.sim_node", "--ros-args", "--params-file", CONFIG,
                    "-p", "lockstep:=true", "-p", f"duration:={DURATION}",
                    "-p", "wait_subscribers:=2", "-p", f"initial_pose:={pose}",
                    env=ros_env, log=tmp_path / "sim.log")
        assert sim.wait(timeout=patience(120)) == 0, (tmp_path / "sim.log").read_text()
        n = round(DURATION * 50) + 1
        assert cap.wait_for(lambda: len(cap.msgs["odom"]) >= n
                            and len(cap.msgs["controller_state"]) >= n, 20.0), (
            len(cap.msgs["odom"]), len(cap.msgs["controller_state"]))
    finally:
        if sim is not None:
            stop(sim)
        ctrl_rc = stop(ctrl, signal.SIGINT)
        cap.close()
    assert ctrl_rc == 0, (tmp_path / "ctrl.log").read_text()
    last = cap.msgs["odom"][-1].pose.pose
    q = last.orientation
    assert math.hypot(last.position.x, last.position.y) <= 0.01
    assert abs(2.0 * math.atan2(q.z, q.w)) <= 0.01
    # The last 2 s (100 samples): holding, commanding exactly zero.
    tail = [m.data for m in cap.msgs["controller_state"][-100:]]
    assert all(d[MODE] == HOLDING for d in tail), [d[MODE] for d in tail]
    assert all(d[V_X] == 0.0 and d[OMEGA] == 0.0 for d in tail)
