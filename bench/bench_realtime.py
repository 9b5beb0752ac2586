"""Real-time runs through the ROS nodes: does the shipped real-time config keep up, and how far
can the odometry rate go?

1. ``ssmr_demo --realtime`` (``config/minitracker.yaml``: 50 Hz odometry, dynamic plant at
   2 kHz, 20 s, recorded): overruns of the simulator's periods, odometry answered by a
   command, the bag's first odometry message and its count against what was published,
   and whether the run settled (the report of the bag). Baseline in the same run: the
   same with ``config/paper_gamma8.yaml`` (2 kHz odometry, 10 s), what ``--realtime`` ran
   before.
2. Unrecorded 5 s real-time runs of the paper's Gamma = 8 config at several odometry rates:
   the fraction of periods that overran (late by more than a period) and of odometry
   answered; ``ssmr_sim`` warns at start above ``REALTIME_MAX_RATE``.

    .venv/bin/python bench/bench_realtime.py [--rates 100 250 500 1000 2000] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SUMMARY = re.compile(r"(\d+) odometry, (\d+) commands, \d+ lock-step timeouts, (\d+) overruns")


def _sim_summary(log: Path) -> dict:
    m = SUMMARY.search(log.read_text())
    if not m:
        raise RuntimeError(f"no summary line in {log}")
    odom, cmds, over = map(int, m.groups())
    return {"odometry": odom, "commands": cmds, "overruns": over,
            "overrun_fraction": over / max(odom - 1, 1),
            "answered_fraction": min(cmds / max(odom - 1, 1), 1.0)}


def recorded(config: str, duration: float, out: Path) -> dict:
    from rosbags.highlevel import AnyReader

    from ssmr_launch.demo import run_demo
    from ssmr_study.metrics import converged

    t0 = time.monotonic()
    rep = run_demo(ROOT / "config" / config, out, lockstep=False, duration=duration)
    res = {"config": config, "duration_s": duration, "wall_s": time.monotonic() - t0,
           **_sim_summary(out / "sim.log")}
    with AnyReader([out / "bag"]) as r:
        conns = [c for c in r.connections if c.topic == "/odom"]
        stamps = [r.deserialize(raw, c.msgtype).header.stamp
                  for c, _, raw in r.messages(connections=conns)]
    res["bag_odometry"] = len(stamps)
    res["bag_first_stamp_s"] = stamps[0].sec + 1e-9 * stamps[0].nanosec if stamps else None
    res["bag_complete"] = len(stamps) == res["odometry"] and res["bag_first_stamp_s"] == 0.0
    m = rep["metrics"]
    res["converged"] = bool(converged(m, rep["epsilon"][0]))
    res["settle_time_s"] = m.get("settle_time")
    return res


def unrecorded(rate: float, seconds: float, out: Path) -> dict:
    from ssmr_launch.demo import run_demo

    out.mkdir(parents=True, exist_ok=True)
    run_demo(ROOT / "config" / "paper_gamma8.yaml", out, lockstep=False, duration=seconds,
             record=False, extra=["-p", f"odom_rate:={rate}"])
    return {"rate_hz": rate, **_sim_summary(out / "sim.log")}


def headlines(data: dict) -> list[tuple[str, str, str]]:
    """The summary rows of this benchmark's JSON: [figure, value, baseline or target]
    (bench/run_all.py prints them)."""
    rows: list[tuple[str, str, str]] = []
    for key, label in (("shipped", "minitracker.yaml 50 Hz"),
                       ("baseline_paper_2khz", "paper_gamma8.yaml 2 kHz")):
        r = data[key]
        rows.append((f"real time {label}: overruns / answered",
                     f"{100 * r['overrun_fraction']:.1f} % / {100 * r['answered_fraction']:.1f} %",
                     f"bag {r['bag_odometry']} of {r['odometry']} odometry from stamp"
                     f" {r['bag_first_stamp_s']:g} s; converged {r['converged']}"))
    for r in data["sweep"]:
        rows.append((f"real time at {r['rate_hz']:g} Hz: overruns / answered",
                     f"{100 * r['overrun_fraction']:.1f} % / {100 * r['answered_fraction']:.1f} %",
                     f"warning above {data['realtime_max_rate_warning_hz']:g} Hz"))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", type=float, nargs="+", default=[100, 250, 500, 1000, 2000])
    ap.add_argument("--seconds", type=float, default=5.0, help="per rate of the sweep")
    ap.add_argument("--domain", type=int, default=130)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    os.environ.update(ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    from ssmr_sim.sim_node import REALTIME_MAX_RATE
    from ssmr_study.metrics import fmt

    res = {"loadavg_start": os.getloadavg(), "realtime_max_rate_warning_hz": REALTIME_MAX_RATE}
    with tempfile.TemporaryDirectory() as tmp:
        res["shipped"] = recorded("minitracker.yaml", 20.0, Path(tmp) / "mt")
        res["baseline_paper_2khz"] = recorded("paper_gamma8.yaml", 10.0, Path(tmp) / "g8")
        res["sweep"] = [unrecorded(r, args.seconds, Path(tmp) / f"r{r:g}") for r in args.rates]
    res["loadavg_end"] = os.getloadavg()
    s, b = res["shipped"], res["baseline_paper_2khz"]
    res["ratios"] = {"overrun_fraction_shipped_to_paper":
                     s["overrun_fraction"] / b["overrun_fraction"] if b["overrun_fraction"]
                     else None,
                     "answered_fraction_shipped_to_paper":
                     s["answered_fraction"] / b["answered_fraction"]}
    print(f"{'run':32} {'odometry':>9} {'answered':>9} {'overruns':>9} {'bag':>13}"
          f" {'first stamp':>11} {'converged':>9} {'settled (s)':>11}")
    for name, r in (("minitracker.yaml 50 Hz, 20 s", s), ("paper_gamma8.yaml 2 kHz, 10 s", b)):
        print(f"{name:32} {r['odometry']:9d} {100 * r['answered_fraction']:8.1f}%"
              f" {r['overruns']:9d} {r['bag_odometry']:6d} of {r['odometry']:<5d}"
              f" {r['bag_first_stamp_s']:11.3f} {str(r['converged']):>9}"
              f" {fmt(r['settle_time_s']):>11}")
    print("ratio shipped / paper 2 kHz: overrun fraction "
          + (f"{res['ratios']['overrun_fraction_shipped_to_paper']:.3f}"
             if res["ratios"]["overrun_fraction_shipped_to_paper"] is not None else "-")
          + f", answered fraction {res['ratios']['answered_fraction_shipped_to_paper']:.2f}")
    print(f"\nreal time, paper_gamma8.yaml, {args.seconds:g} s per rate (the simulator warns"
          f" above {REALTIME_MAX_RATE:g} Hz):")
    print(f"{'rate (Hz)':>9} {'overrun':>8} {'answered':>9}")
    for r in res["sweep"]:
        print(f"{r['rate_hz']:9g} {100 * r['overrun_fraction']:7.2f}%"
              f" {100 * r['answered_fraction']:8.1f}%")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        res["headlines"] = headlines(res)
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
