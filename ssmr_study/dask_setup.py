"""Dask settings of sweeps, and the preload of the embedded LocalCluster's workers.

:data:`SWEEP_CONFIG` is what the embedded cluster runs with (``ssmr_study.sweep.Cluster``).
A ``dask scheduler`` and ``dask worker`` s started by hand (``--scheduler``) get the same
settings from the environment: ``python -m ssmr_study.dask_setup`` prints the ``export``
lines (:func:`environment`).

As a preload (``LocalCluster(preload=[this module])``): a Ctrl-C in a terminal reaches every
process of the foreground group. The client then writes the table and closes the cluster;
the workers leave that to it instead of dying with a KeyboardInterrupt traceback each.
Restarted workers run this again.
"""

from __future__ import annotations

import signal
import threading
from typing import Any

#: Nothing that polls faster than the work needs: on 2 cores every ms of Dask's CPU is taken
#: from the runs (bench/README.md). No sampling profiler in the workers and no work stealing
#: (batches of runs on one thread each need neither); the event loops' blockage tick (for
#: warnings a sweep does not log) every second, not 50 times a second; the memory limit
#: checked every second, not ten times; the system monitor (the dashboard's plots) every
#: 2 s. Idle, the scheduler and one worker then take about 8 and 3 ms of CPU a second,
#: against 45 and 25 with Dask's defaults.
SWEEP_CONFIG: dict[str, Any] = {
    # Dask's nannies start workers with MALLOC_TRIM_THRESHOLD_=65536. Setting it turns off
    # glibc's dynamic mmap threshold: each of a run's arrays above 128 KiB is then mapped
    # afresh and its pages faulted in, which made a run on a worker cost more CPU than in
    # process (bench/bench_sweep.py). Unset (None), a worker allocates as a plain process.
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
    "distributed.scheduler.work-stealing": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}


def environment(config: dict[str, Any] = SWEEP_CONFIG) -> dict[str, str]:
    """``config`` as Dask reads it from the environment (``DASK_A__B__C=value``).

    Dask lower-cases the variable's name, so a key that is an environment variable's name
    (``...pre-spawn-environ.MALLOC_TRIM_THRESHOLD_``) goes in its parent's value, a dict
    literal that Dask merges into its defaults."""
    env: dict[str, Any] = {}
    for k, v in config.items():
        *path, last = k.split(".")
        if last != last.lower():
            env.setdefault(tuple(path), {})[last] = v
        else:
            env[(*path, last)] = v

    def text(v: Any) -> str:
        if isinstance(v, dict):
            return "{" + ", ".join(f'"{k}": {x!r}' for k, x in v.items()) + "}"
        return str(v)

    return {"DASK_" + "__".join(p.upper().replace("-", "_") for p in path): text(v)
            for path, v in env.items()}


def dask_setup(worker: Any) -> None:
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


if __name__ == "__main__":
    import shlex

    for name, value in environment().items():
        print(f"export {name}={shlex.quote(value)}")
