"""``ssmr_experiment --foxglove PORT``: an offline run played on the live view (no ROS).

The rows of the run (``ssmr_study.closed_loop.COLUMNS``, the ground truth at each control
sample, and the command) are sent at ``speed`` times real time once a client has
subscribed to the pose, so that the whole run is seen from t = 0; the scene goes at
``scene_rate`` per sim second. Then the server stays until the viewer leaves (or Ctrl-C).
The goal, the bound (46), Gamma and the limits are the run's parameters.
"""

from __future__ import annotations

import sys
import threading
import time

from .view import Body, LiveView

WAIT_FOR_CLIENT = 600.0  # s: the longest the run waits for a viewer before it gives up


def _listener(topic: str):
    """A foxglove ServerListener that tells when viewers subscribe to and leave ``topic``."""
    from foxglove.websocket import ServerListener

    class Viewers(ServerListener):
        def __init__(self) -> None:
            self.count = 0
            self.came = threading.Event()
            self.left = threading.Event()

        def on_subscribe(self, client, channel) -> None:
            if channel.topic == topic:
                self.count += 1
                self.left.clear()
                self.came.set()

        def on_unsubscribe(self, client, channel) -> None:  # also on a disconnect
            if channel.topic == topic:
                self.count -= 1
                if self.count <= 0:
                    self.left.set()

    return Viewers()


def play(res, port: int, speed: float, scene_rate: float = 10.0,
         wait: float = WAIT_FOR_CLIENT) -> int:
    """Serve ``res`` (an ``ssmr_study.experiment.Result``) on ``port``; the rows sent."""
    ctrl, sim = res.controller, res.sim
    listener = _listener("/ssmr/tf")
    view = LiveView(port, Body(sim.a, sim.b, sim.half_track, sim.wheel_radius),
                    listener=listener)
    try:
        view.set_goal(ctrl.goal, ctrl.position_bound())
        view.set_limits(ctrl.gamma, ctrl.v_max, ctrl.omega_max)
        print(f"ssmr_experiment: live view: {view.url} (waiting for a viewer)",
              file=sys.stderr, flush=True)
        if not listener.came.wait(wait):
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
        # Serving on until the viewer leaves: the last messages reach it, and it keeps the
        # run's last state on screen.
        print(f"ssmr_experiment: played {len(t)} samples at x{speed:g}; serving until the"
              " viewer leaves (Ctrl-C ends)", file=sys.stderr, flush=True)
        listener.left.wait(wait)
        return len(t)
    except KeyboardInterrupt:  # Ctrl-C ends the playback, not the run (its outputs are written)
        print("ssmr_experiment: playback stopped", file=sys.stderr)
        return 0
    finally:
        view.close()
