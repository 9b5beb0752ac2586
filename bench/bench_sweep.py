#!/usr/bin/env python3
"""Sweeps and tuning on Dask: throughput, scaling, overhead per task, the tuner's trials/s.

All in one run, against a baseline measured in the same run:

1. Serial baseline: the sweep's runs (``--runs`` grid points of the paper's Gamma = 8 case,
   ``--duration`` s each at 2 kHz) one after the other in this process, as ``ssmr_sweep
   --workers 0`` runs them (``run_sweep`` in process: the same check of every point and the
   same table, no Dask), after a warm-up (numba's start-up is paid once per process),
   before, between and after the Dask passes: the fastest counts (the machine is shared: one
   pass varied by up to 2x), every pass is reported. Also the task function alone
   (``run_batch``: no check, no table), for scale. And the same serial sweep in 2 plain
   processes at once (forked, no Dask): what 2 workers could reach here.
2. The same sweep by ``run_sweep`` (table written as runs finish) on an embedded LocalCluster
   of 1 and of 2 worker processes, the fastest of ``--repeats`` passes: runs/s, ratio to
   serial, scaling 2 vs 1; on 2 workers also with one run per task (``--batch 1``) against
   the default batching. The cluster's start is timed apart and left out (it is paid once
   per sweep).
3. Dask's overhead per task: ``--tiny`` empty tasks through the same submit / as-completed
   path on the 2 workers (time per task at full throughput), and one task at a time (round
   trip), each also as a fraction of one run.
4. The tuner: ``--trials`` trials of ``--runs-per-trial`` runs on the 2 workers, 4 at a time:
   trials/s against the serial baseline's (runs/s / runs per trial); and the sampler's own
   cost per trial (Optuna's TPE ask + tell and our bookkeeping, with runs that return at
   once).

Wall-clock times (the point of a cluster is wall time), and the CPU each pass took (the
workers', the client's and the scheduler's): CPU per run against the serial loop's is Dask's
cost whatever share of a busy machine a pass got, and CPU / wall the cores it got. The load
average is recorded at the start and the end.

    .venv/bin/python bench/bench_sweep.py [--runs 64] [--duration 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from bench_core import machine  # noqa: E402

from ssmr_study.experiment import run_point  # noqa: E402
from ssmr_study.runparams import BaseParams  # noqa: E402
from ssmr_study.sweep import Cluster, InProcess, Plan, make_axis, run_batch, run_sweep  # noqa: E402
from ssmr_study.tune import Study, parse_dim, tune  # noqa: E402

CONFIG = ROOT / "config" / "paper_gamma8.yaml"


def noop(i: int) -> int:
    return i


def plan_of(n_runs: int, duration: float) -> Plan:
    """``n_runs`` points: Gamma x 4 starting poses."""
    n_gamma = math.ceil(n_runs / 4)
    gammas = [4.0 + 4.0 * i / max(1, n_gamma - 1) for i in range(n_gamma)]
    starts = [[0.0, 1.0, 0.0], [0.5, 0.5, 1.0], [1.0, 0.0, 0.0], [-0.5, 0.5, -1.0]]
    return Plan(BaseParams.load([CONFIG]), [make_axis("gamma", gammas),
                                            make_axis("ssmr_sim.initial_pose", starts)],
                duration=duration)


def serial(plan: Plan, bare: bool = False) -> dict:
    """The sweep in this process, ``--workers 0`` (``bare``: the task function alone)."""
    with tempfile.TemporaryDirectory() as d:
        c0, t0 = time.process_time(), time.perf_counter()
        if bare:
            rows = run_batch(run_point, plan.base, plan.fixed, plan.points(), plan.duration,
                             plan.control_rate)
        else:
            rows = run_sweep(plan, Path(d), run_point, cluster=InProcess(),
                             progress=False).rows
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert len(rows) == plan.size() and all(r["error"] is None for r in rows)
    return {"runs": len(rows), "wall_s": wall, "cpu_s": cpu, "runs_per_s": len(rows) / wall,
            "ms_per_run": 1e3 * wall / len(rows), "cpu_ms_per_run": 1e3 * cpu / len(rows),
            "cores_used": cpu / wall}


def _serial_into(plan: Plan, conn) -> None:
    conn.send(serial(plan))
    conn.close()


def parallel_ceiling(plan: Plan, n: int = 2) -> dict:
    """The serial loop in ``n`` plain processes at once (forked, no Dask, no table): what
    ``n`` workers could reach on this machine at best, the cores' shared caches and memory
    included. Each process runs every point of ``plan``; runs/s = all runs over the wall time
    until the last ends."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    pipes = [ctx.Pipe(duplex=False) for _ in range(n)]
    t0 = time.perf_counter()
    procs = [ctx.Process(target=_serial_into, args=(plan, w)) for _, w in pipes]
    for p in procs:
        p.start()
    each = [r.recv() for r, _ in pipes]
    wall = time.perf_counter() - t0
    for p in procs:
        p.join()
    runs = sum(e["runs"] for e in each)
    cpu = sum(e["cpu_s"] for e in each)
    return {"processes": n, "wall_s": wall, "runs_per_s": runs / wall, "cpu_s": cpu,
            "cpu_ms_per_run": 1e3 * cpu / runs, "cores_used": cpu / wall}


def warm(cluster: Cluster) -> None:
    """Imports and first-call costs on every worker, out of the timed passes."""
    cluster.client.run(lambda: __import__("ssmr_study.experiment") and None)
    small = plan_of(4, 0.05)
    with tempfile.TemporaryDirectory() as d:
        run_sweep(small, Path(d), run_point, cluster=cluster, batch=1, progress=False)


def cpu_now(cluster: Cluster, procs: DaskProcesses | None = None) -> float:
    """CPU seconds so far of this process (the client; the embedded cluster's scheduler and
    nannies) and of the workers, or of every process of ``procs`` (scheduler, nannies,
    workers)."""
    if procs is not None:
        return procs.cpu() + time.process_time()
    return sum(cluster.client.run(time.process_time).values()) + time.process_time()


def _range(d: dict, inverse: bool = False) -> str:
    r = [1 / x if inverse else x for x in d["paired_ratios"]]
    return f"{min(r):.2f}-{max(r):.2f}x"


def _paired(passes: list[dict], serials: list[dict]) -> dict:
    """Each pass against the serial passes just before and after it (the geometric mean of
    their runs/s, the mean of their CPU per run): the machine's speed drifts by tens of per
    cent over minutes here, and a pair shares its moment. The medians over the pairs."""
    ratios, cpus = [], []
    for i, p in enumerate(passes):
        a, b = serials[i], serials[i + 1]
        ratios.append(p["runs_per_s"] / math.sqrt(a["runs_per_s"] * b["runs_per_s"]))
        cpus.append(p["cpu_ms_per_run"] / (0.5 * (a["cpu_ms_per_run"] + b["cpu_ms_per_run"])))
    return {"paired_ratio": statistics.median(ratios), "paired_ratios": ratios,
            "paired_cpu_ratio": statistics.median(cpus), "paired_cpu_ratios": cpus,
            "serial_runs_per_s": [x["runs_per_s"] for x in serials]}


def dask_sweep(cluster: Cluster, plan: Plan, batch: int | None, repeats: int,
               procs: DaskProcesses | None = None, paired: bool = False) -> dict:
    """The fastest of ``repeats`` sweeps (a busy machine only ever slows a pass down), with
    the CPU it took: ``cores_used`` = CPU / wall shows how much of the machine it got.
    ``paired``: a serial pass in this process (the cluster idle) before the first sweep and
    after each, and each sweep's ratio to the two beside it (:func:`_paired`)."""
    passes, serials = [], [serial(plan)] if paired else []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as d:
            c0 = cpu_now(cluster, procs)
            t0 = time.perf_counter()
            res = run_sweep(plan, Path(d), run_point, cluster=cluster, batch=batch,
                            progress=False)
            wall = time.perf_counter() - t0
            cpu = cpu_now(cluster, procs) - c0
        assert res.ran == plan.size() and not res.failed
        passes.append({"wall_s": wall, "cpu_s": cpu, "runs_per_s": plan.size() / wall,
                       "cpu_ms_per_run": 1e3 * cpu / plan.size()})
        if paired:
            serials.append(serial(plan))
    from ssmr_study.sweep import batch_sizes

    best = min(passes, key=lambda p: p["wall_s"])
    wall, cpu = best["wall_s"], best["cpu_s"]
    sizes = batch_sizes(plan.size(), cluster.n_workers, batch)
    out = {"workers": cluster.n_workers, "wall_s": wall,
           "wall_s_all": [p["wall_s"] for p in passes],
           "runs_per_s": plan.size() / wall, "cpu_s": cpu, "cores_used": cpu / wall,
           "cpu_ms_per_run": 1e3 * cpu / plan.size(),
           "batch": batch or f"{max(sizes)}..{min(sizes)}", "tasks": len(sizes)}
    if paired:
        out.update(_paired(passes, serials), serial_passes=serials)
    return out


def overhead(cluster: Cluster, n: int, run_ms: float) -> dict:
    t0 = time.perf_counter()
    got = sum(1 for _ in cluster.map_unordered(noop, [(i,) for i in range(n)]))
    per = (time.perf_counter() - t0) / got
    trips = []
    for i in range(50):
        t = time.perf_counter()
        for _ in cluster.map_unordered(noop, [(i,)]):
            pass
        trips.append(time.perf_counter() - t)
    rt = statistics.median(trips)
    return {"tasks": got, "ms_per_task_throughput": 1e3 * per,
            "tasks_per_s": 1.0 / per, "round_trip_ms_p50": 1e3 * rt,
            "fraction_of_one_run": 1e3 * per / run_ms,
            "round_trip_fraction_of_one_run": 1e3 * rt / run_ms,
            # Runs per task that keep the throughput overhead under 5 % of the work.
            "batch_for_5pct": max(1, math.ceil(1e3 * per / (0.05 * run_ms)))}


class DaskProcesses:
    """``dask scheduler`` and ``workers`` x ``dask worker --nthreads 1`` as processes on
    127.0.0.1 (the ``--scheduler`` case), each in its own session; :meth:`close` ends them.
    ``tuned``: with the sweep's Dask settings in their environment, as bench/README.md and
    ``python -m ssmr_study.dask_setup`` tell users to start them; else Dask's defaults."""

    def __init__(self, tmp: Path, workers: int = 1, tuned: bool = True) -> None:
        import signal
        import subprocess

        from ssmr_study.dask_setup import environment

        self._signal, self._sp = signal, subprocess
        dask = str(Path(sys.executable).with_name("dask"))
        sfile = tmp / "scheduler.json"
        env = dict(os.environ, PYTHONUNBUFFERED="1", **(environment() if tuned else {}))
        self.procs = [subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--dashboard-address",
             ":0", "--scheduler-file", str(sfile)], env=env, cwd=ROOT,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
        end = time.monotonic() + 60
        while not sfile.exists() and time.monotonic() < end:
            time.sleep(0.05)
        time.sleep(0.2)  # the file is written whole before the scheduler listens
        self.address = json.loads(sfile.read_text())["address"]
        for _ in range(workers):
            self.procs.append(subprocess.Popen(
                [dask, "worker", self.address, "--nthreads", "1", "--nworkers", "1",
                 "--no-dashboard"], env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL, start_new_session=True))

    def cpu(self) -> float:
        """CPU seconds so far of every live process of their sessions (a worker's nanny
        and the worker it started included)."""
        groups = {p.pid for p in self.procs}
        tck = os.sysconf("SC_CLK_TCK")
        total = 0
        for d in Path("/proc").iterdir():
            if not d.name.isdigit():
                continue
            try:
                f = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(f[3]) in groups:  # the session id: each process was started in its own
                total += int(f[11]) + int(f[12])
        return total / tck

    def close(self) -> None:
        for p in reversed(self.procs):
            try:
                os.killpg(p.pid, self._signal.SIGTERM)
                p.wait(20)
            except (ProcessLookupError, self._sp.TimeoutExpired):
                try:
                    os.killpg(p.pid, self._signal.SIGKILL)
                except ProcessLookupError:
                    pass


def scheduler_sweep(plan: Plan, repeats: int, tuned: bool = True) -> dict:
    """The sweep on one ``dask worker`` process behind a ``dask scheduler`` process."""
    with tempfile.TemporaryDirectory() as d:
        procs = DaskProcesses(Path(d), workers=1, tuned=tuned)
        try:
            with Cluster(scheduler=procs.address) as cluster:
                end = time.monotonic() + 60
                while cluster.n_workers < 1 and time.monotonic() < end:
                    time.sleep(0.1)
                warm(cluster)
                return dask_sweep(cluster, plan, None, repeats, procs, paired=True)
        finally:
            procs.close()


def big_sweep(n_runs: int, duration: float, workers: int = 2) -> dict:
    """``n_runs`` runs by ``run_sweep`` on a fresh LocalCluster, as the command line runs
    them: the whole wall time, the cluster's start and the table included."""
    plan = plan_of(n_runs, duration)
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        res = run_sweep(plan, Path(d), run_point, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    assert res.ran == plan.size() and not res.failed
    return {"runs": plan.size(), "duration_s": duration, "workers": workers, "wall_s": wall,
            "runs_per_s": plan.size() / wall, "load_at_start": load0,
            "load_at_end": os.getloadavg()[0]}


def study_of(runs_per_trial: int, duration: float) -> Study:
    starts = [[0.0, 1.0, 0.0], [0.5, 0.5, 1.0], [1.0, 0.0, 0.0], [-0.5, 0.5, -1.0],
              [0.0, -1.0, 3.0], [-1.0, 0.0, 0.5], [0.7, -0.7, 2.0], [-0.7, -0.7, -2.0]]
    dims = [parse_dim("ssmr_controller.k1", {"low": 2.0, "high": 10.0, "log": True}),
            parse_dim("ssmr_controller.k2", {"low": 2.0, "high": 10.0, "log": True}),
            parse_dim("ssmr_controller.psi0[1]", {"low": 1.0, "high": 3.0})]
    return Study(BaseParams.load([CONFIG]), dims,
                 [make_axis("ssmr_sim.initial_pose", starts[:runs_per_trial])],
                 duration=duration)


class Instant:
    """Runs that return at once (the metrics of one real run): the sampler's cost alone."""

    def __init__(self, study: Study) -> None:
        ctrl, sim = study.base.build()
        self.metrics = run_point(ctrl, sim, study.duration)

    def __call__(self, *args, **kw) -> dict:
        return self.metrics


def tuner(cluster: Cluster, trials: int, runs_per_trial: int, duration: float,
          serial_runs_per_s: float) -> dict:
    study = study_of(runs_per_trial, duration)
    out = tune(study, trials, run_point, cluster, seed=0, parallel=4, startup_trials=4,
               progress=False)
    assert len(out.trials) == trials and all(t.state == "COMPLETE" for t in out.trials)
    tps = trials / out.wall_s
    ideal = serial_runs_per_s / runs_per_trial
    inst = tune(study, trials, Instant(study), InProcess(), seed=0, parallel=4,
                startup_trials=4, progress=False)
    return {"trials": trials, "runs_per_trial": runs_per_trial, "parallel": 4,
            "workers": cluster.n_workers, "wall_s": out.wall_s, "trials_per_s": tps,
            "serial_trials_per_s": ideal, "ratio_to_serial": tps / ideal,
            "sampler_ms_per_trial": 1e3 * inst.wall_s / trials}


def headlines(data: dict) -> list[tuple[str, str, str]]:
    """The summary rows of this benchmark's JSON: [figure, value, baseline or target]
    (bench/run_all.py prints them)."""
    rows: list[tuple[str, str, str]] = []
    base = data["serial"]["runs_per_s"]
    for k, label in (("1", "1 worker"), ("2", "2 workers"), ("2_batch1", "2 workers, 1 run/task"),
                     ("scheduler_1", "--scheduler, 1 dask worker process"),
                     ("scheduler_1_defaults", "--scheduler, Dask's default settings")):
        if k not in data["dask"]:
            continue
        d = data["dask"][k]
        rows.append((f"sweep on Dask, {label} (runs/s)", f"{d['runs_per_s']:.1f}",
                     f"serial in-process {base:.1f} runs/s: {d['ratio_to_serial']:.2f}x"
                     f" (batch {d['batch']}; {d['cores_used']:.2f} cores used, CPU per run"
                     f" {d['cpu_ratio_to_serial']:.2f}x serial)" + (
                         f"; paired with the serial passes beside each: {d['paired_ratio']:.2f}x"
                         f", CPU per run {d['paired_cpu_ratio']:.2f}x" if "paired_ratio" in d
                         else "")))
    c = data["parallel_ceiling"]
    rows.append(("the serial loop in 2 plain processes at once, no Dask (runs/s)",
                 f"{c['runs_per_s']:.1f}", f"serial {base:.1f} runs/s: "
                 f"{c['ratio_to_serial']:.2f}x, the 2 workers' ceiling here (CPU per run"
                 f" {c['cpu_ratio_to_serial']:.2f}x serial); paired: {c['paired_ratio']:.2f}x"))
    rows.append(("sweep scaling, 2 vs 1 worker", f"{data['scaling_2_vs_1']:.2f}x",
                 f"cluster start {data['dask']['2']['cluster_start_s']:.1f} s, once"))
    o = data["overhead"]
    rows.append(("Dask overhead per task (ms)", f"{o['ms_per_task_throughput']:.2f}",
                 f"{100 * o['fraction_of_one_run']:.1f} % of a {data['config']['duration_s']:g}"
                 f" s run; round trip {o['round_trip_ms_p50']:.1f} ms"))
    if "big" in data:
        b = data["big"]
        rows.append((f"sweep of {b['runs']} runs of 10 s, 2 workers, whole (s wall)",
                     f"{b['wall_s']:.1f}", f"{b['runs_per_s']:.0f} runs/s; load "
                     f"{b['load_at_start']:.1f} -> {b['load_at_end']:.1f} (target < 45 s)"))
    t = data["tune"]
    rows.append(("tuner (trials/s)", f"{t['trials_per_s']:.2f}",
                 f"{t['runs_per_trial']} runs/trial; serial {t['serial_trials_per_s']:.2f}:"
                 f" {t['ratio_to_serial']:.2f}x; sampler {t['sampler_ms_per_trial']:.1f}"
                 " ms/trial"))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=64, help="grid points of the sweep (64)")
    ap.add_argument("--duration", type=float, default=2.0, help="sim seconds per run (2)")
    ap.add_argument("--tiny", type=int, default=1000, help="empty tasks (1000)")
    ap.add_argument("--trials", type=int, default=8, help="tuner trials (8)")
    ap.add_argument("--runs-per-trial", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=2,
                    help="passes of each Dask sweep, the fastest counts (2)")
    ap.add_argument("--scheduler", action="store_true",
                    help="also the sweep on a 'dask scheduler' + one 'dask worker' process")
    ap.add_argument("--scheduler-defaults", action="store_true",
                    help="with --scheduler: also with Dask's default settings in those processes")
    ap.add_argument("--big", type=int, default=0, metavar="N",
                    help="also one sweep of N runs of 10 s on 2 workers, start to end (0: no)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    res: dict = {"machine": machine(), "config": {
        "params": str(CONFIG.relative_to(ROOT)), "runs": args.runs, "duration_s": args.duration,
        "control_rate_hz": 2000.0, "tiny_tasks": args.tiny, "trials": args.trials,
        "runs_per_trial": args.runs_per_trial}}
    plan = plan_of(args.runs, args.duration)
    # The first calls load numba and its cache (about 1 s of CPU, paid once per process):
    # out of the timed passes, as warm() keeps them out of the workers'.
    serial(plan_of(8, args.duration))
    before = serial(plan)
    # Before any Dask thread, so that forking is safe; paired with serial passes, as the
    # Dask sweeps are.
    cpasses, cserials = [], [before]
    for _ in range(args.repeats):
        cpasses.append(parallel_ceiling(plan, 2))
        cserials.append(serial(plan))
    ceiling = {**max(cpasses, key=lambda c: c["runs_per_s"]), **_paired(cpasses, cserials)}
    res["dask"] = {}
    between: list[dict] = []
    for n in (1, 2):
        t0 = time.perf_counter()
        with Cluster(workers=n) as cluster:
            start = time.perf_counter() - t0
            warm(cluster)
            d = dask_sweep(cluster, plan, None, args.repeats, paired=True)
            d["cluster_start_s"] = start
            res["dask"][str(n)] = d
            between.extend(d["serial_passes"])
            if n == 2:
                res["dask"]["2_batch1"] = dask_sweep(cluster, plan, 1, args.repeats)
                run_ms = before["ms_per_run"]
                res["overhead"] = overhead(cluster, args.tiny, run_ms)
                res["tune"] = tuner(cluster, args.trials, args.runs_per_trial, args.duration,
                                    before["runs_per_s"])
    if args.scheduler:
        res["dask"]["scheduler_1"] = scheduler_sweep(plan, args.repeats)
        if args.scheduler_defaults:
            res["dask"]["scheduler_1_defaults"] = scheduler_sweep(plan, args.repeats, False)
    if args.big:
        res["big"] = big_sweep(args.big, 10.0)
    after = serial(plan)
    bare = serial(plan, bare=True)
    # The fastest serial pass is the baseline, as the fastest pass of each Dask sweep counts:
    # on this shared machine one pass of the same loop varies by up to 25 %.
    passes = [*cserials, *between, after]
    base = max(p["runs_per_s"] for p in passes)
    cpu_base = min(p["cpu_ms_per_run"] for p in passes)
    res["serial"] = {"before": before, "after": after, "between": between, "bare": bare,
                     "runs_per_s_all": [p["runs_per_s"] for p in passes], "runs_per_s": base,
                     "cpu_ms_per_run": cpu_base}
    ceiling["ratio_to_serial"] = ceiling["runs_per_s"] / base
    ceiling["cpu_ratio_to_serial"] = ceiling["cpu_ms_per_run"] / cpu_base
    res["parallel_ceiling"] = ceiling
    for d in res["dask"].values():
        d["ratio_to_serial"] = d["runs_per_s"] / base
        # CPU per run against the serial loop's: Dask's cost, whatever share of the
        # machine the pass got.
        d["cpu_ratio_to_serial"] = d["cpu_ms_per_run"] / cpu_base
    res["scaling_2_vs_1"] = res["dask"]["2"]["runs_per_s"] / res["dask"]["1"]["runs_per_s"]
    res["batching_gain_2_workers"] = (res["dask"]["2"]["runs_per_s"]
                                      / res["dask"]["2_batch1"]["runs_per_s"])
    d1, d2 = res["dask"]["1"], res["dask"]["2"]
    res["targets"] = [
        ["a run on 1 Dask worker costs <= 1.2x in process",
         f"{1 / d1['paired_ratio']:.2f}x", f"median of {len(d1['paired_ratios'])} passes, each"
         f" against the serial passes beside it ({_range(d1, True)}); fastest pass against"
         f" the fastest serial {1 / d1['ratio_to_serial']:.2f}x", 1 / d1["paired_ratio"] <= 1.2],
        ["2 workers on 2 cores >= 1.7x serial throughput",
         f"{d2['paired_ratio']:.2f}x", f"paired, as above ({_range(d2)}); fastest against"
         f" fastest {d2['ratio_to_serial']:.2f}x; 2 plain processes, no Dask, paired: "
         f"{ceiling['paired_ratio']:.2f}x", d2["paired_ratio"] >= 1.7]]
    if "scheduler_1" in res["dask"]:
        ds = res["dask"]["scheduler_1"]
        r = 1 / ds["paired_ratio"]
        res["targets"].append(["a run on 1 'dask worker' behind --scheduler costs <= 1.2x",
                               f"{r:.2f}x", f"paired ({_range(ds, True)}); fastest against"
                               f" fastest {1 / ds['ratio_to_serial']:.2f}x", r <= 1.2])
    if "big" in res:
        b = res["big"]
        res["targets"].append([f"{b['runs']}-run sweep of 10 s paper runs, 2 workers, < 45 s",
                               f"{b['wall_s']:.1f} s", f"serial {b['runs'] / base:.0f} s at "
                               f"{base:.1f} runs/s", b["wall_s"] < 45.0 if b["runs"] >= 10000
                               else None])
    t = res["tune"]
    t["serial_trials_per_s"] = base / t["runs_per_trial"]
    t["ratio_to_serial"] = t["trials_per_s"] / t["serial_trials_per_s"]
    res["machine"]["loadavg_at_end"] = list(os.getloadavg())
    show(res)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        res["headlines"] = headlines(res)
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


def show(r: dict) -> None:
    m, c, s = r["machine"], r["config"], r["serial"]
    print(f"{m['cpu']}, {m['cores']} cores, load {m['loadavg_at_start'][0]:.2f} -> "
          f"{m['loadavg_at_end'][0]:.2f}; {c['runs']} runs of {c['duration_s']:g} s "
          f"({c['params']}, 2 kHz)")
    print(f"{'':34}{'runs/s':>9}{'x serial':>10}{'cores':>7}{'CPU/run':>9}  notes")
    print(f"{'serial, in process (baseline)':34}{s['runs_per_s']:9.2f}{1.0:10.2f}"
          f"{max(s['before']['cores_used'], s['after']['cores_used']):7.2f}"
          f"{1.0:9.2f}  passes {', '.join(f'{x:.0f}' for x in s['runs_per_s_all'])}"
          f" (the fastest counts); {s['cpu_ms_per_run']:.1f} ms CPU per run")
    print(f"{'  the task function alone':34}{s['bare']['runs_per_s']:9.2f}"
          f"{s['bare']['runs_per_s'] / s['runs_per_s']:10.2f}  run_batch: no check, no table")
    c = r["parallel_ceiling"]
    print(f"{'2 plain processes, no Dask':34}{c['runs_per_s']:9.2f}"
          f"{c['ratio_to_serial']:10.2f}{c['cores_used']:7.2f}"
          f"{c['cpu_ratio_to_serial']:9.2f}  the serial loop in each: 2 workers' ceiling;"
          f" paired {c['paired_ratio']:.2f}x")
    for k, label in (("1", "Dask, 1 worker"), ("2", "Dask, 2 workers"),
                     ("2_batch1", "Dask, 2 workers, 1 run per task"),
                     ("scheduler_1", "--scheduler, 1 'dask worker'"),
                     ("scheduler_1_defaults", "  the same, Dask's defaults")):
        if k not in r["dask"]:
            continue
        d = r["dask"][k]
        note = (f"batch {d['batch']}" + (f", cluster start {d['cluster_start_s']:.2f} s (once)"
                                          if "cluster_start_s" in d else "")
                + (f"; paired {d['paired_ratio']:.2f}x (CPU {d['paired_cpu_ratio']:.2f}x)"
                   if "paired_ratio" in d else ""))
        print(f"{label:34}{d['runs_per_s']:9.2f}{d['ratio_to_serial']:10.2f}"
              f"{d['cores_used']:7.2f}{d['cpu_ratio_to_serial']:9.2f}  {note}")
    print("(cores: CPU s per wall s the pass got; CPU/run: CPU per run, workers + client +"
          " scheduler, against the serial loop's)")
    print(f"scaling 2 vs 1 worker: {r['scaling_2_vs_1']:.2f}x; batching gain on 2 workers: "
          f"{r['batching_gain_2_workers']:.2f}x")
    o = r["overhead"]
    print(f"Dask overhead per task: {o['ms_per_task_throughput']:.2f} ms at full throughput "
          f"({o['tasks_per_s']:.0f} empty tasks/s on 2 workers), round trip "
          f"{o['round_trip_ms_p50']:.2f} ms; = {100 * o['fraction_of_one_run']:.1f} % of one run"
          f"; under 5 % from {o['batch_for_5pct']} runs per task")
    if "big" in r:
        b = r["big"]
        print(f"sweep of {b['runs']} runs of {b['duration_s']:g} s on {b['workers']} workers, "
              f"start to end: {b['wall_s']:.1f} s ({b['runs_per_s']:.0f} runs/s; load "
              f"{b['load_at_start']:.2f} -> {b['load_at_end']:.2f})")
    t = r["tune"]
    print(f"tuner: {t['trials_per_s']:.2f} trials/s ({t['trials']} trials x "
          f"{t['runs_per_trial']} runs, {t['parallel']} at a time, {t['workers']} workers) = "
          f"{t['ratio_to_serial']:.2f}x the serial {t['serial_trials_per_s']:.2f} trials/s; "
          f"sampler {t['sampler_ms_per_trial']:.1f} ms per trial")


if __name__ == "__main__":
    sys.exit(main())
