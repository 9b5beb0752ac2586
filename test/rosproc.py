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


def run_lockstep_nodes(env: dict, tmp_path: Path, config: str, duration: float,
                       ctrl_args=(), sim_args=(), extra_topics: dict | None = None,
                       during=None, odom_rate: float = 50.0) -> Capture:
    """The controller and the simulator as two processes, lock-step, from ``config`` for
    ``duration`` s; a capture of ``odom`` and ``controller_state`` (and ``extra_topics``)
    holding every message of the run. With ``extra_topics`` (``/diagnostics``), one more of
    them after the run; ``during(cap)`` runs while the controller is still up."""
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64MultiArray

    cap = Capture({"odom": Odometry, "controller_state": Float64MultiArray,
                   **(extra_topics or {})})
    # odom_timeout is wall clock: a lock-step stall behind a slow reader is no fault.
    ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", config,
                 "-p", "odom_timeout:=10.0", "-p", "lockstep:=true", *ctrl_args,
                 env=env, log=tmp_path / "ctrl.log")
    sim = None
    try:
        assert cap.wait_for(lambda: cap.node.count_publishers("controller_state") >= 1, 30.0)
        sim = start("ssmr_sim.sim_node", "--ros-args", "--params-file", config,
                    "-p", "lockstep:=true", "-p", f"duration:={duration}",
                    "-p", "wait_subscribers:=2", *sim_args,
                    env=env, log=tmp_path / "sim.log")
        assert sim.wait(timeout=patience(120)) == 0, (tmp_path / "sim.log").read_text()
        n = round(duration * odom_rate) + 1
        assert cap.wait_for(lambda: len(cap.msgs["odom"]) >= n
                            and len(cap.msgs["controller_state"]) >= n, 20.0), (
            len(cap.msgs["odom"]), len(cap.msgs["controller_state"]))
        if extra_topics:
            # /diagnostics comes at 1 Hz (wall clock): wait for one after the run.
            k = len(cap.msgs["/diagnostics"])
            assert cap.wait_for(lambda: len(cap.msgs["/diagnostics"]) > k, 10.0)
        if during is not None:
            during(cap)  # the controller still up, its odometry period measured
    finally:
        if sim is not None:
            stop(sim)
        ctrl_rc = stop(ctrl, signal.SIGINT)
        cap.close()
    assert ctrl_rc == 0, (tmp_path / "ctrl.log").read_text()
    return cap
