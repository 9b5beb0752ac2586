#!/usr/bin/env python3
"""Real-time soak: the nodes at a real robot's rate, goals changing, the whole run recorded.

    .venv/bin/python bench/soak_realtime.py [--minutes 30] [--goal-period 20] [--goal-radius 1]
        [--out runs/soak_realtime] [--json bench/results/soak_realtime_30min.json]

``config/minitracker.yaml`` (the dynamic plant behind its wheel loop, 50 Hz odometry with
noise, 20 ms command delay, v_max 0.3 m/s), in real time: ``ssmr_record`` (``--executor
single``, so the bag keeps each message's DDS sequence number), ``ssmr_controller`` and
``ssmr_sim`` for ``--minutes``, three processes. This process is the operator: every
``--goal-period`` s it sends, on ``goal_pose``, a new goal drawn uniformly in the disc of
``--goal-radius`` around the robot's pose (odometry), heading uniform. It samples the RSS of
the three processes every ``--rss-period`` s. At the end, from the bag and the logs:

1. **Goals**: each goal reached within the tolerances before the next one, judged on the
   ground truth (the simulator's ``ground_truth`` topic, recorded): position and heading
   error inside from some time on until the next goal (the settle time is reported). The
   tolerances are the controller's: with its goal hold on, 1 cm and 0.01 rad on the ground
   truth (see :func:`goal_tolerances`), else
   the paper's ultimate bounds, ``|theta~| <= epsilon1`` and the position bound (46) of
   ``ControllerParams.position_bound()``.
2. **Completeness**: for every topic, messages recorded (the bag) = messages published (the
   nodes' own counts, printed when they end; the goals counted here); the recorder's own
   summary agrees with the bag; and each topic's sequence numbers run 1..N without a gap.
3. **Memory**: RSS of each node over time, least-squares slopes per hour after the first
   minute and over the second half of the run; flat if the second half's is below
   ``--rss-slope-max`` MB/h (before that, the DDS readers' history pools of the recorder,
   ``--qos-depth`` samples per topic, are still filling: bounded, measured to level off). The
   recorder also grows by design: the MCAP writer keeps each chunk's index for the summary
   it writes at the end (a chunk per ``--flush-interval``, 1 s); its slope is judged after
   subtracting that, the index bytes per chunk measured in this run
   (:func:`index_bytes_per_chunk`).
4. **Warnings**: no WARN or ERROR line in the nodes' logs during the run (from the first
   odometry to the last), and no traceback. Those after the last odometry are listed apart:
   the controller's "no odometry" once the simulator has ended is what it must say.

Exit code 0 if all four hold. ROS_DOMAIN_ID: the first free one of 140-179 (a lock file).
What the run leaves (the bag, the logs, ``run.json``) stays in ``--out``; ``--analyze DIR``
judges such a run again without running it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import psutil

ROOT = Path(__file__).resolve().parents[1]

from bench_core import lock_domain, machine  # noqa: E402

from ssmr_common.angles import wrap, yaw_from_quaternion  # noqa: E402
from ssmr_common.procs import start_module, stop_group  # noqa: E402
from ssmr_common.yaml_params import load_node_params  # noqa: E402
from ssmr_control.params import ControllerParams  # noqa: E402

CONFIG = ROOT / "config" / "minitracker.yaml"
TOPICS = ("odom", "ground_truth", "cmd_vel", "goal_pose", "controller_state", "/clock",
          "/diagnostics")
NODES = ("ssmr_sim", "ssmr_controller", "ssmr_record")


#: With the goal hold on, a goal is reached within these on the ground truth (issue 10's
#: "ends within 1 cm and 0.01 rad": the hold's own tolerance is judged on noisy odometry).
HELD_POSITION, HELD_HEADING = 0.01, 0.01


def goal_tolerances(values: dict) -> tuple[float, float, str]:
    """(position m, heading rad, where from) that a goal must be reached within.

    With the controller's goal hold on (``goal_tolerance``): 1 cm and 0.01 rad on the ground
    truth. Without it: the paper's ultimate bounds, epsilon1 (45) and the position bound (46).
    """
    ctrl = ControllerParams.from_dict(values, strict=False)
    if ctrl.holds:
        xy, yaw = ctrl.goal_tolerance
        return HELD_POSITION, HELD_HEADING, (
            f"the goal hold (goal_tolerance [{xy:g}, {yaw:g}] on the odometry): 1 cm and"
            " 0.01 rad on the ground truth")
    return (float(ctrl.position_bound()), float(ctrl.epsilon[0]),
            "position: position_bound() (46), heading: epsilon[0] (45)")


class Operator:
    """The soak's own ROS node: sends the goals, follows the odometry."""

    def __init__(self) -> None:
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self._rclpy = rclpy
        self._PoseStamped = PoseStamped
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, args=[])
        self.node = rclpy.create_node("soak_operator", context=self.ctx)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.goal_pub = self.node.create_publisher(PoseStamped, "goal_pose", reliable)
        self.pose: tuple[float, float, float] | None = None
        self.first_odom_wall: float | None = None
        self.last_odom_wall: float | None = None
        self.odom_seen = 0
        self.goals_sent = 0
        self.node.create_subscription(Odometry, "odom", self._on_odom, reliable)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running and self.ctx.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_odom(self, m) -> None:
        self.last_odom_wall = time.time()
        if self.first_odom_wall is None:
            self.first_odom_wall = self.last_odom_wall
        q = m.pose.pose.orientation
        self.pose = (m.pose.pose.position.x, m.pose.pose.position.y,
                     yaw_from_quaternion(q.x, q.y, q.z, q.w))
        self.odom_seen += 1

    def send_goal(self, x: float, y: float, yaw: float) -> None:
        g = self._PoseStamped()
        g.header.frame_id = "odom"
        g.header.stamp = self.node.get_clock().now().to_msg()
        g.pose.position.x, g.pose.position.y = x, y
        g.pose.orientation.z, g.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        self.goal_pub.publish(g)
        self.goals_sent += 1

    def wait(self, cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            time.sleep(0.05)
        return cond()

    def close(self) -> None:
        from rclpy.duration import Duration

        self.goal_pub.wait_for_all_acked(Duration(seconds=5.0))
        self._running = False
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.ctx)


def start(module: str, args: list[str], env: dict, log: Path) -> subprocess.Popen:
    return start_module(module, args, env, log, cwd=ROOT)


def stop(proc: subprocess.Popen, timeout: float = 60.0) -> int:
    return stop_group(proc, timeout=timeout)


# -- the run ---------------------------------------------------------------------------------

def run(args, out: Path, env: dict) -> dict:
    """Start everything, send the goals, sample RSS; return what the analysis needs."""
    logs = {n: out / f"{n}.log" for n in NODES}
    ros = ["--ros-args", "--params-file", str(args.config)]
    duration = args.minutes * 60.0
    procs: dict[str, subprocess.Popen] = {}
    op = None
    rss: dict[str, list[tuple[float, float]]] = {n: [] for n in NODES}
    goals: list[dict] = []
    rng = random.Random(args.seed)
    try:
        procs["ssmr_record"] = start("ssmr_bag.recorder", [
            "-o", str(out / "bag"), "--executor", "single", "--topics", *TOPICS], env,
            logs["ssmr_record"])
        op = Operator()
        procs["ssmr_controller"] = start("ssmr_control.controller_node", ros, env,
                                         logs["ssmr_controller"])
        # The recorder subscribes to a topic once it has a publisher: the controller's and
        # ours before the simulator starts (the simulator waits for odom's three readers).
        n = op.node
        if not op.wait(lambda: all(n.count_subscribers(t) >= 1 for t in
                                   ("cmd_vel", "controller_state", "/diagnostics"))
                       and op.goal_pub.get_subscription_count() >= 2, 60.0):
            raise RuntimeError("the recorder and the controller did not subscribe within 60 s")
        procs["ssmr_sim"] = start("ssmr_sim.sim_node", [
            *ros, "-p", f"duration:={duration}", "-p", "wait_subscribers:=3"], env,
            logs["ssmr_sim"])
        if not op.wait(lambda: op.pose is not None, 90.0):
            raise RuntimeError("no odometry within 90 s: see the simulator's log")
        t0 = time.monotonic()
        wall0 = op.first_odom_wall
        n_goals = max(1, int(duration // args.goal_period))
        next_goal, next_rss, next_print = t0, t0, t0 + 60.0
        ps = {name: psutil.Process(p.pid) for name, p in procs.items()}
        while procs["ssmr_sim"].poll() is None:
            now = time.monotonic()
            if len(goals) < n_goals and now >= next_goal:
                x, y, _ = op.pose
                r = args.goal_radius * math.sqrt(rng.random())
                a = rng.uniform(-math.pi, math.pi)
                goal = (x + r * math.cos(a), y + r * math.sin(a), rng.uniform(-math.pi, math.pi))
                op.send_goal(*goal)
                goals.append({"sent_wall": time.time(), "goal": goal, "distance": r})
                next_goal += args.goal_period
            if now >= next_rss:
                for name, p in ps.items():
                    try:
                        rss[name].append((now - t0, p.memory_info().rss / 1e6))
                    except psutil.Error:
                        pass
                next_rss += args.rss_period
            if now >= next_print:
                print(f"{(now - t0) / 60:5.1f} min: {len(goals)} goals, {op.odom_seen} odometry"
                      f" seen, RSS " + ", ".join(f"{k} {v[-1][1]:.1f} MB" for k, v in rss.items()
                                                if v), flush=True)
                next_print += 60.0
            time.sleep(0.02)
        wall = time.monotonic() - t0
    finally:
        codes = {}
        # The simulator ends by itself (duration); then the controller (its last stop and
        # counts), then the recorder (it finalizes the bag), our node last.
        for name in ("ssmr_sim", "ssmr_controller"):
            if name in procs:
                codes[name] = stop(procs[name])
        if op is not None:
            op.close()
        if "ssmr_record" in procs:
            codes["ssmr_record"] = stop(procs["ssmr_record"])
    return {"codes": codes, "rss": rss, "goals": goals, "wall_s": wall, "wall0": wall0,
            "wall1": op.last_odom_wall, "goals_sent": op.goals_sent, "logs": logs}


# -- the analysis ----------------------------------------------------------------------------

def published_counts(logs: dict[str, Path], goals_sent: int) -> dict[str, int]:
    sim = logs["ssmr_sim"].read_text(errors="replace")
    ctrl = logs["ssmr_controller"].read_text(errors="replace")
    m = re.search(r"(\d+) odometry, \d+ commands.*?published (\d+) ground_truth, (\d+) /clock",
                  sim)
    c = re.search(r"published (\d+) cmd_vel, (\d+) controller_state, (\d+) /diagnostics", ctrl)
    if not m or not c:
        raise RuntimeError("a node printed no counts: see its log in " + str(logs["ssmr_sim"].parent))
    return {"/odom": int(m[1]), "/ground_truth": int(m[2]), "/clock": int(m[3]),
            "/cmd_vel": int(c[1]), "/controller_state": int(c[2]), "/diagnostics": int(c[3]),
            "/goal_pose": goals_sent}


def read_bag(bag: Path):
    """Per topic: count, sequence numbers; the goals and the ground truth (log time s)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts: dict[str, int] = {}
    seqs: dict[str, list[int]] = {}
    goals, truth = [], []
    with open(next(bag.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        chunks = len(reader.get_summary().chunk_indexes)
        for _schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=True):
            t = channel.topic
            counts[t] = counts.get(t, 0) + 1
            seqs.setdefault(t, []).append(message.sequence)
            if t == "/goal_pose":
                q = decoded.pose.orientation
                goals.append((message.log_time * 1e-9, decoded.pose.position.x,
                              decoded.pose.position.y, yaw_from_quaternion(q.x, q.y, q.z, q.w)))
            elif t == "/ground_truth":
                p, q = decoded.pose.pose.position, decoded.pose.pose.orientation
                truth.append((message.log_time * 1e-9, p.x, p.y,
                              yaw_from_quaternion(q.x, q.y, q.z, q.w)))
    return counts, seqs, goals, np.array(truth).reshape(-1, 4), chunks


def recorder_counts(log: Path) -> dict[str, int]:
    text = log.read_text(errors="replace")
    m = re.search(r"ssmr_record: .*? messages in [0-9.]+ s: (.*)", text)
    if not m:
        return {}
    out = {}
    for part in m[1].split(", "):
        name, _, n = part.rpartition(" ")
        out[name] = int(n)
    return out


def judge_goals(goals, truth: np.ndarray, pos_tol: float, head_tol: float,
                period: float) -> list[dict]:
    """Per goal: settled (inside both tolerances from some time on until the next goal, or
    for the last one, ``period`` s after it)."""
    rows = []
    for k, (t_k, gx, gy, gth) in enumerate(goals):
        t_end = goals[k + 1][0] if k + 1 < len(goals) else t_k + period
        w = truth[(truth[:, 0] >= t_k) & (truth[:, 0] < t_end)]
        if len(w) == 0:
            rows.append({"goal": k, "reached": False, "settle_s": None, "samples": 0})
            continue
        pos = np.hypot(w[:, 1] - gx, w[:, 2] - gy)
        head = np.abs([wrap(th - gth) for th in w[:, 3]])
        inside = (pos <= pos_tol) & (head <= head_tol)
        outside = np.nonzero(~inside)[0]
        first_in = 0 if len(outside) == 0 else outside[-1] + 1
        reached = bool(inside[-1])
        rows.append({
            "goal": k, "reached": reached,
            "settle_s": float(w[first_in, 0] - t_k) if reached else None,
            "final_position_error": float(pos[-1]), "final_heading_error": float(head[-1]),
            "window_s": float(min(t_end, w[-1, 0]) - t_k),
            "samples": int(len(w)), "distance": float(np.hypot(w[0, 1] - gx, w[0, 2] - gy)),
        })
    return rows


def index_bytes_per_chunk(chunks: int = 500) -> float:
    """Python memory the bag writer keeps per chunk until it closes (the chunk index of the
    MCAP summary), measured with tracemalloc on chunks like the recorder's."""
    import tempfile
    import tracemalloc

    from ssmr_bag.mcapfile import BagWriter

    with tempfile.TemporaryDirectory() as tmp:
        w = BagWriter(Path(tmp) / "b")
        topics = [w.add_topic(t if t.startswith("/") else "/" + t, "std_msgs/msg/String")
                  for t in TOPICS]
        data = b"x" * 300
        for k in range(50):  # past the first allocations
            for t in topics:
                w.write(t, k, data)
            w.flush()
        tracemalloc.start()
        before = tracemalloc.take_snapshot()
        for k in range(chunks):
            for j in range(50):
                for t in topics:
                    w.write(t, 10**9 + k * 10**6 + j, data)
            w.flush()
        after = tracemalloc.take_snapshot()
        tracemalloc.stop()
        w.close()
    return sum(d.size_diff for d in after.compare_to(before, "filename")) / chunks


def _slope(a: np.ndarray, t_from: float) -> float | None:
    late = a[a[:, 0] >= t_from]
    return float(np.polyfit(late[:, 0] / 3600.0, late[:, 1], 1)[0]) if len(late) >= 3 else None


def rss_slopes(rss: dict, warmup: float, half: float, slope_max: float,
               expected: dict) -> dict:
    """Per node: RSS figures, slopes (MB/h) after ``warmup`` and after ``half`` s, and
    whether the latter is flat once the ``expected`` growth (MB/h, by design) is taken off."""
    out = {}
    for name, samples in rss.items():
        a = np.array(samples).reshape(-1, 2)
        slope, late = _slope(a, warmup), _slope(a, half)
        by_design = expected.get(name, 0.0)
        out[name] = {"samples": len(a), "start_mb": float(a[0, 1]) if len(a) else None,
                     "end_mb": float(a[-1, 1]) if len(a) else None,
                     "max_mb": float(a[:, 1].max()) if len(a) else None,
                     "slope_mb_per_h": slope, "second_half_slope_mb_per_h": late,
                     "expected_mb_per_h": by_design,
                     "flat": late is not None and abs(late - by_design) <= slope_max}
    return out


_LOG_LINE = re.compile(r"^\[(WARN|ERROR|FATAL)\] \[(\d+\.\d+)\] \[([^\]]*)\]: (.*)$")


def warnings_in(logs: dict[str, Path], wall0: float, wall1: float):
    """WARN/ERROR lines (and tracebacks) of the nodes' logs: (during the run, after it)."""
    during, after = [], []
    for name, path in logs.items():
        for line in path.read_text(errors="replace").splitlines():
            m = _LOG_LINE.match(line.strip())
            if "Traceback" in line or (m and wall0 <= float(m[2]) <= wall1 + 0.1):
                during.append(f"{name}: {line.strip()}")
            elif m and float(m[2]) > wall1:
                after.append(f"{name}: {line.strip()}")
    return during, after


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--goal-period", type=float, default=20.0, help="s between goals (20)")
    ap.add_argument("--goal-radius", type=float, default=1.0,
                    help="goals within this distance of the robot (m, 1)")
    ap.add_argument("--rss-period", type=float, default=10.0, help="s between RSS samples")
    ap.add_argument("--rss-slope-max", type=float, default=2.0,
                    help="flat: |RSS slope| below this (MB/h, 2)")
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None,
                    help="run directory (default runs/soak_realtime_<time>); must not exist")
    ap.add_argument("--json", type=Path, default=None,
                    help="default bench/results/soak_realtime_<minutes>min.json")
    ap.add_argument("--analyze", type=Path, metavar="DIR",
                    help="judge the run in DIR (its run.json, bag and logs) without running")
    args = ap.parse_args()
    if args.minutes <= 0 or args.goal_period <= 0:
        ap.error("--minutes and --goal-period must be > 0")
    info = machine()
    if args.analyze:
        out = args.analyze
        saved = json.loads((out / "run.json").read_text())
        r = {**saved, "logs": {k: Path(v) for k, v in saved["logs"].items()}}
        args.minutes, args.goal_period = saved["minutes"], saved["goal_period"]
    else:
        out = args.out or ROOT / "runs" / time.strftime("soak_realtime_%Y%m%d-%H%M%S")
        if out.exists():
            ap.error(f"{out} exists")
        out.mkdir(parents=True)
        domain = lock_domain(range(140, 180))
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=str(ROOT),
                   PYTHONUNBUFFERED="1")
        os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        print(f"soak_realtime: {args.minutes:g} min, goals every {args.goal_period:g} s within"
              f" {args.goal_radius:g} m, {args.config.name}, ROS_DOMAIN_ID {domain}, out {out}",
              flush=True)
        r = run(args, out, env)
        (out / "run.json").write_text(json.dumps(
            {**r, "logs": {k: str(v) for k, v in r["logs"].items()}, "minutes": args.minutes,
             "goal_period": args.goal_period}) + "\n")
    json_path = args.json or ROOT / "bench" / "results" / f"soak_realtime_{args.minutes:g}min.json"

    values = load_node_params([args.config], "ssmr_controller")
    pos_tol, head_tol, tol_src = goal_tolerances(values)
    published = published_counts(r["logs"], r["goals_sent"])
    recorded, seqs, bag_goals, truth, chunks = read_bag(out / "bag")
    rec_summary = recorder_counts(r["logs"]["ssmr_record"])
    topics = []
    for t in sorted(published):
        s = seqs.get(t, [])
        topics.append({"topic": t, "published": published[t], "recorded": recorded.get(t, 0),
                       "recorder_summary": rec_summary.get(t),
                       "sequences_1_to_n": s == list(range(1, len(s) + 1))})
    complete = all(x["published"] == x["recorded"] == x["recorder_summary"]
                   and x["sequences_1_to_n"] for x in topics)
    judged = judge_goals(bag_goals, truth, pos_tol, head_tol, args.goal_period)
    reached = sum(g["reached"] for g in judged)
    settle = [g["settle_s"] for g in judged if g["reached"]]
    warmup = min(60.0, 0.2 * args.minutes * 60.0)
    per_chunk = index_bytes_per_chunk()
    index_mb_per_h = chunks / (r["wall_s"] / 3600.0) * per_chunk / 1e6
    half = 0.5 * args.minutes * 60.0
    memory = rss_slopes(r["rss"], warmup, half, args.rss_slope_max,
                        {"ssmr_record": index_mb_per_h})
    warns, warns_after = warnings_in(r["logs"], r["wall0"], r["wall1"])
    checks = {
        "every goal reached": reached == len(judged) == len(r["goals"]) and len(judged) > 0,
        "bag complete": complete,
        "RSS flat": all(m["flat"] for m in memory.values()),
        "no warning during the run": not warns,
        "exit codes 0": all(c == 0 for c in r["codes"].values()),
    }
    res = {
        "command": "python bench/soak_realtime.py " + " ".join(sys.argv[1:]),
        "machine": info, "loadavg_at_end": list(os.getloadavg()), "minutes": args.minutes,
        "wall_s": r["wall_s"], "config": str(args.config.relative_to(ROOT))
        if args.config.is_relative_to(ROOT) else str(args.config),
        "goal_period_s": args.goal_period, "goal_radius_m": args.goal_radius,
        "seed": args.seed, "out": str(out),
        "tolerances": {"position_m": pos_tol, "heading_rad": head_tol, "from": tol_src},
        "goals": {"sent": len(r["goals"]), "in_bag": len(bag_goals), "reached": reached,
                  "settle_s_median": float(np.median(settle)) if settle else None,
                  "settle_s_max": max(settle) if settle else None,
                  "per_goal": judged},
        "topics": topics, "memory": memory, "rss_samples": r["rss"],
        "bag_chunks": chunks, "index_bytes_per_chunk": per_chunk,
        "warnings": warns, "warnings_after_the_run": warns_after, "exit_codes": r["codes"],
        "checks": checks,
    }
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(res, indent=2) + "\n")

    print(f"\ngoals: {reached} of {len(judged)} reached within {pos_tol:.4g} m / {head_tol:.4g}"
          f" rad ({tol_src}); settle median "
          f"{res['goals']['settle_s_median'] if settle else '-'} s, max "
          f"{res['goals']['settle_s_max'] if settle else '-'} s")
    for g in judged:
        if not g["reached"] and g["samples"]:
            print(f"  goal {g['goal']:3d} ({g['distance']:.2f} m away) not reached: at the end"
                  f" {g['final_position_error']:.4f} m, {g['final_heading_error']:.4f} rad")
    print(f"{'topic':<20} {'published':>10} {'recorded':>10} {'recorder':>10}  seq 1..N")
    for x in topics:
        print(f"{x['topic']:<20} {x['published']:>10} {x['recorded']:>10}"
              f" {x['recorder_summary'] or '-':>10}  {x['sequences_1_to_n']}")
    for name, m in memory.items():
        slope, late = m["slope_mb_per_h"], m["second_half_slope_mb_per_h"]
        print(f"RSS {name:<16} {m['start_mb']:.1f} -> {m['end_mb']:.1f} MB (max {m['max_mb']:.1f}),"
              f" slope {'-' if slope is None else f'{slope:+.2f}'} MB/h after {warmup:.0f} s,"
              f" {'-' if late is None else f'{late:+.2f}'} MB/h over the second half"
              + (f" (the chunk index: {m['expected_mb_per_h']:+.2f} MB/h, {chunks} chunks of"
                 f" {per_chunk:.0f} B)" if m["expected_mb_per_h"] else ""))
    print(f"warnings during the run: {len(warns)}" + "".join(f"\n  {w}" for w in warns[:20]))
    print(f"after the last odometry: {len(warns_after)}"
          + "".join(f"\n  {w}" for w in warns_after[:5]))
    for k, v in checks.items():
        print(f"{'PASS' if v else 'FAIL'}  {k}")
    print(f"wrote {json_path}")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
