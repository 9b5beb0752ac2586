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

:class:`RobotDriver` is a thin shell over functions of plain numbers that numba can compile
into the offline loops (``@jitable``, :mod:`ssmr_common.jit`; :mod:`ssmr_sim.batch` drives
them): :func:`driver_start`, :func:`driver_command`, :func:`driver_advance` (which steps the
plant by :func:`plant_step`), :func:`odometry_status` and :func:`driver_odometry`. Their state
is a :class:`DriverVec` and two flat ring buffers, ``queue`` (the commands on their way:
arrival time, v_x, omega) and ``hist`` (the odometry samples kept for ``odom_delay``: time and
6 values); the noise comes in as 6 draws per message (``random.Random(seed).gauss(0, 1)``,
in the order X, Y, theta, v_x, v_y, omega), drawn live here and ahead of time offline.
"""

from __future__ import annotations

import math
import random
from dataclasses import replace
from typing import Any, NamedTuple

from ssmr_common import jit
from ssmr_common.jit import jitable

from .dynamic import DynamicPlant, dynamic_step
from .params import SimParams
from .plant import (
    MODEL_DYNAMIC,
    KinematicPlant,
    PlantConsts,
    PlantState,
    PlantVec,
    kinematic_step_at,
)

_EPS = 1e-9  # s: times closer than this are equal (grid arithmetic)
QUEUE_STRIDE = 3  # a pending command in ``queue``: arrival time, v_x, omega
HIST_STRIDE = 7  # an odometry sample in ``hist``: time, X, Y, theta, v_x, v_y, omega
NOISE_DRAWS = 6  # Gaussian draws per odometry message

# odometry_status codes
ODOM_OK = 0
ODOM_AHEAD = 1  # t is ahead of the plant
ODOM_TOO_OLD = 2  # t - odom_delay is before the kept history


class Odometry(NamedTuple):
    """One odometry message: measurement time, pose in odom, twist in the body frame."""

    stamp: float
    X: float
    Y: float
    theta: float
    v_x: float
    v_y: float
    omega: float


class DriverConsts(NamedTuple):
    """The driver's conditions and time grid as plain numbers (:func:`driver_consts`)."""

    odom_period: float  # T (s)
    substeps: int  # plant steps per odometry period
    dt: float  # plant step T / substeps (s)
    cmd_delay: float  # (s)
    odom_delay: float  # (s)
    keep: float  # span of the odometry history (s)
    limited: bool  # any velocity or acceleration limit
    encoders: bool  # odometry_source 'encoders'
    noisy: bool  # any odometry noise
    trivial: bool  # nothing on: the plain zero-order hold
    linear_max_velocity: float
    linear_max_acceleration: float
    angular_max_velocity: float
    angular_max_acceleration: float
    noise_position: float
    noise_heading: float
    noise_linear: float
    noise_angular: float


class DriverVec(NamedTuple):
    """The driver's state besides its buffers: plant time ``i dt``, commands, encoders."""

    i: int  # plant steps done
    target_v: float  # the command that has reached the robot (before limits)
    target_w: float
    applied_v: float  # the command applied over the last step (after limits)
    applied_w: float
    enc_X: float  # encoder dead reckoning
    enc_Y: float
    enc_theta: float
    enc_v: float
    enc_w: float
    q_head: int  # ring buffer ``queue``: index of the oldest entry, number of entries
    q_count: int
    h_head: int  # ring buffer ``hist``
    h_count: int


def driver_consts(params: SimParams, odom_rate: float | None = None) -> DriverConsts:
    """The :class:`DriverConsts` of a validated :class:`SimParams`; ``odom_rate`` (> 0)
    in place of its own (what ``replace(params, odom_rate=...)`` gives, without validating
    every field again)."""
    c = params
    rate = c.odom_rate if odom_rate is None else float(odom_rate)
    odom_period = 1.0 / rate
    substeps = max(1, round(c.step_rate / rate))
    dt = odom_period / substeps
    limited = any((c.linear_max_velocity, c.linear_max_acceleration, c.angular_max_velocity,
                   c.angular_max_acceleration))
    encoders = c.odometry_source == "encoders"
    noisy = any((c.odom_noise_position, c.odom_noise_heading, c.odom_noise_linear,
                 c.odom_noise_angular))
    trivial = not (limited or encoders or noisy or c.cmd_delay or c.odom_delay)
    return DriverConsts(
        float(odom_period), int(substeps), float(dt), float(c.cmd_delay), float(c.odom_delay),
        float(c.odom_delay + 4.0 * dt), bool(limited), bool(encoders), bool(noisy),
        bool(trivial), float(c.linear_max_velocity), float(c.linear_max_acceleration),
        float(c.angular_max_velocity), float(c.angular_max_acceleration),
        float(c.odom_noise_position), float(c.odom_noise_heading), float(c.odom_noise_linear),
        float(c.odom_noise_angular))


def hist_capacity(dc: DriverConsts) -> int:
    """Entries of ``hist``: the samples within ``keep`` of the newest, one per plant step,
    plus the one before them and a margin for rounding."""
    return int(dc.keep / dc.dt) + 8


def queue_capacity(dc: DriverConsts, commands_per_period: float = 1.0) -> int:
    """Entries of ``queue`` enough for ``commands_per_period`` commands per odometry period
    (an offline run sends one) while they wait for ``cmd_delay``."""
    return int(math.ceil(commands_per_period * (dc.cmd_delay / dc.odom_period + 2.0))) + 2


# -- the plant -------------------------------------------------------------------------------
def make_plant(params: SimParams) -> KinematicPlant | DynamicPlant:
    """The plant described by a :class:`ssmr_sim.params.SimParams`, at its initial pose.

    ``model: kinematic`` (default): :class:`KinematicPlant`, the inputs are the body
    velocities (19), (12). ``model: dynamic``: :class:`ssmr_sim.dynamic.DynamicPlant`, the
    full model (5)-(7) behind a PI wheel velocity loop (``friction`` is then always Coulomb).
    """
    if getattr(params, "model", "kinematic") == "dynamic":
        plant = DynamicPlant(params.robot, params.drive)
    else:
        plant = KinematicPlant(params.robot, params.friction, params.tanh_slope,
                               params.coulomb_step)
    plant.reset(*params.initial_pose)
    return plant


@jitable(inline=True)  # once per step, large NamedTuples: see ssmr_common.jit
def plant_step(pc: PlantConsts, ps: PlantVec, v_x: float, omega: float, dt: float) -> PlantVec:
    """One step of either plant (``pc.model``) with ``(v_x, omega)`` held over ``dt``."""
    if pc.model == MODEL_DYNAMIC:
        return dynamic_step(pc, ps, v_x, omega, dt)
    return plant_step_at(pc, ps, math.cos(ps.theta), math.sin(ps.theta), v_x, omega, dt)


@jitable(inline=True)  # see plant_step
def plant_step_at(pc: PlantConsts, ps: PlantVec, cth: float, sth: float, v_x: float,
                  omega: float, dt: float) -> PlantVec:
    """:func:`plant_step` with ``cth = cos(ps.theta)``, ``sth = sin(ps.theta)`` given (the
    kinematic plant's first piece starts from them; the dynamic plant takes its own)."""
    if pc.model == MODEL_DYNAMIC:
        return dynamic_step(pc, ps, v_x, omega, dt)
    X, Y, theta, v_y = kinematic_step_at(pc, ps.X, ps.Y, ps.theta, cth, sth, ps.v_y, v_x,
                                         omega, dt)
    return PlantVec(X, Y, theta, v_x, v_y, omega, v_x, omega, ps.int_left, ps.int_right,
                    ps.tau_left, ps.tau_right, ps.work_in, ps.work_friction)


# -- the conditions --------------------------------------------------------------------------
@jitable
def limit(v: float, v0: float, dt: float, v_max: float, a_max: float) -> float:
    """diff_drive_controller's limiter: rate limit against ``v0``, then clip (0 = none)."""
    if a_max > 0.0:
        dv = a_max * dt
        v = min(max(v, v0 - dv), v0 + dv)
    if v_max > 0.0:
        v = min(max(v, -v_max), v_max)
    return v


@jitable
def dead_reckon(X: float, Y: float, th: float, v: float, w: float,
                dt: float) -> tuple[float, float, float]:
    """Encoder odometry: the realised (v_x, omega) of a step, integrated as a unicycle."""
    dth = w * dt
    if abs(dth) > 1e-9:
        k = v / w
        X += k * (math.sin(th + dth) - math.sin(th))
        Y -= k * (math.cos(th + dth) - math.cos(th))
    else:
        X += v * dt * math.cos(th + 0.5 * dth)
        Y += v * dt * math.sin(th + 0.5 * dth)
    return X, Y, th + dth


@jitable
def _record(dc: DriverConsts, hist: Any, head: int, count: int, i: int, ps: PlantVec,
            enc_X: float, enc_Y: float, enc_theta: float, enc_v: float,
            enc_w: float) -> tuple[int, int]:
    """Append the odometry sample of plant time ``i dt`` to ``hist`` (the encoders' or the
    ground truth); drop what ``keep`` no longer needs (all but the newest sample at or
    before ``t - keep``). Returns the new ``(h_head, h_count)``."""
    cap = len(hist) // HIST_STRIDE
    if count >= cap:
        raise IndexError("odometry history full")
    t = i * dc.dt
    j = HIST_STRIDE * ((head + count) % cap)
    hist[j] = t
    if dc.encoders:
        hist[j + 1] = enc_X
        hist[j + 2] = enc_Y
        hist[j + 3] = enc_theta
        hist[j + 4] = enc_v
        hist[j + 5] = 0.0
        hist[j + 6] = enc_w
    else:
        hist[j + 1] = ps.X
        hist[j + 2] = ps.Y
        hist[j + 3] = ps.theta
        hist[j + 4] = ps.v_x
        hist[j + 5] = ps.v_y
        hist[j + 6] = ps.omega
    count += 1
    while count > 1 and hist[HIST_STRIDE * ((head + 1) % cap)] <= t - dc.keep:
        head = (head + 1) % cap
        count -= 1
    return head, count


@jitable
def driver_start(dc: DriverConsts, ps: PlantVec, hist: Any) -> DriverVec:
    """Time 0, no pending command, encoders at the plant's pose, its first odometry sample."""
    hh, hc = _record(dc, hist, 0, 0, 0, ps, ps.X, ps.Y, ps.theta, 0.0, 0.0)
    return DriverVec(0, 0.0, 0.0, 0.0, 0.0, ps.X, ps.Y, ps.theta, 0.0, 0.0, 0, 0, hh, hc)


@jitable
def driver_command(dc: DriverConsts, ds: DriverVec, queue: Any, t: float, v_x: float,
                   omega: float) -> DriverVec:
    """A command sent at ``t``: queued to reach the robot at ``t + cmd_delay`` (time order)."""
    if not (math.isfinite(v_x) and math.isfinite(omega)):
        raise ValueError("command must be finite")
    cap = len(queue) // QUEUE_STRIDE
    if ds.q_count >= cap:
        raise IndexError("command queue full")
    j = QUEUE_STRIDE * ((ds.q_head + ds.q_count) % cap)
    queue[j] = t + dc.cmd_delay
    queue[j + 1] = v_x
    queue[j + 2] = omega
    return DriverVec(ds.i, ds.target_v, ds.target_w, ds.applied_v, ds.applied_w, ds.enc_X,
                     ds.enc_Y, ds.enc_theta, ds.enc_v, ds.enc_w, ds.q_head, ds.q_count + 1,
                     ds.h_head, ds.h_count)


@jitable
def driver_advance(dc: DriverConsts, pc: PlantConsts, ds: DriverVec, ps: PlantVec,
                   queue: Any, hist: Any, t_to: float) -> tuple[DriverVec, PlantVec]:
    """Integrate the plant on its grid up to the first grid time at or after ``t_to``.

    Each step: the commands that have arrived (in order, the last wins), the limiter, one
    plant step, the encoders, the odometry sample.
    """
    dt = dc.dt
    qcap = len(queue) // QUEUE_STRIDE
    i = ds.i
    tv, tw = ds.target_v, ds.target_w
    av, aw = ds.applied_v, ds.applied_w
    qh, qc = ds.q_head, ds.q_count
    ex, ey, eth, ev, ew = ds.enc_X, ds.enc_Y, ds.enc_theta, ds.enc_v, ds.enc_w
    hh, hc = ds.h_head, ds.h_count
    while i * dt < t_to - _EPS:
        t = i * dt
        while qc > 0 and queue[QUEUE_STRIDE * qh] <= t + _EPS:
            tv = queue[QUEUE_STRIDE * qh + 1]
            tw = queue[QUEUE_STRIDE * qh + 2]
            qh = (qh + 1) % qcap
            qc -= 1
        if dc.limited:
            av = limit(tv, av, dt, dc.linear_max_velocity, dc.linear_max_acceleration)
            aw = limit(tw, aw, dt, dc.angular_max_velocity, dc.angular_max_acceleration)
        else:
            av, aw = tv, tw
        ps = plant_step(pc, ps, av, aw, dt)
        i += 1
        if dc.encoders:
            ev, ew = ps.twist_v, ps.twist_w
            ex, ey, eth = dead_reckon(ex, ey, eth, ev, ew, dt)
        hh, hc = _record(dc, hist, hh, hc, i, ps, ex, ey, eth, ev, ew)
    return DriverVec(i, tv, tw, av, aw, ex, ey, eth, ev, ew, qh, qc, hh, hc), ps


@jitable
def driver_push(dc: DriverConsts, ds: DriverVec, ps: PlantVec, hist: Any, dx: float,
                dy: float) -> tuple[DriverVec, PlantVec]:
    """The robot moved by ``(dx, dy)`` in its body frame at the plant's time (a shove, a
    kidnap; velocities kept), and sampled there: the ground truth odometry sees it, the
    encoders do not."""
    c, s = math.cos(ps.theta), math.sin(ps.theta)
    ps = PlantVec(ps.X + (c * dx - s * dy), ps.Y + (s * dx + c * dy), ps.theta, ps.v_x, ps.v_y,
                  ps.omega, ps.twist_v, ps.twist_w, ps.int_left, ps.int_right, ps.tau_left,
                  ps.tau_right, ps.work_in, ps.work_friction)
    hh, hc = _record(dc, hist, ds.h_head, ds.h_count, ds.i, ps, ds.enc_X, ds.enc_Y,
                     ds.enc_theta, ds.enc_v, ds.enc_w)
    return DriverVec(ds.i, ds.target_v, ds.target_w, ds.applied_v, ds.applied_w, ds.enc_X,
                     ds.enc_Y, ds.enc_theta, ds.enc_v, ds.enc_w, ds.q_head, ds.q_count, hh,
                     hc), ps


# -- odometry --------------------------------------------------------------------------------
@jitable
def odometry_status(dc: DriverConsts, ds: DriverVec, hist: Any, t: float) -> int:
    """ODOM_OK if :func:`driver_odometry` can answer for ``t``, else why not."""
    if t > ds.i * dc.dt + _EPS:
        return ODOM_AHEAD
    stamp = hist[HIST_STRIDE * ds.h_head]
    if stamp > 0.0 and t - dc.odom_delay < stamp - _EPS:
        return ODOM_TOO_OLD
    return ODOM_OK


@jitable
def driver_odometry(dc: DriverConsts, ds: DriverVec, hist: Any, t: float, noise: Any,
                    j: int) -> Odometry:
    """The odometry message delivered at ``t`` (:func:`odometry_status` must be ODOM_OK).

    The sample of the last grid time at or before ``t - odom_delay`` (the first one before
    it), plus ``noise[j:j + 6]`` times the noise levels when noisy.
    """
    cap = len(hist) // HIST_STRIDE
    t_meas = t - dc.odom_delay
    k = HIST_STRIDE * ds.h_head
    for back in range(ds.h_count - 1, -1, -1):
        kk = HIST_STRIDE * ((ds.h_head + back) % cap)
        if hist[kk] <= t_meas + _EPS:
            k = kk
            break
    X, Y, th, v, vy, w = (hist[k + 1], hist[k + 2], hist[k + 3], hist[k + 4], hist[k + 5],
                          hist[k + 6])
    if dc.noisy:
        X += noise[j] * dc.noise_position
        Y += noise[j + 1] * dc.noise_position
        th += noise[j + 2] * dc.noise_heading
        v += noise[j + 3] * dc.noise_linear
        n_vy = noise[j + 4] * dc.noise_linear  # drawn always: the same sequence
        if not dc.encoders:  # encoders do not measure v_y at all
            vy += n_vy
        w += noise[j + 5] * dc.noise_angular
    return Odometry(hist[k], X, Y, th, v, vy, w)


_TWOPI = 2.0 * math.pi  # as random.py's TWOPI


@jitable
def gauss_from_uniforms(u: Any, out: Any) -> Any:
    """``random.Random.gauss(0.0, 1.0)`` from the uniforms ``u`` its ``random()`` returns,
    two draws a pair (the Box-Muller pair CPython computes: the cosine's draw, then the sine's
    it keeps for the next call), in ``out`` (filled and returned; ``len(u)`` even)."""
    for i in range(0, len(u) - 1, 2):
        x2pi = u[i] * _TWOPI
        g2rad = math.sqrt(-2.0 * math.log(1.0 - u[i + 1]))
        out[i] = 0.0 + (math.cos(x2pi) * g2rad) * 1.0  # mu + z * sigma, a -0.0 as 0.0
        out[i + 1] = 0.0 + (math.sin(x2pi) * g2rad) * 1.0
    return out


def mt_key(seed: int) -> list[int]:
    """The key CPython's ``random.seed(int)`` gives MT19937's ``init_by_array``: the absolute
    value's 32-bit words, least significant first (at least one)."""
    n, words = abs(int(seed)), []
    while True:
        words.append(n & 0xFFFFFFFF)
        n >>= 32
        if not n:
            return words


def draw_noise(seed: int, messages: int, *, lists: bool = False) -> Any:
    """The draws of ``messages`` odometry messages, as :class:`RobotDriver` makes them
    (``random.Random(seed).gauss(0, 1)``, ``NOISE_DRAWS`` a message), the same to the bit
    (tested), all at once: ``random()``'s uniforms from numpy's MT19937 seeded with the same
    key (``RandomState`` given a list runs ``init_by_array``; its ``random_sample`` is
    ``random()``'s 53-bit formula), then :func:`gauss_from_uniforms`, compiled when numba is
    active here. A float64 array; ``lists``: a list. In Python, one ``gauss`` call a draw cost
    a quarter of a compiled MiniTracker run (issue 20)."""
    import numpy as np

    n = NOISE_DRAWS * messages
    u = np.random.RandomState(mt_key(seed)).random_sample(n + n % 2)
    fn = _gauss_compiled()
    if fn is not None and not lists:
        return fn(u, np.empty_like(u))[:n]
    out = gauss_from_uniforms(u.tolist(), [0.0] * len(u))[:n]  # numpy's scalars: 5x slower
    return out if lists else np.array(out, dtype=np.float64)


_GAUSS: list[Any] = []


def _gauss_compiled() -> Any:
    """:func:`gauss_from_uniforms` compiled, once numba is active in this process (a
    compiled loop's set-up), else None (a plain-Python run need not load numba)."""
    if not jit.active():
        return None
    if not _GAUSS:
        _GAUSS.append(jit.compile_fast(gauss_from_uniforms))
    return _GAUSS[0]


# -- the shell -------------------------------------------------------------------------------
class RobotDriver:
    """A plant seen through a real driver: delays, limits, encoder odometry, noise."""

    def __init__(self, plant: Any, params: SimParams | None = None, *,
                 odom_rate: float | None = None) -> None:
        """``plant``: a :class:`~ssmr_sim.plant.KinematicPlant` or
        :class:`~ssmr_sim.dynamic.DynamicPlant`; ``params``: the conditions (a validated
        SimParams; default: all off), with ``odom_rate`` overriding its odometry rate."""
        if not all(hasattr(plant, k) for k in ("consts", "vec", "load")):
            raise TypeError(f"RobotDriver drives a KinematicPlant or a DynamicPlant"
                            f" (got {type(plant).__name__})")
        conditions = params if params is not None else SimParams()
        if odom_rate is not None:
            conditions = replace(conditions, odom_rate=float(odom_rate))
        self.cond = conditions
        self.plant = plant
        self.consts = dc = driver_consts(conditions)
        self.odom_period = dc.odom_period
        self.substeps = dc.substeps
        self.dt = dc.dt
        #: No delay, limit, noise or encoder odometry: the driver is a plain zero-order hold.
        self.trivial = dc.trivial
        self._rng = random.Random(conditions.seed)
        self._restart()

    # -- state -------------------------------------------------------------------------------
    def _restart(self) -> None:
        dc = self.consts
        self._queue = [0.0] * (QUEUE_STRIDE * queue_capacity(dc))
        self._hist = [0.0] * (HIST_STRIDE * hist_capacity(dc))
        self._ds = driver_start(dc, self.plant.vec(), self._hist)

    def reset(self, X: float = 0.0, Y: float = 0.0, theta: float = 0.0) -> None:
        """Plant at rest at ``(X, Y, theta)``, time 0, no pending commands, noise re-seeded."""
        self.plant.reset(X, Y, theta)
        self._rng = random.Random(self.cond.seed)
        self._restart()

    @property
    def time(self) -> float:
        """Plant time (s)."""
        return self._ds.i * self.dt

    @property
    def state(self) -> PlantState:
        """Ground truth now."""
        return self.plant.state

    @property
    def applied(self) -> tuple[float, float]:
        """The command applied over the last step (after the limits)."""
        return self._ds.applied_v, self._ds.applied_w

    def push(self, dx: float, dy: float) -> None:
        """Move the robot by ``(dx, dy)`` in its body frame now (a shove: velocities kept)."""
        plant = self.plant
        self._ds, ps = driver_push(self.consts, self._ds, plant.vec(), self._hist, dx, dy)
        plant.load(ps)

    # -- commands ----------------------------------------------------------------------------
    def command(self, t: float, v_x: float, omega: float) -> None:
        """A command sent at ``t``; it reaches the robot at ``t + cmd_delay`` (in time order)."""
        if not (math.isfinite(v_x) and math.isfinite(omega)):
            raise ValueError(f"command must be finite (got v_x={v_x!r}, omega={omega!r})")
        ds = self._ds
        if ds.q_count == len(self._queue) // QUEUE_STRIDE:  # full: twice the room, in order
            q, h = self._queue, QUEUE_STRIDE * ds.q_head
            self._queue = q[h:] + q[:h] + [0.0] * len(q)
            self._ds = ds = ds._replace(q_head=0)
        self._ds = driver_command(self.consts, ds, self._queue, t, float(v_x), float(omega))

    def advance(self, t_to: float) -> PlantState:
        """Integrate the plant on its grid up to the first grid time at or after ``t_to``."""
        plant = self.plant
        self._ds, ps = driver_advance(self.consts, plant.consts, self._ds, plant.vec(),
                                      self._queue, self._hist, t_to)
        plant.load(ps)
        return plant.state

    # -- odometry ----------------------------------------------------------------------------
    def odometry(self, t: float | None = None) -> Odometry:
        """The odometry message delivered at ``t`` (default: now).

        It carries the state at the last grid time at or before ``t - odom_delay`` (the
        start pose before time 0), plus noise. ``t`` may lie at most a few plant steps
        before the plant time (the history kept is ``odom_delay`` plus 4 steps).
        """
        dc, ds = self.consts, self._ds
        if t is None:
            t = ds.i * dc.dt
        status = odometry_status(dc, ds, self._hist, t)
        if status == ODOM_AHEAD:
            raise ValueError(f"odometry at t={t:g} s is ahead of the plant (t={self.time:g} s)")
        if status == ODOM_TOO_OLD:
            raise ValueError(f"odometry at t={t:g} s is older than the kept history"
                             f" (from {self._hist[HIST_STRIDE * ds.h_head]:g} s)")
        noise = _NO_NOISE
        if dc.noisy:
            g = self._rng.gauss
            noise = [g(0.0, 1.0) for _ in range(NOISE_DRAWS)]
        return driver_odometry(dc, ds, self._hist, t, noise, 0)


_NO_NOISE: list[float] = []
