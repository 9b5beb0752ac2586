#!/usr/bin/env python3
"""One run from the command line: wall time of ``ssmr_experiment``, and where it goes.

1. ``ssmr_experiment --params config/paper_gamma8.yaml --control-rate 2000 --duration D``
   with its default outputs (metrics.json, the trajectory, plot.png), D = 10 s and 110 s,
   wall-clock medians over ``--repeats`` fresh processes, for this checkout and for a
   baseline revision (``--baseline``, extracted with ``git archive`` and run the same way,
   its numba cache warmed first); the marginal cost of the 100 s more; and the same with
   ``--no-plot``.
2. The start-up budget of one such run, measured inside a fresh process (medians): imports
   (numpy, the experiment module), the parameter files, the run (interpreted, as the
   command line runs 10 s; compiled: importing numba and loading the loop from its cache
   on the first call, then a cached call), the metrics, writing the trajectory (Parquet,
   CSV), the figure's data (numpy), importing matplotlib with the blank figure, drawing
   plot.png; each piece alone, one after the other.
3. The command's steps as it takes them, for 10 s and 110 s: the time from the start at
   which numpy is imported and the plot's process forked, the imports are done, the run is
   done, the figure's data are sent, the metrics are computed, the other outputs are
   written, and plot.png is drawn (in the forked process and its helper, which imported
   matplotlib meanwhile): the last two apart is what the plot adds. And importing
   matplotlib as it is and as that process does (without the artists' docstrings), in turn.

The commands run as installed code runs, with Python's bytecode cache (PYTHONDONTWRITEBYTECODE
dropped from the environment; the first run of each tree writes it).

The load average is recorded beside every figure: the machine is shared, so lean on the
ratios of figures taken in the same run.

    .venv/bin/python bench/bench_startup.py [--repeats 5] [--baseline REV] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "4ac8e53"  # the last commit before issue 20's work
TARGET_WALL_S = 1.0  # the 10 s paper run, default outputs
TARGET_MARGINAL_S = 1.0  # 100 s more simulated time


def cli(src: Path, duration: float, out: Path, plot: bool = True) -> list[str]:
    cmd = [sys.executable, "-m", "ssmr_study.experiment", "--params",
           str(src / "config" / "paper_gamma8.yaml"), "--control-rate", "2000", "--duration",
           f"{duration:g}", "--out", str(out)]
    return cmd + ([] if plot else ["--no-plot"])


def _env() -> dict:
    """The environment of the commands: without PYTHONPATH (the tree in the working directory
    runs); with Python's bytecode cache, as installed code runs (``PYTHONDONTWRITEBYTECODE``
    dropped: the first run of a tree writes its cache, as installing it would)."""
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def wall(src: Path, duration: float, plot: bool, repeats: int) -> dict:
    """Median wall time of the command in fresh processes (cwd ``src``: its code runs)."""
    env = _env()
    times, loads = [], []
    with tempfile.TemporaryDirectory() as d:
        for _ in range(repeats):
            loads.append(os.getloadavg()[0])
            t0 = time.perf_counter()
            r = subprocess.run(cli(src, duration, Path(d) / "run", plot), cwd=src, env=env,
                               capture_output=True, text=True)
            times.append(time.perf_counter() - t0)
            if r.returncode != 0:
                raise RuntimeError(r.stderr[-2000:])
        files = sorted(p.name for p in (Path(d) / "run").iterdir())
    return {"wall_s_median": statistics.median(times), "wall_s": times,
            "load_median": statistics.median(loads), "outputs": files}


_BUDGET = r"""
import json, sys, time, tempfile
from pathlib import Path
T = {}
t = time.perf_counter()
import numpy as np
T["import numpy"] = time.perf_counter() - t; t = time.perf_counter()
from ssmr_study import experiment
T["import ssmr_study.experiment"] = time.perf_counter() - t; t = time.perf_counter()
ctrl, sim = experiment.load_params(["config/paper_gamma8.yaml"])
T["read the parameter files"] = time.perf_counter() - t; t = time.perf_counter()
res = experiment.simulate(ctrl, sim, 10.0, 2000.0, compiled=False)
T["run 10 s, interpreted (+ metrics)"] = time.perf_counter() - t; t = time.perf_counter()
from ssmr_common import jit
jit.enabled()
T["import numba"] = time.perf_counter() - t; t = time.perf_counter()
experiment.simulate(ctrl, sim, 10.0, 2000.0, compiled=True)
T["run 10 s, compiled: first call (load the cache)"] = time.perf_counter() - t
t = time.perf_counter()
experiment.simulate(ctrl, sim, 10.0, 2000.0, compiled=True)
T["run 10 s, compiled, cached"] = time.perf_counter() - t; t = time.perf_counter()
experiment.measure(res)  # the metrics again, in one compiled pass now that numba is loaded
T["metrics (compiled)"] = time.perf_counter() - t
with tempfile.TemporaryDirectory() as d:
    t = time.perf_counter()
    experiment.write_trajectory(res.data, Path(d) / "trajectory.parquet")
    T["write trajectory.parquet (with importing pyarrow)"] = time.perf_counter() - t
    t = time.perf_counter()
    experiment.write_trajectory(res.data, Path(d) / "trajectory.csv")
    T["write trajectory.csv"] = time.perf_counter() - t; t = time.perf_counter()
    from ssmr_study import plotting
    spec = plotting.prepare_run(res)
    T["the figure's data (plotting.prepare_run, numpy)"] = time.perf_counter() - t
    t = time.perf_counter()
    plotting.skip_artist_docstrings()  # as in the plot's process
    fig = plotting.blank()
    T["import matplotlib (no artist docstrings), blank figure"] = time.perf_counter() - t
    t = time.perf_counter()
    plotting.draw(spec, Path(d) / "plot.png", fig)
    T["draw plot.png into it"] = time.perf_counter() - t
print(json.dumps(T))
"""

#: What the command does, in its order, with the time of each step from the start of the
#: script (the interpreter's own start-up not included): the plot's process forked first.
_TIMELINE = r"""
import json, os, sys, time, tempfile
t0 = time.perf_counter()
T = {}
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as ssmr_study.experiment_cli
import numpy
from ssmr_study.plot_process import PlotProcess
p = PlotProcess()
T["numpy imported, plot process forked"] = time.perf_counter() - t0
from ssmr_study import experiment, plotting
T["imports"] = time.perf_counter() - t0
ctrl, sim = experiment.load_params(["config/paper_gamma8.yaml"])
res = experiment.run_loop(ctrl, sim, float(sys.argv[1]), 2000.0, compiled=None)
T["run done"] = time.perf_counter() - t0
from pathlib import Path
with tempfile.TemporaryDirectory() as d:
    p.submit(plotting.prepare_run(res), Path(d) / "plot.png")
    T["figure's data sent"] = time.perf_counter() - t0
    experiment.measure(res)
    T["metrics computed"] = time.perf_counter() - t0
    (Path(d) / "metrics.json").write_text(json.dumps(res.metrics))
    experiment.write_trajectory(res.data, Path(d) / "trajectory.parquet")
    T["metrics.json, trajectory.parquet written"] = time.perf_counter() - t0
    p.result()
    T["plot.png drawn"] = time.perf_counter() - t0
print(json.dumps(T))
"""


#: matplotlib's import (after numpy's), as it is and as the plot's process imports it.
_MPL = r"""
import sys, time
import numpy
from ssmr_study import plotting
t = time.perf_counter()
if sys.argv[1] == "skip":
    plotting.skip_artist_docstrings()
from matplotlib.figure import Figure
from matplotlib.backends.backend_agg import FigureCanvasAgg
print(time.perf_counter() - t)
"""


def mpl_import(repeats: int) -> dict:
    """Medians of importing matplotlib's Figure and Agg canvas, as it is and without the
    artists' docstrings, in turn in fresh processes."""
    out: dict[str, list[float]] = {"as it is": [], "without artist docstrings": []}
    for _ in range(repeats):
        for key, arg in (("as it is", "plain"), ("without artist docstrings", "skip")):
            r = subprocess.run([sys.executable, "-c", _MPL, arg], cwd=ROOT, env=_env(),
                               capture_output=True, text=True)
            if r.returncode != 0:
                raise RuntimeError(r.stderr[-2000:])
            out[key].append(float(r.stdout.strip().splitlines()[-1]))
    return {k: statistics.median(v) for k, v in out.items()}


def timeline(duration: float, repeats: int) -> dict:
    """Medians of :data:`_TIMELINE`'s steps for a run of ``duration`` s."""
    runs = []
    for _ in range(repeats):
        r = subprocess.run([sys.executable, "-c", _TIMELINE, f"{duration:g}"], cwd=ROOT,
                           env=_env(), capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(r.stderr[-2000:])
        runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    return {k: statistics.median(x[k] for x in runs) for k in runs[0]}


def budget(repeats: int) -> dict:
    runs, loads = [], []
    for _ in range(repeats):
        loads.append(os.getloadavg()[0])
        r = subprocess.run([sys.executable, "-c", _BUDGET], cwd=ROOT, env=_env(),
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(r.stderr[-2000:])
        runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    out = {"phases_s": {k: statistics.median(x[k] for x in runs) for k in runs[0]},
           "load_median": statistics.median(loads), "repeats": repeats}
    out["timeline_s"] = {f"{d:g}": timeline(d, repeats) for d in (10.0, 110.0)}
    out["import_matplotlib_s"] = mpl_import(max(repeats, 7))  # half a second each
    return out


def extract(rev: str, where: Path) -> Path:
    """The tree of ``rev`` in ``where`` (git archive)."""
    where.mkdir(parents=True, exist_ok=True)
    a = subprocess.run(["git", "archive", rev], cwd=ROOT, capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(where)], input=a.stdout, check=True)
    return where


def headlines(data: dict) -> list[tuple[str, str, str]]:
    """The summary rows of this benchmark's JSON: [figure, value, baseline or target]
    (bench/run_all.py prints them)."""
    rows: list[tuple[str, str, str]] = []
    now, base = data["current"], data.get("baseline")
    for key, label in (("10", "10 s"), ("110", "110 s")):
        c = now[key]
        ref = (f"baseline {data['baseline_rev']} {base[key]['wall_s_median']:.2f} s"
               if base else "no baseline")
        tgt = " (target <= 1.0 s)" if key == "10" else ""
        rows.append((f"ssmr_experiment, paper {label} at 2 kHz, default outputs (s wall)",
                     f"{c['wall_s_median']:.2f}",
                     f"{ref}{tgt}; load {c['load_median']:.1f}"))
    rows.append(("ssmr_experiment, marginal cost of 100 s more (s wall)",
                 f"{now['marginal_s']:.2f}",
                 (f"baseline {base['marginal_s']:.2f} s; " if base else "")
                 + f"{100 / max(now['marginal_s'], 1e-9):.0f}x real time (target <= 1.0 s)"))
    c = now["10_no_plot"]
    rows.append(("ssmr_experiment, paper 10 s, --no-plot (s wall)", f"{c['wall_s_median']:.2f}",
                 f"baseline {base['10_no_plot']['wall_s_median']:.2f} s" if base else ""))
    ph = data["budget"]["phases_s"]
    rows.append(("start-up budget of one run (s, in-process medians)",
                 " / ".join(f"{v:.2f}" for v in ph.values()), "; ".join(ph)))
    for dur, steps in data["budget"].get("timeline_s", {}).items():
        rows.append((f"ssmr_experiment's steps, {dur} s run (s from the start)",
                     " / ".join(f"{v:.2f}" for v in steps.values()), "; ".join(steps)))
    mpl = data["budget"].get("import_matplotlib_s")
    if mpl:
        rows.append(("importing matplotlib after numpy (s)",
                     " / ".join(f"{v:.2f}" for v in mpl.values()), "; ".join(mpl)))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="fresh processes per figure (5)")
    ap.add_argument("--baseline", default=BASELINE, metavar="REV",
                    help=f"revision to compare with ({BASELINE}); 'none' for none")
    ap.add_argument("--json", type=Path, metavar="FILE")
    args = ap.parse_args(argv)
    res: dict = {"command": " ".join(["bench/bench_startup.py", *(argv if argv is not None
                                                              else sys.argv[1:])]),
                 "loadavg_at_start": list(os.getloadavg()), "cores": os.cpu_count(),
                 "baseline_rev": None if args.baseline == "none" else args.baseline}
    with tempfile.TemporaryDirectory() as d:
        trees = {"current": ROOT}
        if res["baseline_rev"]:
            trees["baseline"] = extract(args.baseline, Path(d) / "baseline")
        for name, src in trees.items():
            with tempfile.TemporaryDirectory() as o:  # warm numba's cache of this tree
                subprocess.run(cli(src, 110.0, Path(o) / "w", plot=False), cwd=src,
                               env=_env(), capture_output=True)
            e = {}
            for dur in (10.0, 110.0):
                e[f"{dur:g}"] = wall(src, dur, True, args.repeats)
            e["10_no_plot"] = wall(src, 10.0, False, args.repeats)
            e["marginal_s"] = e["110"]["wall_s_median"] - e["10"]["wall_s_median"]
            res[name] = e
            print(f"{name:9} 10 s {e['10']['wall_s_median']:.2f} s, 110 s "
                  f"{e['110']['wall_s_median']:.2f} s (marginal {e['marginal_s']:.2f} s), "
                  f"10 s --no-plot {e['10_no_plot']['wall_s_median']:.2f} s; load "
                  f"{e['10']['load_median']:.1f}; outputs {e['10']['outputs']}", flush=True)
    res["budget"] = budget(args.repeats)
    print(f"start-up budget (in-process medians, load {res['budget']['load_median']:.1f}):")
    for k, v in res["budget"]["phases_s"].items():
        print(f"   {k:52} {v:6.3f} s")
    print("importing matplotlib (Figure, Agg) after numpy: "
          + ", ".join(f"{k} {v:.3f} s" for k, v in res["budget"]["import_matplotlib_s"].items()))
    for dur, steps in res["budget"]["timeline_s"].items():
        print(f"the command's steps, {dur} s run (from the script's start, the plot drawn in"
              " its forked process):")
        for k, v in steps.items():
            print(f"   {k:52} {v:6.3f} s")
    c = res["current"]
    res["targets"] = {
        "wall_10s": {"value": c["10"]["wall_s_median"], "target": TARGET_WALL_S, "op": "<=",
                     "met": c["10"]["wall_s_median"] <= TARGET_WALL_S},
        "marginal_100s": {"value": c["marginal_s"], "target": TARGET_MARGINAL_S, "op": "<=",
                          "met": c["marginal_s"] <= TARGET_MARGINAL_S}}
    res["loadavg_at_end"] = list(os.getloadavg())
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        res["headlines"] = headlines(res)
        args.json.write_text(json.dumps(res, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
