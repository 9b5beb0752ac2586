"""What RViz2 and Foxglove show of a run: ``/tf`` (odom -> base_link) and markers.

* :class:`TfPublisher`: ``tf2_msgs/TFMessage`` on ``/tf``, as Gazebo's diff drive and
  ros2_controllers' diff_drive_controller publish it. ``tf2_msgs`` is on every ROS install
  but not on PyPI, so the venv here has none: without it the node says so once and goes
  on without ``/tf`` (the markers and the odometry still show the robot, in ``odom``).
* :class:`RobotMarkers` (simulator): the robot's footprint and heading at its pose, and its
  trail, on ``markers`` (``visualization_msgs/MarkerArray``).
* :func:`goal_markers` (controller, the one node that knows the goal): the goal pose and
  the disc of the bound (46) on the final position error.

All markers are in the odometry frame with the pose in the marker, so they need no tf. The
marker namespaces carry the node's namespace (``robot1/footprint``), so that two robots on
one display do not replace each other's markers.
"""

from __future__ import annotations

import math
from collections import deque

from geometry_msgs.msg import Point, TransformStamped
from visualization_msgs.msg import Marker, MarkerArray

from .qos import marker_pub, tf_pub

try:  # on every ROS install; not on PyPI (see the module docstring)
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the install
    TFMessage = None

TRAIL_SPACING = 0.01  # m between two points of the trail
TRAIL_POINTS = 2000  # the newest this many points (20 m of path at the spacing above)
LINE_WIDTH = 0.005  # m


def marker_ns(node, name: str) -> str:
    ns = node.get_namespace().strip("/")
    return f"{ns}/{name}" if ns else name


def _rgba(m: Marker, r: float, g: float, b: float, a: float = 1.0) -> None:
    m.color.r, m.color.g, m.color.b, m.color.a = r, g, b, a


def _set_pose(m: Marker, x: float, y: float, theta: float) -> None:
    m.pose.position.x = x
    m.pose.position.y = y
    m.pose.orientation.z = math.sin(0.5 * theta)
    m.pose.orientation.w = math.cos(0.5 * theta)


class TfPublisher:
    """``parent -> child`` on ``/tf``; :attr:`available` False when tf2_msgs is missing."""

    def __init__(self, node, parent: str, child: str) -> None:
        self.available = TFMessage is not None
        self.publisher = None
        if not self.available:
            node.get_logger().warning(
                "publish_tf: tf2_msgs is not installed in this Python (it comes with every ROS"
                " 2 install, not from PyPI): no /tf; the markers and odom still show the robot")
            return
        self.publisher = node.create_publisher(TFMessage, "/tf", tf_pub())
        self._tf = TransformStamped()
        self._tf.header.frame_id = parent
        self._tf.child_frame_id = child
        self._msg = TFMessage(transforms=[self._tf])

    def publish(self, stamp, x: float, y: float, theta: float) -> None:
        if not self.available:
            return
        tf = self._tf
        tf.header.stamp = stamp
        tf.transform.translation.x = x
        tf.transform.translation.y = y
        tf.transform.rotation.z = math.sin(0.5 * theta)
        tf.transform.rotation.w = math.cos(0.5 * theta)
        self._msg.transforms = [tf]
        self.publisher.publish(self._msg)


class RobotMarkers:
    """Footprint, heading arrow and trail of the robot, published as one MarkerArray.

    The footprint is the rectangle of the wheels' contact area, from the rear wheels' back
    (``-(a + r)``) to the front wheels' front (``b + r``), ``2c`` wide.
    """

    def __init__(self, node, frame: str, a: float, b: float, half_track: float,
                 wheel_radius: float, lockstep: bool = False) -> None:
        self.publisher = node.create_publisher(MarkerArray, "markers",
                                                           marker_pub(lockstep))
        self._trail: deque[Point] = deque(maxlen=TRAIL_POINTS)
        rear, front, c = -(a + wheel_radius), b + wheel_radius, half_track
        fp = Marker(ns=marker_ns(node, "footprint"), id=0, type=Marker.LINE_STRIP)
        fp.points = [Point(x=x, y=y) for x, y in ((rear, -c), (front, -c), (front, c),
                                                  (rear, c), (rear, -c))]
        fp.scale.x = LINE_WIDTH
        _rgba(fp, 0.1, 0.4, 1.0)
        head = Marker(ns=marker_ns(node, "heading"), id=0, type=Marker.ARROW)
        head.scale.x, head.scale.y, head.scale.z = front, 0.2 * c, 0.2 * c
        _rgba(head, 0.1, 0.4, 1.0)
        trail = Marker(ns=marker_ns(node, "trail"), id=0, type=Marker.LINE_STRIP)
        trail.pose.orientation.w = 1.0
        trail.scale.x = LINE_WIDTH
        _rgba(trail, 1.0, 0.5, 0.0)
        self._markers = (fp, head, trail)
        for m in self._markers:
            m.header.frame_id = frame
            m.action = Marker.ADD
            m.frame_locked = False
        self._msg = MarkerArray(markers=list(self._markers))

    def add_point(self, x: float, y: float) -> None:
        """Extend the trail (every odometry message; a point every TRAIL_SPACING m)."""
        last = self._trail[-1] if self._trail else None
        if last is None or math.hypot(x - last.x, y - last.y) >= TRAIL_SPACING:
            self._trail.append(Point(x=x, y=y))

    def clear_trail(self) -> None:
        self._trail.clear()

    def publish(self, stamp, x: float, y: float, theta: float) -> None:
        fp, head, trail = self._markers
        _set_pose(fp, x, y, theta)
        _set_pose(head, x, y, theta)
        self.add_point(x, y)
        trail.points = list(self._trail)
        last = self._trail[-1]
        if (last.x, last.y) != (x, y):  # the trail ends at the robot
            trail.points.append(Point(x=x, y=y))
        for m in self._markers:
            m.header.stamp = stamp
        self.publisher.publish(self._msg)


def goal_markers(node, frame: str, goal: tuple[float, float, float], bound: float,
                 stamp) -> MarkerArray:
    """The goal as an arrow, and a flat disc of radius ``bound`` around it (46)."""
    x, y, theta = goal
    arrow = Marker(ns=marker_ns(node, "goal"), id=0, type=Marker.ARROW)
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.15, 0.02, 0.02
    _rgba(arrow, 0.0, 0.8, 0.2)
    disc = Marker(ns=marker_ns(node, "goal_bound"), id=0, type=Marker.CYLINDER)
    disc.scale.x = disc.scale.y = 2.0 * bound
    disc.scale.z = 0.002
    _rgba(disc, 0.0, 0.8, 0.2, 0.3)
    for m in (arrow, disc):
        m.header.frame_id = frame
        m.header.stamp = stamp
        m.action = Marker.ADD
        _set_pose(m, x, y, theta)
    return MarkerArray(markers=[arrow, disc])
