"""The live view of a run over the Foxglove WebSocket protocol, with foxglove-sdk (no ROS).

Foxglove's own Python SDK serves the protocol itself, so the Foxglove app (or any client of
``@foxglove/ws-protocol``) can watch a run from the venv, where neither ``tf2_msgs`` nor
``foxglove_bridge`` is. The server has its own ``foxglove.Context``: its channels go to it
alone, and it publishes no ROS topic, so beside a ``foxglove_bridge`` (port 8765) it only
needs another port (:data:`DEFAULT_PORT`). Channels (:data:`CHANNELS`):

* ``/ssmr/tf`` (``foxglove.FrameTransform``): odom -> base_link, the robot's pose;
* ``/ssmr/scene`` (``foxglove.SceneUpdate``): the footprint and heading at the robot (in
  base_link), the trail, the goal and the disc of the position bound (46) (in odom);
* JSON, for the Plot panel: ``/ssmr/errors`` (x̃ = X - X_g, ỹ = Y - Y_g, θ̃ wrapped to
  (-pi, pi]), ``/ssmr/command`` (v_x, omega and the limits v_max, omega_max, 0 = none),
  ``/ssmr/gamma`` (|v_x omega| and Gamma of (18)), ``/ssmr/icr`` (x_ICR = -v_y/omega and
  the bounds -a, b), ``/ssmr/mode`` (the law's mode, number and name);
* ``/ssmr/diagnostics`` (``foxglove.Log``): the controller's diagnostics.

Times are sim time in ns (as a bag on sim time). The messages are built here from plain
numbers; the simulator node and ``ssmr_experiment --foxglove`` only feed them.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

DEFAULT_PORT = 8766  # foxglove_bridge's default is 8765
TRAIL_SPACING = 0.01  # m between two points of the trail (as the RViz markers)
TRAIL_POINTS = 2000
LINE = 0.005  # m

#: Channel -> schema name: what the bundled layout and the tests may name.
CHANNELS = {
    "/ssmr/tf": "foxglove.FrameTransform",
    "/ssmr/scene": "foxglove.SceneUpdate",
    "/ssmr/errors": "ssmr.Errors",
    "/ssmr/command": "ssmr.Command",
    "/ssmr/gamma": "ssmr.Gamma",
    "/ssmr/icr": "ssmr.Icr",
    "/ssmr/mode": "ssmr.Mode",
    "/ssmr/diagnostics": "foxglove.Log",
}
#: Fields of the JSON channels (all numbers but ``mode.name``).
FIELDS = {
    "/ssmr/errors": ("x_err", "y_err", "theta_err"),
    "/ssmr/command": ("v_x", "omega", "v_max", "omega_max"),
    "/ssmr/gamma": ("abs_vx_omega", "gamma"),
    "/ssmr/icr": ("x_icr", "minus_a", "b"),
    "/ssmr/mode": ("mode", "name"),
}


class PortInUse(ValueError):
    """The port is taken (by another view, or a foxglove_bridge)."""


def app_url(port: int, host: str = "127.0.0.1") -> str:
    """The Foxglove app's URL that opens the view on ``port`` (as the SDK's ``app_url``)."""
    from urllib.parse import quote

    return ("https://app.foxglove.dev?ds=foxglove-websocket&ds.url="
            + quote(f"ws://{host}:{port}", safe=""))


def check_port(port: int, host: str = "127.0.0.1") -> None:
    """Raise :class:`PortInUse` when ``port`` cannot be bound now (before starting nodes)."""
    import socket

    with socket.socket() as s:
        try:
            s.bind((host, port))
        except OSError:
            raise PortInUse(f"port {port} is in use (another live view, or a"
                            " foxglove_bridge?): choose another") from None


def _schema(channel: str) -> dict:
    props = {f: {"type": "string" if f == "name" else "number"} for f in FIELDS[channel]}
    return {"type": "object", "title": CHANNELS[channel], "properties": props}


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


@dataclass(frozen=True)
class Body:
    """The robot's geometry (m): ICR bounds -a, b; half track c; wheel radius r."""

    a: float
    b: float
    half_track: float
    wheel_radius: float


class LiveView:
    """A Foxglove WebSocket server and the channels of one robot (see the module docstring)."""

    def __init__(self, port: int, body: Body, *, odom_frame: str = "odom",
                 base_frame: str = "base_link", host: str = "127.0.0.1",
                 name: str = "ssmr_stabilizer", listener=None) -> None:
        import foxglove
        import foxglove.messages
        from foxglove.channels import FrameTransformChannel, LogChannel, SceneUpdateChannel
        from foxglove.messages import Timestamp

        self._Timestamp = Timestamp
        self._m = foxglove.messages
        self.body = body
        self.odom_frame, self.base_frame = odom_frame, base_frame
        self._ctx = ctx = foxglove.Context()  # ours alone (kept: the server needs it alive)
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port, context=ctx,
                                                server_listener=listener)
        except RuntimeError as exc:
            if "in use" in str(exc):
                raise PortInUse(f"port {port} is in use (another live view, or a"
                                " foxglove_bridge?): choose another") from None
            raise
        self.port = self.server.port
        self._tf = FrameTransformChannel("/ssmr/tf", context=ctx)
        self._scene = SceneUpdateChannel("/ssmr/scene", context=ctx)
        self._log = LogChannel("/ssmr/diagnostics", context=ctx)
        self._json = {c: foxglove.Channel(c, schema=_schema(c), context=ctx) for c in FIELDS}
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_POINTS)
        self.goal: tuple[float, float, float] | None = None
        self.bound = 0.0
        self.gamma = math.nan
        self.v_max = self.omega_max = 0.0

    @property
    def url(self) -> str:
        """The Foxglove app's URL that opens this server."""
        return self.server.app_url() or f"ws://127.0.0.1:{self.port}"

    def close(self) -> None:
        self.server.stop()

    # -- message builders -----------------------------------------------------------------
    def _time(self, t_ns: int):
        return self._Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)

    def _quat(self, theta: float):
        return self._m.Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))

    def _pose(self, x: float, y: float, theta: float):
        m = self._m
        return m.Pose(position=m.Vector3(x=x, y=y, z=0.0), orientation=self._quat(theta))

    def _color(self, r: float, g: float, b: float, a: float = 1.0):
        return self._m.Color(r=r, g=g, b=b, a=a)

    def _line(self, points, color, pose=None):
        m = self._m
        return m.LinePrimitive(type=m.LinePrimitiveLineType.LineStrip,
                               pose=pose or self._pose(0.0, 0.0, 0.0), thickness=LINE,
                               points=[m.Point3(x=x, y=y, z=0.0) for x, y in points],
                               color=color)

    def robot_entities(self, t_ns: int, x: float, y: float) -> list:
        """The footprint and heading (in base_frame) and the trail (in odom_frame)."""
        m, bd = self._m, self.body
        rear, front, c = -(bd.a + bd.wheel_radius), bd.b + bd.wheel_radius, bd.half_track
        blue = self._color(0.1, 0.4, 1.0)
        ts = self._time(t_ns)
        body = m.SceneEntity(
            timestamp=ts, frame_id=self.base_frame, id="robot",
            lines=[self._line([(rear, -c), (front, -c), (front, c), (rear, c), (rear, -c)],
                              blue)],
            arrows=[m.ArrowPrimitive(pose=self._pose(0.0, 0.0, 0.0), shaft_length=0.8 * front,
                                     shaft_diameter=0.1 * c, head_length=0.2 * front,
                                     head_diameter=0.2 * c, color=blue)])
        trail = m.SceneEntity(timestamp=ts, frame_id=self.odom_frame, id="trail",
                              lines=[self._line([*self._trail, (x, y)],
                                                self._color(1.0, 0.5, 0.0))])
        return [body, trail]

    def goal_entities(self, t_ns: int) -> list:
        """The goal (an arrow) and the disc of the bound (46) around it, in odom_frame."""
        if self.goal is None:
            return []
        m = self._m
        gx, gy, gth = self.goal
        green = self._color(0.0, 0.8, 0.2)
        return [m.SceneEntity(
            timestamp=self._time(t_ns), frame_id=self.odom_frame, id="goal",
            arrows=[m.ArrowPrimitive(pose=self._pose(gx, gy, gth), shaft_length=0.12,
                                     shaft_diameter=0.02, head_length=0.03, head_diameter=0.04,
                                     color=green)],
            cylinders=[m.CylinderPrimitive(
                pose=self._pose(gx, gy, 0.0),
                size=m.Vector3(x=2 * self.bound, y=2 * self.bound, z=0.002),
                bottom_scale=1.0, top_scale=1.0, color=self._color(0.0, 0.8, 0.2, 0.3))])]

    # -- what the feeders call ------------------------------------------------------------
    def set_goal(self, goal: tuple[float, float, float], bound: float) -> None:
        self.goal, self.bound = tuple(float(v) for v in goal), float(bound)

    def set_limits(self, gamma: float, v_max: float = 0.0, omega_max: float = 0.0) -> None:
        self.gamma, self.v_max, self.omega_max = float(gamma), float(v_max), float(omega_max)

    def pose(self, t_ns: int, x: float, y: float, theta: float, scene: bool = True) -> None:
        """The robot at (x, y, theta) in odom_frame at sim time ``t_ns``: the transform, the
        trail, and with ``scene`` the scene update (callers throttle it)."""
        m = self._m
        last = self._trail[-1] if self._trail else None
        if last is None or math.hypot(x - last[0], y - last[1]) >= TRAIL_SPACING:
            self._trail.append((x, y))
        self._tf.log(m.FrameTransform(
            timestamp=self._time(t_ns), parent_frame_id=self.odom_frame,
            child_frame_id=self.base_frame, translation=m.Vector3(x=x, y=y, z=0.0),
            rotation=self._quat(theta)), log_time=t_ns)
        if self.goal is not None:
            gx, gy, gth = self.goal
            self._json["/ssmr/errors"].log(
                {"x_err": x - gx, "y_err": y - gy, "theta_err": _wrap(theta - gth)},
                log_time=t_ns)
        if scene:
            self._scene.log(m.SceneUpdate(entities=self.robot_entities(t_ns, x, y)
                                          + self.goal_entities(t_ns)), log_time=t_ns)

    def command(self, t_ns: int, v_x: float, omega: float) -> None:
        self._json["/ssmr/command"].log({"v_x": v_x, "omega": omega, "v_max": self.v_max,
                                         "omega_max": self.omega_max}, log_time=t_ns)
        self._json["/ssmr/gamma"].log({"abs_vx_omega": abs(v_x * omega), "gamma": self.gamma},
                                      log_time=t_ns)

    def icr(self, t_ns: int, x_icr: float) -> None:
        """x_ICR = -v_y/omega (NaN while omega is about 0: not plotted)."""
        if math.isfinite(x_icr):
            self._json["/ssmr/icr"].log({"x_icr": x_icr, "minus_a": -self.body.a,
                                         "b": self.body.b}, log_time=t_ns)

    def mode(self, t_ns: int, mode: int, name: str) -> None:
        self._json["/ssmr/mode"].log({"mode": mode, "name": name}, log_time=t_ns)

    def diagnostic(self, t_ns: int, level: int, name: str, message: str) -> None:
        """A diagnostic status (level 0 OK, 1 WARN, 2 ERROR, 3 STALE) as a Foxglove Log."""
        L = self._m.LogLevel
        self._log.log(self._m.Log(timestamp=self._time(t_ns),
                                  level={0: L.Info, 1: L.Warning, 2: L.Error}.get(level, L.Unknown),
                                  name=name, message=message), log_time=t_ns)
