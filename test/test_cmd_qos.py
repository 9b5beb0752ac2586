"""cmd_vel in real time: a slow driver is never handed a stale command; lock-step keeps all.

A driver that stalls (a callback that takes 0.5 s, 25 periods at 50 Hz) and then takes the
commands queued for it acts on commands as old as its queue is deep. The simulator takes
``cmd_vel`` with depth 1 and a lifespan of two periods (``ros_qos.cmd_vel_sub``), so it
never acts on one older than that; a depth-10 reader of the same commands, side by side,
shows what the stall would otherwise cost. ``bench/bench_cmd_qos.py`` measures the same
with the process stopped instead (SIGSTOP), against the old publisher QoS.
"""

from __future__ import annotations

import math
import threading
import time

import pytest
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor

from ssmr_control.controller_node import ControllerNode
from ssmr_ros import qos as ros_qos
from ssmr_sim.sim_node import SimNode

from conftest import ROOT
from rosproc import start, stop

CONFIG = str(ROOT / "config" / "minitracker.yaml")
RATE = 50.0  # Hz: minitracker.yaml's odometry
STALL = 0.5  # s
STALL_EVERY = 40  # commands


class Spun:
    """A node in its own context and thread (a stall in one does not stall the others)."""

    def __init__(self, name: str) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._run = True
        self._thread = threading.Thread(target=self._spin, daemon=True)

    def _spin(self) -> None:
        while self._run and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def go(self) -> Spun:
        self._thread.start()
        return self

    def close(self) -> None:
        self._run = False
        self._thread.join(STALL + 2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


class Driver(Spun):
    """Takes cmd_vel with ``qos``; stalls for STALL s every STALL_EVERY commands; notes the
    age of each command it acts on (now - its DDS source time stamp)."""

    def __init__(self, name: str, qos) -> None:
        super().__init__(name)
        self.ages: list[float] = []  # s
        self.after_stall: list[float] = []  # s: the first command taken after each stall
        self._stalled = False
        self.node.create_subscription(Twist, "cmd_vel", self._on_cmd, qos)

    def _on_cmd(self, _msg, info) -> None:
        age = 1e-9 * (time.time_ns() - info["source_timestamp"])
        self.ages.append(age)
        if self._stalled:
            self.after_stall.append(age)
            self._stalled = False
        if len(self.ages) % STALL_EVERY == 0:
            time.sleep(STALL)  # the driver is busy: commands queue up for it
            self._stalled = True


class OdometrySource(Spun):
    """Odometry at RATE on the wall clock (stamps = now), the robot standing at (0, 1, 0)."""

    def __init__(self) -> None:
        super().__init__("odom_source")
        self.pub = self.node.create_publisher(Odometry, "odom", ros_qos.odom_pub(False))
        self.msg = Odometry()
        self.msg.header.frame_id = "odom"
        self.msg.child_frame_id = "base_link"
        self.msg.pose.pose.position.y = 1.0
        self.msg.pose.pose.orientation.w = 1.0
        self.node.create_timer(1.0 / RATE, self._tick)

    def _tick(self) -> None:
        self.msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(self.msg)


def test_a_stalled_driver_never_acts_on_a_command_older_than_two_periods(ros_env, tmp_path):
    max_age = ros_qos.cmd_max_age(RATE)
    assert max_age == pytest.approx(2.0 / RATE)
    ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG,
                 "-p", "odom_timeout:=5.0", env=ros_env, log=tmp_path / "ctrl.log")
    ours = Driver("ours", ros_qos.cmd_vel_sub(max_age)).go()
    deep = Driver("depth10", ros_qos._reliable(10)).go()  # a typical driver's depth-10 reader
    src = OdometrySource().go()
    try:
        def done():
            return len(ours.after_stall) >= 3 and len(deep.after_stall) >= 3

        end = time.monotonic() + 120
        while time.monotonic() < end and not done():
            assert ctrl.poll() is None, (tmp_path / "ctrl.log").read_text()
            time.sleep(0.1)
        assert done(), (len(ours.ages), len(deep.ages), (tmp_path / "ctrl.log").read_text())
    finally:
        for s in (src, ours, deep):
            s.close()
        assert stop(ctrl) == 0
    # The depth-10 reader acted on commands queued during its stall: ~9 periods old...
    assert max(deep.after_stall) > 5.0 / RATE, deep.after_stall
    # ...ours never on one older than its lifespan (plus the moment between take and now).
    assert max(ours.ages) <= max_age + 0.02, sorted(ours.ages)[-5:]
    assert max(ours.after_stall) <= max_age + 0.02, ours.after_stall


@pytest.fixture
def ctx(ros_env):
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


@pytest.mark.parametrize("lockstep,depth", [(False, 1), (True, ros_qos.DEEP)])
def test_cmd_vel_depth_real_time_and_lockstep(ctx, lockstep, depth):
    """Real time: the writer holds one command; lock-step: all (a recorder loses none)."""
    from rclpy.parameter import Parameter

    ctrl = ControllerNode(context=ctx, parameter_overrides=[Parameter("lockstep",
                                                                      value=lockstep)])
    sim = SimNode(context=ctx, parameter_overrides=[Parameter("lockstep", value=lockstep),
                                                    Parameter("odom_rate", value=RATE)])
    try:
        assert ctrl.cmd_pub.qos_profile.depth == depth
        sub = sim._cmd_sub.qos_profile
        assert sub.depth == 1
        if lockstep:  # every answer counts, however long it took
            assert sub.lifespan.nanoseconds in (0, 2**63 - 1) or math.isinf(
                sub.lifespan.nanoseconds)
        else:
            assert sub.lifespan.nanoseconds == round(2e9 / RATE)
        # a change of the odometry rate gives the commands a new lifespan
        sim.set_parameters([Parameter("odom_rate", value=100.0)])
        if not lockstep:
            assert sim._cmd_sub.qos_profile.lifespan.nanoseconds == round(2e9 / 100.0)
    finally:
        ctrl.destroy_node()
        sim.destroy_node()
