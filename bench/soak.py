"""Soak: a long lock-step run through both nodes; rate drift, memory growth, message loss.

    .venv/bin/python bench/soak.py [--minutes 10] [--rate 1000] [--json FILE]

Runs ``ssmr_sim`` (lock-step, ``odom_rate = step_rate = --rate``) and ``ssmr_controller``
with the Gamma = 8 paper config for ``--minutes`` simulated minutes. Every 5 s it samples
the RSS of both processes and the simulator's progress (odometry received by an observer
node); at the end it compares what each node published with what the other received.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = str(ROOT / "config" / "paper_gamma8.yaml")


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def headlines(data: dict) -> list[tuple[str, str, str]]:
    """The summary rows of this benchmark's JSON: [figure, value, baseline or target]
    (bench/run_all.py prints them)."""
    rows: list[tuple[str, str, str]] = []
    rows.append(("soak steps/s, first -> last tenth",
                 f"{data['steps_per_s_first_tenth'] or 0:.0f} -> "
                 f"{data['steps_per_s_last_tenth'] or 0:.0f}",
                 f"{data['sim_seconds']:g} sim s at {data['rate_hz']:g} Hz"))
    s, e = data.get("rss_kb_start") or {}, data.get("rss_kb_end") or {}
    for p in s:
        rows.append((f"soak RSS {p} (MB)", f"{s[p] / 1024:.1f} -> {e[p] / 1024:.1f}", ""))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    env = dict(os.environ, ROS_DOMAIN_ID=str(193 + os.getpid() % 6), PYTHONPATH=str(ROOT),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    os.environ.update(ROS_DOMAIN_ID=env["ROS_DOMAIN_ID"],
                      ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    obs = rclpy.create_node("soak_observer")
    count = [0]
    obs.create_subscription(Odometry, "odom", lambda m: count.__setitem__(0, count[0] + 1),
                            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    ex = SingleThreadedExecutor()
    ex.add_node(obs)
    running = [True]

    def spin_loop():
        while running[0]:
            ex.spin_once(timeout_sec=0.1)

    spin = threading.Thread(target=spin_loop, daemon=True)
    spin.start()
    duration = args.minutes * 60.0
    ctrl = subprocess.Popen([sys.executable, "-m", "ssmr_control.controller_node", "--ros-args",
                             "--params-file", CONFIG, "-p", "lockstep:=true"], env=env, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    sim = subprocess.Popen([sys.executable, "-m", "ssmr_sim.sim_node", "--ros-args",
                            "--params-file", CONFIG, "-p", "lockstep:=true", "-p",
                            f"duration:={duration}", "-p", f"odom_rate:={args.rate}", "-p",
                            f"step_rate:={args.rate}", "-p", "wait_subscribers:=2"],
                           env=env, cwd=ROOT, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, start_new_session=True)
    samples = []
    t0 = time.monotonic()
    while sim.poll() is None:
        time.sleep(5.0)
        if sim.poll() is not None:
            break
        samples.append({"wall": time.monotonic() - t0, "odom_seen": count[0],
                        "rss_sim_kb": rss_kb(sim.pid), "rss_ctrl_kb": rss_kb(ctrl.pid)})
        s = samples[-1]
        print(f"{s['wall']:7.1f} s  odom {s['odom_seen']:8d}  RSS sim {s['rss_sim_kb']} kB"
              f"  controller {s['rss_ctrl_kb']} kB", flush=True)
    sim_out = sim.communicate()[0]
    os.killpg(ctrl.pid, signal.SIGINT)
    ctrl_out = ctrl.communicate(timeout=30)[0]
    running[0] = False
    spin.join(2.0)
    obs.destroy_node()
    rclpy.shutdown()
    m = re.search(r"(\d+) odometry, (\d+) commands, (\d+) lock-step timeouts", sim_out)
    c = re.search(r"ssmr_controller: (\d+) samples", ctrl_out)
    published, commands, timeouts = (int(x) for x in m.groups())
    received = int(c.group(1))
    live = [s for s in samples if s["odom_seen"] > 0]
    rates = [(b["odom_seen"] - a["odom_seen"]) / (b["wall"] - a["wall"])
             for a, b in zip(live, live[1:])]
    k = max(1, len(rates) // 10)
    res = {
        "sim_seconds": duration, "rate_hz": args.rate, "wall_s": time.monotonic() - t0,
        "odometry_published": published, "odometry_received_by_controller": received,
        "commands_received_by_sim": commands, "lockstep_timeouts": timeouts,
        "steps_per_s_first_tenth": sum(rates[:k]) / k if rates else None,
        "steps_per_s_last_tenth": sum(rates[-k:]) / k if rates else None,
        "rss_kb_start": {"sim": live[0]["rss_sim_kb"], "controller": live[0]["rss_ctrl_kb"]}
        if live else None,
        "rss_kb_end": {"sim": live[-1]["rss_sim_kb"], "controller": live[-1]["rss_ctrl_kb"]}
        if live else None,
    }
    print(json.dumps(res, indent=2))
    if args.json:
        res["headlines"] = headlines(res)
        args.json.write_text(json.dumps({**res, "samples": samples}, indent=2) + "\n")
    # Every odometry reached the controller; every one but the last (published as the run
    # ends) was answered.
    ok = published == received and commands == published - 1 and timeouts == 0
    print("no message lost" if ok else "MESSAGES LOST or lock-step timeouts")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
