"""Over DDS, lock-step, config/minitracker.yaml: the nodes agree with the core (issue 19).

* with Nav2's velocity-smoother limits (2.5 m/s^2, 3.2 rad/s^2) in the simulator and the
  same ``accel_max`` in the controller, the robot goes in the core's steps (its last turn in
  mode ``turning``) and ends holding within 1 cm and 0.01 rad, and no command changed by
  more than ``a T`` from one sample to the next;
* behind 50 ms of command delay and 20 ms of odometry delay, with ``latency: 0.07``, a run
  from a start of bench_robustness.py ends holding at the goal;
* with ``mass: 1.6`` the robot cannot move: the controller ends in mode ``failed``,
  commanding zero, and ``/diagnostics`` says ERROR with the reason; a ``progress_timeout``
  shorter than two odometry periods is refused.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from ssmr_control.controller_node import STATE_FIELDS
from ssmr_control.law_types import FAILED, HOLDING, TURNING

from conftest import ROOT
from rosproc import run_lockstep_nodes

CONFIG = str(ROOT / "config" / "minitracker.yaml")
MODE, V_X, OMEGA = (STATE_FIELDS.index(k) for k in ("mode", "v_x", "omega"))
A_V, A_W = 2.5, 3.2


def _run(ros_env, tmp_path, duration, ctrl_args, sim_args, extra_topics=None, during=None):
    return run_lockstep_nodes(ros_env, tmp_path, CONFIG, duration, ctrl_args, sim_args,
                              extra_topics, during)


def test_acceleration_limits_lockstep_ends_holding_within_the_tolerances(ros_env, tmp_path):
    # Settles at 5.3 s offline: the approach onto the goal, then a turn in place (10.8 s with
    # the law's own last turn, held to the 0.15 s braking cap).
    cap = _run(ros_env, tmp_path, 16.0, ["-p", f"accel_max:=[{A_V}, {A_W}]"],
               ["-p", "initial_pose:=[-0.8, 0.4, 2.6]",
                "-p", f"linear_max_acceleration:={A_V}",
                "-p", f"angular_max_acceleration:={A_W}"])
    last = cap.msgs["odom"][-1].pose.pose
    q = last.orientation
    assert math.hypot(last.position.x, last.position.y) <= 0.01
    assert abs(2.0 * math.atan2(q.z, q.w)) <= 0.01
    data = [m.data for m in cap.msgs["controller_state"]]
    modes = [d[MODE] for d in data]
    assert TURNING in modes and modes.index(TURNING) < modes.index(HOLDING)
    tail = data[-100:]
    assert all(d[MODE] == HOLDING for d in tail), [d[MODE] for d in tail]
    assert all(d[V_X] == 0.0 and d[OMEGA] == 0.0 for d in tail)
    T = 0.02
    for a, b in zip(data, data[1:]):
        assert abs(b[V_X] - a[V_X]) <= A_V * T * 1.05 + 1e-9
        assert abs(b[OMEGA] - a[OMEGA]) <= A_W * T * 1.05 + 1e-9


def _short_timeout_refused(cap):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(cap.node, "ssmr_controller")
    assert client.wait_for_services(30)

    def call(value):
        fut = client.set_parameters([Parameter("progress_timeout", value=value)])
        assert cap.wait_for(fut.done, 30)
        return fut.result().results[0]

    res = call(0.03)  # 50 Hz odometry: two periods are 0.04 s
    assert not res.successful and "progress_timeout" in res.reason and "0.04" in res.reason
    assert call(3.0).successful


def test_a_robot_that_cannot_move_ends_failed_with_an_error(ros_env, tmp_path):
    """Also: progress_timeout shorter than two (measured) odometry periods is refused."""
    cap = _run(ros_env, tmp_path, 6.0, [],
               ["-p", "initial_pose:=[0.0, 1.0, 0.0]", "-p", "mass:=1.6"],
               {"/diagnostics": DiagnosticArray}, during=_short_timeout_refused)
    tail = [m.data for m in cap.msgs["controller_state"][-50:]]
    assert all(d[MODE] == FAILED for d in tail), [d[MODE] for d in tail]
    assert all(d[V_X] == 0.0 and d[OMEGA] == 0.0 for d in tail)
    st = cap.msgs["/diagnostics"][-1].status[0]
    assert st.level == DiagnosticStatus.ERROR, st
    assert "no progress" in st.message
    assert dict((kv.key, kv.value) for kv in st.values)["mode"] == "failed"


def test_behind_lag_with_latency_lockstep_ends_holding_at_the_goal(ros_env, tmp_path):
    # bench_robustness.py's scenario 3 under its lag condition: the nodes run the predictor
    # to the end the offline loop reaches (holding at the goal).
    goal, start_pose = [1.4599511344088123, 4.178637888673249, -2.8402710540263483], [
        1.4449802301250887, 4.384692796302053, -0.2532289965808614]
    cap = _run(ros_env, tmp_path, 12.0, ["-p", "latency:=0.07", "-p", f"goal:={goal}"],
               ["-p", f"initial_pose:={start_pose}", "-p", "cmd_delay:=0.05",
                "-p", "odom_delay:=0.02", "-p", "seed:=0"])
    last = cap.msgs["odom"][-1].pose.pose
    q = last.orientation
    assert math.hypot(last.position.x - goal[0], last.position.y - goal[1]) <= 0.01
    yaw = 2.0 * math.atan2(q.z, q.w)
    assert abs(math.remainder(yaw - goal[2], 2 * math.pi)) <= 0.01
    tail = [m.data for m in cap.msgs["controller_state"]][-50:]
    assert all(d[MODE] == HOLDING and d[V_X] == 0.0 and d[OMEGA] == 0.0 for d in tail)
