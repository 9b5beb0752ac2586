"""Child processes in a process group of their own, so that a signal reaches the whole tree
(``ros2 run``, a shell and the node): started with their output in a log, ended with a
signal and, if they hang, SIGKILL. No ROS import: the demo, the benchmarks and the tests
share it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path


def start_process(argv: list[str], env: dict, log: Path | None = None,
                  cwd: Path | None = None) -> subprocess.Popen:
    """``argv`` in a new session; stdout and stderr into ``log`` (or nowhere)."""
    if log is None:
        return subprocess.Popen(argv, env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                                stderr=subprocess.STDOUT, start_new_session=True)
    with open(log, "wb") as out:  # the child has its own copy of the descriptor
        return subprocess.Popen(argv, env=env, cwd=cwd, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)


def start_module(module: str, args: list[str], env: dict, log: Path | None = None,
                 cwd: Path | None = None) -> subprocess.Popen:
    """``python -m module args`` with this interpreter (see :func:`start_process`)."""
    return start_process([sys.executable, "-m", module, *args], env, log, cwd)


def stop_group(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 20.0) -> int:
    """``sig`` to the process group of ``proc`` (SIGINT: a Ctrl-C), wait up to ``timeout`` s,
    then SIGKILL; its exit code."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()
    return proc.returncode
