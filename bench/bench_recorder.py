#!/usr/bin/env python3
"""Benchmark of ssmr_record: 1 kHz Odometry + 1 kHz Twist for --duration s, published by another
process (ssmr_bag.synthetic); published vs recorded counts per topic, loss, recorder CPU.

    .venv/bin/python bench/bench_recorder.py --duration 60 --json runs/bench_recorder.json

--baseline also runs, in the same run, a bare rclpy subscriber process (raw, same QoS, counting
in its callback) beside the recorder. --search RATE... then records at each rate for
--search-duration s and reports the highest rate per topic recorded with no loss (with
--baseline, also the highest the bare subscriber received with no loss, in the same runs),
and the rate the publisher really reached (it is one Python process too).
Every process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and its own ROS_DOMAIN_ID.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
TOPICS = {"odom": "/odom", "cmd": "/cmd_vel"}

BASELINE = r"""
import signal, sys, json, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from nav_msgs.msg import Odometry
from geometry_msgs.msg import Twist
stop = []
signal.signal(signal.SIGINT, lambda *a: stop.append(1))
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
node = rclpy.create_node("bench_baseline")
counts = {"/odom": 0, "/cmd_vel": 0}
qos = QoSProfile(depth=int(sys.argv[1]), reliability=ReliabilityPolicy.RELIABLE)
def counter(topic):
    def cb(data):
        counts[topic] += 1
    return cb
for t, typ in (("/odom", Odometry), ("/cmd_vel", Twist)):
    node.create_subscription(typ, t, counter(t), qos, raw=True)
ex = rclpy.executors.SingleThreadedExecutor()
ex.add_node(node)
while not stop:
    ex.spin_once(timeout_sec=0.05)
print(json.dumps(counts), flush=True)
"""


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a live process (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def latencies(bag: Path) -> dict[str, dict[str, float]]:
    """Receive time - publish time (ms) per topic: how far behind the recorder ran."""
    import numpy as np
    from mcap.reader import make_reader

    lag: dict[str, list[int]] = {}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            lag.setdefault(channel.topic, []).append(message.log_time - message.publish_time)
    out = {}
    for topic, v in lag.items():
        a = np.array(v) * 1e-6
        out[topic] = {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
                      "max": float(a.max())}
    return out


def env_for_run() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(random.Random(os.getpid() + time.time_ns()).randint(100, 149))
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def run_once(rate: float, duration: float, executor: str, baseline: bool, depth: int,
             workdir: Path) -> dict:
    env = env_for_run()
    out = workdir / f"bag_{int(rate)}_{executor}_{time.monotonic_ns()}"
    procs: list[subprocess.Popen] = []

    def popen(args):
        p = subprocess.Popen(args, env=env, cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        procs.append(p)
        return p

    try:
        rec = popen([sys.executable, "-m", "ssmr_bag.recorder", "-o", str(out), "--topics",
                     "odom", "cmd_vel", "--executor", executor, "--qos-depth", str(depth)])
        base = popen([sys.executable, "-c", BASELINE, str(depth)]) if baseline else None
        count = int(round(rate * duration))
        pub = popen([sys.executable, "-m", "ssmr_bag.synthetic", "--kinds", "odom,cmd",
                     "--rate", str(rate), "--count", str(count), "--depth", str(depth),
                     "--subscribers", "2" if baseline else "1", "--wait", "60",
                     "--linger", "2"])
        # CPU of the recorder while it records: sampled at the start and end of publishing
        pub_out, pub_err = pub.communicate(timeout=duration * 3 + 120)
        if pub.returncode != 0:
            raise RuntimeError(f"publisher failed: {pub_err[-1000:]}")
        published = json.loads(pub_out.strip().splitlines()[-1])
        rec_cpu = cpu_seconds(rec.pid)
        base_cpu = cpu_seconds(base.pid) if base else None
        rec.send_signal(signal.SIGINT)
        rec_out, rec_err = rec.communicate(timeout=60)
        base_counts = None
        if base:
            base.send_signal(signal.SIGINT)
            b_out, _ = base.communicate(timeout=30)
            base_counts = json.loads(b_out.strip().splitlines()[-1])
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.communicate(timeout=10)
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    latency = latencies(out) if executor == "single" else {}
    recorded = {t["topic_metadata"]["name"]: t["message_count"]
                for t in meta["topics_with_message_count"]}
    res = {"rate_hz": rate, "duration_s": duration, "executor": executor, "qos_depth": depth,
           "recorder_exit": rec.returncode, "publish_elapsed_s": published["elapsed"],
           "bag_bytes": sum(f.stat().st_size for f in out.iterdir()),
           "recorder_cpu_s": rec_cpu, "topics": {}}
    for kind, topic in TOPICS.items():
        n = published["counts"][kind]
        r = recorded.get(topic, 0)
        entry = {"published": n, "recorded": r, "lost": n - r,
                 "loss_percent": 100.0 * (n - r) / n if n else 0.0}
        if topic in latency:
            entry["latency_ms"] = latency[topic]
        if base_counts is not None:
            entry["baseline_received"] = base_counts[topic]
            entry["baseline_lost"] = n - base_counts[topic]
        res["topics"][topic] = entry
    if base_cpu is not None:
        res["baseline_cpu_s"] = base_cpu
    res["summary_line"] = next((x for x in rec_out.splitlines() if x.startswith("ssmr_record:")),
                               "")
    if rec.returncode != 0:
        res["recorder_stderr"] = rec_err[-2000:]
    return res


def show(res: dict) -> None:
    print(f"rate {res['rate_hz']:g} Hz x {res['duration_s']:g} s, executor {res['executor']}, "
          f"publisher took {res['publish_elapsed_s']:.2f} s, recorder CPU "
          f"{res['recorder_cpu_s']:.1f} s, bag {res['bag_bytes'] / 1e6:.1f} MB, exit "
          f"{res['recorder_exit']}")
    for topic, e in res["topics"].items():
        line = (f"  {topic:9s} published {e['published']:7d}  recorded {e['recorded']:7d}  "
                f"lost {e['lost']:5d} ({e['loss_percent']:.3f} %)")
        if "latency_ms" in e:
            lat = e["latency_ms"]
            line += (f"  latency ms median {lat['median']:.2f} p99 {lat['p99']:.1f} "
                     f"max {lat['max']:.0f}")
        if "baseline_received" in e:
            line += f"  | bare subscriber received {e['baseline_received']:7d}"
        print(line, flush=True)


def headlines(data: dict) -> list[tuple[str, str, str]]:
    """The summary rows of this benchmark's JSON: [figure, value, baseline or target]
    (bench/run_all.py prints them)."""
    rows: list[tuple[str, str, str]] = []
    m = data["main"]
    for topic, e in m["topics"].items():
        extra = (f"; bare subscriber received {e['baseline_received']}"
                 if "baseline_received" in e else "")
        rows.append((f"recorder {topic} at {m['rate_hz']:g} Hz, lost", f"{e['lost']}",
                     f"of {e['published']} published{extra}"))
    rows.append(("recorder CPU (s)", f"{m['recorder_cpu_s']:.1f}",
                 f"bare subscriber {m['baseline_cpu_s']:.1f} s" if "baseline_cpu_s" in m
                 else f"{m['duration_s']:g} s of publishing"))
    best = data.get("highest_lossless_rate_hz")
    if best:
        tried = ", ".join(f"{r['rate_hz']:g} (reached {r['published_rate_hz']:.0f})"
                          for r in data["search"])
        bare = best.get("bare_subscriber", {}).get("/odom")
        rows.append(("recorder, highest lossless odom rate (Hz)",
                     f"{best['ssmr_record']['/odom'] or 0:g}",
                     (f"bare subscriber {bare or 0:g} Hz; " if "bare_subscriber" in best
                      else "") + f"tried {tried} Hz, Odometry + Twist each"))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds of publishing (60)")
    ap.add_argument("--rate", type=float, default=1000.0, help="Hz per topic (1000)")
    ap.add_argument("--executor", choices=("events", "single"), default="events",
                    help="the recorder's --executor (events)")
    ap.add_argument("--qos-depth", type=int, default=1000)
    ap.add_argument("--baseline", action="store_true",
                    help="also a bare rclpy subscriber, in the same run")
    ap.add_argument("--search", type=float, nargs="*", metavar="RATE",
                    help="then record at these rates (Hz per topic) to find the highest lossless")
    ap.add_argument("--search-duration", type=float, default=10.0)
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the results as JSON")
    ap.add_argument("--keep", type=Path, metavar="DIR", help="keep the bags in DIR")
    args = ap.parse_args(argv)
    results: dict = {"command": " ".join([Path(sys.argv[0]).name, *(argv or sys.argv[1:])]),
                     "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory(prefix="bench_recorder_") as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        main_run = run_once(args.rate, args.duration, args.executor, args.baseline,
                            args.qos_depth, work)
        show(main_run)
        results["main"] = main_run
        if args.search:
            results["search"] = []
            # who -> topic -> highest rate with no loss at it and at every lower rate tried
            best: dict[str, dict[str, float | None]] = {
                who: dict.fromkeys(TOPICS.values())
                for who in (("ssmr_record", "bare_subscriber") if args.baseline
                            else ("ssmr_record",))}
            failed: set[tuple[str, str]] = set()
            for rate in sorted(args.search):
                r = run_once(rate, args.search_duration, args.executor, args.baseline,
                             args.qos_depth, work)
                r["published_rate_hz"] = (r["topics"]["/odom"]["published"]
                                          / max(r["publish_elapsed_s"], 1e-9))
                show(r)
                print(f"  publisher reached {r['published_rate_hz']:.0f} Hz per topic",
                      flush=True)
                results["search"].append(r)
                for topic, e in r["topics"].items():
                    lost = {"ssmr_record": e["lost"], "bare_subscriber": e.get("baseline_lost")}
                    for who in best:
                        if lost[who] == 0 and (who, topic) not in failed:
                            best[who][topic] = rate
                        elif lost[who]:
                            failed.add((who, topic))
            results["highest_lossless_rate_hz"] = best
            print("highest rate with no loss at it and at every lower rate tried (Hz per topic):"
                  f" {best}")
    ok = all(e["lost"] == 0 for e in main_run["topics"].values()) and main_run[
        "recorder_exit"] == 0
    results["zero_loss"] = ok
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        results["headlines"] = headlines(results)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
