"""SIGINT and SIGTERM as a request to stop that the node's own loop checks.

rclpy's default handlers shut the context down from another thread at any moment, so a
publish already under way fails ("publisher's context is invalid") and the process ends
with a traceback and code 1. With these handlers the signal only sets a flag; the loop sees
it at its next wake-up (every ``POLL`` s at most), leaves, and the node ends in order: a last
stop command, the summary, ``destroy_node``, ``shutdown``, exit code 0. A second signal
raises ``KeyboardInterrupt`` at once, for a user who does not want to wait.
"""

from __future__ import annotations

import re
import signal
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


class RosArgumentError(ValueError):
    """The ROS arguments (a ``--params-file``, a ``-p``, a remap) cannot be used; one line."""


def _params_files(args: list[str]) -> list[str]:
    """The files of ``--params-file`` among the ``--ros-args`` of ``args``."""
    out = []
    ros = False
    for i, a in enumerate(args):
        if a == "--ros-args":
            ros = True
        elif a == "--":
            ros = False
        elif ros and a == "--params-file" and i + 1 < len(args):
            out.append(args[i + 1])
    return out


def init_ros(args: list[str] | None) -> StopRequest:
    """``rclpy.init`` without rclpy's signal handlers, ours installed instead.

    Parameter files that are no YAML at all are refused first, in one line (rcl would print
    its own error and raise); whatever else rcl refuses raises :class:`RosArgumentError`
    with rcl's reason.
    """
    import sys

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from .yaml_params import read_yaml

    argv = sys.argv if args is None else args
    for path in _params_files(argv):
        try:
            read_yaml(path)
        except ValueError as exc:
            raise RosArgumentError(str(exc)) from None
    stop = StopRequest().install()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:  # rclpy's RCLError: "failed to initialize rcl: ..."
        # rcl's message ends with where in its C source it failed: of no use to a user.
        text = re.sub(r", at /\S+:\d+", "", " ".join(str(exc).split()))
        raise RosArgumentError(f"cannot start ROS: {text}") from None
    return stop
