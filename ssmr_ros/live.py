"""The simulator's live view (``foxglove_port``): ROS messages in, :mod:`ssmr_live.view` out.

The simulator knows the pose, the commands it takes and the ICR of its own plant; what the
controller knows comes from its topics and parameters: the mode from ``controller_state``,
its diagnostics from ``/diagnostics``, and Gamma, v_max, omega_max, the goal and the bound
(46) from its parameters (read when its first state arrives, and again on each of its
``/parameter_events``; the goal also from its goal markers on ``markers``, whichever
comes first). Only subscriptions: the
view publishes no ROS topic.
"""

from __future__ import annotations

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_parameter_events
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from ssmr_common.angles import yaw_from_quaternion
from ssmr_common.params import ParameterError
from ssmr_live.view import Body, LiveView, PortInUse

from . import qos as ros_qos

ASK_AGAIN = 1.0  # s (wall): ask the controller's parameters again while unanswered
CONTROLLER = "ssmr_controller"  # the controller node, in the simulator's namespace
#: The controller's parameters the view shows: the limits, and the goal with the bound (46).
LIMITS = ("gamma", "v_max", "omega_max", "goal", "epsilon", "k2")


def _ns(t: float) -> int:
    return int(round(t * 1e9))


class LiveFeed:
    """A :class:`LiveView` on ``port`` fed by ``node`` (the simulator)."""

    def __init__(self, node, port: int, body: Body, odom_frame: str, base_frame: str) -> None:
        try:
            self.view = LiveView(port, body, odom_frame=odom_frame, base_frame=base_frame)
        except PortInUse as exc:
            raise ParameterError("foxglove_port", str(exc)) from None
        except ImportError:
            raise ParameterError("foxglove_port", "the live view needs foxglove-sdk: pip install"
                                 " foxglove-sdk==0.30.3 (requirements.txt)") from None
        self._node = node
        self._t = 0  # ns: sim time of the last pose, the time of what the controller says
        self._asked = -math.inf  # monotonic s of the last request for the parameters
        self._answered = False
        ns = node.get_namespace().rstrip("/")
        self._controller = f"{ns}/{CONTROLLER}"
        self._params = AsyncParameterClient(node, self._controller)
        node.create_subscription(MarkerArray, "markers", self._on_markers, ros_qos.viewer_sub())
        node.create_subscription(Float64MultiArray, "controller_state", self._on_state,
                                 ros_qos.viewer_sub())
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics,
                                 ros_qos.viewer_sub())
        node.create_subscription(ParameterEvent, "/parameter_events", self._on_param_event,
                                 qos_profile_parameter_events)
        print(f"live view: {self.view.url}", file=sys.stderr, flush=True)
        node.get_logger().info(f"live view (Foxglove WebSocket) on port {self.view.port}:"
                               f" open {self.view.url}")

    def close(self) -> None:
        self.view.close()

    # -- from the simulator -------------------------------------------------------------------
    def pose(self, t: float, x: float, y: float, theta: float, scene: bool) -> None:
        self._t = _ns(t)
        self.view.pose(self._t, x, y, theta, scene)

    def plant(self, t: float, v_y: float, omega: float) -> None:
        self.view.icr(_ns(t), -v_y / omega if abs(omega) > 0.05 else math.nan)

    def command(self, t: float, v_x: float, omega: float) -> None:
        self.view.command(_ns(t), v_x, omega)

    # -- from the controller --------------------------------------------------------------
    def _on_markers(self, msg: MarkerArray) -> None:
        goal = bound = None
        for m in msg.markers:
            kind = m.ns.rsplit("/", 1)[-1]
            p, q = m.pose.position, m.pose.orientation
            if kind == "goal":
                goal = (p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w))
            elif kind == "goal_bound":
                bound = 0.5 * m.scale.x
        if goal is not None:
            self.view.set_goal(goal, bound if bound is not None else self.view.bound)

    def _on_state(self, msg: Float64MultiArray) -> None:
        from ssmr_control.law_types import MODE_NAMES  # plain data: the mode names

        if not self._answered and time.monotonic() - self._asked > ASK_AGAIN:
            self._ask_limits()  # first state; or the request went out before it was heard
        names = msg.layout.dim[0].label.split(",") if msg.layout.dim else []
        if "mode" in names and names.index("mode") < len(msg.data):
            mode = int(msg.data[names.index("mode")])
            self.view.mode(self._t, mode, MODE_NAMES[mode] if 0 <= mode < len(MODE_NAMES)
                           else str(mode))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            self.view.diagnostic(self._t, int.from_bytes(st.level, "little")
                                 if isinstance(st.level, bytes) else int(st.level),
                                 st.name, st.message)

    def _on_param_event(self, msg: ParameterEvent) -> None:
        if msg.node == self._controller and any(
                p.name in LIMITS for p in (*msg.new_parameters, *msg.changed_parameters)):
            self._ask_limits()

    def _ask_limits(self) -> None:
        self._asked = time.monotonic()
        future = self._params.get_parameters(list(LIMITS))
        future.add_done_callback(self._got_limits)

    def _got_limits(self, future) -> None:
        res = future.result()
        if res is None or len(res.values) != len(LIMITS):
            return
        from ssmr_control.params import position_bound

        try:
            v = dict(zip(LIMITS, (parameter_value_to_python(x) for x in res.values)))
            self.view.set_limits(float(v["gamma"]), float(v["v_max"]), float(v["omega_max"]))
            goal = [float(x) for x in v["goal"]]
            bound = position_bound([float(x) for x in v["epsilon"]], float(v["k2"]))
        except (TypeError, ValueError, KeyError):  # not (yet) the controller's values
            return
        self._answered = True
        if len(goal) == 3:
            self.view.set_goal(tuple(goal), bound)
