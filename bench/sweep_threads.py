#!/usr/bin/env python3
"""Where a sweep's CPU goes: every thread of every process, idle and during a sweep.

The CPU of each thread (``/proc/PID/task/TID/stat``) of this process (the client, and the
embedded cluster's scheduler and nannies on its event loop) and of the worker processes,
around ``--idle`` s of an idle cluster and around each of ``--repeats`` sweeps of ``--runs``
10 s paper runs (bench_sweep.py's plan), against the serial in-process CPU per run measured
first. ``--config JSON``: Dask settings on top (e.g. ``'{"distributed.admin.tick.interval":
"20ms"}'``, Dask's default, against the sweep's). The figures of bench/README.md's "On Dask".

    .venv/bin/python bench/sweep_threads.py --workers 2 --runs 1000 --repeats 2 --idle 5
"""
import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
TCK = os.sysconf("SC_CLK_TCK")


def tree(pid):
    out = [pid]
    for p in os.listdir("/proc"):
        if p.isdigit():
            try:
                st = open(f"/proc/{p}/stat").read()
            except OSError:
                continue
            if int(st.rsplit(")", 1)[1].split()[1]) == pid:
                out += tree(int(p))
    return out


def snap(pids):
    d = {}
    for pid in pids:
        try:
            cmd = open(f"/proc/{pid}/cmdline").read().replace("\0", " ")
            for t in os.listdir(f"/proc/{pid}/task"):
                f = open(f"/proc/{pid}/task/{t}/stat").read().rsplit(")", 1)[1].split()
                d[(pid, int(t))] = (cmd, (int(f[11]) + int(f[12])) / TCK)
        except OSError:
            pass
    return d


def thread_names():
    return {t.native_id: t.name for t in threading.enumerate()}


def report(cl, pids, s0, s1, per, unit):
    names = thread_names()
    for v in cl.client.run(thread_names).values():
        names.update(v)
    try:
        names.update(cl.client.run_on_scheduler(thread_names))
    except Exception:
        pass
    byproc = {}
    tot = 0
    for k, (cmd, cpu) in s1.items():
        dc = cpu - s0.get(k, (0, 0))[1]
        tot += dc
        byproc.setdefault((k[0], cmd), []).append((k[1], dc))
    for (pid, cmd), ths in byproc.items():
        s = sum(c for _, c in ths)
        kind = "worker" if "multiprocessing" in cmd else "client"
        print(f"  {pid} {kind}: {1e3*s/per:.3f} {unit}  " + ", ".join(
            f"{names.get(n, n)}:{1e3*c/per:.3f}" for n, c in sorted(ths, key=lambda x: -x[1]) if c > 0))
    return tot


def main():
    from bench_sweep import plan_of, warm

    from ssmr_study.experiment import run_point
    from ssmr_study.sweep import Cluster, run_batch, run_sweep
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--batch", type=int, default=None)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--extra-pids", default="")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--idle", type=float, default=0)
    ap.add_argument("--noserial", action="store_true")
    ap.add_argument("--config", default="{}")
    a = ap.parse_args()
    import json

    import dask

    dask.config.set(json.loads(a.config))
    plan = plan_of(a.runs, 10.0)
    pts = plan.points()
    ser = float("nan")
    if not a.noserial:
        c0, t0 = time.process_time(), time.perf_counter()
        run_batch(run_point, plan.base, plan.fixed, pts, plan.duration, plan.control_rate)
        ser = (time.process_time() - c0) / a.runs
        print(f"serial: {1e3*ser:.3f} ms CPU/run, {1e3*(time.perf_counter()-t0)/a.runs:.3f} wall")
    with Cluster(workers=a.workers, scheduler=a.scheduler) as cl:
        warm(cl)
        pids = tree(os.getpid()) + [int(x) for x in a.extra_pids.split(",") if x]
        if a.idle:
            s0 = snap(pids)
            time.sleep(a.idle)
            s1 = snap(pids)
            print(f"idle {a.idle} s:")
            report(cl, pids, s0, s1, a.idle, "ms CPU/s")
        for _ in range(a.repeats):
            s0 = snap(pids)
            t0 = time.perf_counter()
            with tempfile.TemporaryDirectory() as d:
                run_sweep(plan, Path(d), run_point, cluster=cl, batch=a.batch, progress=False)
            wall = time.perf_counter() - t0
            s1 = snap(pids)
            print(f"sweep wall {wall:.2f} s = {1e3 * wall / a.runs:.3f} ms/run "
                  f"({a.runs / wall:.1f} runs/s, {ser * a.runs / wall:.3f}x serial)")
            tot = report(cl, pids, s0, s1, a.runs, "ms/run")
            print(f"  total CPU {1e3*tot/a.runs:.3f} ms/run; serial {1e3*ser:.3f}")


if __name__ == "__main__":
    main()
