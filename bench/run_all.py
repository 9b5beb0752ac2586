#!/usr/bin/env python3
"""Run every benchmark with modest durations; JSON into bench/results/, one summary table.

    .venv/bin/python bench/run_all.py [--only core memory ...] [--skip soak ...] [--out DIR]

Each script runs in its own process, one after the other (the machine has few cores: two
benchmarks at once would measure each other), and writes DIR/NAME.json; DIR/summary.json
holds the machine, the exact commands, their exit codes, their printed tables and the
headline figures (the summary table printed at the end). Scripts that are not there are
skipped.

Each script writes its own summary: a top-level ``"headlines"`` key in its JSON, a list of
``[figure, value, baseline or target]`` rows (its ``headlines()`` function); this file only
prints them. The scripts import the installed package (``make install``, editable); to
benchmark another checkout, put it first on ``PYTHONPATH``.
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
    "startup": ("bench_startup.py", ["--repeats", "7"]),
    "memory": ("bench_memory.py", ["--duration", "10", "--long-duration", "20"]),
    "ros_loop": ("bench_ros_loop.py", ["--rate", "1000", "--seconds", "5"]),
    "recorder": ("bench_recorder.py", ["--duration", "10", "--baseline", "--search", "2000",
                                       "4000", "8000", "16000", "--search-duration", "5"]),
    "soak": ("soak.py", ["--minutes", "0.5"]),
    "sweep": ("bench_sweep.py", ["--runs", "1000", "--duration", "10", "--tiny", "1000",
                                 "--trials", "8", "--repeats", "5", "--scheduler", "--big", "10000"]),
    "peers": ("bench_peers.py", ["--seeds", "8", "--ablation"]),
    "realtime": ("bench_realtime.py", ["--seconds", "5"]),
    "cmd_qos": ("bench_cmd_qos.py", ["--seconds", "10"]),
    "robustness": ("bench_robustness.py", ["--quick"]),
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


def target_rows(targets) -> list[list[str]]:
    """A script's ``"targets"``: a list of ``[target, measured, baseline, met]`` rows, or a
    mapping ``name -> {value, target, op, met}``; as rows of text."""
    if not targets:
        return []
    if isinstance(targets, dict):
        return [[k, f"{t['value']:.3g}", f"target {t['op']} {t['target']:g}",
                 "yes" if t["met"] else "NO"] for k, t in targets.items()]
    return [[str(t[0]), str(t[1]), str(t[2]),
             "-" if t[3] is None else ("yes" if t[3] else "NO")] for t in targets]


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
    targets = []
    for name, r in summary["runs"].items():
        if "json" not in r:
            continue
        r.pop("summary_error", None)
        try:
            data = json.loads((ROOT / r["json"]).read_text())
            rows = data["headlines"]
            r["headlines"] = [[str(x) for x in row] for row in rows]
            r["targets"] = target_rows(data.get("targets"))
        except (KeyError, TypeError, ValueError) as exc:
            r["headlines"] = []
            r["summary_error"] = f"{type(exc).__name__}: {exc} (no 'headlines' in its JSON)"
        table += [(name, *row) for row in r["headlines"]]
        targets += [(name, *row) for row in r.get("targets", [])]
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
    if targets:
        lines.append("")
        lines.append("targets (measured in this run, beside the baseline measured in the same run):")
        wt = max(len(t[1]) for t in targets)
        lines.append(f"{'bench':9}  {'target':{wt}}  {'measured':>10}  {'met':5}  baseline")
        for name, tgt, val, ref, met in targets:
            lines.append(f"{name:9}  {tgt:{wt}}  {val:>10}  {met:5}  {ref}")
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
