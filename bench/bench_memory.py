#!/usr/bin/env python3
"""Memory of the node processes during a lock-step run, against a bare rclpy node.

Peak RSS (``VmHWM``) and RSS (``VmRSS``) of each process, read from /proc/<pid>/status
every 20 ms while it lives:

1. baseline: ``ssmr_sim`` in lock-step driven by the bare rclpy echo node
   (``bench/baseline_nodes.py echo``: answers each Odometry with a Twist, no control law);
2. ours: the same ``ssmr_sim`` run with ``ssmr_controller`` (and ``ssmr_record`` recording
   the run's topics to MCAP, when ssmr_bag/recorder.py exists), the 2 kHz Gamma = 8 run of
   config/paper_gamma8.yaml for ``--duration`` sim s;
3. longer run (``--long-duration`` sim s, 0 = skip): ssmr_sim + ssmr_controller, RSS when
   stepping starts and at the end, and the growth per 10 000 exchanges.

An observer node in this process counts the odometry (progress, and when stepping starts).
Every process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of its own
scenario, in 200-230.

    .venv/bin/python bench/bench_memory.py [--duration 10] [--long-duration 20] [--json FILE]

bench/soak.py does the long runs (minutes); this one only asks whether RSS grows at all.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
from ssmr_common.procs import start_process, stop_group  # noqa: E402

CONFIG = str(ROOT / "config" / "paper_gamma8.yaml")
PY = sys.executable
DOMAINS = range(200, 231)


def status_kb(pid: int) -> dict[str, int]:
    """VmRSS and VmHWM (kB) of a live process; {} once it is gone."""
    out = {}
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(("VmRSS:", "VmHWM:")):
                out[line[:5]] = int(line.split()[1])
    except (OSError, ValueError):
        return {}
    return out


class Sampler:
    """Reads VmRSS/VmHWM of named processes every ``period`` s in a thread."""

    def __init__(self, period: float = 0.02, series_period: float = 0.5) -> None:
        self.procs: dict[str, int] = {}
        self.last: dict[str, dict[str, int]] = {}
        self.max_rss: dict[str, int] = {}
        self.max_hwm: dict[str, int] = {}
        self.series: dict[str, list[tuple[float, int, int]]] = {}  # (t, odom seen, rss)
        self.period = period
        self.series_period = series_period
        self.progress = lambda: 0
        self.t0 = time.monotonic()
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def add(self, name: str, pid: int) -> None:
        self.procs[name] = pid
        self.series[name] = []

    def _run(self) -> None:
        next_series = 0.0
        while not self._stop:
            now = time.monotonic() - self.t0
            take = now >= next_series
            if take:
                next_series = now + self.series_period
            for name, pid in list(self.procs.items()):
                s = status_kb(pid)
                if not s:
                    continue
                self.note(name, s)
                if take:
                    self.series[name].append((now, self.progress(), s["VmRSS"]))
            time.sleep(self.period)

    def snapshot(self, name: str) -> dict[str, int]:
        """Read now (the process is alive) and return the last values."""
        s = status_kb(self.procs[name])
        if s:
            self.note(name, s)
        return dict(self.last.get(name, {}))

    def note(self, name: str, s: dict[str, int]) -> None:
        self.last[name] = s
        self.max_rss[name] = max(self.max_rss.get(name, 0), s["VmRSS"])
        self.max_hwm[name] = max(self.max_hwm.get(name, 0), s["VmHWM"])

    def close(self) -> None:
        self._stop = True
        self._thread.join(2.0)


class Observer:
    """Counts odometry messages (raw, no deserialisation) in this process."""

    def __init__(self, domain: int) -> None:
        os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        import rclpy
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("bench_memory_observer", context=self.ctx)
        self.count = 0

        def on_odom(_):
            self.count += 1

        self.node.create_subscription(
            Odometry, "odom", on_odom, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
            raw=True)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._run = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._run:
            self.ex.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        import rclpy

        self._run = False
        self._thread.join(2.0)
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def _env(domain: int) -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
                PYTHONUNBUFFERED="1")


def _start(args: list[str], env: dict, log: Path) -> subprocess.Popen:
    return start_process([PY, *args], env, log, cwd=ROOT)


def _stop(p: subprocess.Popen) -> int:
    return stop_group(p, timeout=15.0)


def _wait(cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.1)
    return False


def run_scenario(name: str, peers: dict[str, list[str]], duration: float, domain: int,
                 tmp: Path, series: bool = False) -> dict:
    """``peers`` (name -> argv) first, then ssmr_sim in lock-step for ``duration`` sim s."""
    env = _env(domain)
    obs = Observer(domain)
    sampler = Sampler()
    sampler.progress = lambda: obs.count
    procs: dict[str, subprocess.Popen] = {}
    res: dict = {"scenario": name, "domain": domain, "duration_sim_s": duration}
    try:
        for pname, argv in peers.items():
            procs[pname] = _start(argv, env, tmp / f"{name}_{pname}.log")
            sampler.add(pname, procs[pname].pid)
        # Every peer up and in the graph before the run (the recorder subscribes to cmd_vel
        # once the controller's publisher shows up).
        def ready():
            n = obs.node
            ok = n.count_publishers("cmd_vel") >= 1
            if "ssmr_record" in peers:
                ok = ok and n.count_subscribers("cmd_vel") >= 1
            return ok

        if not _wait(ready, 60.0):
            raise RuntimeError(f"{name}: peers not in the graph within 60 s: see {tmp}")
        time.sleep(1.0)  # settle: the idle figures
        idle = {p: sampler.snapshot(p) for p in peers}
        subs = 1 + len(peers)  # the observer and every peer subscribe to odom
        sim_args = ["-m", "ssmr_sim.sim_node", "--ros-args", "--params-file", CONFIG, "-p",
                    "lockstep:=true", "-p", f"duration:={duration}", "-p",
                    f"wait_subscribers:={subs}"]
        t0 = time.monotonic()
        sim = _start(sim_args, env, tmp / f"{name}_sim.log")
        procs["ssmr_sim"] = sim
        sampler.add("ssmr_sim", sim.pid)
        # The sim exits at the end of the run; read it as late as possible before that.
        while sim.poll() is None:
            s = status_kb(sim.pid)
            if s:
                sampler.note("ssmr_sim", s)
            time.sleep(0.02)
        wall = time.monotonic() - t0
        if sim.returncode != 0:
            raise RuntimeError(f"{name}: ssmr_sim exited with {sim.returncode}: see {tmp}")
        time.sleep(0.3)
        end = {p: sampler.snapshot(p) for p in peers}
        end["ssmr_sim"] = sampler.last["ssmr_sim"]
        res["wall_s"] = wall
        res["odometry_seen"] = obs.count
        res["processes"] = {}
        for p in [*peers, "ssmr_sim"]:
            e = end.get(p, {})
            res["processes"][p] = {
                "idle_rss_kb": idle.get(p, {}).get("VmRSS"),
                "peak_rss_kb": sampler.max_hwm.get(p), "end_rss_kb": e.get("VmRSS"),
                "max_sampled_rss_kb": sampler.max_rss.get(p)}
            if series:
                res["processes"][p]["series"] = sampler.series.get(p, [])
    finally:
        sampler.close()
        codes = {p: _stop(pr) for p, pr in reversed(list(procs.items()))}
        obs.close()
    res["exit_codes"] = codes
    return res


def growth(series: list[tuple[float, int, int]]) -> dict | None:
    """RSS when stepping starts (first sample with odometry seen), at the end, per 10k steps."""
    live = [s for s in series if s[1] > 0]
    if len(live) < 2:
        return None
    first, last = live[0], live[-1]
    mid = live[len(live) // 2]
    steps = last[1] - first[1]

    def rate(a, b):
        return (b[2] - a[2]) * 1e4 / (b[1] - a[1]) if b[1] > a[1] else None

    # The second half tells a steady growth from the warm-up of the first steps.
    return {"start_rss_kb": first[2], "mid_rss_kb": mid[2], "end_rss_kb": last[2],
            "steps": steps, "kb_per_10k_steps": rate(first, last),
            "kb_per_10k_steps_second_half": rate(mid, last)}


def headlines(data: dict) -> list[tuple[str, str, str]]:
    """The summary rows of this benchmark's JSON: [figure, value, baseline or target]
    (bench/run_all.py prints them)."""
    rows: list[tuple[str, str, str]] = []
    for scen in ("baseline", "ours") if "baseline" in data else ():
        for p, e in data[scen]["processes"].items():
            rows.append((f"peak RSS {p} ({scen}) (MB)", f"{e['peak_rss_kb'] / 1024:.1f}",
                         f"{data['ratios_to_bare_echo_peak'][f'{scen}:{p}']:.2f}x bare echo"))
    for p, e in (data.get("long") or {}).get("processes", {}).items():
        g = e.get("growth")
        if g:
            half = g.get("kb_per_10k_steps_second_half")
            rows.append((f"RSS growth {p}, longer run (kB / 10k steps)",
                         f"{g['kb_per_10k_steps']:+.0f}",
                         f"{g['start_rss_kb'] / 1024:.1f} -> {g['end_rss_kb'] / 1024:.1f} MB"
                         + (f"; second half {half:+.0f}" if half is not None else "")))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0,
                    help="sim s of the baseline and full runs, 0 = skip them (10)")
    ap.add_argument("--long-duration", type=float, default=20.0,
                    help="sim s of the longer run, 0 = skip (20)")
    ap.add_argument("--json", type=Path, metavar="FILE")
    args = ap.parse_args(argv)
    res: dict = {"command": " ".join(["bench/bench_memory.py",
                                      *(argv if argv is not None else sys.argv[1:])]),
                 "machine": {"cores": os.cpu_count(), "python": platform.python_version(),
                             "loadavg_at_start": list(os.getloadavg())}}
    base = DOMAINS[os.getpid() % (len(DOMAINS) - 3)]
    record = (ROOT / "ssmr_bag" / "recorder.py").exists()
    ctrl = ["-m", "ssmr_control.controller_node", "--ros-args", "--params-file", CONFIG,
            "-p", "lockstep:=true"]  # lock-step runs: cmd_vel keeps every command
    with tempfile.TemporaryDirectory(prefix="bench_memory_") as tmpd:
        tmp = Path(tmpd)
        if args.duration > 0:
            res["baseline"] = run_scenario(
                "baseline", {"bare_echo": [str(ROOT / "bench" / "baseline_nodes.py"), "echo"]},
                args.duration, base, tmp)
            peers = {"ssmr_controller": ctrl}
            if record:
                peers["ssmr_record"] = ["-m", "ssmr_bag.recorder", "-o", str(tmp / "bag")]
            res["ours"] = run_scenario("ours", peers, args.duration, base + 1, tmp)
        if args.long_duration > 0:
            r = run_scenario("long", {"ssmr_controller": ctrl}, args.long_duration, base + 2, tmp,
                             series=True)
            for e in r["processes"].values():
                e["growth"] = growth(e.pop("series"))
            res["long"] = r
    res["machine"]["loadavg_at_end"] = list(os.getloadavg())
    if "baseline" in res:
        bare = res["baseline"]["processes"]["bare_echo"]["peak_rss_kb"]
        res["ratios_to_bare_echo_peak"] = {
            f"{scen}:{p}": e["peak_rss_kb"] / bare
            for scen in ("baseline", "ours") for p, e in res[scen]["processes"].items()
            if e["peak_rss_kb"]}
    show(res)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        res["headlines"] = headlines(res)
        args.json.write_text(json.dumps(res, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def show(res: dict) -> None:
    print(f"lock-step runs of config/paper_gamma8.yaml at 2 kHz, {os.cpu_count()} cores; RSS in MB")
    if "baseline" in res:
        bare = res["baseline"]["processes"]["bare_echo"]["peak_rss_kb"]
        print(f"{'scenario':10}{'process':17}{'idle':>8}{'peak':>8}{'end':>8}{'x bare echo':>13}")
    for scen in ("baseline", "ours") if "baseline" in res else ():
        r = res[scen]
        for p, e in r["processes"].items():
            idle = f"{e['idle_rss_kb'] / 1024:8.1f}" if e["idle_rss_kb"] else f"{'-':>8}"
            print(f"{scen:10}{p:17}{idle}{e['peak_rss_kb'] / 1024:8.1f}"
                  f"{e['end_rss_kb'] / 1024:8.1f}{e['peak_rss_kb'] / bare:13.2f}")
        print(f"{'':10}({r['duration_sim_s']:g} sim s, {r['odometry_seen']} odometry seen, "
              f"{r['wall_s']:.1f} wall s)")
    if "long" in res:
        r = res["long"]
        print(f"longer run, {r['duration_sim_s']:g} sim s ({r['odometry_seen']} odometry, "
              f"{r['wall_s']:.1f} wall s): RSS when stepping starts -> half way -> end")
        for p, e in r["processes"].items():
            g = e["growth"]
            if g:
                half = g["kb_per_10k_steps_second_half"]
                print(f"  {p:17}{g['start_rss_kb'] / 1024:8.1f} -> {g['mid_rss_kb'] / 1024:6.1f} -> "
                      f"{g['end_rss_kb'] / 1024:6.1f} MB over {g['steps']} steps "
                      f"({g['kb_per_10k_steps']:+.1f} kB per 10k steps, second half "
                      f"{half if half is None else f'{half:+.1f}'}), peak "
                      f"{e['peak_rss_kb'] / 1024:.1f} MB")


if __name__ == "__main__":
    sys.exit(main())
