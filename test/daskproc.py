"""A real Dask cluster for tests: ``dask scheduler`` and ``dask worker`` as processes.

The scheduler listens on a free port (``--port 0``, its address read from its scheduler
file); every process runs in its own session, so :meth:`DaskProcesses.close` ends it and
all it started.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from patience import patience

DASK = str(Path(sys.executable).with_name("dask"))


def wait_until(cond, timeout: float, step: float = 0.02) -> bool:
    """Poll ``cond`` until it holds or ``timeout`` s pass; the last answer."""
    end = time.monotonic() + patience(timeout)
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return bool(cond())


def live_members(pgid: int) -> list[int]:
    """Processes of group ``pgid`` that have not exited (zombies left out)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] != "Z" and int(fields[2]) == pgid:
            out.append(int(d.name))
    return out


def end(proc: subprocess.Popen, timeout: float = 20.0) -> None:
    """SIGTERM to ``proc``'s session, SIGKILL after ``timeout``."""
    for sig, wait in ((signal.SIGTERM, patience(timeout)), (signal.SIGKILL, patience(10.0))):
        if proc.poll() is not None and not live_members(proc.pid):
            return
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait)
        except subprocess.TimeoutExpired:
            continue
        wait_until(lambda: not live_members(proc.pid), wait)


class DaskProcesses:
    """``dask scheduler`` + ``workers`` x ``dask worker`` (one thread each) on 127.0.0.1."""

    def __init__(self, tmp: Path, workers: int = 2, nanny: bool = True) -> None:
        self.tmp = Path(tmp)
        self.tmp.mkdir(parents=True, exist_ok=True)
        sfile = self.tmp / "scheduler.json"
        self.procs: list[subprocess.Popen] = []
        self.workers: list[subprocess.Popen] = []
        self.client = None
        # The plain-Python path: slow enough runs for the tests to kill things mid-sweep
        # (and the compiled runs in the test process must give the same rows).
        env = dict(os.environ, PYTHONUNBUFFERED="1", SSMR_NUMBA="0")
        try:
            self.procs.append(self._start(
                [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0",
                 "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(sfile)],
                "scheduler.log", env))
            assert wait_until(lambda: _address(sfile) is not None, 120, 0.1), \
                (self.tmp / "scheduler.log").read_text()
            self.address = _address(sfile)
            for i in range(workers):
                p = self._start([DASK, "worker", self.address, "--host", "127.0.0.1",
                                 "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                 "--name", f"w{i}", "--nanny" if nanny else "--no-nanny"],
                                f"worker{i}.log", env)
                self.procs.append(p)
                self.workers.append(p)
            from distributed import Client

            self.client = Client(self.address, timeout=patience(60))
            self.client.wait_for_workers(workers, timeout=patience(120))
        except BaseException:
            self.close()
            raise

    def _start(self, cmd: list[str], log: str, env: dict) -> subprocess.Popen:
        with open(self.tmp / log, "wb") as f:
            return subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, env=env,
                                    start_new_session=True)

    def worker_pids(self) -> dict[str, int]:
        """Worker address -> pid of the process that runs its tasks."""
        return self.client.run(os.getpid)

    def n_workers(self) -> int:
        return len(self.client.scheduler_info()["workers"])

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        for p in reversed(self.procs):
            end(p)


def _address(sfile: Path) -> str | None:
    try:
        return json.loads(sfile.read_text())["address"]
    except (OSError, ValueError, KeyError):
        return None


def module_cluster(tmp_path_factory):
    """Body of a module fixture: a `dask scheduler` and two `dask worker` processes, ended
    after the module (``yield from module_cluster(tmp_path_factory)``)."""
    cluster = DaskProcesses(tmp_path_factory.mktemp("dask"), workers=2)
    yield cluster
    cluster.close()
