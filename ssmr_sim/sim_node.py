"""ROS 2 node ``ssmr_sim``: the SSMR plant behind the interface of a real robot driver.

A thin shell over :mod:`ssmr_sim.plant`: takes ``cmd_vel`` (geometry_msgs/Twist, or
TwistStamped with ``stamped:=true`` as Jazzy's diff_drive_controller), holds the last
command (zero-order hold), stops the robot when no valid command came for ``cmd_timeout``
(sim s), integrates at ``step_rate`` and publishes ``odom`` (nav_msgs/Odometry: pose in
``odom_frame``, twist ``v_x, v_y, omega`` in ``base_frame``, REP-103/105) at ``odom_rate``,
stamped with sim time, and ``/clock`` so that other nodes can use ``use_sim_time``. For
RViz2 and Foxglove: ``odom_frame -> base_frame`` on ``/tf`` (``publish_tf``, when tf2_msgs
is installed) and markers of the footprint, heading and trail on ``markers``.

Modes: real time (``real_time_factor``) and lock-step (``lockstep:=true``): after each
odometry message it waits (at most ``lockstep_timeout`` wall s) for the command that
answers it, then integrates the next period; a run is then deterministic and as fast as
the machine allows. Both start once ``wait_subscribers`` readers are there (a recorder
then has the run from its first message). ``duration`` (sim s) ends the node cleanly.
Service ``~/reset`` (std_srvs/Trigger) puts the robot back at ``initial_pose`` and sim time
back to 0. QoS: ``ssmr_ros/qos.py``.
"""

from __future__ import annotations

import math
import sys
import time

import rclpy
from geometry_msgs.msg import Twist, TwistStamped, Vector3
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node, NodeNameNonExistentError
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from ssmr_common.params import ParameterError
from ssmr_ros import qos as ros_qos
from ssmr_ros.params import Listened, ParameterGuard
from ssmr_ros.shutdown import POLL, StopRequest, init_ros
from ssmr_ros.viz import RobotMarkers, TfPublisher

from .driver import RobotDriver, make_plant
from .params import SIM_SPEC, SimParams

_WARN_PERIOD = 2.0
#: Odometry rates above this are not kept in real time by these Python nodes on 2 shared
#: cores (bench/bench_realtime.py, two runs: 250 Hz late in 0-0.4 % of the periods, 500 Hz
#: 2.5-4 %, 2 kHz 21-58 %): said once at start.
REALTIME_MAX_RATE = 250.0
_BEHIND_WINDOW = 1.0  # wall s over which overruns are counted for the "behind" warning
_BEHIND_FRACTION = 0.05  # warn when more than this fraction of the periods overran
_WAIT_LIMIT = 30.0  # wall s: the longest a run waits for its readers


class SimNode(Node):
    """The simulator as a ROS 2 node (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("ssmr_sim", **kwargs)
        self.params = ParameterGuard(
            self, SIM_SPEC, lambda v: SimParams.from_dict(v, strict=False), self._apply_params)
        v = self.params.values
        self.stamped = v["stamped"]
        self.lockstep = v["lockstep"]
        self.driver = RobotDriver(make_plant(self.params.obj), self.params.obj)
        self._t0 = 0.0  # sim time at which the current driver started (its clock is 0 there)
        self._cmd = (0.0, 0.0)
        self._cmd_time = 0.0  # sim time of the last valid command
        self._answered = False  # lock-step: a command came since the last odometry
        self._warned: dict[str, float] = {}
        self.done = False
        self.stop_request = StopRequest()  # main() installs it: SIGINT/SIGTERM end the loops
        self.published = 0
        self.truth_published = 0
        self.clock_published = 0
        self.commands = 0
        self.rejected = 0
        self.timeouts = 0
        self.overruns = 0
        self.lockstep_rate = 0.0  # steps per wall second of the last lock-step run
        self.run_wall = 0.0  # wall seconds of the real-time loop
        self._wall_map: tuple[float, float, float] | None = None  # real time: wall -> sim
        self._run_start = 0.0
        # stamped: odometry stamp -> when it was published, to time the answers (ms)
        self._sent: dict[tuple[int, int], float] = {}
        self.latencies: list[float] = []

        # Lock-step: keep every sample until each reader has it (publish blocks instead of
        # overwriting), so a slow recorder slows the run down rather than losing odometry.
        self.odom_pub = self.create_publisher(Odometry, "odom", ros_qos.odom_pub(self.lockstep))
        self.clock_pub = (self.create_publisher(Clock, "/clock", ros_qos.clock_pub(self.lockstep))
                          if self._publishes_clock(v) else None)
        # The plant's true state with each odometry (no noise, no delay, no encoders), for
        # recording and judging a run; only while somebody subscribes.
        self.truth_pub = self.create_publisher(Odometry, "ground_truth",
                                               ros_qos.odom_pub(self.lockstep))
        self._truth_listened = Listened(self.truth_pub)
        self._clock_listened = Listened(self.clock_pub) if self.clock_pub else False
        self._cmd_sub = None
        self._subscribe_cmd()
        self.create_service(Trigger, "~/reset", self._on_reset)
        # A shove: the robot moved by (x, y) m in its body frame, now (tests, demos).
        self.create_subscription(Vector3, "~/push", self._on_push, ros_qos.push_sub())
        self._tf = (TfPublisher(self, v["odom_frame"], v["base_frame"]) if v["publish_tf"]
                    else None)
        self._markers: RobotMarkers | None = None
        if v["marker_rate"] > 0.0:  # now: a recorder finds the topic before the run starts
            self._make_markers()
        self._next_tf = 0.0  # sim time of the next /tf and markers message
        self._next_marker = 0.0
        self.live = None  # the live view (foxglove_port): ssmr_ros/live.py
        if v["foxglove_port"]:
            from ssmr_live.view import Body
            from ssmr_ros.live import LiveFeed

            p = self.params.obj
            self.live = LiveFeed(self, v["foxglove_port"], Body(p.a, p.b, p.half_track, p.wheel_radius),
                                 v["odom_frame"], v["base_frame"])

        self._odom = Odometry()
        self._odom.header.frame_id = v["odom_frame"]
        self._odom.child_frame_id = v["base_frame"]
        self._truth = Odometry()
        self._truth.header.frame_id = v["odom_frame"]
        self._truth.child_frame_id = v["base_frame"]
        self._clock_msg = Clock()
        self.get_logger().info(
            ("lock-step, " if self.lockstep else f"real time x{v['real_time_factor']:g}, ") +
            f"odom {v['odom_rate']:g} Hz, plant {v['step_rate']:g} Hz, friction "
            f"{self.params.obj.friction}, start {list(self.params.obj.initial_pose)}")
        rate = v["odom_rate"] * v["real_time_factor"]
        if not self.lockstep and rate > REALTIME_MAX_RATE:
            self.get_logger().warning(
                f"real time at {rate:g} odometry messages per wall second: these Python nodes"
                f" keep real time up to about {REALTIME_MAX_RATE:g} Hz on 2 cores, so this run"
                " will fall behind. For the paper's 2 kHz configs use lockstep:=true (or"
                " ssmr_experiment); for real time config/minitracker.yaml (50 Hz odometry,"
                " the sampled law)")

    def recorded_publishers(self) -> list[tuple[str, object]]:
        """(topic, publisher) of what a recorder takes from us, odometry first."""
        pubs = [("odom", self.odom_pub), ("ground_truth", self.truth_pub),
                ("/clock", self.clock_pub), ("/tf", self._tf.publisher if self._tf else None),
                ("markers", self._markers.publisher if self._markers else None)]
        return [(name, pub) for name, pub in pubs if pub is not None]

    def _make_markers(self) -> None:
        p = self.params.obj
        self._markers = RobotMarkers(self, self.params.values["odom_frame"], p.a, p.b,
                                     p.half_track, p.wheel_radius, lockstep=self.lockstep)

    def _publishes_clock(self, v) -> bool:
        if "publish_clock" in getattr(self, "_parameter_overrides", {}):
            return v["publish_clock"]
        if self.get_namespace() != "/":
            self.get_logger().info(
                f"in namespace {self.get_namespace()}: not publishing the global /clock (two"
                " simulators would both drive it); publish_clock:=true for one of them")
            return False
        return v["publish_clock"]

    def _subscribe_cmd(self) -> None:
        """cmd_vel, the newest command; in real time none older than two periods (QoS)."""
        v = self.params.values
        max_age = (None if self.lockstep
                   else ros_qos.cmd_max_age(v["odom_rate"], v["real_time_factor"]))
        if self._cmd_sub is not None:
            self.destroy_subscription(self._cmd_sub)
        self._cmd_sub_key = (v["odom_rate"], v["real_time_factor"])
        self._cmd_sub = self.create_subscription(
            TwistStamped if self.stamped else Twist, "cmd_vel", self._on_cmd,
            ros_qos.cmd_vel_sub(max_age))

    # -- parameters ----------------------------------------------------------------------
    def _apply_params(self, obj: SimParams, values) -> None:
        # New physics and driver conditions from the current state and time on.
        st = self.driver.state
        t = self.t_sim
        self.driver = RobotDriver(make_plant(obj), obj)
        self.driver.plant.state = st
        self._t0 = t
        self.driver.command(0.0, *self._cmd)
        if not self.lockstep and self._cmd_sub_key != (values["odom_rate"],
                                                       values["real_time_factor"]):
            self._subscribe_cmd()  # the commands' lifespan is two of the new periods

    # -- helpers -------------------------------------------------------------------------
    @property
    def t_sim(self) -> float:
        """Sim time (s): the driver's plant clock, continued across parameter changes."""
        return self._t0 + self.driver.time

    @property
    def plant(self):
        return self.driver.plant

    def _set_cmd(self, v_x: float, omega: float) -> None:
        """Hand a command to the driver, sent now (it applies delay and limits)."""
        self._cmd = (v_x, omega)
        t = self.driver.time
        if self._wall_map is not None:  # real time: where on the sim clock "now" is
            wall0, t_sim0, rtf = self._wall_map
            now = t_sim0 + (time.perf_counter() - wall0) * rtf - self._t0  # driver's clock
            t = min(max(t, now), t + self.odom_period)
        self.driver.command(t, v_x, omega)

    def _warn(self, kind: str, text: str) -> None:
        now = time.monotonic()
        if now - self._warned.get(kind, -1e9) >= _WARN_PERIOD:
            self._warned[kind] = now
            self.get_logger().warning(text)

    @property
    def odom_period(self) -> float:
        return 1.0 / self.params.values["odom_rate"]

    @staticmethod
    def _split(t: float) -> tuple[int, int]:
        sec = int(t)
        nsec = int(round((t - sec) * 1e9))
        if nsec >= 1_000_000_000:
            sec, nsec = sec + 1, nsec - 1_000_000_000
        return sec, nsec

    def publish_odometry(self) -> None:
        st = self.driver.odometry()
        t = self._t0 + st.stamp  # the measurement's time (earlier with odom_delay)
        # /clock first: a reader on sim time (a recorder) is then at this message's time
        # when it takes the message.
        if self.clock_pub is not None and self._clock_listened:
            self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = self._split(self.t_sim)
            self.clock_pub.publish(self._clock_msg)
            self.clock_published += 1
        sec, nsec = self._split(t)
        m = self._fill(self._odom, sec, nsec, st)
        self._answered = False
        if self.stamped:
            if len(self._sent) > 10000:
                self._sent.clear()
            self._sent[(sec, nsec)] = time.perf_counter()
        if self.lockstep:
            self._publish_blocking(m)
        else:
            self.odom_pub.publish(m)
        self.published += 1
        if self._truth_listened:
            self._publish_truth()
        self._publish_views(t, m.header.stamp, st.X, st.Y, st.theta)
        if self.live is not None:
            self.live.plant(t, st.v_y, st.omega)

    def _publish_views(self, t: float, stamp, x: float, y: float, theta: float) -> None:
        """/tf and the markers of the odometry just published, each at its own rate."""
        v = self.params.values
        if self.live is not None:  # the scene at the markers' rate (10 Hz if none)
            rate = v["marker_rate"] or 10.0
            self.live.pose(t, x, y, theta, scene=t >= self._next_marker - 1e-9)
            if v["marker_rate"] <= 0.0 and t >= self._next_marker - 1e-9:
                self._next_marker = t + 1.0 / rate
        if self._tf is not None and t >= self._next_tf - 1e-9:
            self._tf.publish(stamp, x, y, theta)
            self._next_tf = t + 1.0 / v["tf_rate"]
        if v["marker_rate"] <= 0.0:
            return
        if self._markers is None:
            self._make_markers()
        if t >= self._next_marker - 1e-9:
            self._markers.publish(stamp, x, y, theta)
            self._next_marker = t + 1.0 / v["marker_rate"]
        else:
            self._markers.add_point(x, y)

    def _publish_truth(self) -> None:
        """``ground_truth``: the plant state now, stamped with the sim time now."""
        self.truth_pub.publish(self._fill(self._truth, *self._split(self.t_sim),
                                          self.driver.state))
        self.truth_published += 1

    @staticmethod
    def _fill(m: Odometry, sec: int, nsec: int, st) -> Odometry:
        """``m`` with the stamp and the pose and body twist of ``st`` (X, Y, theta, v_x,
        v_y, omega)."""
        m.header.stamp.sec = sec
        m.header.stamp.nanosec = nsec
        pose = m.pose.pose
        pose.position.x = st.X
        pose.position.y = st.Y
        pose.orientation.z = math.sin(0.5 * st.theta)
        pose.orientation.w = math.cos(0.5 * st.theta)
        tw = m.twist.twist
        tw.linear.x = st.v_x
        tw.linear.y = st.v_y
        tw.angular.z = st.omega
        return m

    def _publish_blocking(self, msg) -> None:
        """Publish on the keep-all odometry writer, waiting while a slow reader catches up.

        The DDS writer refuses a sample (after its blocking time, 100 ms) while its history
        is full of samples some reader has not acknowledged; the sample was then not written,
        so writing it again is right.
        """
        deadline = time.monotonic() + 30.0
        while True:
            try:
                self.odom_pub.publish(msg)
                return
            except RuntimeError:  # rclpy._rclpy_pybind11.RCLError: "cannot publish data"
                if not self.running():
                    return  # the run is ending: nobody will read this sample
                if time.monotonic() > deadline:
                    raise
                self._warn("slow", "a reader of odom is behind: waiting for it (lock-step)")

    def integrate(self, period: float) -> None:
        """Advance the plant and sim time by ``period`` with the held command."""
        v = self.params.values
        if self.t_sim - self._cmd_time > v["cmd_timeout"] and self._cmd != (0.0, 0.0):
            self._warn("timeout", f"no command for {v['cmd_timeout']:g} s"
                       " (cmd_timeout): stopping the robot")
            self._set_cmd(0.0, 0.0)
        self.driver.advance(self.driver.time + period)

    # -- callbacks -----------------------------------------------------------------------
    def _on_cmd(self, msg) -> None:
        if self.stamped:
            sent = self._sent.pop((msg.header.stamp.sec, msg.header.stamp.nanosec), None)
            if sent is not None and len(self.latencies) < 10_000_000:
                self.latencies.append(1e3 * (time.perf_counter() - sent))
        tw = msg.twist if self.stamped else msg
        v_x, omega = tw.linear.x, tw.angular.z
        self._answered = True
        if not (math.isfinite(v_x) and math.isfinite(omega)):
            self.rejected += 1
            self._warn("cmd", f"cmd_vel with linear.x={v_x} angular.z={omega}: refused,"
                       " keeping the last valid command")
            return
        self._set_cmd(v_x, omega)
        self._cmd_time = self.t_sim
        self.commands += 1
        if self.live is not None:
            self.live.command(self.t_sim, v_x, omega)

    def _on_push(self, msg: Vector3) -> None:
        if not (math.isfinite(msg.x) and math.isfinite(msg.y)):
            self._warn("push", f"push ({msg.x}, {msg.y}) is not finite: ignored")
            return
        self.driver.push(msg.x, msg.y)
        st = self.driver.state
        self.get_logger().info(f"pushed by ({msg.x:g}, {msg.y:g}) m in the body frame: now at"
                               f" ({st.X:.3f}, {st.Y:.3f})")

    def _on_reset(self, req, resp):
        self.driver.reset(*self.params.obj.initial_pose)
        self._t0 = 0.0
        self._cmd = (0.0, 0.0)
        self._cmd_time = 0.0
        self._next_tf = self._next_marker = 0.0
        if self._markers is not None:
            self._markers.clear_trail()
        resp.success = True
        resp.message = "robot at initial_pose, sim time 0"
        return resp

    # -- loops ---------------------------------------------------------------------------
    def running(self) -> bool:
        return self.context.ok() and not self.stop_request

    def finished(self) -> bool:
        d = self.params.values["duration"]
        return d > 0.0 and self.t_sim >= d - 1e-9

    def _readers_ready(self) -> bool:
        if self.odom_pub.get_subscription_count() < self.params.values["wait_subscribers"]:
            return False
        if self.params.values["wait_recorder"] and not self._recorder_ready():
            return False
        # Lock-step also needs someone to answer.
        return not self.lockstep or self.count_publishers(self._cmd_sub.topic_name) > 0

    def _recorder_ready(self) -> bool:
        """The named recorder subscribes to odom (the graph's list of its subscriptions), and
        on each of our topics it takes, our publisher has matched every reader the graph
        lists there (so the recorder's among them)."""
        name = self.params.values["wait_recorder"]
        ns, _, node = (name if name.startswith("/") else
                       f"{self.get_namespace().rstrip('/')}/{name}").rpartition("/")
        try:
            taken = {t for t, _ in self.get_subscriber_names_and_types_by_node(node, ns or "/")}
        except NodeNameNonExistentError:
            return False
        if self.odom_pub.topic_name not in taken:
            return False
        return all(pub.get_subscription_count() >= self.count_subscribers(pub.topic_name)
                   for _, pub in self.recorded_publishers() if pub.topic_name in taken)

    def wait_for_readers(self, executor: SingleThreadedExecutor) -> None:
        """Start only once the readers are there (bounded): a recorder misses no message."""
        deadline = time.monotonic() + _WAIT_LIMIT
        if not self._readers_ready():
            n = self.params.values["wait_subscribers"]
            rec = self.params.values["wait_recorder"]
            self.get_logger().info(
                f"waiting for {n} reader{'s' if n > 1 else ''} of odom (wait_subscribers)"
                + (f", the recorder {rec} (wait_recorder)" if rec else "")
                + (" and a publisher of cmd_vel" if self.lockstep else ""))
        while self.running() and not self._readers_ready():
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f"starting after {_WAIT_LIMIT:g} s without all the readers of"
                    " wait_subscribers" + (" and wait_recorder"
                                           if self.params.values["wait_recorder"] else ""))
                break
            executor.spin_once(timeout_sec=0.05)
        # Our side has matched them; give their side a moment too, or a reader that matches
        # late (volatile) starts after our first messages.
        end = time.monotonic() + 0.25
        while self.running() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)

    def run_lockstep(self, executor: SingleThreadedExecutor) -> None:
        """Publish, wait for the answer, integrate; until ``duration`` or shutdown."""
        v = self.params.values
        self.wait_for_readers(executor)
        period = self.odom_period
        rtf = v["real_time_factor"]
        waiting = True  # False after a timeout: free-run in real time until commands return
        stepped = 0
        t_start = time.perf_counter()
        while self.running():
            self.publish_odometry()
            if self.finished():
                break
            if waiting:
                wait_until = time.monotonic() + v["lockstep_timeout"]
                while not self._answered and self.running():
                    left = wait_until - time.monotonic()
                    if left <= 0.0:
                        self.timeouts += 1
                        waiting = False
                        self._set_cmd(0.0, 0.0)
                        self.get_logger().warning(
                            f"no command within lockstep_timeout = {v['lockstep_timeout']:g} s:"
                            " stopping the robot; running in real time until commands return")
                        break
                    executor.spin_once(timeout_sec=min(left, POLL))
            else:
                end = time.monotonic() + period / rtf
                while self.running() and not self._answered:
                    left = end - time.monotonic()
                    if left <= 0.0:
                        break
                    executor.spin_once(timeout_sec=min(left, POLL))
                if self._answered:
                    waiting = True
                    self.get_logger().info("commands are back: lock-step again")
            self.integrate(period)
            stepped += 1
        wall = time.perf_counter() - t_start
        self.lockstep_rate = stepped / wall if wall > 0 else 0.0
        self.done = True

    def _check_behind(self, window: tuple[float, int, int], late: bool):
        """Warn (throttled) when more than 5 % of the periods of the last second overran."""
        begin, periods, late_ones = window[0], window[1] + 1, window[2] + late
        now = time.perf_counter()
        if now - begin < _BEHIND_WINDOW:
            return begin, periods, late_ones
        if late_ones > _BEHIND_FRACTION * periods:
            self._warn("behind", f"falling behind real time: {late_ones} of the last {periods}"
                       f" periods overran at {self.params.values['odom_rate']:g} Hz odometry"
                       " (lower odom_rate, or lockstep:=true)")
        return now, 0, 0

    def run_realtime(self, executor: SingleThreadedExecutor) -> None:
        """Publish, take commands as they come until the next period is due, integrate.

        One thread: between two odometry messages the executor runs (commands, services),
        and each command enters the driver at its arrival time on the sim clock, so the
        zero-order hold starts when the command arrived, not at the next period.
        """
        v = self.params.values
        self.wait_for_readers(executor)
        period = self.odom_period
        rtf = v["real_time_factor"]
        start = self._run_start = time.perf_counter()
        t0 = self.t_sim
        self._wall_map = (start, t0, rtf)
        window = (start, 0, 0)  # (wall start, periods, overruns) of the "behind" check
        while self.running() and not self.done:
            self.publish_odometry()
            if self.finished():
                break
            target = start + (self.t_sim + period - t0) / rtf
            left = 0.0  # stays so when a signal ends the run before the wait
            while self.running():
                left = target - time.perf_counter()
                if left <= 0.0:
                    break
                executor.spin_once(timeout_sec=min(left, POLL))
            late = -left > period / rtf
            if late:
                self.overruns += 1
            window = self._check_behind(window, late)
            self.integrate(period)
        self.run_wall = time.perf_counter() - start
        self._wall_map = None
        self.done = True


def _latency_text(lat: list[float]) -> str:
    """Odometry -> answering command latency, seen from here (stamped commands only)."""
    if not lat:
        return ""
    q = sorted(lat)

    def pct(p: float) -> float:
        return q[min(len(q) - 1, int(p / 100.0 * len(q)))]

    return (f"; odom->cmd latency over {len(q)}: p50 {pct(50):.3f} ms, p90 {pct(90):.3f} ms,"
            f" p99 {pct(99):.3f} ms")


def main(args: list[str] | None = None) -> int:
    stop = init_ros(args, "ssmr_sim", __doc__ or "", SIM_SPEC)
    node = None
    executor = None
    code = 0
    try:
        node = SimNode()
        node.stop_request = stop
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if node.lockstep:
            node.run_lockstep(executor)
        else:
            node.run_realtime(executor)
        # The last messages must reach every reader (a recorder records /clock and the rest
        # too) before we go. After a signal the readers are likely stopping as well, so
        # wait less.
        wait = 1.0 if stop else 10.0
        topic = {pub: name for name, pub in node.recorded_publishers()}
        for pub in ros_qos.wait_acked(list(topic), wait):
            if not stop:
                node.get_logger().warning(f"a reader of {topic[pub]} did not acknowledge the"
                                          f" last messages within {wait:g} s")
        node.get_logger().info(
            f"sim time {node.t_sim:.3f} s, {node.published} odometry, {node.commands}"
            f" commands, {node.timeouts} lock-step timeouts, {node.overruns} overruns"
            + (f", {node.lockstep_rate:.0f} steps per wall s" if node.lockstep else
               f", {node.run_wall or time.perf_counter() - node._run_start:.3f} wall s")
            + _latency_text(node.latencies)
            + f"; published {node.truth_published} ground_truth, {node.clock_published} /clock"
            + (f"; stopped by {stop.signal}" if stop else ""))
    except ParameterError as exc:
        print(f"ssmr_sim: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.done = True
            if node.live is not None:
                node.live.close()
            node.destroy_node()
        if executor is not None:  # before the context goes, not in its __del__ at exit
            executor.shutdown()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
