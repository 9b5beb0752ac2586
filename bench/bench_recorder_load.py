#!/usr/bin/env python3
"""Does the recorder keep every message of a lock-step run on a busy machine?

    .venv/bin/python bench/bench_recorder_load.py [--runs 30] [--parallel 2] [--busy 2]
        [--qos-depth N] [--json bench/results/recorder_load.json]

``--parallel`` streams side by side, each on its own ROS domain, each running ``--runs``
times the lock-step demo of ``config/paper_gamma8.yaml`` (``ssmr_launch.demo.run_demo``:
recorder, controller and simulator, 2 s at 2 kHz), beside ``--busy`` ``yes > /dev/null``
loops (ended by their PIDs). Each bag is checked: every ``/clock`` tick 0..4000 once, and
every command of ``controller_state`` also on ``cmd_vel``; the counts of every topic. A run
"lost" messages if any is missing. ``--qos-depth`` is passed to ``ssmr_record`` (default: its
own). Measured on 2 cores (e86ddea, `bench/results/recorder_load_depth*.json`): the default
(10 000) 0 of 60 runs lost messages; `--qos-depth 1000` 1 of 40 (126 `/clock` ticks mid-run).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from bench_core import lock_domain, machine  # noqa: E402

CONFIG = ROOT / "config" / "paper_gamma8.yaml"
TICKS = 4001  # 2 s at 2 kHz, ticks 0..4000


def _ranges(xs: list[int]) -> list[list[int]]:
    out: list[list[int]] = []
    for x in xs:
        if out and x == out[-1][1] + 1:
            out[-1][1] = x
        else:
            out.append([x, x])
    return out


def check_bag(bag: Path) -> dict:
    """Counts per topic, the /clock ticks missing (ranges), the commands missing."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts: dict[str, int] = {}
    ticks, cmds, state = [], set(), []
    with open(next(bag.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/clock":
                ticks.append(round((msg.clock.sec * 10**9 + msg.clock.nanosec) / 500_000))
            elif channel.topic == "/cmd_vel":
                cmds.add((msg.linear.x, msg.angular.z))
            elif channel.topic == "/controller_state":
                state.append((msg.data[0], msg.data[1]))
    missing_ticks = sorted(set(range(TICKS)) - set(ticks))
    missing_cmds = sum(1 for c in state if c not in cmds)
    return {"counts": counts, "clock_missing": _ranges(missing_ticks),
            "clock_duplicates": len(ticks) - len(set(ticks)),
            "cmd_vel_missing": missing_cmds,
            "lost": bool(missing_ticks) or missing_cmds > 0 or len(ticks) != len(set(ticks))
            or counts.get("/odom") != TICKS or counts.get("/controller_state") != TICKS}


def worker(runs: int, record_args: list[str]) -> int:
    """One stream: its own domain, ``runs`` demo runs, a JSON line each."""
    from ssmr_launch.demo import run_demo

    os.environ["ROS_DOMAIN_ID"] = str(lock_domain(range(180, 200)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    with tempfile.TemporaryDirectory(prefix="recorder_load_") as tmp:
        for i in range(runs):
            out = Path(tmp) / f"run{i}"
            run_demo(CONFIG, out, lockstep=True, duration=2.0, record_args=record_args)
            print(json.dumps({"run": i, **check_bag(out / "bag")}), flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30, help="runs per stream (30)")
    ap.add_argument("--parallel", type=int, default=2, help="streams side by side (2)")
    ap.add_argument("--busy", type=int, default=2, help="busy loops beside them (2)")
    ap.add_argument("--qos-depth", type=int, default=None, help="ssmr_record --qos-depth")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    record_args = [] if args.qos_depth is None else ["--qos-depth", str(args.qos_depth)]
    if args.worker:
        return worker(args.runs, record_args)
    busy = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(args.busy)]
    t0 = time.monotonic()
    try:
        cmd = [sys.executable, __file__, "--worker", "--runs", str(args.runs), *(
            [] if args.qos_depth is None else ["--qos-depth", str(args.qos_depth)])]
        streams = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
                   for _ in range(args.parallel)]
        results = []
        for p in streams:
            out, _ = p.communicate()
            if p.returncode != 0:
                raise RuntimeError(f"a stream failed with exit code {p.returncode}")
            results += [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    finally:
        for p in busy:
            p.kill()
            p.wait()
    lost = [r for r in results if r["lost"]]
    depth = args.qos_depth if args.qos_depth is not None else "default"
    print(f"recorder --qos-depth {depth}: {len(lost)} of {len(results)} runs lost messages"
          f" ({args.parallel} streams, {args.busy} busy loops, {time.monotonic() - t0:.0f} s)")
    for r in lost:
        print(f"  run {r['run']}: counts {r['counts']}, /clock missing {r['clock_missing'][:6]},"
              f" cmd_vel missing {r['cmd_vel_missing']}")
    if args.json:
        args.json.write_text(json.dumps({
            "command": " ".join(sys.argv), "machine": machine(), "qos_depth": depth,
            "runs": len(results), "lost": len(lost), "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
