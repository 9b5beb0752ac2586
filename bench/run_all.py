#!/usr/bin/env python3
"""Run every benchmark with modest durations; JSON into bench/results/, one summary table.

    .venv/bin/python bench/run_all.py [--only core memory ...] [--skip soak ...] [--out DIR]

Each script runs in its own process, one after the other (the machine has few cores: two
benchmarks at once would measure each other), and writes DIR/NAME.json; DIR/summary.json
holds the machine, the exact commands, their exit codes, their printed tables and the
headline figures (the summary table printed at the end). Scripts that are not there are
skipped.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"
#: name -> (script, arguments): modest durations, minutes in all.
SCRIPTS = {
    "core": ("bench_core.py", ["--repeats", "7"]),
    "memory": ("bench_memory.py", ["--duration", "10", "--long-duration", "20"]),
    "ros_loop": ("bench_ros_loop.py", ["--rate", "1000", "--seconds", "5"]),
    "recorder": ("bench_recorder.py", ["--duration", "10", "--baseline", "--search", "2000",
                                       "4000", "8000", "16000", "--search-duration", "5"]),
    "soak": ("soak.py", ["--minutes", "0.5"]),
    "sweep": ("bench_sweep.py", ["--runs", "1000", "--duration", "10", "--tiny", "1000",
                                 "--trials", "8"]),
    "peers": ("bench_peers.py", ["--seeds", "8", "--ablation"]),
    "realtime": ("bench_realtime.py", ["--seconds", "5"]),
    "cmd_qos": ("bench_cmd_qos.py", ["--seconds", "10"]),
}


def machine() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        mem = next(x for x in Path("/proc/meminfo").read_text().splitlines()
                   if x.startswith("MemTotal")).split(":", 1)[1].strip()
    except (OSError, StopIteration):
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = ""
    return {"cpu": cpu or platform.processor(), "cores": os.cpu_count(), "memory": mem,
            "python": f"{platform.python_implementation()} {platform.python_version()}",
            "platform": platform.platform(), "commit": commit}


def run(name: str, out: Path) -> dict:
    script, args = SCRIPTS[name]
    path = BENCH / script
    js = out / f"{name}.json"
    cmd = [sys.executable, str(path.relative_to(ROOT)), *args, "--json",
           str(js.relative_to(ROOT) if js.is_relative_to(ROOT) else js)]
    shown = " ".join(".venv/bin/python" if c == sys.executable else shlex.quote(c)
                     for c in cmd)
    if not path.exists():
        return {"command": shown, "skipped": f"{script} not found"}
    print(f"\n=== {name}: {shown}", flush=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    t0 = time.monotonic()
    lines = []
    p = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    for line in p.stdout:
        sys.stdout.write(line)
        lines.append(line.rstrip("\n"))
    p.wait()
    res = {"command": shown, "exit_code": p.returncode, "wall_s": time.monotonic() - t0,
           "output": lines[-80:]}
    if js.exists() and js.stat().st_mtime >= time.time() - res["wall_s"] - 1:
        res["json"] = str(js.relative_to(ROOT) if js.is_relative_to(ROOT) else js)
    return res


def _get(d, *keys, default=None):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def headlines(name: str, data: dict) -> list[tuple[str, str, str]]:
    """(figure, value, baseline or target) rows of one benchmark's JSON."""
    rows = []
    if name == "core":
        c = data["controller"]
        rows.append(("controller step, continuous (us CPU)",
                     f"{c['continuous_us']['cpu_median']:.2f}",
                     f"numpy baseline {c['numpy_baseline_us']['cpu_median']:.1f} us: "
                     f"{c['speedup_vs_numpy']:.1f}x faster (target >= 5x, < 10 us)"))
        for k, label in (("sampled_2khz", "2 kHz"), ("sampled_50hz", "50 Hz")):
            s = c[k]
            rows.append((f"controller step, sampled, {label} (us CPU)",
                         f"{s['us']['cpu_median']:.2f}",
                         f"p50 {s['per_sample_us']['p50']:.1f}, p99 "
                         f"{s['per_sample_us']['p99']:.1f} us; {s['ratio_to_continuous']:.1f}x "
                         "continuous"))
        for k, e in data["plant"].items():
            if isinstance(e, dict) and "steps_per_s" in e:
                rows.append((f"plant step {k} (steps/s)", f"{e['steps_per_s']:.0f}",
                             f"{e['ratio_to_coulomb_exact']:.2f}x the time of coulomb_exact"))
        for k, e in data["closed_loop"].items():
            if isinstance(e, dict) and "realtime_multiple" in e:
                target = {"paper_gamma8_continuous": " (target >= 2000x)",
                          "minitracker_20s": " (target >= 1000x)"}.get(k, "")
                rows.append((f"closed loop {k}, compiled (x real time)",
                             f"{e['realtime_multiple']:.0f}",
                             f"{1e3 * e['compiled_s']['cpu_median']:.2f} ms CPU; plain Python "
                             f"{e['plain_realtime_multiple']:.1f}x: {e['speedup']:.1f}x faster,"
                             f" identical rows {e['bit_identical']}" + target))
        cm = data.get("compiled", {})
        for k, e in cm.get("plant", {}).items():
            rows.append((f"plant step {k}, numba (steps/s)", f"{e['steps_per_s']:.0f}",
                         f"{e['speedup']:.1f}x the plain-Python plant"))
        for k, e in cm.get("open_loop", {}).items():
            rows.append((f"driver + plant {k}, numba (x real time)",
                         f"{e['compiled_realtime_multiple']:.0f}",
                         f"{e['speedup']:.1f}x the classes ({e['plain_realtime_multiple']:.0f}x)"))
        if "compile" in cm:
            c = cm["compile"]
            rows.append(("numba start-up: empty cache / cached (CPU s)",
                         f"{c['cold']['start_cpu_s']:.2f} / {c['warm']['start_cpu_s']:.2f}",
                         f"import numba + ssmr_sim.batch + first run_driver; pure Python "
                         f"{c['pure_python']['start_cpu_s']:.2f}"))
    elif name == "memory":
        for scen in ("baseline", "ours") if "baseline" in data else ():
            for p, e in data[scen]["processes"].items():
                rows.append((f"peak RSS {p} ({scen}) (MB)", f"{e['peak_rss_kb'] / 1024:.1f}",
                             f"{data['ratios_to_bare_echo_peak'][f'{scen}:{p}']:.2f}x bare echo"))
        for p, e in _get(data, "long", "processes", default={}).items():
            g = e.get("growth")
            if g:
                half = g.get("kb_per_10k_steps_second_half")
                rows.append((f"RSS growth {p}, longer run (kB / 10k steps)",
                             f"{g['kb_per_10k_steps']:+.0f}",
                             f"{g['start_rss_kb'] / 1024:.1f} -> {g['end_rss_kb'] / 1024:.1f} MB"
                             + (f"; second half {half:+.0f}" if half is not None else "")))
    elif name == "ros_loop":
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
    elif name == "recorder":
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
    elif name == "peers":
        for cond, v in data["verdicts"].items():
            every = min(k for name_, k in v.items() if name_ not in ("runs",
                        "turn-drive-turn recovers"))
            rows.append((f"stabilizer vs turn-drive-turn, {cond}: runs meeting every criterion",
                         f"{every}/{v['runs']}",
                         "turn-drive-turn recovers from a push: "
                         f"{v.get('turn-drive-turn recovers', '-')}"))
    elif name == "sweep":
        base = data["serial"]["runs_per_s"]
        for k, label in (("1", "1 worker"), ("2", "2 workers"), ("2_batch1", "2 workers, 1 run/task")):
            d = data["dask"][k]
            rows.append((f"sweep on Dask, {label} (runs/s)", f"{d['runs_per_s']:.1f}",
                         f"serial in-process {base:.1f} runs/s: {d['ratio_to_serial']:.2f}x"
                         f" (batch {d['batch']}; {d['cores_used']:.2f} cores used, CPU per run"
                         f" {d['cpu_ratio_to_serial']:.2f}x serial)"))
        rows.append(("sweep scaling, 2 vs 1 worker", f"{data['scaling_2_vs_1']:.2f}x",
                     f"cluster start {data['dask']['2']['cluster_start_s']:.1f} s, once"))
        o = data["overhead"]
        rows.append(("Dask overhead per task (ms)", f"{o['ms_per_task_throughput']:.2f}",
                     f"{100 * o['fraction_of_one_run']:.1f} % of a {data['config']['duration_s']:g}"
                     f" s run; round trip {o['round_trip_ms_p50']:.1f} ms"))
        t = data["tune"]
        rows.append(("tuner (trials/s)", f"{t['trials_per_s']:.2f}",
                     f"{t['runs_per_trial']} runs/trial; serial {t['serial_trials_per_s']:.2f}:"
                     f" {t['ratio_to_serial']:.2f}x; sampler {t['sampler_ms_per_trial']:.1f}"
                     " ms/trial"))
    elif name == "realtime":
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
    elif name == "cmd_qos":
        for stall, v in data["simulator_before_to_now"].items():
            rows.append((f"oldest command the simulator acts on, {stall} stall (ms)",
                         f"{v['now_ms']:.1f}", f"before: {v['before_ms']:.1f} ms"
                         f" ({v['ratio']:.2f}x); lifespan {data['sim_now_lifespan_ms']:g} ms"))
        for key, r in data["runs"].items():
            rows.append((f"oldest command a depth-10 driver acts on, {key} (ms)",
                         f"{r['depth10']['oldest_ms']:.1f}", "the reader's depth decides"))
    elif name == "soak":
        rows.append(("soak steps/s, first -> last tenth",
                     f"{data['steps_per_s_first_tenth'] or 0:.0f} -> "
                     f"{data['steps_per_s_last_tenth'] or 0:.0f}",
                     f"{data['sim_seconds']:g} sim s at {data['rate_hz']:g} Hz"))
        s, e = data.get("rss_kb_start") or {}, data.get("rss_kb_end") or {}
        for p in s:
            rows.append((f"soak RSS {p} (MB)", f"{s[p] / 1024:.1f} -> {e[p] / 1024:.1f}", ""))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=list(SCRIPTS), metavar="NAME")
    ap.add_argument("--skip", nargs="+", choices=list(SCRIPTS), default=[], metavar="NAME")
    ap.add_argument("--out", type=Path, default=BENCH / "results")
    ap.add_argument("--summary-only", action="store_true",
                    help="run nothing: the table again from the JSON of the last run_all")
    args = ap.parse_args(argv)
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    names = [n for n in (args.only or SCRIPTS) if n not in args.skip]
    if args.summary_only:
        summary = json.loads((out / "summary.json").read_text())
    else:
        summary = {"machine": machine(), "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                   "loadavg_at_start": list(os.getloadavg()), "runs": {}}
        for name in names:
            summary["runs"][name] = run(name, out)
        summary["loadavg_at_end"] = list(os.getloadavg())
    table = []
    for name, r in summary["runs"].items():
        if "json" not in r:
            continue
        r.pop("summary_error", None)
        try:
            data = json.loads((ROOT / r["json"]).read_text())
            r["headlines"] = headlines(name, data)
        except (KeyError, TypeError, ValueError, ZeroDivisionError) as exc:
            r["headlines"] = []
            r["summary_error"] = f"{type(exc).__name__}: {exc}"
        table += [(name, *row) for row in r["headlines"]]
    m = summary["machine"]
    lines = [f"machine: {m['cpu']}, {m['cores']} cores, {m['memory']}, {m['python']}, "
             f"{m['platform']}, commit {m['commit']}",
             f"load average {summary['loadavg_at_start'][0]:.2f} at start, "
             f"{summary['loadavg_at_end'][0]:.2f} at end (shared machine: lean on the ratios)",
             ""]
    w = max([len(r[1]) for r in table] + [10])
    lines.append(f"{'bench':9}  {'figure':{w}}  {'value':>14}  baseline / target")
    for name, fig, val, ref in table:
        lines.append(f"{name:9}  {fig:{w}}  {val:>14}  {ref}")
    lines.append("")
    lines.append("commands (from the repository root):")
    for name, r in summary["runs"].items():
        status = r.get("skipped") or (f"exit {r['exit_code']}, {r['wall_s']:.0f} s"
                                      + (f", summary: {r['summary_error']}"
                                         if "summary_error" in r else ""))
        lines.append(f"  {name:9} {r['command']}   [{status}]")
    text = "\n".join(lines)
    print("\n" + text)
    summary["table"] = lines
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "summary.txt").write_text(text + "\n")
    print(f"\nwrote {out / 'summary.json'} and summary.txt")
    return 0 if all(r.get("exit_code", 0) == 0 for r in summary["runs"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
