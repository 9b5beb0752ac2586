"""ROS 2 node ``ssmr_controller``: odometry in, saturated velocity command out.

A thin shell over :class:`ssmr_control.stabilizer.Stabilizer`: one sample of the law per
``odom`` message, the command on ``cmd_vel``. Topics are relative, so namespaces and
remapping work.

* sub ``odom`` (nav_msgs/Odometry: pose in ``odom_frame``), ``goal_pose``
  (geometry_msgs/PoseStamped, e.g. RViz2's "2D Goal Pose");
* pub ``cmd_vel`` (geometry_msgs/Twist, or TwistStamped with ``stamped:=true``),
  ``controller_state`` (std_msgs/Float64MultiArray, fields named in
  ``layout.dim[0].label``), ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, at the
  first sample, then 1 Hz),
  ``markers`` (visualization_msgs/MarkerArray: the goal and the (46) bound, on each change
  and at 1 Hz); QoS in ``ssmr_ros/qos.py`` (``lockstep`` keeps every command);
* service ``~/enable`` (std_srvs/SetBool): off publishes one stop, then nothing.

Safety: odometry with NaN/Inf, a bad quaternion or another frame is refused with a
throttled warning and answered with a stop (once); no odometry for ``odom_timeout``
(wall clock) also stops; a stamp going backwards or a gap over ``max_period`` restarts the
oscillator instead of integrating a negative or huge period. A goal farther than
``max_goal_distance`` from the current pose is refused (``goal_pose`` with a warning, a
``goal`` parameter change by the on-set callback, with the reason); the goal of the
parameter file is checked against the first odometry, and if it is too far the controller
commands one stop and nothing else (diagnostics ERROR) until a goal within reach is set.
SIGINT or SIGTERM ends it in order, with a last stop on ``cmd_vel`` and exit code 0.

With ``managed: true`` it is a lifecycle node (:class:`ManagedControllerNode`), commanding
only once configured and activated (``ros2 lifecycle set``, or a lifecycle manager).
"""

from __future__ import annotations

import math
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.service import Service
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool
from visualization_msgs.msg import MarkerArray

from ssmr_common.angles import yaw_from_quaternion
from ssmr_common.params import ParameterError
from ssmr_ros import qos as ros_qos
from ssmr_ros.managed import managed_requested
from ssmr_ros.params import Listened, ParameterGuard
from ssmr_ros.shutdown import POLL, init_ros
from ssmr_ros.viz import goal_markers

from .params import CONTROLLER_SPEC, ControllerParams, check_progress_timeout
from .stabilizer import FAILED, MODE_NAMES, PROGRESS_FAILED, Stabilizer

#: Elements of ``controller_state.data``, in order (also in ``layout.dim[0].label``).
STATE_FIELDS = (
    "v_x", "omega", "v_x_nominal", "omega_nominal", "s", "kappa", "x1", "x2", "x3",
    "z1", "z2", "z3", "psi1", "psi2", "xi1", "xi2", "u_omega", "tau_s", "theta_err",
    "x_icr", "saturated", "period", "mode",
)
_QUAT_TOL = 1e-2  # |q| within 1 +- this; float32 drivers are not exactly unit
_WARN_PERIOD = 2.0  # s between repeated warnings of one kind
_FINAL_SPIN = 0.5  # s: after a lifecycle shutdown, for its service answer to leave
STOP_ACK_WAIT = 3.0  # s: on the way out, the longest wait for the readers' acknowledgements
_POSITION_MAX = CONTROLLER_SPEC["goal"].hi  # m: poses, like goals, within the declared range


def odometry_fault(msg: Odometry, odom_frame: str, base_frame: str) -> tuple[str, str] | None:
    """``(field, reason)`` why an odometry message cannot be used, or None."""
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    t = msg.twist.twist
    for name, v in (("pose.pose.position.x", p.x), ("pose.pose.position.y", p.y),
                    ("pose.pose.position.z", p.z), ("pose.pose.orientation.x", q.x),
                    ("pose.pose.orientation.y", q.y), ("pose.pose.orientation.z", q.z),
                    ("pose.pose.orientation.w", q.w), ("twist.twist.linear.x", t.linear.x),
                    ("twist.twist.linear.y", t.linear.y),
                    ("twist.twist.angular.z", t.angular.z)):
        if not math.isfinite(v):
            return name, f"odometry field {name} is {v}"
    for name, v in (("pose.pose.position.x", p.x), ("pose.pose.position.y", p.y)):
        if abs(v) > _POSITION_MAX:  # finite, but the law's arithmetic would overflow
            return name, (f"odometry field {name} is {v:g}, beyond +-{_POSITION_MAX:g} m"
                          " (the range of poses)")
    n = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if abs(n - 1.0) > _QUAT_TOL:
        return "orientation", (f"odometry pose.pose.orientation is not a unit quaternion"
                               f" (|q| = {n:.4g})")
    if odom_frame and msg.header.frame_id != odom_frame:
        return "frame_id", (f"odometry header.frame_id is '{msg.header.frame_id}', expected "
                f"'{odom_frame}' (parameter odom_frame)")
    if base_frame and msg.child_frame_id and msg.child_frame_id != base_frame:
        return "child_frame_id", (f"odometry child_frame_id is '{msg.child_frame_id}', expected "
                f"'{base_frame}' (parameter base_frame)")
    return None


class ControllerNode(Node):
    """The stabilizer as a ROS 2 node (see the module docstring).

    The set-up is in two steps, those of a managed node: :meth:`configure` (parameters,
    the law, publishers) and :meth:`activate` (subscriptions, the service, timers); the plain
    node runs both at once, :class:`ManagedControllerNode` on request.
    """

    _STARTS_ACTIVE = True  # False: a lifecycle node, configured and activated on request

    def __init__(self, **kwargs) -> None:
        super().__init__("ssmr_controller", **kwargs)
        self.samples = 0
        self.saturated_samples = 0
        self.rejected = 0
        self.sent = {"cmd_vel": 0, "controller_state": 0, "/diagnostics": 0}  # published
        self._reset_state()
        self.active = False
        self._active_handles: list = []  # what activate() created: destroyed by deactivate()
        if self._STARTS_ACTIVE:
            self.configure()
            self.activate()

    def _reset_state(self) -> None:
        """The run's state, as before the first odometry (the counters are the process's)."""
        self._last_stamp: float | None = None
        self._period_est = 0.0
        self._last_rx = time.monotonic()
        self._got_odom = False
        self._stopped = False  # a stop was sent and nothing else since
        self._fault: str | None = None
        self._warned: dict[str, float] = {}
        self._pose: tuple[float, float] | None = None  # (X, Y) of the last valid odometry
        self._goal_checked = False  # the running goal was checked against a pose
        self._goal_fault: str | None = None  # why the start-up goal is refused
        self._odom_stamp = None  # of the last odometry: the markers' stamp (sim time)

    def configure(self) -> None:
        """Declare and validate the parameters (raises :class:`ParameterError` with the
        reason), build the law, create the publishers."""
        self.params = ParameterGuard(
            self, CONTROLLER_SPEC, lambda v: ControllerParams.from_dict(v, strict=False),
            self._apply_params,
        )
        v = self.params.values
        self.stab = Stabilizer(self.params.obj)
        self.enabled = v["enabled"]
        self.stamped = v["stamped"]
        # Added after the guard's callback, so called before it (rclpy calls the last added
        # first): a goal too far is refused before the guard takes the change.
        self.add_on_set_parameters_callback(self._check_goal_distance)
        self.add_on_set_parameters_callback(self._check_progress_timeout)
        self.add_post_set_parameters_callback(self._goal_set)

        # Real time: the newest command only; lock-step: every one, for a recorder.
        cmd_type = TwistStamped if self.stamped else Twist
        self.cmd_pub = self.create_publisher(cmd_type, "cmd_vel",
                                             ros_qos.cmd_vel_pub(v["lockstep"]))
        self.state_pub = self.create_publisher(Float64MultiArray, "controller_state",
                                               ros_qos.state_pub())
        self._state_listened = Listened(self.state_pub)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics",
                                              ros_qos.diagnostics_pub())
        self.marker_pub = self.create_publisher(MarkerArray, "markers", ros_qos.marker_pub())

        self._cmd = cmd_type()
        self._twist = self._cmd.twist if self.stamped else self._cmd
        if self.stamped:
            self._cmd.header.frame_id = v["base_frame"]
        self._state = Float64MultiArray()
        self._state.layout.dim = [MultiArrayDimension(
            label=",".join(STATE_FIELDS), size=len(STATE_FIELDS), stride=len(STATE_FIELDS))]
        p = self.params.obj
        self.get_logger().info(
            f"gamma={p.gamma:g} rho={p.rho:g} k1={p.k1:g} k2={p.k2:g} goal={list(p.goal)} "
            f"law={p.discretization} cmd_vel={'TwistStamped' if self.stamped else 'Twist'}")

    def activate(self) -> None:
        """Start taking odometry and goals and commanding."""
        v = self.params.values
        # Only the newest odometry matters to a controller: no backlog of stale poses.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._active_handles = [
            self.create_subscription(Odometry, "odom", self._on_odom, ros_qos.odom_sub()),
            self.create_subscription(PoseStamped, "goal_pose", self._on_goal,
                                     ros_qos.goal_sub()),
            self.create_service(SetBool, "~/enable", self._on_enable),
            self.create_timer(max(0.005, min(0.1, v["odom_timeout"] / 5)), self._watchdog,
                              clock=steady),
            self.create_timer(1.0, self._publish_diagnostics, clock=steady),
            self.create_timer(1.0, self.publish_goal, clock=steady),  # for late viewers
        ]
        self.active = True

    def deactivate(self) -> None:
        """Command a stop and take nothing more until activated again."""
        self._publish_cmd(0.0, 0.0)
        self._stopped = True
        self._last_stamp = None  # resume with a fresh oscillator and schedule
        for handle in self._active_handles:
            destroy = {Subscription: self.destroy_subscription, Service: self.destroy_service,
                       Timer: self.destroy_timer}[type(handle)]
            destroy(handle)
        self._active_handles = []
        self.active = False

    def cleanup(self) -> None:
        """Undo :meth:`configure`: publishers and parameter callbacks go; the parameters
        stay declared with their values, for the next :meth:`configure` to validate."""
        self.params.close()
        self.remove_on_set_parameters_callback(self._check_goal_distance)
        self.remove_post_set_parameters_callback(self._goal_set)
        for pub in (self.cmd_pub, self.state_pub, self.diag_pub, self.marker_pub):
            self.destroy_publisher(pub)
        self._reset_state()

    # -- parameters ----------------------------------------------------------------------
    def _apply_params(self, obj: ControllerParams, values) -> None:
        self.stab.set_params(obj)
        if values["enabled"] != self.enabled:
            self._set_enabled(values["enabled"])
        self.publish_goal()

    def publish_goal(self) -> None:
        p = self.params.obj
        stamp = self._odom_stamp or self.get_clock().now().to_msg()
        self.marker_pub.publish(goal_markers(self, self.params.values["odom_frame"], p.goal,
                                             p.position_bound(), stamp))

    def _goal_too_far(self, goal, limit: float) -> str | None:
        """Why ``goal`` is farther than ``limit`` from the current pose; None if it is not,
        if ``limit`` is 0 (off) or if no pose is known yet."""
        if limit <= 0.0 or self._pose is None:
            return None
        x, y = self._pose
        d = math.hypot(goal[0] - x, goal[1] - y)
        if not d > limit:
            return None
        return (f"[{goal[0]:g}, {goal[1]:g}] is {d:.3g} m from the current pose ({x:.3g}, {y:.3g}),"
                f" farther than max_goal_distance = {limit:g} m")

    def _check_goal_distance(self, params) -> SetParametersResult:
        """On-set callback: refuse a new ``goal`` too far from the current pose."""
        new = {p.name: p.value for p in params}
        if "goal" not in new:
            return SetParametersResult(successful=True)
        try:
            goal = [float(v) for v in new["goal"]]
            limit = float(new.get("max_goal_distance", self.params.values["max_goal_distance"]))
        except (TypeError, ValueError):
            return SetParametersResult(successful=True)  # the guard refuses it, and says why
        if len(goal) != 3 or not all(math.isfinite(v) for v in (*goal, limit)):
            return SetParametersResult(successful=True)  # likewise
        why = self._goal_too_far(goal, limit)
        if why is None:
            return SetParametersResult(successful=True)
        reason = str(ParameterError("goal", why))
        self.get_logger().warning(f"refused: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    def _check_progress_timeout(self, params) -> SetParametersResult:
        """On-set callback: ``progress_timeout`` of at least two odometry periods (measured)."""
        value = {p.name: p.value for p in params}.get("progress_timeout", 0.0)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return SetParametersResult(successful=True)  # the guard refuses it, and says why
        try:
            check_progress_timeout(float(value), self._period_est)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _goal_set(self, params) -> None:
        """Post-set callback: a goal was accepted; with no pose yet, it is checked later."""
        if any(p.name == "goal" for p in params):
            self._goal_fault = None
            self._goal_checked = self._pose is not None

    # -- helpers -------------------------------------------------------------------------
    def _warn(self, kind: str, text: str) -> None:
        now = time.monotonic()
        if now - self._warned.get(kind, -1e9) >= _WARN_PERIOD:
            self._warned[kind] = now
            self.get_logger().warning(text)

    def _publish_cmd(self, v_x: float, omega: float, stamp=None) -> None:
        tw = self._twist
        tw.linear.x = v_x
        tw.angular.z = omega
        if self.stamped:
            self._cmd.header.stamp = stamp if stamp is not None else self.get_clock().now().to_msg()
        self.cmd_pub.publish(self._cmd)
        self.sent["cmd_vel"] += 1

    def _stop_once(self, stamp=None) -> None:
        """Command a stop unless one was the last thing sent; the next sample restarts."""
        if not self._stopped:
            self._publish_cmd(0.0, 0.0, stamp)
            self._stopped = True
            # accel_max ramps from what was sent last: the stop
            self.stab.out = self.stab.out._replace(v_x=0.0, omega=0.0)
        self._last_stamp = None  # resume with a fresh oscillator and schedule

    def stop_robot(self) -> None:
        """On the way out: a stop, unless nothing or a stop was the last command sent; then
        until every reader (a driver, a recorder) has what we published, 3 s at most in all.

        3 s: Fast DDS's heartbeat period (see ``ros_qos.wait_acked``), and under ``ros2
        launch``'s 5 s from SIGINT to SIGTERM. A reader that left cleanly is unmatched at
        once; only a dead one costs the wait."""
        if self.samples:
            self._stop_once()
        ros_qos.wait_acked([self.cmd_pub, self.state_pub, self.diag_pub], STOP_ACK_WAIT)

    def _set_enabled(self, on: bool) -> None:
        self.enabled = on
        if not on:
            self._stop_once()
        self.get_logger().info("control enabled" if on else "control disabled: stopped")

    # -- callbacks -----------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        self._last_rx = time.monotonic()
        self._got_odom = True
        fault = odometry_fault(msg, self.params.values["odom_frame"],
                               self.params.values["base_frame"])
        if fault is not None:
            self.rejected += 1
            field, self._fault = fault
            self._warn("odom " + field, f"{self._fault}: refused, commanding a stop")
            self._stop_once(msg.header.stamp)
            return
        self._fault = None
        self._odom_stamp = msg.header.stamp
        pos = msg.pose.pose.position
        self._pose = (pos.x, pos.y)
        if not self._goal_checked:  # the goal of the parameter file, at the first odometry
            self._goal_checked = True
            why = self._goal_too_far(self.params.obj.goal, self.params.values["max_goal_distance"])
            if why is not None:
                self._goal_fault = (f"goal {why}: not moving until a goal within"
                                    " max_goal_distance is set")
                self.get_logger().error(self._goal_fault)
        if self._goal_fault is not None:
            self._stop_once(msg.header.stamp)
            return
        if not self.enabled:
            return
        st = msg.header.stamp
        t = st.sec + 1e-9 * st.nanosec
        stab = self.stab
        if self._last_stamp is None:
            stab.reset()
        else:
            dt = t - self._last_stamp
            if dt < 0.0 or dt > self.params.values["max_period"]:
                self._warn("time", f"odometry time jumped by {dt:+.3f} s: restarting the"
                           " oscillator")
                stab.reset()
            elif dt == 0.0:
                self._warn("time", "odometry stamp did not advance: holding the oscillator")
            else:
                stab.advance(dt)
                self._period_est = dt if self._period_est == 0.0 else (
                    0.9 * self._period_est + 0.1 * dt)
        self._last_stamp = t
        q = msg.pose.pose.orientation
        out = stab.compute(pos.x, pos.y, yaw_from_quaternion(q.x, q.y, q.z, q.w),
                           self._period_est or None)
        self._publish_cmd(out.v_x, out.omega, st)
        self._stopped = False
        self.samples += 1
        if self.samples == 1:  # the status from the first sample on, not a second later
            self._publish_diagnostics()
        if out.kappa < 1.0:
            self.saturated_samples += 1
        if not self._state_listened:
            return
        tw = msg.twist.twist
        w = tw.angular.z
        x_icr = -tw.linear.y / w if abs(w) > 0.05 else math.nan
        self._state.data = [
            out.v_x, out.omega, out.v_x_nominal, out.omega_nominal, out.s, out.kappa,
            out.x1, out.x2, out.x3, out.z1, out.z2, out.z3, out.psi1, out.psi2, out.xi1,
            out.xi2, out.u_omega, out.tau_s, out.theta_err, x_icr,
            1.0 if out.kappa < 1.0 else 0.0, self._period_est, float(out.mode),
        ]
        self.state_pub.publish(self._state)
        self.sent["controller_state"] += 1

    def _on_goal(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        q = msg.pose.orientation
        frame = self.params.values["odom_frame"]
        vals = (p.x, p.y, q.x, q.y, q.z, q.w)
        if not all(math.isfinite(v) for v in vals):
            self._warn("goal nan", "goal_pose has a NaN or Inf field: ignored")
            return
        if frame and msg.header.frame_id not in (frame, ""):
            self._warn("goal frame", f"goal_pose is in frame '{msg.header.frame_id}', expected"
                       f" '{frame}': ignored (no tf here)")
            return
        n = math.sqrt(sum(v * v for v in vals[2:]))
        if n < 1e-9:
            self._warn("goal quat", "goal_pose orientation is a zero quaternion: ignored")
            return
        goal = [p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w)]
        why = self._goal_too_far(goal, self.params.values["max_goal_distance"])
        if why is not None:
            self._warn("goal far", f"goal_pose {why}: refused, the running goal stays")
            return
        result = self.set_parameters([Parameter("goal", value=goal)])[0]
        if result.successful:
            self.stab.reset()  # also when the same goal is sent again
            self.get_logger().info(f"new goal {goal}: oscillator restarted")
        else:
            self._warn("goal param", f"goal_pose refused: {result.reason}")

    def _on_enable(self, req: SetBool.Request, resp: SetBool.Response) -> SetBool.Response:
        result = self.set_parameters([Parameter("enabled", value=bool(req.data))])[0]
        resp.success = result.successful
        resp.message = "enabled" if self.enabled else "disabled (stopped)"
        return resp

    def _watchdog(self) -> None:
        if not self._got_odom or not self.enabled:
            return
        age = time.monotonic() - self._last_rx
        if age > self.params.values["odom_timeout"] and not self._stopped:
            self._warn("stale", f"no odometry for {age:.2f} s (odom_timeout): commanding a stop")
            self._stop_once()

    def _publish_diagnostics(self) -> None:
        age = time.monotonic() - self._last_rx if self._got_odom else math.inf
        if self._fault:
            level, text = DiagnosticStatus.ERROR, self._fault
        elif self._goal_fault:
            level, text = DiagnosticStatus.ERROR, self._goal_fault
        elif not self._got_odom or age > self.params.values["odom_timeout"]:
            level, text = DiagnosticStatus.WARN, "no recent odometry: stopped"
        elif not self.enabled:
            level, text = DiagnosticStatus.OK, "disabled"
        elif self.stab.mode == FAILED:
            level, text = DiagnosticStatus.ERROR, PROGRESS_FAILED.format(self.params.obj)
        else:
            level, text = DiagnosticStatus.OK, MODE_NAMES[self.stab.mode]
        out = self.stab.out
        status = DiagnosticStatus(
            level=level, name=f"{self.get_fully_qualified_name().lstrip('/')}: stabilizer",
            message=text,
            hardware_id=self.get_namespace(),
            values=[KeyValue(key=k, value=f"{v:.6g}" if isinstance(v, float) else str(v))
                    for k, v in (("mode", MODE_NAMES[self.stab.mode]),
                                 ("samples", self.samples),
                                 ("saturated_samples", self.saturated_samples),
                                 ("rejected_odometry", self.rejected),
                                 ("kappa", out.kappa), ("tau_s", out.tau_s), ("z3", out.z3),
                                 ("period_estimate", self._period_est),
                                 ("odometry_age", age))])
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)
        self.sent["/diagnostics"] += 1


class ManagedControllerNode(ControllerNode, LifecycleNode):
    """``ssmr_controller`` as a lifecycle (managed) node, as Nav2's servers are.

    *configure*: declare and validate the parameters (a bad one: the transition fails, the
    reason is logged, the node stays unconfigured); *activate*: take odometry and command;
    *deactivate*: one stop on ``cmd_vel``, then nothing; *cleanup*: back to unconfigured
    (the parameters keep their values, checked again at the next configure); *shutdown*:
    a stop when active, then the process ends. rclpy refuses a transition that the current
    state does not allow.
    """

    _STARTS_ACTIVE = False

    def __init__(self, **kwargs) -> None:
        self.finalized = False
        self.configured = False
        super().__init__(**kwargs)
        self.get_logger().info("managed: unconfigured (ros2 lifecycle set <node> configure)")

    def _LifecycleNodeMixin__on_change_state(self, req, resp):  # noqa: N802 - rclpy's name
        """rclpy's ``change_state`` service, which raises (and so ends the node) on a
        transition id the current state does not have: refused with ``success: false`` and
        a warning instead, as rclcpp does (a transition label is refused so by rclpy)."""
        try:
            return LifecycleNode._LifecycleNodeMixin__on_change_state(self, req, resp)
        except _rclpy.RCLError as exc:
            self.get_logger().warning(f"transition {req.transition.id} refused in state"
                                      f" {self._state_machine.current_state[1]}: {exc}")
            resp.success = False
            return resp

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.configure()
        except ParameterError as exc:
            self.get_logger().error(f"configure refused: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.configured = True
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.activate()
        self.get_logger().info("active: commanding")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.deactivate()
        self.get_logger().info("inactive: stopped, not commanding")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.cleanup()
        self.configured = False
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.active:
            self.deactivate()
            ros_qos.wait_acked([self.cmd_pub], STOP_ACK_WAIT)  # the stop reaches the driver
        if self.configured:
            self.cleanup()
            self.configured = False
        self.finalized = True
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.active:
            self.deactivate()
        return TransitionCallbackReturn.SUCCESS


def main(args: list[str] | None = None) -> int:
    stop = init_ros(args, "ssmr_controller", __doc__ or "", CONTROLLER_SPEC)
    node = None
    executor = None
    code = 0
    try:
        argv = list(sys.argv if args is None else args)
        node = (ManagedControllerNode if managed_requested(argv, "ssmr_controller")
                else ControllerNode)()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while node.context.ok() and not stop and not getattr(node, "finalized", False):
            executor.spin_once(timeout_sec=POLL)
        if not stop and node.context.ok():  # shut down: the answer to the request goes out
            end = time.monotonic() + _FINAL_SPIN
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=POLL)
        if stop and node.active:
            # Leaving on a signal: the robot must not coast on our last command until the
            # driver's own timeout stops it.
            node.stop_robot()
    except ParameterError as exc:
        print(f"ssmr_controller: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            print(f"ssmr_controller: {node.samples} samples, {node.saturated_samples} saturated,"
                  f" {node.rejected} odometry refused; published "
                  + ", ".join(f"{n} {k}" for k, n in node.sent.items())
                  + (f"; stopped by {stop.signal}" if stop else ""), flush=True)
            node.destroy_node()
        if executor is not None:  # before the context goes, not in its __del__ at exit
            executor.shutdown()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
