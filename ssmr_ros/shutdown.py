"""SIGINT and SIGTERM as a request to stop that the node's own loop checks.

rclpy's default handlers shut the context down from another thread at any moment, so a
publish already under way fails ("publisher's context is invalid") and the process ends
with a traceback and code 1. With these handlers the signal only sets a flag; the loop sees
it at its next wake-up (every ``POLL`` s at most), leaves, and the node ends in order: a last
stop command, the summary, ``destroy_node``, ``shutdown``, exit code 0. A second signal
raises ``KeyboardInterrupt`` at once, for a user who does not want to wait.
"""

from __future__ import annotations

import os
import re
import signal
import sys
import tempfile
from types import FrameType

POLL = 0.1  # s: the longest a loop waits in the executor before it looks at the flag


class StopRequest:
    """Set by SIGINT or SIGTERM once :meth:`install` ran; false until then."""

    def __init__(self) -> None:
        self.signal: str | None = None

    def install(self) -> StopRequest:
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)
        return self

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        if self.signal is not None:
            raise KeyboardInterrupt
        self.signal = signal.Signals(signum).name

    def __bool__(self) -> bool:
        return self.signal is not None


def _rcl_text(exc: BaseException) -> str:
    """rcl's message without its source locations (", at /project/src/parse.c:435")."""
    return re.sub(r",? at /\S+\.c:\d+", "", str(exc)).strip()


def init_ros(args: list[str] | None, prog: str | None = None, summary: str = "",
             spec=None) -> StopRequest:
    """``rclpy.init`` without rclpy's signal handlers, ours installed instead.

    With ``prog`` and ``spec``, the command line is checked first (``node_cli``): ``--help``
    exits 0, a bad argument or a missing ``--params-file`` exits 2 with one line, and so
    does a file or ``-p`` rcl cannot parse (instead of rclpy's traceback).
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    if prog is not None and spec is not None:
        from .node_cli import UsageError, check_argv, fail

        try:
            check_argv(prog, list(sys.argv if args is None else args), summary, spec)
        except UsageError as exc:
            fail(prog, str(exc))
    stop = StopRequest().install()
    if prog is None:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        return stop
    # rcl logs "Failed to parse global arguments" on stderr before it raises: held back,
    # so that a bad argument gives our one line; passed on when rclpy starts.
    with tempfile.TemporaryFile() as held:
        saved = os.dup(2)
        sys.stderr.flush()
        os.dup2(held.fileno(), 2)
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
            error = None
        except Exception as exc:  # noqa: BLE001 - RCLError, UnknownROSArgsError: bad --ros-args
            error = exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        if error is None:
            held.seek(0)
            sys.stderr.buffer.write(held.read())
            sys.stderr.flush()
            return stop
    from .node_cli import fail

    if type(error).__name__ == "UnknownROSArgsError":
        bad = str(error).strip("[]").replace("'", "").replace(",", "")  # "['--bogus']"
        fail(prog, f"unknown ROS arguments: {bad} (see --help)")
    fail(prog, f"cannot start ROS: {_rcl_text(error)}")
    return stop  # not reached: fail() exits
