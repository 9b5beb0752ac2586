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
from collections.abc import Callable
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
    message read from ``r`` (none: cancelled) and write the outcome on ``w``.

    With a second core it forks a helper (:class:`_Helper`) once the blank figure is made:
    each then draws half of the figure (:data:`ssmr_study.plotting.HALVES`), and this one
    lays the helper's half over its own and writes the file."""
    import gc

    gc.disable()  # a short-lived process; its garbage goes with it
    helper = None
    try:
        from ssmr_study import plotting

        plotting.skip_artist_docstrings()  # a third of matplotlib's import time
        fig = plotting.blank()
        helper = _Helper.start(fig, (r, w))
        mine = None if helper is None else plotting.HALVES["top"]
        for _ in plotting.warm_up(fig, mine):  # while the run goes on, no longer
            if select.select([r], [], [], 0)[0]:
                break
        head = _read_exactly(r, _HEADER.size)
        msg = None if head is None else _read_exactly(r, _HEADER.unpack(head)[0])
        if msg is None:  # cancelled, or the parent ended before it sent all
            return 0
        if helper is not None:
            helper.send(head + msg)
        spec, path = pickle.loads(msg)
        if helper is None:
            plotting.draw(spec, Path(path), fig)
        else:
            top = plotting.render_half(spec, fig, "top")
            bottom = helper.pixels()
            if bottom is None:  # it failed: the whole figure here (its error, if any)
                plotting.draw(spec, Path(path), plotting.blank())
            else:
                plotting.save_pixels(plotting.overlay(top, bottom, fig), Path(path), fig)
        outcome = b"ok"
    except BaseException as exc:  # every failure goes to the parent, in one line
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        outcome = f"error {last}".encode()
    try:
        os.write(w, outcome)
    except OSError:  # the parent is gone
        pass
    if helper is not None:
        helper.close()
    return 0 if outcome == b"ok" else 1


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class _Helper:
    """The second drawing process, forked by the first (:func:`_child`) from its blank
    figure, matplotlib imported: it draws the bottom half of the figure when the message
    comes (forwarded by the first) into memory both share, and says ``ok``.

    The figure's drawing is half the command's time after the run (0.2 s of CPU, 0.1 s
    each half); the two halves share no pixel, so laid over each other they are the
    figure drawn whole, to the byte of plot.png (test/test_experiment_outputs.py)."""

    def __init__(self, fig, inherited: tuple[int, ...]) -> None:
        import mmap

        import numpy as np

        w, h = fig.canvas.get_width_height(physical=True)
        self.shape = (int(h), int(w), 4)
        self.mem = mmap.mmap(-1, int(np.prod(self.shape)))  # MAP_SHARED | MAP_ANONYMOUS
        # The command's pipes are not the helper's own.
        pid, w_data, r_res = _fork(inherited, lambda r, w: self._draw(fig, r, w))
        self.pid: int | None = pid
        self._w: int | None = w_data
        self._r: int | None = r_res

    @classmethod
    def start(cls, fig, inherited: tuple[int, ...]) -> _Helper | None:
        """The helper, if this machine has a second core for it and the fork is safe."""
        if not hasattr(os, "fork") or _cores() < 2 or _threads() != 1:
            return None
        try:
            return cls(fig, inherited)
        except OSError:
            return None

    def _draw(self, fig, r: int, w: int) -> int:
        import numpy as np

        from ssmr_study import plotting

        for _ in plotting.warm_up(fig, plotting.HALVES["bottom"]):
            if select.select([r], [], [], 0)[0]:
                break
        head = _read_exactly(r, _HEADER.size)
        msg = None if head is None else _read_exactly(r, _HEADER.unpack(head)[0])
        if msg is None:  # cancelled: the first process ended
            return 0
        spec, _ = pickle.loads(msg)
        try:
            pixels = plotting.render_half(spec, fig, "bottom")
            np.frombuffer(self.mem, dtype=np.uint8).reshape(self.shape)[...] = pixels
            outcome = b"ok"
        except Exception:  # the first process draws it all again, and says the error
            outcome = b"error"
        with contextlib.suppress(OSError):
            os.write(w, outcome)
        return 0

    def send(self, msg: bytes) -> None:
        """Forward the command's message (header and pickle) to the helper."""
        try:
            with os.fdopen(self._w, "wb", closefd=True) as f:
                self._w = None
                f.write(msg)
        except BrokenPipeError:  # it ended: pixels() says so
            pass

    def pixels(self):
        """The helper's half (rows by columns by RGBA), or None if it has none."""
        import numpy as np

        if self._r is None:
            return None
        outcome = os.read(self._r, 16)
        if outcome != b"ok":
            return None
        return np.frombuffer(self.mem, dtype=np.uint8).reshape(self.shape)

    def close(self) -> None:
        """End it (a closed pipe: it stops at its next look) and reap it."""
        for name in ("_w", "_r"):
            fd = getattr(self, name)
            if fd is not None:
                os.close(fd)
                setattr(self, name, None)
        if self.pid is not None:
            with contextlib.suppress(ChildProcessError):
                os.waitpid(self.pid, 0)
            self.pid = None


def _fork(close: tuple[int, ...],
          body: Callable[[int, int], int]) -> tuple[int, int, int]:
    """A child over two pipes: ``(pid, w_data, r_res)``. The child closes ``close`` and the
    parent's ends, runs ``body(r_data, w_res)`` and exits with its code (what it printed,
    warnings, flushed first); it never returns into the caller's code."""
    r_data, w_data = os.pipe()
    r_res, w_res = os.pipe()
    try:  # room for the whole message (about 0.5 MB): a send never waits for the child
        import fcntl

        fcntl.fcntl(w_data, fcntl.F_SETPIPE_SZ, PIPE_SIZE)
    except (ImportError, AttributeError, OSError):  # not Linux, or a lower limit:
        pass  # a send may wait for the child to read
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            for fd in (*close, w_data, r_res):
                os.close(fd)
            code = body(r_data, w_res)
        finally:
            for f in (sys.stdout, sys.stderr):
                with contextlib.suppress(Exception):
                    f.flush()
            os._exit(code)
    os.close(r_data)
    os.close(w_res)
    return pid, w_data, r_res


class PlotProcess:
    """A forked process that draws one figure: :meth:`submit` it, then :meth:`result`;
    :meth:`close` ends it either way (cancelled if nothing was submitted)."""

    def __init__(self) -> None:
        pid, w_data, r_res = _fork((), _child)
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

    @property
    def submitted(self) -> bool:
        """Whether a figure was submitted."""
        return self._path is not None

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
