"""The controller's odometry check for generated messages (Hypothesis; see props.py).

``odometry_fault`` needs nav_msgs only, no running node. For any message (random fields,
NaN, Inf, huge, subnormal, non-unit quaternions, other frames, odd strings) it returns a
reason or None and never raises; what it accepts is finite, unit (to 1 %) and in the
configured frames, and the law gives finite commands for it (what the node then does).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from nav_msgs.msg import Odometry

from ssmr_common.angles import yaw_from_quaternion
from ssmr_control.controller_node import odometry_fault
from ssmr_control.params import CONTROLLER_SPEC, ControllerParams
from ssmr_control.stabilizer import Stabilizer

from props import examples, typed_params

#: Any float: NaN, +-Inf, subnormal, huge, and the ordinary ones.
anything = st.one_of(st.floats(), st.floats(-10.0, 10.0), st.sampled_from(
    [0.0, -0.0, 5e-324, -5e-324, 2.2e-308, 1e308, -1.7976931348623157e308, 1e6, 1e6 + 1]))
#: Frame names: the expected ones, near misses, and any text (control characters, emoji,
#: lone surrogates, very long).
frames = st.one_of(st.sampled_from(["odom", "base_link", "", "/odom", "odom ", "map"]),
                   st.text(alphabet=st.characters(codec=None), max_size=300))
USED = ("pose.pose.position.x", "pose.pose.position.y", "pose.pose.position.z",
        "pose.pose.orientation.x", "pose.pose.orientation.y", "pose.pose.orientation.z",
        "pose.pose.orientation.w", "twist.twist.linear.x", "twist.twist.linear.y",
        "twist.twist.angular.z")


@st.composite
def odometry(draw):
    m = Odometry()
    m.header.frame_id = draw(frames)
    m.child_frame_id = draw(frames)
    m.header.stamp.sec = draw(st.integers(-2**31, 2**31 - 1))
    m.header.stamp.nanosec = draw(st.integers(0, 2**32 - 1))
    p, q = m.pose.pose.position, m.pose.pose.orientation
    p.x, p.y, p.z = draw(anything), draw(anything), draw(anything)
    if draw(st.booleans()):  # a unit quaternion about z, perhaps scaled a little
        yaw, k = draw(st.floats(-10.0, 10.0)), draw(st.sampled_from([1.0, 1.009, 0.991, 1.02]))
        q.x, q.y, q.z, q.w = 0.0, 0.0, k * math.sin(yaw / 2), k * math.cos(yaw / 2)
    else:
        q.x, q.y, q.z, q.w = draw(anything), draw(anything), draw(anything), draw(anything)
    tw = m.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = draw(anything), draw(anything), draw(anything)
    tw.angular.x, tw.angular.y, tw.angular.z = draw(anything), draw(anything), draw(anything)
    m.pose.covariance = draw(st.lists(anything, min_size=36, max_size=36))
    return m


def _field(m, name):
    v = m
    for part in name.split("."):
        v = getattr(v, part)
    return v


@pytest.mark.slow
@examples(300)
@given(m=odometry(), odom_frame=frames, base_frame=frames)
@example(m=Odometry(), odom_frame="odom", base_frame="base_link")  # a zero quaternion
def test_odometry_check_returns_a_reason_or_none_and_never_raises(m, odom_frame, base_frame):
    fault = odometry_fault(m, odom_frame, base_frame)
    if fault is not None:
        field, reason = fault
        assert isinstance(field, str) and isinstance(reason, str) and reason
        return
    # Accepted: finite, within the range of poses, unit, in the configured frames.
    assert all(math.isfinite(_field(m, name)) for name in USED)
    assert max(abs(m.pose.pose.position.x), abs(m.pose.pose.position.y)) <= 1e6
    q = m.pose.pose.orientation
    assert abs(math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) - 1.0) <= 0.01
    assert not odom_frame or m.header.frame_id == odom_frame
    assert not base_frame or not m.child_frame_id or m.child_frame_id == base_frame


@pytest.mark.slow
@examples(150)
@given(m=odometry(), p=typed_params(ControllerParams, CONTROLLER_SPEC),
       T=st.floats(min_value=1e-4, max_value=0.25))
def test_accepted_odometry_gives_finite_commands(m, p, T):
    """What the node does with a message the check accepts: the law, then the command."""
    m.header.frame_id, m.child_frame_id = "odom", "base_link"
    if odometry_fault(m, "odom", "base_link") is not None:
        return
    pos, q = m.pose.pose.position, m.pose.pose.orientation
    out = Stabilizer(p).compute(pos.x, pos.y, yaw_from_quaternion(q.x, q.y, q.z, q.w), T)
    assert math.isfinite(out.v_x) and math.isfinite(out.omega), (out.v_x, out.omega)
