"""ROS loop benchmarks: our nodes against bare rclpy baselines measured in the same run.

1. Real time (1.0x): achieved odometry and command rates, and odometry -> command latency
   (p50/p90/p99) through ``ssmr_controller``, against a bare echo node driven by the same
   simulator. Both answer with a TwistStamped carrying the odometry's stamp; the simulator
   notes when it published each odometry and when its answer came (one clock, one
   process: no third observer whose own lag would enter the figure).
2. Lock-step: simulated seconds per wall second of the 2 kHz Gamma = 8 run through both
   nodes, against a bare rclpy ping-pong of Odometry -> Twist in lock-step.

    .venv/bin/python bench/bench_ros_loop.py [--rate 1000] [--seconds 10] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
from ssmr_common.procs import start_process, stop_group  # noqa: E402

CONFIG = str(ROOT / "config" / "paper_gamma8.yaml")
PY = sys.executable


def _env(domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    return env


def _start(args: list[str], env: dict, log: Path) -> subprocess.Popen:
    return start_process([PY, *args], env, log, cwd=ROOT)


def _stop(p: subprocess.Popen) -> None:
    stop_group(p, timeout=10.0)


def realtime(answerer: list[str], rate: float, seconds: float, domain: int, tmp: Path) -> dict:
    """Simulator in real time (stamped) + an answerer; the simulator times each answer."""
    import re

    env = _env(domain)
    ans = _start(answerer, env, tmp / "answerer.log")
    time.sleep(2.0)  # the answerer is up before the first odometry
    sim = _start(["-m", "ssmr_sim.sim_node", "--ros-args", "--params-file", CONFIG, "-p",
                  "stamped:=true", "-p", f"odom_rate:={rate}", "-p", f"step_rate:={rate}",
                  "-p", "cmd_timeout:=1000.0", "-p", f"duration:={seconds + 2.0}"],
                 env, tmp / "sim.log")
    try:
        sim.wait(timeout=seconds + 60)
    finally:
        _stop(sim)
        _stop(ans)
    text = (tmp / "sim.log").read_text()
    m = re.search(r"(\d+) odometry, (\d+) commands.*?, ([0-9.]+) wall s; odom->cmd latency over"
                  r" (\d+): p50 ([0-9.]+) ms, p90 ([0-9.]+) ms, p99 ([0-9.]+) ms", text)
    if not m:
        raise RuntimeError("no summary in the simulator's log:\n" + text[-2000:])
    odom, cmds, wall, n = int(m[1]), int(m[2]), float(m[3]), int(m[4])
    return {
        "odom_rate": odom / wall, "cmd_rate": cmds / wall, "answered_fraction": n / odom,
        "latency_ms_p50": float(m[5]), "latency_ms_p90": float(m[6]),
        "latency_ms_p99": float(m[7]),
    }


def lockstep_ours(domain: int, tmp: Path, duration: float = 10.0) -> dict:
    env = _env(domain)
    ctrl = _start(["-m", "ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG,
                   "-p", "lockstep:=true"], env, tmp / "ctrl.log")
    try:
        t0 = time.perf_counter()
        sim = subprocess.run([PY, "-m", "ssmr_sim.sim_node", "--ros-args", "--params-file",
                              CONFIG, "-p", "lockstep:=true", "-p", f"duration:={duration}"],
                             env=env, cwd=ROOT, capture_output=True, text=True, timeout=600)
        wall = time.perf_counter() - t0
    finally:
        _stop(ctrl)
    # The simulator reports its own stepping rate (discovery and start-up excluded).
    import re

    m = re.search(r"([0-9.]+) steps per wall s", sim.stdout + sim.stderr)
    if not m:
        raise RuntimeError("no stepping rate in the simulator's output:\n" + sim.stderr[-2000:])
    rate = float(m.group(1))
    stepping = duration * 2000 / rate
    steps = duration * 2000
    return {"sim_seconds_per_wall_second": duration / stepping,
            "exchanges_per_s": steps / stepping, "wall_including_startup": wall}


def lockstep_bare(domain: int, tmp: Path, count: int = 20000) -> dict:
    env = _env(domain)
    echo = _start([str(ROOT / "bench" / "baseline_nodes.py"), "echo"], env, tmp / "echo.log")
    try:
        r = subprocess.run([PY, str(ROOT / "bench" / "baseline_nodes.py"), "ping", "--count",
                            str(count)], env=env, cwd=ROOT, capture_output=True, text=True,
                           timeout=600)
    finally:
        _stop(echo)
    rate = float(r.stdout.strip().split(":")[-1].split()[0])
    return {"exchanges_per_s": rate}


def headlines(data: dict) -> list[tuple[str, str, str]]:
    """The summary rows of this benchmark's JSON: [figure, value, baseline or target]
    (bench/run_all.py prints them)."""
    rows: list[tuple[str, str, str]] = []
    rt = data.get("realtime", {})
    if rt:
        o, b = rt["ssmr_controller"], rt["bare_echo"]
        rows.append((f"odom -> cmd latency p50 at {rt['rate_hz']:g} Hz (ms)",
                     f"{o['latency_ms_p50']:.3f}",
                     f"bare echo {b['latency_ms_p50']:.3f} ms: {rt['p50_ratio']:.2f}x "
                     "(target <= 1.2)"))
        rows.append(("odom -> cmd latency p99 (ms)", f"{o['latency_ms_p99']:.3f}",
                     f"bare echo {b['latency_ms_p99']:.3f} ms"))
    ls = data.get("lockstep", {})
    if ls:
        rows.append(("lock-step exchanges/s, ssmr nodes",
                     f"{ls['ssmr_nodes']['exchanges_per_s']:.0f}",
                     f"bare ping-pong {ls['bare_pingpong']['exchanges_per_s']:.0f}: "
                     f"{ls['ratio']:.2f}x (target <= 1.5)"))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="odometry rate, real time (Hz)")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--skip-lockstep", action="store_true")
    args = ap.parse_args()
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench_ros_{os.getpid()}"
    tmp.mkdir(parents=True, exist_ok=True)
    base = 150 + os.getpid() % 40
    res = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                       "platform": platform.platform()}}
    bare = realtime([str(ROOT / "bench" / "baseline_nodes.py"), "echo", "--stamped"],
                    args.rate, args.seconds, base, tmp)
    ours = realtime(["-m", "ssmr_control.controller_node", "--ros-args", "--params-file",
                     CONFIG, "-p", "stamped:=true"], args.rate, args.seconds, base + 1, tmp)
    res["realtime"] = {"rate_hz": args.rate, "bare_echo": bare, "ssmr_controller": ours,
                       "p50_ratio": ours["latency_ms_p50"] / bare["latency_ms_p50"]}
    print(f"real time at {args.rate:g} Hz for {args.seconds:g} s (odom -> cmd_vel latency):")
    print(f"{'':18}{'odom/s':>9}{'cmd/s':>9}{'answered':>10}{'p50 ms':>9}{'p90 ms':>9}"
          f"{'p99 ms':>9}")
    for name, r in (("bare rclpy echo", bare), ("ssmr_controller", ours)):
        print(f"{name:18}{r['odom_rate']:9.1f}{r['cmd_rate']:9.1f}{r['answered_fraction']:10.4f}"
              f"{r['latency_ms_p50']:9.3f}{r['latency_ms_p90']:9.3f}{r['latency_ms_p99']:9.3f}")
    print(f"p50 ratio ours / bare: {res['realtime']['p50_ratio']:.2f} (target <= 1.2)")
    if not args.skip_lockstep:
        b = lockstep_bare(base + 2, tmp)
        o = lockstep_ours(base + 3, tmp)
        res["lockstep"] = {"bare_pingpong": b, "ssmr_nodes": o,
                           "ratio": b["exchanges_per_s"] / o["exchanges_per_s"]}
        print("lock-step, 2 kHz Gamma = 8 run, 10 sim s:")
        print(f"  bare rclpy ping-pong: {b['exchanges_per_s']:8.1f} exchanges/s")
        print(f"  ssmr_sim + controller: {o['exchanges_per_s']:8.1f} exchanges/s ="
              f" {o['sim_seconds_per_wall_second']:.3f} sim s per wall s")
        print(f"  ratio bare / ours: {res['lockstep']['ratio']:.2f} (target <= 1.5)")
    if args.json:
        res["headlines"] = headlines(res)
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
