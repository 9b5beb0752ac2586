"""``ssmr_experiment --foxglove PORT``: an offline run played on the live view (no ROS).

The rows of the run (``ssmr_study.closed_loop.COLUMNS``, the ground truth at each control
sample, and the command) are sent at ``speed`` times real time once a client has
subscribed to the pose, so that the whole run is seen from t = 0; the scene goes at
``scene_rate`` per sim second. The goal, the bound (46), Gamma and the limits are the
run's parameters.
"""

from __future__ import annotations

import sys
import threading
import time

from .view import Body, LiveView

WAIT_FOR_CLIENT = 600.0  # s: the longest the run waits for a viewer before it gives up


class _Subscribed:
    """A foxglove ServerListener: set once a client subscribes to ``topic``."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.event = threading.Event()

    def on_subscribe(self, client, channel) -> None:
        if channel.topic == self.topic:
            self.event.set()


def play(res, port: int, speed: float, scene_rate: float = 10.0,
         wait: float = WAIT_FOR_CLIENT) -> int:
    """Serve ``res`` (an ``ssmr_study.experiment.Result``) on ``port``; the rows sent."""
    ctrl, sim = res.controller, res.sim
    listener = _Subscribed("/ssmr/tf")
    view = LiveView(port, Body(sim.a, sim.b, sim.half_track, sim.wheel_radius),
                    listener=listener)
    try:
        view.set_goal(ctrl.goal, ctrl.position_bound())
        view.set_limits(ctrl.gamma, ctrl.v_max, ctrl.omega_max)
        print(f"ssmr_experiment: live view: {view.url} (waiting for a viewer)",
              file=sys.stderr, flush=True)
        if not listener.event.wait(wait):
            print(f"ssmr_experiment: no viewer subscribed within {wait:g} s", file=sys.stderr)
            return 0
        c = res.column
        t, x, y, th = c("t"), c("X"), c("Y"), c("theta")
        v_y, om, cv, co = c("v_y"), c("omega"), c("cmd_v_x"), c("cmd_omega")
        start = time.monotonic()
        next_scene = 0.0
        for i in range(len(t)):
            delay = start + (t[i] - t[0]) / speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            ns = int(round(t[i] * 1e9))
            scene = t[i] >= next_scene - 1e-9
            if scene:
                next_scene = t[i] + 1.0 / scene_rate
            view.pose(ns, float(x[i]), float(y[i]), float(th[i]), scene)
            view.command(ns, float(cv[i]), float(co[i]))
            view.icr(ns, float(-v_y[i] / om[i]) if abs(om[i]) > 0.05 else float("nan"))
        print(f"ssmr_experiment: played {len(t)} samples at x{speed:g}", file=sys.stderr)
        return len(t)
    except KeyboardInterrupt:  # Ctrl-C ends the playback, not the run (its outputs are written)
        print("ssmr_experiment: playback stopped", file=sys.stderr)
        return 0
    finally:
        view.close()
