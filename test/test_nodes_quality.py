"""Over DDS, lock-step, with config/minitracker.yaml: from S1-S4 the nodes end at rest.

The simulator and the controller as two processes, as a user runs them: each start of
issue 10's benchmark ends holding (mode 1 in ``controller_state``, commands exactly zero)
within 1 cm and 0.01 rad of the goal on the odometry, and stays there.
"""

import math

import pytest

from ssmr_control.controller_node import STATE_FIELDS
from ssmr_control.law_types import HOLDING

from conftest import ROOT
from rosproc import run_lockstep_nodes

CONFIG = str(ROOT / "config" / "minitracker.yaml")
DURATION = 10.0  # s of sim time, 50 Hz: 501 odometry messages
STARTS = {"S1": (0.0, 1.0, 0.0), "S2": (0.0, 0.3, 0.0), "S3": (1.0, 0.0, 0.0),
          "S4": (0.0, 0.0, math.pi / 2)}
MODE, V_X, OMEGA = (STATE_FIELDS.index(k) for k in ("mode", "v_x", "omega"))


@pytest.mark.parametrize("name", list(STARTS))
def test_minitracker_lockstep_ends_holding_within_the_tolerances(name, ros_env, tmp_path):
    pose = list(STARTS[name])
    cap = run_lockstep_nodes(ros_env, tmp_path, CONFIG, DURATION,
                             sim_args=["-p", f"initial_pose:={pose}"])
    last = cap.msgs["odom"][-1].pose.pose
    q = last.orientation
    assert math.hypot(last.position.x, last.position.y) <= 0.01
    assert abs(2.0 * math.atan2(q.z, q.w)) <= 0.01
    # The last 2 s (100 samples): holding, commanding exactly zero.
    tail = [m.data for m in cap.msgs["controller_state"][-100:]]
    assert all(d[MODE] == HOLDING for d in tail), [d[MODE] for d in tail]
    assert all(d[V_X] == 0.0 and d[OMEGA] == 0.0 for d in tail)
