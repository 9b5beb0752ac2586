"""A real robot driver's conditions around a plant, no ROS: what the controller really sees.

:class:`RobotDriver` wraps a plant (:class:`~ssmr_sim.plant.KinematicPlant` or
:class:`~ssmr_sim.dynamic.DynamicPlant`) and adds, each switched by a parameter of
:data:`ssmr_sim.params.SIM_SPEC` and all off by default:

* a transport delay on the commands (``cmd_delay``): a command sent at ``t`` reaches the
  robot at ``t + cmd_delay``;
* velocity and acceleration limits on the command, as ros2_controllers'
  diff_drive_controller applies them (``linear_max_velocity``, ``linear_max_acceleration``,
  ``angular_max_velocity``, ``angular_max_acceleration``; 0 = no limit; symmetric): at each
  plant step the delayed command is first rate-limited against the previous applied one,
  then clipped, like its ``SpeedLimiter::limit`` (jerk limits are not modelled);
* odometry from the ground truth or from the encoders (``odometry_source``): ``encoders``
  dead-reckons the realised ``v_x`` and ``omega`` (the wheel speeds, no longitudinal slip)
  as a unicycle, so it does not see the lateral slip ``v_y`` of (19);
* a transport delay on the odometry (``odom_delay``): the message delivered at ``t``
  carries the pose and twist measured at ``t - odom_delay`` (its stamp);
* Gaussian noise on the reported pose and twist (``odom_noise_*``), white, from a
  ``random.Random(seed)``: a run is reproducible.

Time: the plant advances on a fixed grid ``t_i = i dt`` with ``dt = T_odom / n``,
``n = max(1, round(step_rate / odom_rate))`` (the odometry period is a whole number of
plant steps). A command takes effect at the first step that starts at or after its
arrival time, and odometry is sampled on the grid; with all conditions off this is exactly
the zero-order hold of the earlier runner.

Use (offline runner and sim node alike)::

    drv = RobotDriver(make_plant(sim), sim)
    m = drv.odometry(t)                  # measurement delivered at t
    drv.command(t, v_x, omega)           # time-stamped command in
    drv.advance(t + T)                   # integrate to the next odometry time
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import replace
from typing import NamedTuple, Protocol

from .params import SimParams
from .plant import PlantState

_EPS = 1e-9  # s: times closer than this are equal (grid arithmetic)


class Plant(Protocol):
    state: PlantState
    step_twist: tuple[float, float]

    def reset(self, X: float = 0.0, Y: float = 0.0, theta: float = 0.0) -> None: ...

    def step(self, v_x: float, omega: float, dt: float) -> PlantState: ...


class Odometry(NamedTuple):
    """One odometry message: measurement time, pose in odom, twist in the body frame."""

    stamp: float
    X: float
    Y: float
    theta: float
    v_x: float
    v_y: float
    omega: float


def limit(v: float, v0: float, dt: float, v_max: float, a_max: float) -> float:
    """diff_drive_controller's limiter: rate limit against ``v0``, then clip (0 = none)."""
    if a_max > 0.0:
        dv = a_max * dt
        v = min(max(v, v0 - dv), v0 + dv)
    if v_max > 0.0:
        v = min(max(v, -v_max), v_max)
    return v


class RobotDriver:
    """A plant seen through a real driver: delays, limits, encoder odometry, noise."""

    def __init__(self, plant: Plant, params: SimParams | None = None, *,
                 odom_rate: float | None = None) -> None:
        """``params``: the conditions (a validated SimParams; default: all off), with
        ``odom_rate`` overriding its odometry rate."""
        conditions = params if params is not None else SimParams()
        if odom_rate is not None:
            conditions = replace(conditions, odom_rate=float(odom_rate))
        self.cond = conditions
        self.plant = plant
        self.odom_period = 1.0 / conditions.odom_rate
        self.substeps = max(1, round(conditions.step_rate / conditions.odom_rate))
        self.dt = self.odom_period / self.substeps
        self._rng = random.Random(conditions.seed)
        self._noisy = any((conditions.odom_noise_position, conditions.odom_noise_heading,
                           conditions.odom_noise_linear, conditions.odom_noise_angular))
        self._keep = conditions.odom_delay + 4.0 * self.dt  # history span (s)
        # Fast path of advance(): nothing between command and plant, odometry = plant state.
        self._limited = any((conditions.linear_max_velocity, conditions.linear_max_acceleration,
                             conditions.angular_max_velocity,
                             conditions.angular_max_acceleration))
        self._encoders = conditions.odometry_source == "encoders"
        #: No delay, limit, noise or encoder odometry: the driver is a plain zero-order hold.
        self.trivial = not (self._limited or self._encoders or self._noisy
                            or conditions.cmd_delay or conditions.odom_delay)
        self._restart()

    # -- state -------------------------------------------------------------------------------
    def _restart(self) -> None:
        st = self.plant.state
        self._i = 0  # plant time = i dt
        self._pending: deque[tuple[float, float, float]] = deque()
        self._target = (0.0, 0.0)  # command that has reached the robot (before limits)
        self.applied = (0.0, 0.0)  # command applied over the last step (after limits)
        self._enc = [st.X, st.Y, st.theta]
        self._enc_twist = (0.0, 0.0)
        self._history: deque[tuple[float, tuple[float, ...]]] = deque()
        self._record()

    def reset(self, X: float = 0.0, Y: float = 0.0, theta: float = 0.0) -> None:
        """Plant at rest at ``(X, Y, theta)``, time 0, no pending commands, noise re-seeded."""
        self.plant.reset(X, Y, theta)
        self._rng = random.Random(self.cond.seed)
        self._restart()

    @property
    def time(self) -> float:
        """Plant time (s)."""
        return self._i * self.dt

    @property
    def state(self) -> PlantState:
        """Ground truth now."""
        return self.plant.state

    def push(self, dx: float, dy: float) -> None:
        """Move the robot by ``(dx, dy)`` in its body frame now (a shove: velocities kept)."""
        st = self.plant.state
        c, s = math.cos(st.theta), math.sin(st.theta)
        st.X += c * dx - s * dy
        st.Y += s * dx + c * dy
        self._record()

    # -- commands ----------------------------------------------------------------------------
    def command(self, t: float, v_x: float, omega: float) -> None:
        """A command sent at ``t``; it reaches the robot at ``t + cmd_delay`` (in time order)."""
        if not (math.isfinite(v_x) and math.isfinite(omega)):
            raise ValueError(f"command must be finite (got v_x={v_x!r}, omega={omega!r})")
        self._pending.append((t + self.cond.cmd_delay, float(v_x), float(omega)))

    def advance(self, t_to: float) -> PlantState:
        """Integrate the plant on its grid up to the first grid time at or after ``t_to``."""
        c = self.cond
        dt = self.dt
        plant = self.plant
        pending = self._pending
        limited, encoders = self._limited, self._encoders
        while self._i * dt < t_to - _EPS:
            t = self._i * dt
            while pending and pending[0][0] <= t + _EPS:
                _, v, w = pending.popleft()
                self._target = (v, w)
            if limited:
                v0, w0 = self.applied
                v = limit(self._target[0], v0, dt, c.linear_max_velocity,
                          c.linear_max_acceleration)
                w = limit(self._target[1], w0, dt, c.angular_max_velocity,
                          c.angular_max_acceleration)
                self.applied = (v, w)
            else:
                self.applied = v, w = self._target
            plant.step(v, w, dt)
            self._i += 1
            if encoders:
                self._dead_reckon(dt)
            self._record()
        return plant.state

    # -- odometry ----------------------------------------------------------------------------
    def _dead_reckon(self, dt: float) -> None:
        """Encoder odometry: the realised (v_x, omega) of the step, integrated as a unicycle."""
        v, w = self.plant.step_twist
        X, Y, th = self._enc
        dth = w * dt
        if abs(dth) > 1e-9:
            k = v / w
            X += k * (math.sin(th + dth) - math.sin(th))
            Y -= k * (math.cos(th + dth) - math.cos(th))
        else:
            X += v * dt * math.cos(th + 0.5 * dth)
            Y += v * dt * math.sin(th + 0.5 * dth)
        self._enc = [X, Y, th + dth]
        self._enc_twist = (v, w)

    def _record(self) -> None:
        st = self.plant.state
        if self.cond.odometry_source == "encoders":
            X, Y, th = self._enc
            v, w = self._enc_twist
            sample = (X, Y, th, v, 0.0, w)
        else:
            sample = (st.X, st.Y, st.theta, st.v_x, st.v_y, st.omega)
        t = self.time
        h = self._history
        h.append((t, sample))
        while len(h) > 1 and h[1][0] <= t - self._keep:
            h.popleft()

    def odometry(self, t: float | None = None) -> Odometry:
        """The odometry message delivered at ``t`` (default: now).

        It carries the state at the last grid time at or before ``t - odom_delay`` (the
        start pose before time 0), plus noise. ``t`` may lie at most a few plant steps
        before the plant time (the history kept is ``odom_delay`` plus 4 steps).
        """
        now = self.time
        if t is None:
            t = now
        if t > now + _EPS:
            raise ValueError(f"odometry at t={t:g} s is ahead of the plant (t={now:g} s)")
        t_meas = t - self.cond.odom_delay
        stamp, sample = self._history[0]
        if stamp > 0.0 and t_meas < stamp - _EPS:
            raise ValueError(f"odometry at t={t:g} s is older than the kept history"
                             f" (from {stamp:g} s)")
        for ts, s in reversed(self._history):
            if ts <= t_meas + _EPS:
                stamp, sample = ts, s
                break
        X, Y, th, v, vy, w = sample
        if self._noisy:
            c = self.cond
            g = self._rng.gauss
            X += g(0.0, 1.0) * c.odom_noise_position
            Y += g(0.0, 1.0) * c.odom_noise_position
            th += g(0.0, 1.0) * c.odom_noise_heading
            v += g(0.0, 1.0) * c.odom_noise_linear
            n_vy = g(0.0, 1.0) * c.odom_noise_linear  # drawn always: the same sequence
            if c.odometry_source != "encoders":  # encoders do not measure v_y at all
                vy += n_vy
            w += g(0.0, 1.0) * c.odom_noise_angular
        return Odometry(stamp, X, Y, th, v, vy, w)
