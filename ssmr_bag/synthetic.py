"""A synthetic run on the topics of the nodes, at known values and counts (tests, benchmark).

``python -m ssmr_bag.synthetic --rate 1000 --count 5000`` publishes, at each of ``count``
ticks ``k``: Odometry on ``odom`` (pose x = k/1000 m, y = -k/1000 m, heading 0.001 k rad,
twist v_x = k/100, v_y = 0, omega = 1, header stamp = k/rate s), a command on ``cmd_vel``
(v_x = k/100, omega = -k/1000; TwistStamped with ``--stamped``), Float64MultiArray on
``controller_state`` (data = [k, 2k, k/rate]: fields "k,two_k,tau_s"), Clock on ``/clock``
(k/rate s), and DiagnosticArray on ``/diagnostics`` every ``--diag-every`` ticks; PoseStamped
on ``goal_pose`` once at the start (1, 2, heading 0.5). ``--kinds`` picks a subset.
It waits (up to ``--wait`` s) until every publisher has a subscriber, publishes, waits until
every reader has acknowledged every message (at most ``--ack-timeout`` s: a sample the
transport dropped is sent again only after a heartbeat), lingers ``--linger`` s, and prints
the counts (and whether all was acknowledged) as one JSON line.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

KINDS = ("odom", "cmd", "goal", "state", "clock", "diag")
STATE_FIELDS = "k,two_k,tau_s"
GOAL = (1.0, 2.0, 0.5)


def odom_values(k: int, rate: float) -> dict[str, float]:
    """The values of Odometry number ``k`` (what the tests check)."""
    return {"x": k / 1000.0, "y": -k / 1000.0, "theta": 0.001 * k, "v_x": k / 100.0,
            "v_y": 0.0, "omega": 1.0, "t": k / rate}


def cmd_values(k: int) -> dict[str, float]:
    return {"v_x": k / 100.0, "omega": -k / 1000.0}


def _stamp(msg_stamp, t: float) -> None:
    sec = int(math.floor(t))
    msg_stamp.sec = sec
    msg_stamp.nanosec = int(round((t - sec) * 1e9)) % 1_000_000_000


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ssmr_synthetic", description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="ticks per second (1000)")
    ap.add_argument("--count", type=int, default=1000, help="ticks (1000)")
    ap.add_argument("--kinds", default=",".join(KINDS), help="comma-separated subset of " +
                    ",".join(KINDS))
    ap.add_argument("--stamped", action="store_true", help="TwistStamped on cmd_vel")
    ap.add_argument("--diag-every", type=int, default=100)
    ap.add_argument("--depth", type=int, default=1000, help="publisher history depth")
    ap.add_argument("--wait", type=float, default=20.0, help="longest wait for subscribers (s)")
    ap.add_argument("--subscribers", type=int, default=1,
                    help="subscribers each publisher waits for (1)")
    ap.add_argument("--linger", type=float, default=1.0,
                    help="wait after the acknowledgements (s)")
    ap.add_argument("--ack-timeout", type=float, default=30.0,
                    help="longest wait for the readers' acknowledgements (s)")
    ap.add_argument("--go-file", default=None, metavar="PATH",
                    help="publish once PATH exists (within --wait), instead of a second after"
                         " the readers matched: for a reader that can say it has matched us")
    ap.add_argument("--ns", default="", help="namespace of the relative topics")
    args = ap.parse_args(argv)
    kinds = [k for k in args.kinds.split(",") if k]
    if bad := set(kinds) - set(KINDS):
        ap.error(f"unknown kinds {sorted(bad)}")

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from ssmr_ros.qos import wait_acked

    rclpy.init()
    node = rclpy.create_node("ssmr_synthetic", namespace=args.ns or None)
    qos = QoSProfile(depth=args.depth, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pubs = {}
    if "odom" in kinds:
        pubs["odom"] = node.create_publisher(Odometry, "odom", qos)
    if "cmd" in kinds:
        pubs["cmd"] = node.create_publisher(TwistStamped if args.stamped else Twist, "cmd_vel", qos)
    if "goal" in kinds:
        pubs["goal"] = node.create_publisher(PoseStamped, "goal_pose", latched)
    if "state" in kinds:
        pubs["state"] = node.create_publisher(Float64MultiArray, "controller_state", qos)
    if "clock" in kinds:
        pubs["clock"] = node.create_publisher(Clock, "/clock", qos)
    if "diag" in kinds:
        pubs["diag"] = node.create_publisher(DiagnosticArray, "/diagnostics", qos)

    deadline = time.monotonic() + args.wait
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() >= args.subscribers for p in pubs.values()):
            break
        time.sleep(0.02)
    matched = all(p.get_subscription_count() >= args.subscribers for p in pubs.values())
    # Our writers have matched the readers; a reader matches our writer when it has our
    # announcement, which nothing here can observe, and a reader that matches late drops what
    # came before. The reader's side says so through --go-file; else give it a second (a
    # loaded machine took more than the 0.2 s used before, and more than 1 s at a load of 7).
    if args.go_file:
        go = Path(args.go_file)
        while not go.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        matched = matched and go.exists()
    else:
        time.sleep(1.0)

    counts = dict.fromkeys(pubs, 0)
    odom, cmd = Odometry(), (TwistStamped() if args.stamped else Twist())
    odom.header.frame_id, odom.child_frame_id = "odom", "base_link"
    state = Float64MultiArray()
    state.layout.dim = [MultiArrayDimension(label=STATE_FIELDS, size=3, stride=3)]
    if "goal" in pubs:
        g = PoseStamped()
        g.header.frame_id = "odom"
        g.pose.position.x, g.pose.position.y = GOAL[0], GOAL[1]
        g.pose.orientation.z, g.pose.orientation.w = math.sin(GOAL[2] / 2), math.cos(GOAL[2] / 2)
        pubs["goal"].publish(g)
        counts["goal"] += 1
    period = 1.0 / args.rate
    start = time.perf_counter()
    for k in range(args.count):
        ahead = start + k * period - time.perf_counter()
        if ahead > 0:
            time.sleep(ahead)
        t = k / args.rate
        if "odom" in pubs:
            v = odom_values(k, args.rate)
            _stamp(odom.header.stamp, t)
            p = odom.pose.pose
            p.position.x, p.position.y = v["x"], v["y"]
            p.orientation.z, p.orientation.w = math.sin(v["theta"] / 2), math.cos(v["theta"] / 2)
            tw = odom.twist.twist
            tw.linear.x, tw.linear.y, tw.angular.z = v["v_x"], v["v_y"], v["omega"]
            pubs["odom"].publish(odom)
            counts["odom"] += 1
        if "cmd" in pubs:
            c = cmd_values(k)
            tw = cmd.twist if args.stamped else cmd
            if args.stamped:
                _stamp(cmd.header.stamp, t)
            tw.linear.x, tw.angular.z = c["v_x"], c["omega"]
            pubs["cmd"].publish(cmd)
            counts["cmd"] += 1
        if "state" in pubs:
            state.data = [float(k), 2.0 * k, t]
            pubs["state"].publish(state)
            counts["state"] += 1
        if "clock" in pubs:
            clk = Clock()
            _stamp(clk.clock, t)
            pubs["clock"].publish(clk)
            counts["clock"] += 1
        if "diag" in pubs and k % args.diag_every == 0:
            d = DiagnosticArray()
            _stamp(d.header.stamp, t)
            d.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name="ssmr_synthetic",
                                         message=f"tick {k}",
                                         values=[KeyValue(key="k", value=str(k))])]
            pubs["diag"].publish(d)
            counts["diag"] += 1
    elapsed = time.perf_counter() - start
    acked = not wait_acked(list(pubs.values()), args.ack_timeout)
    time.sleep(args.linger)
    print(json.dumps({"counts": counts, "elapsed": elapsed, "matched": matched,
                      "acked": acked}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
