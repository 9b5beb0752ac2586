"""The oldest command a slow driver acts on, in real time: cmd_vel QoS before and after.

``ssmr_controller`` answers odometry at 50 Hz (wall-clock stamps, minitracker.yaml) and
three drivers, each its own process, take its ``cmd_vel``:

* ``sim_before``: the simulator's old subscription (reliable, depth 1);
* ``sim_now``: its subscription now (depth 1, lifespan two periods: ``ros_qos.cmd_vel_sub``);
* ``depth10``: a typical driver's reader (reliable, depth 10, no lifespan).

Each stalls 0.5 s every 2 s, in one of two ways: ``callback`` (its callback is busy;
its DDS threads go on receiving) or ``sigstop`` (the whole process is stopped, as a driver
that hangs or loses its link, then resumes). Each notes the age of every command it acts
on (now minus the command's DDS source time stamp). The publisher is the controller with
the old real-time QoS (reliable, depth 10 000, what ``lockstep:=true`` keeps) and the new
one (depth 1): the baseline is the old QoS, measured in the same run.

    .venv/bin/python bench/bench_cmd_qos.py [--seconds 10] [--json bench/results/cmd_qos.json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = str(ROOT / "config" / "minitracker.yaml")
RATE = 50.0
STALL, EVERY = 0.5, 2.0  # s
DRIVERS = {"sim_before": (1, None), "sim_now": (1, "auto"), "depth10": (10, None)}
PUBLISHERS = {"old (depth 10000)": ["-p", "lockstep:=true"], "new (depth 1)": []}


def driver_main(args) -> int:
    """One driver process: take cmd_vel, note ages, stall in the callback if asked."""
    import rclpy
    from geometry_msgs.msg import Twist

    from ssmr_ros import qos as ros_qos

    rclpy.init()
    node = rclpy.create_node(f"driver_{args.driver}")
    depth, life = DRIVERS[args.driver]
    qos = ros_qos._reliable(depth) if life is None else ros_qos.cmd_vel_sub(
        ros_qos.cmd_max_age(RATE))
    ages: list[float] = []
    state = {"next_stall": None}

    def on_cmd(_msg, info) -> None:
        now = time.time_ns()
        ages.append(1e-9 * (now - info["source_timestamp"]))
        if args.stall == "callback":
            t = time.monotonic()
            if state["next_stall"] is None:
                state["next_stall"] = t + EVERY
            elif t >= state["next_stall"]:
                time.sleep(STALL)
                state["next_stall"] = time.monotonic() + EVERY

    node.create_subscription(Twist, "cmd_vel", on_cmd, qos)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__("now", True))
    try:
        while not stop["now"]:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        Path(args.out).write_text(json.dumps(ages))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _odometry_source(seconds: float, stopper) -> dict:
    """Publish odometry at RATE for ``seconds`` (wall stamps); call ``stopper(t)`` each tick."""
    import rclpy
    from nav_msgs.msg import Odometry

    from ssmr_ros import qos as ros_qos

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("odom_source", context=ctx)
    pub = node.create_publisher(Odometry, "odom", ros_qos.odom_pub(False))
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
    msg.pose.pose.position.y = 1.0
    msg.pose.pose.orientation.w = 1.0
    # wait until the controller has matched us
    end = time.monotonic() + 60
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        time.sleep(0.05)
    t0 = time.monotonic()
    k = 0
    while True:
        t = time.monotonic() - t0
        if t >= seconds:
            break
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
        stopper(t)
        k += 1
        time.sleep(max(0.0, t0 + k / RATE - time.monotonic()))
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    return {"published": k}


def one_run(publisher: str, stall: str, seconds: float, domain: int, tmp: Path) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    procs = {}
    ctrl = subprocess.Popen([sys.executable, "-m", "ssmr_control.controller_node", "--ros-args",
                             "--params-file", CONFIG, "-p", "odom_timeout:=5.0",
                             *PUBLISHERS[publisher]], env=env, cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    for name in DRIVERS:
        procs[name] = subprocess.Popen(
            [sys.executable, __file__, "--driver", name, "--stall", stall, "--out",
             str(tmp / f"{name}.json")], env=env, cwd=ROOT, start_new_session=True)
    time.sleep(3.0)  # the drivers match the controller's cmd_vel
    state = {"next": EVERY, "stopped_until": None}

    def stopper(t: float) -> None:
        if stall != "sigstop":
            return
        if state["stopped_until"] is not None and t >= state["stopped_until"]:
            for p in procs.values():
                os.kill(p.pid, signal.SIGCONT)
            state["stopped_until"] = None
            state["next"] = t + EVERY
        elif state["stopped_until"] is None and t >= state["next"]:
            for p in procs.values():
                os.kill(p.pid, signal.SIGSTOP)
            state["stopped_until"] = t + STALL

    try:
        src = _odometry_source(seconds, stopper)
    finally:
        for p in procs.values():
            os.kill(p.pid, signal.SIGCONT)
        time.sleep(0.5)
        for p in [*procs.values(), ctrl]:
            os.killpg(p.pid, signal.SIGINT)
        for p in [*procs.values(), ctrl]:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
    out = {"published_odometry": src["published"]}
    for name in DRIVERS:
        ages = sorted(json.loads((tmp / f"{name}.json").read_text()))
        out[name] = {"taken": len(ages),
                     "oldest_ms": 1e3 * ages[-1] if ages else None,
                     "p50_ms": 1e3 * ages[len(ages) // 2] if ages else None,
                     "p99_ms": 1e3 * ages[int(0.99 * (len(ages) - 1))] if ages else None,
                     "older_than_2_periods": sum(a > 2.0 / RATE for a in ages)}
    return out


def headlines(data: dict) -> list[tuple[str, str, str]]:
    """The summary rows of this benchmark's JSON: [figure, value, baseline or target]
    (bench/run_all.py prints them)."""
    rows: list[tuple[str, str, str]] = []
    for stall, v in data["simulator_before_to_now"].items():
        rows.append((f"oldest command the simulator acts on, {stall} stall (ms)",
                     f"{v['now_ms']:.1f}", f"before: {v['before_ms']:.1f} ms"
                     f" ({v['ratio']:.2f}x); lifespan {data['sim_now_lifespan_ms']:g} ms"))
    for key, r in data["runs"].items():
        rows.append((f"oldest command a depth-10 driver acts on, {key} (ms)",
                     f"{r['depth10']['oldest_ms']:.1f}", "the reader's depth decides"))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--domain", type=int, default=120, help="first ROS_DOMAIN_ID (uses 4)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--driver", help=argparse.SUPPRESS)
    ap.add_argument("--stall", default="callback", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.driver:
        return driver_main(args)
    from ssmr_ros import qos as ros_qos

    res = {"rate_hz": RATE, "stall_s": STALL, "every_s": EVERY, "seconds": args.seconds,
           "sim_now_lifespan_ms": 1e3 * ros_qos.cmd_max_age(RATE), "loadavg": os.getloadavg(),
           "runs": {}}
    k = 0
    with tempfile.TemporaryDirectory() as tmp:
        for stall in ("callback", "sigstop"):
            for pub in PUBLISHERS:
                d = Path(tmp) / f"{stall}_{k}"
                d.mkdir()
                res["runs"][f"{stall} / {pub}"] = one_run(pub, stall, args.seconds,
                                                          args.domain + k, d)
                k += 1
    print(f"oldest command acted on (ms) by a driver stalled {STALL:g} s every {EVERY:g} s,"
          f" odometry {RATE:g} Hz (two periods = {2e3 / RATE:g} ms); p50 in brackets:")
    print(f"{'stall':9} {'publisher':18} " + " ".join(f"{n:>18}" for n in DRIVERS))
    for key, r in res["runs"].items():
        stall, pub = key.split(" / ")
        print(f"{stall:9} {pub:18} " + " ".join(
            f"{r[n]['oldest_ms']:9.1f} [{r[n]['p50_ms']:5.1f}]" for n in DRIVERS))
    ratios = {}
    for stall in ("callback", "sigstop"):
        old, new = (res["runs"][f"{stall} / {p}"] for p in PUBLISHERS)
        for n in DRIVERS:
            ratios[f"{stall}/{n}"] = new[n]["oldest_ms"] / old[n]["oldest_ms"]
    res["ratio_new_to_old_publisher"] = ratios
    base = {s: res["runs"][f"{s} / old (depth 10000)"]["sim_before"]["oldest_ms"]
            for s in ("callback", "sigstop")}
    now = {s: res["runs"][f"{s} / new (depth 1)"]["sim_now"]["oldest_ms"]
           for s in ("callback", "sigstop")}
    res["simulator_before_to_now"] = {s: {"before_ms": base[s], "now_ms": now[s],
                                          "ratio": now[s] / base[s]} for s in base}
    print("ratios new / old publisher QoS (oldest): " + ", ".join(
        f"{k} {v:.2f}" for k, v in ratios.items()))
    print("simulator, old QoS on both sides -> new on both: " + ", ".join(
        f"{s} {v['before_ms']:.1f} -> {v['now_ms']:.1f} ms ({v['ratio']:.2f}x)"
        for s, v in res["simulator_before_to_now"].items()))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        res["headlines"] = headlines(res)
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
