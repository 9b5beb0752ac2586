"""plot.png drawn beside the run: a process forked when the command starts.

Importing matplotlib and drawing the figure cost more than a short run itself. On a machine
with a second core they need not wait for it: ``ssmr_experiment`` forks this process first
(:func:`prestart`, once numpy is imported and before the run's modules are; only while the
process has a single thread, so that the fork is safe: :mod:`ssmr_study.experiment_cli`).
The child imports matplotlib and makes the blank figure (:func:`ssmr_study.plotting.blank`,
:func:`~ssmr_study.plotting.warm_up`) while the parent imports, runs and computes the
metrics, then draws what the parent sends through a pipe
(:func:`ssmr_study.plotting.prepare`, a pickled dict of about 0.5 MB, whatever the run's
length) while the parent writes the trajectory. The parent waits for it before it returns:
the figure is complete when the command ends, and a failure to draw it is the command's
error (:class:`PlotError`), said after the other outputs are written.

This module imports nothing but the standard library, as it runs before the heavy imports.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import select
import signal
import struct
import sys
import traceback
from pathlib import Path
from typing import Any

_HEADER = struct.Struct("<Q")  # the length of the pickled message that follows
PIPE_SIZE = 1 << 20  # bytes; Linux's default /proc/sys/fs/pipe-max-size

#: The process :func:`prestart` forked, until :func:`take` hands it over.
_early: PlotProcess | None = None


class PlotError(RuntimeError):
    """The figure was not drawn (the message says why)."""


def _read_exactly(fd: int, n: int) -> bytes | None:
    chunks, got = [], 0
    while got < n:
        b = os.read(fd, min(n - got, 1 << 20))
        if not b:
            return None
        chunks.append(b)
        got += len(b)
    return b"".join(chunks)


def _child(r: int, w: int) -> int:
    """The forked process: import matplotlib, make the blank figure, then draw the one
    message read from ``r`` (none: cancelled) and write the outcome on ``w``."""
    import gc

    gc.disable()  # a short-lived process; its garbage goes with it
    try:
        from ssmr_study import plotting

        plotting.skip_artist_docstrings()  # a third of matplotlib's import time
        fig = plotting.blank()
        for _ in plotting.warm_up(fig):  # while the run goes on, no longer
            if select.select([r], [], [], 0)[0]:
                break
        head = _read_exactly(r, _HEADER.size)
        msg = None if head is None else _read_exactly(r, _HEADER.unpack(head)[0])
        if msg is None:  # cancelled, or the parent ended before it sent all
            return 0
        spec, path = pickle.loads(msg)
        plotting.draw(spec, Path(path), fig)
        outcome = b"ok"
    except BaseException as exc:  # every failure goes to the parent, in one line
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        outcome = f"error {last}".encode()
    try:
        os.write(w, outcome)
    except OSError:  # the parent is gone
        pass
    return 0 if outcome == b"ok" else 1


class PlotProcess:
    """A forked process that draws one figure: :meth:`submit` it, then :meth:`result`;
    :meth:`close` ends it either way (cancelled if nothing was submitted)."""

    def __init__(self) -> None:
        r_data, w_data = os.pipe()
        r_res, w_res = os.pipe()
        try:  # room for the whole message (about 0.5 MB): submit() never waits for the child
            import fcntl

            fcntl.fcntl(w_data, fcntl.F_SETPIPE_SZ, PIPE_SIZE)
        except (ImportError, AttributeError, OSError):  # not Linux, or a lower limit:
            pass  # submit() may wait for the child to read
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child never returns into the caller's code
            code = 1
            try:
                os.close(w_data)
                os.close(r_res)
                code = _child(r_data, w_res)
            finally:
                for f in (sys.stdout, sys.stderr):  # what the child printed (warnings)
                    with contextlib.suppress(Exception):
                        f.flush()
                os._exit(code)
        os.close(r_data)
        os.close(w_res)
        self.pid: int | None = pid
        self._w: int | None = w_data
        self._r = r_res
        self._path: Path | None = None

    def submit(self, spec: dict[str, Any], path: Path) -> None:
        """Send the figure to draw (:func:`ssmr_study.plotting.prepare`) into ``path``."""
        if self._w is None:
            raise PlotError(f"{path}: not drawn: the drawing process was closed")
        msg = pickle.dumps((spec, str(path)), protocol=pickle.HIGHEST_PROTOCOL)
        self._path = Path(path)
        try:
            with os.fdopen(self._w, "wb", closefd=True) as f:
                self._w = None
                f.write(_HEADER.pack(len(msg)))
                f.write(msg)
        except BrokenPipeError:  # it ended before reading: result() says how
            pass

    def result(self) -> Path:
        """Wait for the figure: its path, or :class:`PlotError`."""
        path = self._path
        if path is None:
            raise PlotError("nothing was submitted to draw")
        chunks = []
        while b := os.read(self._r, 65536):
            chunks.append(b)
        outcome = b"".join(chunks).decode(errors="replace")
        status = self._reap()
        if outcome == "ok":
            return path
        if outcome.startswith("error "):
            raise PlotError(f"{path}: not drawn: {outcome[6:]}")
        raise PlotError(f"{path}: not drawn: the drawing process {_ended(status)}")

    def close(self) -> None:
        """End the process and reap it: killed if nothing was submitted (it holds nothing
        but a blank figure, and may still be importing matplotlib), else once it is done
        (a figure half written is no figure)."""
        if self._w is not None:
            os.close(self._w)
            self._w = None
            if self.pid is not None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(self.pid, signal.SIGKILL)
        if self.pid is not None:
            self._reap()

    def _reap(self) -> int:
        if self._r is not None:
            os.close(self._r)
            self._r = None
        pid, self.pid = self.pid, None
        if pid is None:
            return 0
        return os.waitpid(pid, 0)[1]

    def __enter__(self) -> PlotProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _ended(status: int) -> str:
    if os.WIFSIGNALED(status):
        return f"was killed by signal {os.WTERMSIG(status)}"
    return f"exited with status {os.waitstatus_to_exitcode(status)} without a figure"


#: Options after which ``ssmr_experiment`` draws no plot.png of a single run.
_NO_PLOT = ("--no-plot", "-h", "--help", "--sweep", "--seeds", "--starts")


def wanted(argv: list[str]) -> bool:
    """Whether the command line ``argv`` (of ``ssmr_experiment``) will draw one run's plot:
    a guess before parsing it, on the safe side (a process not used is closed)."""
    if not argv or argv[0] == "plot":
        return False
    return not any(a.split("=", 1)[0] in _NO_PLOT for a in argv)


def _threads() -> int:
    """Threads of this process (1 where /proc does not say)."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return 1


def prestart(argv: list[str]) -> None:
    """Fork the drawing process now if ``argv`` will draw a plot, this system can fork and
    this process has a single thread (a fork copies only the calling thread: a lock another
    one held would stay locked in the child); else the figure is drawn in the command's
    own process."""
    global _early
    if _early is None and hasattr(os, "fork") and wanted(argv) and _threads() == 1:
        try:
            _early = PlotProcess()
        except OSError:  # no process to spare: drawn in process
            _early = None


def take() -> PlotProcess | None:
    """The process :func:`prestart` forked (once), or None."""
    global _early
    p, _early = _early, None
    return p
