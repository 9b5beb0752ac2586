"""Helpers for tests that start ROS processes: start them, capture topics, end them all."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

from patience import patience

from ssmr_common.procs import start_module, stop_group

ROOT = Path(__file__).resolve().parents[1]


def start(module: str, *args: str, env: dict, log: Path | None = None) -> subprocess.Popen:
    """``python -m module args`` in its own process group (so a test can signal it)."""
    return start_module(module, list(args), env, log, cwd=ROOT)


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 20.0) -> int:
    """Signal ``proc``, wait, kill if it hangs; returns its exit code."""
    return stop_group(proc, sig, patience(timeout))


class Capture:
    """An in-process rclpy node recording messages of some topics, spun in a thread."""

    def __init__(self, topics: dict, namespace: str = "", depth: int = 10000) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"capture_{os.getpid()}", namespace=namespace or None,
                                      context=self.context)
        self.msgs: dict[str, list] = {name: [] for name in topics}
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        for name, typ in topics.items():
            self.node.create_subscription(typ, name, self.msgs[name].append, qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._running = True
        self._thread.start()

    def _spin(self) -> None:
        while self._running and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def publisher(self, typ, name: str):
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        return self.node.create_publisher(
            typ, name, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))

    def wait_for(self, cond, timeout: float) -> bool:
        """Poll ``cond()`` until true, up to ``patience(timeout)`` s; its last value."""
        end = time.monotonic() + patience(timeout)
        while time.monotonic() < end:
            if cond():
                return True
            time.sleep(0.02)
        return cond()

    def close(self) -> None:
        self._running = False
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)
