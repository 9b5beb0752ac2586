"""Faults injected into the running nodes: bad messages, stale data, time jumps, dead peers."""

import math
import signal
import time

import pytest
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from patience import patience
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import SetBool

from ssmr_control.controller_node import STATE_FIELDS

from conftest import ROOT
from rosproc import Capture, start, stop

CONFIG = str(ROOT / "config" / "paper_gamma8.yaml")
PROBE_X = -3.0  # X of the odometry that probes the connections (goal at the origin)


def odom(t, x=0.0, y=1.0, yaw=0.0, frame="odom", quat=None):
    m = Odometry()
    m.header.stamp.sec = int(t)
    m.header.stamp.nanosec = int(round((t - int(t)) * 1e9))
    m.header.frame_id = frame
    m.child_frame_id = "base_link"
    m.pose.pose.position.x = x
    m.pose.pose.position.y = y
    q = quat or (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    return m


def wait_log(path, needle: str, timeout: float = 30.0) -> bool:
    """Wait until the process log at ``path`` contains ``needle``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if needle in path.read_text():
            return True
        time.sleep(0.02)
    return needle in path.read_text()


class Rig:
    """A controller process, fed and watched by an in-test node.

    ``odom_timeout`` is 5 s unless a test sets it: a loaded machine must not make the
    controller's wall-clock watchdog fire between two messages of a test.
    """

    def __init__(self, env, tmp_path, *params, odom_timeout: float = 5.0):
        self.log = tmp_path / "ctrl.log"
        self.cap = Capture({"cmd_vel": Twist, "controller_state": Float64MultiArray})
        self.odom_pub = self.cap.publisher(Odometry, "odom")
        self.goal_pub = self.cap.publisher(PoseStamped, "goal_pose")
        args = ["--ros-args", "--params-file", CONFIG, "-p", f"odom_timeout:={odom_timeout}"]
        for p in params:
            args += ["-p", p]
        self.proc = start("ssmr_control.controller_node", *args, env=env, log=self.log)
        self.t = 0.0
        ok = self.cap.wait_for(lambda: self.odom_pub.get_subscription_count() >= 1
                               and self.cap.node.count_publishers("cmd_vel") >= 1, 30)
        assert ok, self.log.read_text()
        # Until the controller answers with a command and a state, both matched both ways
        # (a reader may match after the first sample, and the controller re-asks who listens
        # to controller_state at most every 0.5 s): probe with odometry...
        probe = self.cap.wait_for(self._probe, 30)
        assert probe, self.log.read_text()
        # ...then restart it (disable: one stop; enable) and forget the probes: the stop is
        # the last of them on cmd_vel; on controller_state they are told by their pose.
        enable = self.cap.node.create_client(SetBool, "ssmr_controller/enable")
        assert enable.wait_for_service(patience(30))
        for on in (False, True):
            future = enable.call_async(SetBool.Request(data=on))
            assert self.cap.wait_for(future.done, 30) and future.result().success
        assert self.cap.wait_for(lambda: _is_stop(self.cmds[-1]), 30)
        self.cmds.clear()

    def _probe(self) -> bool:
        answered = lambda: bool(self.cmds and self.cap.msgs["controller_state"])  # noqa: E731
        if answered():
            return True
        self.odom_pub.publish(odom(self.t, x=PROBE_X))
        self.t += 0.02
        time.sleep(0.1)
        return answered()

    @property
    def cmds(self):
        return self.cap.msgs["cmd_vel"]

    @property
    def states(self):
        """The controller states of the test's own odometry (x2 = X - goal X for theta = 0)."""
        return [m for m in self.cap.msgs["controller_state"] if m.data[STATE_FIELDS.index("x2")]
                != PROBE_X]

    def feed(self, n, dt=0.02, **kw):
        """Publish n odometry messages, each once the controller has answered the one before.

        Good odometry is answered with a command and a state; the first refused one with a
        stop, the next ones with nothing (they are published 50 ms apart: the controller keeps
        only the newest odometry, and nothing tells when it has taken one it refuses).
        """
        bad = bool(kw)
        for _ in range(n):
            before = (len(self.cmds), len(self.states))
            stopped = bool(self.cmds) and _is_stop(self.cmds[-1])
            self.odom_pub.publish(odom(self.t, **kw))
            self.t += dt
            if not bad:
                ok = self.cap.wait_for(lambda b=before: len(self.cmds) > b[0]
                                       and len(self.states) > b[1], 30)
                assert ok, "no answer to odometry"
            elif not stopped:
                ok = self.cap.wait_for(lambda b=before: len(self.cmds) > b[0], 30)
                assert ok, "no stop for refused odometry"
            else:
                time.sleep(0.05)

    def state(self, field):
        labels = self.states[-1].layout.dim[0].label.split(",")
        return self.states[-1].data[labels.index(field)]

    def close(self):
        rc = stop(self.proc, signal.SIGINT)
        self.cap.close()
        return rc


@pytest.fixture
def rig(ros_env, tmp_path):
    r = Rig(ros_env, tmp_path)
    yield r
    assert r.close() == 0
    assert "Traceback" not in r.log.read_text()


def _is_stop(m):
    return m.linear.x == 0.0 and m.angular.z == 0.0


@pytest.mark.parametrize("bad,needle", [
    (dict(x=math.nan), "pose.pose.position.x is nan"),
    (dict(y=math.inf), "pose.pose.position.y is inf"),
    (dict(quat=(0.0, 0.0, 0.0, 0.0)), "not a unit quaternion"),
    (dict(quat=(0.0, 0.0, 0.5, 0.5)), "not a unit quaternion"),
    (dict(frame="map"), "header.frame_id is 'map'"),
    (dict(x=1e300), "pose.pose.position.x is 1e+300, beyond"),  # the law would give NaN
])
def test_bad_odometry_is_refused_with_one_stop(rig, bad, needle):
    rig.feed(10)
    assert len(rig.cmds) == 10 and not _is_stop(rig.cmds[-1])
    rig.feed(5, **bad)
    assert len(rig.cmds) == 11  # one stop for the five bad messages, then nothing
    assert _is_stop(rig.cmds[-1])
    assert all(math.isfinite(v) for m in rig.cmds for v in (m.linear.x, m.angular.z))
    rig.feed(1)
    assert rig.state("tau_s") == 0.0  # restarted when good data came back
    rig.feed(4)
    assert len(rig.cmds) == 16 and not _is_stop(rig.cmds[-1])
    assert wait_log(rig.log, needle)


def test_stale_odometry_stops_then_resumes_with_a_fresh_oscillator(ros_env, tmp_path):
    r = Rig(ros_env, tmp_path, odom_timeout=1.0)
    try:
        r.feed(50)
        assert r.state("tau_s") > 0.02
        n = len(r.cmds)
        # One stop after odom_timeout (wall clock)...
        assert r.cap.wait_for(lambda: len(r.cmds) > n, 30)
        assert wait_log(r.log, "no odometry for")
        time.sleep(1.0)  # ...then nothing (an absence: there is no event to wait for)
        assert len(r.cmds) == n + 1 and _is_stop(r.cmds[-1])
        r.feed(1)
        assert r.state("tau_s") == 0.0
        r.feed(4)
        assert len(r.cmds) == n + 6 and not _is_stop(r.cmds[-1])
    finally:
        assert r.close() == 0


def test_time_jump_backwards_restarts_instead_of_negative_period(rig):
    rig.feed(50)
    assert rig.state("tau_s") > 0.02
    rig.t = 0.0  # the sim was reset, or a bag replay looped
    rig.feed(1)
    assert rig.state("tau_s") == 0.0
    assert wait_log(rig.log, "time jumped")
    assert all(math.isfinite(v) for m in rig.cmds for v in (m.linear.x, m.angular.z))


def goal_msg(x, y, yaw=0.0, frame="odom"):
    g = PoseStamped()
    g.header.frame_id = frame
    g.pose.position.x, g.pose.position.y = x, y
    g.pose.orientation.z, g.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return g


def restarted(rig, dt=0.02) -> bool:
    """The oscillator was restarted before the last sample: xi is back at xi0 = (0, -1)
    (it turns from the first sample on) and tau_s is at most the one period since."""
    return ((rig.state("xi1"), rig.state("xi2")) == (0.0, -1.0)
            and rig.state("tau_s") <= dt + 1e-12)


def test_bad_goals_are_ignored_good_ones_restart(rig):
    rig.feed(20)
    bad = goal_msg(math.nan, 0.0)
    rig.goal_pub.publish(bad)
    rig.goal_pub.publish(goal_msg(0.5, 0.0, frame="map"))
    assert wait_log(rig.log, "NaN or Inf") and wait_log(rig.log, "frame 'map'")
    rig.feed(20)
    assert rig.state("tau_s") > 0.02 and not restarted(rig)
    rig.goal_pub.publish(goal_msg(1.0, 0.0))
    assert wait_log(rig.log, "new goal [1.0, 0.0, 0.0]")
    rig.feed(1)
    assert restarted(rig)


def test_far_goal_same_goal_and_goal_burst_stay_finite_and_limited(ros_env, tmp_path):
    # max_goal_distance off: the law itself must keep a 140 m goal within the limits.
    r = Rig(ros_env, tmp_path, "v_max:=0.5", "omega_max:=2.0", "max_goal_distance:=0.0")
    try:
        r.goal_pub.publish(goal_msg(100.0, 100.0))
        assert wait_log(r.log, "new goal [100.0, 100.0, 0.0]")
        r.feed(20)
        r.goal_pub.publish(goal_msg(0.0, 1.0))  # the current pose
        assert wait_log(r.log, "new goal [0.0, 1.0, 0.0]")
        r.feed(20)
        for k in range(100):  # 100 goals in about a second
            r.goal_pub.publish(goal_msg(k * 0.01, -k * 0.01, k * 0.1) if k % 10 == 0
                               else PoseStamped(header=Header(frame_id="odom")))
            r.odom_pub.publish(odom(r.t))
            r.t += 0.01
            time.sleep(0.005)
        r.feed(1)  # answered after every command of the burst
        assert len(r.cmds) > 41
        for m in r.cmds:
            assert math.isfinite(m.linear.x) and math.isfinite(m.angular.z)
            assert abs(m.linear.x) <= 0.5 + 1e-9 and abs(m.angular.z) <= 2.0 + 1e-9
    finally:
        assert r.close() == 0
    assert "Traceback" not in r.log.read_text()


def _param_client(rig):
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(rig.cap.node, "ssmr_controller")
    assert client.wait_for_services(30)
    return client


def _call(rig, future):
    assert rig.cap.wait_for(future.done, 30)
    return future.result()


def test_goal_farther_than_max_goal_distance_is_refused(rig):
    """Default max_goal_distance 5 m; the robot is at (0, 1)."""
    from rclpy.parameter import Parameter

    rig.feed(20)
    rig.goal_pub.publish(goal_msg(6.0, 1.0))  # 6 m away
    assert wait_log(rig.log, "goal_pose [6, 1] is 6 m from the current pose (0, 1), farther"
                    " than max_goal_distance = 5 m: refused, the running goal stays")
    rig.feed(5)
    assert rig.state("tau_s") > 0.02 and not restarted(rig)  # the running goal goes on
    # The same through the parameter (ros2 param set): refused by the on-set callback.
    client = _param_client(rig)
    res = _call(rig, client.set_parameters([Parameter("goal", value=[0.0, -5.0, 0.0])]))
    assert not res.results[0].successful
    reason = res.results[0].reason
    assert "'goal'" in reason and "max_goal_distance = 5 m" in reason and "6 m" in reason
    goal = _call(rig, client.get_parameters(["goal"])).values[0].double_array_value
    assert list(goal) == [0.0, 0.0, 0.0]
    # Within the limit: taken.
    rig.goal_pub.publish(goal_msg(4.0, 1.0))
    assert wait_log(rig.log, "new goal [4.0, 1.0, 0.0]")
    res = _call(rig, client.set_parameters([Parameter("goal", value=[0.5, -3.0, 1.0])]))
    assert res.results[0].successful
    rig.feed(1)
    assert restarted(rig)


def test_start_up_goal_too_far_is_not_driven_to(ros_env, tmp_path):
    """The params file's goal is 13 m from the first odometry: one stop, ERROR, no motion;
    a goal within max_goal_distance ends it."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    log = tmp_path / "ctrl.log"
    cap = Capture({"cmd_vel": Twist, "controller_state": Float64MultiArray,
                   "/diagnostics": DiagnosticArray})
    odom_pub = cap.publisher(Odometry, "odom")
    goal_pub = cap.publisher(PoseStamped, "goal_pose")
    proc = start("ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG, "-p",
                 "goal:=[10.0, 1.0, 0.0]", "-p", "odom_timeout:=5.0", env=ros_env, log=log)
    cmds = cap.msgs["cmd_vel"]
    t = [0.0]

    def send(x=-3.0):
        odom_pub.publish(odom(t[0], x=x))
        t[0] += 0.02
        time.sleep(0.02)

    try:
        assert cap.wait_for(lambda: odom_pub.get_subscription_count() >= 1, 30)
        # Odometry until the controller answers: with a stop, and nothing more.
        assert cap.wait_for(lambda: send() or bool(cmds), 30), log.read_text()
        assert wait_log(log, "goal [10, 1] is 13 m from the current pose (-3, 1), farther than"
                        " max_goal_distance = 5 m: not moving")
        for _ in range(20):
            send()
        errors = lambda: [s for a in cap.msgs["/diagnostics"] for s in a.status  # noqa: E731
                          if s.level == DiagnosticStatus.ERROR
                          and "max_goal_distance" in s.message]
        assert cap.wait_for(lambda: errors(), 30)  # 1 Hz diagnostics
        assert len(cmds) == 1 and _is_stop(cmds[0]) and not cap.msgs["controller_state"]
        goal_pub.publish(goal_msg(0.0, 0.0))
        assert wait_log(log, "new goal [0.0, 0.0, 0.0]")
        assert cap.wait_for(lambda: send() or len(cmds) > 1, 30)
        assert not _is_stop(cmds[-1])
    finally:
        rc = stop(proc, signal.SIGINT)
        cap.close()
    assert rc == 0
    assert "Traceback" not in log.read_text()
