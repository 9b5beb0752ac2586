"""The stabilizer as plain functions over floats: one source for Python and for numba.

The law of Kozlowski and Pazderski and its extensions, written in the subset that numba
compiles (floats, ints, bools and NamedTuples of them, no classes): :class:`LawConsts` (the
parameters, built once from a :class:`~ssmr_control.params.ControllerParams`),
:class:`LawState` (the oscillator, the scaled time, the mode) and :class:`Command` (one
sample's command and internals). :class:`ssmr_control.stabilizer.Stabilizer` wraps them for
the node; the offline closed loop calls them from compiled code
(:mod:`ssmr_study.closed_loop`). Each function is marked ``@jitable``: called from Python it
is itself, at the cost of a Python call.

Per sample::

    s, cmd = law_compute(c, s, cmd, X, Y, theta, T)   # the command for the pose (T: hold time)
    ...hold cmd.v_x, cmd.omega for T...
    s = law_advance(s, T)                              # exact update of xi and tau_s

``law_compute`` evaluates, with the derivatives ``Psi'`` and ``x_d*'`` taken in scaled time
(d/d tau_s, not d/dt: taking d/dt multiplies by kappa twice and breaks the z3 cancellation;
docs/control_law.md#where-the-printed-paper-is-wrong-and-how-we-know): the transformation
(21)-(22) and ``z`` of (30); ``u_omega`` of (33), then ``u`` of (32) (``x_d*'`` needs
``u_omega``); ``(v_x, omega)`` from ``u`` (inverse of (23)); the scaling (47)-(50) in its
corrected reading ``kappa = min(1, 1/s)`` with ``s = |v_x omega| / Gamma`` (48) (or
``1/sqrt(s)``), also bounded by ``v_max`` and ``omega_max``; the command is ``kappa * eta``.
With ``discretization: sampled`` the command comes from :mod:`ssmr_control.sampled` instead.
``law_advance`` integrates (29) and (49) exactly under the zero-order hold:
``tau_s += kappa T`` and ``xi`` rotates by ``kappa u_omega T`` (51).

The extensions, each off by default (the paper's law then runs unchanged, bit for bit):

* ``psi0_from_error``: at each (re)start ``xi0`` and ``psi_i(0)`` are fitted to the error:
  ``Psi(0) xi(0) = x*(0)`` (``z*(0) = 0``: the robot does not first drive ``psi20`` just to
  meet the oscillator), with room for the sweep that ``x3`` needs, ``psi1 psi2 pi >= |x3|``
  (the area rule: by (23), while the pose follows the oscillator ``x3`` changes by twice the
  area the ellipse ``Psi xi`` sweeps, so half a cycle moves it by ``psi1 psi2 pi``;
  docs/control_law.md#the-area-rule). ``psi0`` is then ``[swing, reach]``: the heading
  swing (rad) of a sweep and the largest ``psi2`` (m) a sweep may take.
* ``initial_rotation_tolerance``: when the goal's bearing is farther off than this (and the
  goal farther than the align radius), the law first runs toward a goal at the current
  position facing the goal (or facing away from it, whichever turns less): a pure rotation
  (aligning); then toward the goal's position, still facing it (approaching); within the
  approach radius, toward the goal itself (tracking). Already facing the goal (or away from
  it) with the goal's heading farther off than the tolerance, it starts with the approach.
  The chained form moves a heading change far from the goal along an arc around it; turned
  first, the rest is a drive and a final turn. With the hold on too, where the goal's
  heading is more than ``_FAR_TURN`` off the approach's (:func:`turns_last`), the approach
  ends on the goal itself and a turn in place takes its heading (mode TURNING), as
  turn-drive-turn does: the law's last leg would swing the robot round the goal.
* ``z3_deadband``: the z3 loop (33) acts on ``z3`` outside ``[-d, d]`` only (doubled once the
  schedule is spent, where a sweep at amplitude eps would only chatter).
* ``accel_max``: the command changes by at most ``a T`` per sample; the time scaling slows
  so that the state follows the command sent (:func:`accel_limit`). Where the limits would
  hold the law's turns below ``omega_max`` (:func:`turn_capped`), the aligning turn is a
  rest-to-rest turn at them instead (:func:`turn_command`), and with the initial rotation
  and the hold on, the law goes in steps (:func:`stepwise`): the approach drives onto the
  goal itself and stops there, then a turn in place to its heading (mode TURNING); a robot
  that the turn left outside ``goal_tolerance`` starts the steps again.
* ``latency``: the law acts on the pose carried ``latency`` ahead by the last command
  (:func:`ahead`), the pose that the command it computes will meet (a Smith predictor).
* ``progress_timeout`` / ``progress_distance``: a progress check (:func:`_progress`); no
  progress for that long: mode FAILED, zero command until a new goal, a reset or a push.
* ``goal_tolerance`` / ``reengage_tolerance``: a goal checker with hysteresis. Inside the
  first (and slow), the command is zero (holding); pushed outside the second, the law
  restarts. The hold is entered on one sample, which noise or a lag may have put inside a
  tolerance the robot rests outside, so once at rest it is judged again on the mean pose
  (:func:`_at_rest`): a mean heading more than ``REST_MARGIN`` tolerances off turns in place
  to it (mode TURNING, :func:`proportional_turn`) and holds again; a mean position more than
  ``REST_MARGIN_XY`` off runs the law again. A schedule that ran out short of the goal (z3
  stays out of twice its band) also restarts.
* With ``psi0_from_error``, a leg whose robot is farther from its goal than twice the reach
  ``psi2(0)`` fitted at its start (plus the approach radius), or an approach driving away from
  the goal it passed by more than the approach radius, restarts from there: the plan no
  longer describes where the robot is.
"""

from __future__ import annotations

import math

from ssmr_common.angles import wrap
from ssmr_common.jit import jitable

from .law_types import (
    ALIGNING,
    APPROACHING,
    FAILED,
    HOLDING,
    TRACKING,
    TURNING,
    Command,
    LawConsts,
    LawState,
)
from .oscillator import rotate, schedule
from .sampled import plan_sampled
from .transform import to_robot, to_x, to_x_at

_SPENT = math.log(10.0)  # alpha tau past which the schedule (44) is within 10 % of its start
_PERSIST = 5  # samples z3 must stay outside twice its dead band to restart a spent oscillator
_HOLD_LEAD = 0.1  # s: how far ahead a command is judged when entering the hold
_ASTRAY = 2.0  # times the fitted reach psi2(0): a leg whose robot is farther off restarts
_PROGRESS_ARM = 0.1  # m: a heading error shrunk by progress_distance / this (rad) is progress
MOVING_ALLOWANCE = 3.0  #: progress_timeouts of moving, the error not below its best: FAILED
_REST_SETTLE = 0.1  # s (+ latency): from the zero command to the first pose of the mean at rest
_REST_WINDOW = 0.25  # s: the mean pose at rest is taken over this long (13 samples at 50 Hz)
#: Times goal_tolerance[1]: a mean heading at rest farther off turns in place again (a
#: turn by a few mrad costs little).
REST_MARGIN = 1.5
#: Times goal_tolerance[0]: a mean position at rest farther off runs the law again (wider:
#: a manoeuvre for a few mm costs centimetres of path and seconds).
REST_MARGIN_XY = 1.75
_REST_OK = -1  # LawState.outside in HOLDING: the mean at rest was judged inside
_REST_TURN = -2  # its heading outside (its position inside): a turn in place
_REST_FAR = -3  # its position outside: the law again
_TURN_GAIN = 0.25  # of 1 / (period + latency): proportional_turn's gain (1/s)
_REVERSAL = 0.15  # s: under accel_max, turn rates the limits stop within this (braking_limits)
_REVERSAL_V = 0.25  # s: the same for v_x (braking_limits)
_APPROACH_SHARE = 0.25  # of accel_max's linear limit that the approach brakes with (braking_limits)
_TURN_SHARE = 0.5  # of accel_max's angular limit that the aligning turn brakes with (turn_command)
_FAR_TURN = 0.5 * math.pi  # rad: a goal heading this far off the approach's: a last turn in place


# -- state -------------------------------------------------------------------------------------
@jitable
def law_reset(c: LawConsts) -> LawState:
    """Restart: the oscillator and the gain schedule from the parameters (a new goal, a stop,
    a time jump); with ``psi0_from_error`` or the initial rotation, fitted at the next sample."""
    return LawState(c.xi01, c.xi02, 0.0, 0.0, 0.0, False, 0.0, 1.0, c.p01, c.p02, c.gx, c.gy,
                    c.gth, TRACKING, c.from_error or c.rotation_tol > 0.0, 0, 0.0, 0.0, -1.0,
                    -1.0, 0.0, 0.0, 0.0)


@jitable
def law_advance(s: LawState, T: float) -> LawState:
    """Integrate (29) and (49) exactly over ``T`` seconds of held command."""
    if T <= 0.0:
        return s
    xi1, xi2 = rotate(s.xi1, s.xi2, s.rate * T)  # (29)
    p_t, p_e = (s.p_t + T, s.p_e + T) if s.p_t >= 0.0 else (s.p_t, s.p_e)
    return LawState(xi1, xi2, s.tau + s.dtau * T,
                    s.th_err, s.th_prev, s.has_th, s.rate, s.dtau, s.g10, s.g20, s.lgx, s.lgy,
                    s.lgth, s.mode, s.fresh, s.outside, s.p_d, s.p_y, p_t, p_e, s.fx, s.fy,
                    s.fth)


@jitable
def _with(s: LawState, mode: int, lgx: float, lgy: float, lgth: float, fresh: bool,
          outside: int) -> LawState:
    return LawState(s.xi1, s.xi2, s.tau, s.th_err, s.th_prev, s.has_th, s.rate, s.dtau, s.g10,
                    s.g20, lgx, lgy, lgth, mode, fresh, outside, s.p_d, s.p_y, s.p_t, s.p_e, s.fx,
                    s.fy, s.fth)


@jitable
def _fit(c: LawConsts, s: LawState, X: float, Y: float, theta: float) -> LawState:
    """A new start toward the state's goal: scaled time 0, and with ``psi0_from_error``
    ``xi0`` and ``psi_i(0)`` from the error (see the module docstring)."""
    xi1, xi2, g10, g20 = s.xi1, s.xi2, s.g10, s.g20
    if c.from_error:
        x1, x2, x3, _ = to_x(X, Y, theta, wrap(theta - s.lgth), s.lgx, s.lgy)
        # The heading swing of a sweep when x3 needs one, else just what x1 needs; psi2 so
        # that half a cycle sweeps x3 (psi1 psi2 pi = |x3|), within reach, or x2 needs.
        psi1 = max(abs(x1), c.p01) if abs(x3) > c.deadband else abs(x1)
        psi1 = max(psi1, c.e1)
        psi2 = max(abs(x2), min(abs(x3) / (math.pi * psi1), c.p02), c.e2)
        n = math.hypot(x1 / psi1, x2 / psi2)
        if n > 1.0:  # x* outside that ellipse: grow it to pass through x*
            psi1 *= n
            psi2 *= n
            n = 1.0
        if n > 1e-9:  # the point of the ellipse in x*'s direction: z*(0) = 0 when n = 1
            xi1, xi2 = x1 / (psi1 * n), x2 / (psi2 * n)
        else:
            xi1, xi2 = c.xi01, c.xi02
        g10, g20 = psi1 - c.e1, psi2 - c.e2
    return LawState(xi1, xi2, 0.0, 0.0, s.th_prev, False, s.rate, s.dtau, g10, g20, s.lgx,
                    s.lgy, s.lgth, s.mode, s.fresh, 0, s.p_d, s.p_y, s.p_t, s.p_e, s.fx, s.fy,
                    s.fth)


@jitable
def align_radius(c: LawConsts) -> float:
    """Farther than this at a (re)start, the robot first turns to face the goal (m).

    A sweep's lateral effect (psi2 per radian) is swamped by the skid of a turning skid-steer
    (up to ``a omega``, or ``2 a`` per radian in x3) unless psi2 is well above the axle offset:
    so even a few centimetres are left to turn-drive-turn, not to a sweep.
    """
    return max(2.0 * c.tol_xy, 2.0 * c.e2)


@jitable
def approach_radius(c: LawConsts) -> float:
    """The approach ends this close to the goal (m): the law then takes the goal's heading
    too (the re-engage radius: what the hold would tolerate a push to)."""
    return max(c.re_xy, 2.0 * c.e2)


@jitable
def _start(c: LawConsts, s: LawState, X: float, Y: float, theta: float) -> LawState:
    """First sample after a restart: the initial rotation if due, the oscillator fit."""
    mode, lgx, lgy, lgth = TRACKING, c.gx, c.gy, c.gth
    d = math.hypot(c.gx - X, c.gy - Y)
    # Face the goal, or put it straight behind, whichever turns less.
    bearing = wrap(math.atan2(c.gy - Y, c.gx - X) - theta)
    turn = bearing if abs(bearing) <= 0.5 * math.pi else wrap(bearing + math.pi)
    steps = turns_last(c, theta + turn)
    if c.rotation_tol > 0.0 and d > (c.tol_xy if steps else align_radius(c)):
        if abs(turn) > c.rotation_tol:
            mode, lgx, lgy, lgth = ALIGNING, X, Y, theta + turn
        elif steps or (abs(wrap(c.gth - theta - turn)) > c.rotation_tol
                       and d > approach_radius(c)):
            # Facing it already, the goal's heading far off (or in steps): drive there
            # first, then turn (in one sweep the law would swing the robot round on the way).
            mode, lgx, lgy, lgth = APPROACHING, c.gx, c.gy, theta + turn
    elif turns_last(c, theta):
        mode = TURNING  # within goal_tolerance of the goal's position: its heading is left
    return _fit(c, _with(s, mode, lgx, lgy, lgth, False, 0), X, Y, theta)


@jitable
def _spent(c: LawConsts, s: LawState) -> bool:
    return s.tau * min(c.a1, c.a2) > _SPENT


@jitable
def deadband(c: LawConsts, s: LawState) -> float:
    """The z3 dead band: doubled once the schedule is spent, where a sweep at amplitude eps
    would only chatter (twice the band restarts the oscillator instead)."""
    if c.deadband > 0.0 and c.from_error and _spent(c, s):
        return 2.0 * c.deadband
    return c.deadband


@jitable
def kappa_of(c: LawConsts, v_x: float, omega: float) -> tuple[float, float]:
    """(48), (50) corrected: ``kappa = min(1, 1/s)`` (or ``1/sqrt(s)``), with v/omega limits."""
    s = abs(v_x * omega) / c.gamma
    kappa = 1.0
    if s > 1.0:
        if c.scaling == 0:
            kappa = 1.0 / s
        elif c.scaling == 1:
            kappa = 1.0 / math.sqrt(s)
    if c.v_max > 0.0 and abs(v_x) * kappa > c.v_max:
        kappa = c.v_max / abs(v_x)
    if c.omega_max > 0.0 and abs(omega) * kappa > c.omega_max:
        kappa = c.omega_max / abs(omega)
    return kappa, s


@jitable
def _share(lo: float, hi: float, want: float, last: float, step: float) -> tuple[float, float]:
    """The interval ``[lo, hi]`` of ``f`` cut to ``|f want - last| <= step``."""
    if want > 0.0:
        return max(lo, (last - step) / want), min(hi, (last + step) / want)
    if want < 0.0:
        return max(lo, (last + step) / want), min(hi, (last - step) / want)
    if abs(last) > step:
        return 1.0, 0.0  # empty
    return lo, hi


@jitable
def accel_limit(c: LawConsts, prev: Command, v_x: float, omega: float,
                period: float) -> tuple[float, float, float]:
    """``(v_x, omega, f)``: the command sent under ``accel_max`` and the share ``f`` of the
    planned step of scaled time that it carries (the time scaling (47)-(50), extended).

    The command ``kappa eta`` may change by at most ``a T`` per sample. Scaling ``kappa`` by
    ``f`` keeps the command on the plan (the kinematics is driftless: moving by ``f kappa eta``
    for ``T`` is moving by the plan for ``f kappa T`` of scaled time), so the largest ``f`` in
    [0, 1] that meets both limits is taken and scaled time, the oscillator and the schedule
    advance by ``f`` of their planned step. When no ``f`` does (a reversal, a turn started at
    speed), the command is the planned one clipped to the limits around the last (braking at
    the limit) and ``f`` the share of the plan it carries (its projection on the plan, each
    component weighted by ``1/(a T)^2``). Unknown period (``<= 0``): the last command holds.
    """
    big = 1e9  # an off limit: no bound on that component
    dv = c.acc_v * period if c.acc_v > 0.0 else big
    dw = c.acc_w * period if c.acc_w > 0.0 else big
    if period <= 0.0:
        dv = 0.0 if c.acc_v > 0.0 else big
        dw = 0.0 if c.acc_w > 0.0 else big
    lo, hi = _share(0.0, 1.0, v_x, prev.v_x, dv)
    lo, hi = _share(lo, hi, omega, prev.omega, dw)
    if lo <= hi:
        return hi * v_x, hi * omega, hi
    # No share fits: the share nearest to fitting (least worst of |f eta_i - last_i| / (a_i T),
    # a max of two convex functions, found among its breakpoints), clipped to the limits.
    rv = 1.0 / max(dv, 1e-12)
    rw = 1.0 / max(dw, 1e-12)
    best_f, best = 0.0, math.inf
    for k in range(6):
        f = 0.0
        if k == 1:
            f = 1.0
        elif k == 2 and v_x != 0.0:
            f = prev.v_x / v_x
        elif k == 3 and omega != 0.0:
            f = prev.omega / omega
        elif k == 4 and v_x * rv != omega * rw:
            f = (prev.v_x * rv - prev.omega * rw) / (v_x * rv - omega * rw)
        elif k == 5 and v_x * rv != -omega * rw:
            f = (prev.v_x * rv + prev.omega * rw) / (v_x * rv + omega * rw)
        f = min(max(f, 0.0), 1.0)
        worst = max(abs(f * v_x - prev.v_x) * rv, abs(f * omega - prev.omega) * rw)
        if worst < best:
            best_f, best = f, worst
    vs = min(max(best_f * v_x, prev.v_x - dv), prev.v_x + dv)
    ws = min(max(best_f * omega, prev.omega - dw), prev.omega + dw)
    return vs, ws, best_f


@jitable
def braking_limits(c: LawConsts, s: LawState, X: float, Y: float, x1: float, psi1: float,
                   psi2: float) -> LawConsts:
    """``c`` with ``v_max``, ``omega_max`` lowered to what ``accel_max`` can stop from within
    the motion still planned: ``sqrt(2 a_v (d + psi2))`` with ``d`` the distance to the
    leg's goal and ``psi2`` (44) the lateral reach still planned (on the approach, a straight
    drive, ``sqrt(2 (_APPROACH_SHARE a_v) d)``: braking at a quarter of the limit, the margin
    for the command delay and the wheel loop that stopping on the goal needs),
    ``sqrt(2 a_omega (|x1| + psi1))`` with ``x1`` the heading error and ``psi1`` the swing
    still planned, and to
    ``a_v _REVERSAL_V`` and ``a_omega _REVERSAL``, what the limits bring to rest within that
    time (the sampled plan turns its command around within a few periods: from a faster
    command the robot falls behind the plan; 0.15-0.45 s measured, docs/control_law.md). Aimed at
    what it can stop on, the law seldom asks for a change the limits cut (braking then
    keeps the plan; a cut command leaves it)."""
    v_max, omega_max = c.v_max, c.omega_max
    if c.acc_v > 0.0:
        d = math.hypot(X - s.lgx, Y - s.lgy)
        room = _APPROACH_SHARE * d if s.mode == APPROACHING else d + psi2
        cap = min(math.sqrt(2.0 * c.acc_v * room),
                  c.acc_v * _REVERSAL_V)
        v_max = cap if v_max <= 0.0 else min(v_max, cap)
    if c.acc_w > 0.0:
        cap = min(math.sqrt(2.0 * c.acc_w * (abs(x1) + psi1)), c.acc_w * _REVERSAL)
        omega_max = cap if omega_max <= 0.0 else min(omega_max, cap)
    return LawConsts(c.gx, c.gy, c.gth, c.gamma, c.rho, c.k1, c.k2, c.e1, c.e2, c.e3, c.a1,
                     c.a2, c.p01, c.p02, c.xi01, c.xi02, c.scaling, v_max, omega_max,
                     c.sampled, c.z3_bandwidth, c.from_error, c.deadband, c.rotation_tol,
                     c.holds, c.tol_xy, c.tol_yaw, c.re_xy, c.re_yaw, c.acc_v, c.acc_w,
                     c.prog_d, c.prog_t, c.lat, c.plain)


@jitable
def ramp_down(c: LawConsts, prev: Command, period: float) -> tuple[float, float]:
    """The command toward zero within ``accel_max`` (zero at once without limits)."""
    v, w = 0.0, 0.0
    if c.acc_v > 0.0:
        d = c.acc_v * max(period, 0.0)
        v = min(max(0.0, prev.v_x - d), prev.v_x + d)
    if c.acc_w > 0.0:
        d = c.acc_w * max(period, 0.0)
        w = min(max(0.0, prev.omega - d), prev.omega + d)
    return v, w


@jitable
def ahead(X: float, Y: float, theta: float, v_x: float, omega: float,
          t: float) -> tuple[float, float, float]:
    """The pose after ``t`` s at constant ``(v_x, omega)``: (1) with ``v_y = 0``, exactly
    (an arc; a line where ``omega`` is 0). ``latency`` acts on it: the pose is ``t`` old when
    it arrives, and the command reaches the wheels later still, so the law is given the pose
    the command will act on, as the last command (still driving the robot) carries it."""
    th = theta + omega * t
    if abs(omega * t) < 1e-9:
        return X + v_x * t * math.cos(theta), Y + v_x * t * math.sin(theta), th
    r = v_x / omega
    return X + r * (math.sin(th) - math.sin(theta)), Y - r * (math.cos(th) - math.cos(theta)), th


# -- one sample ------------------------------------------------------------------------------
@jitable(inline=True)  # once per step, large NamedTuples: see ssmr_common.jit
def law_compute(c: LawConsts, s: LawState, prev: Command, X: float, Y: float, theta: float,
                period: float) -> tuple[LawState, Command]:
    """The command for the pose ``(X, Y, theta)`` (odom frame) at state ``s``; ``prev`` is the
    last sample's command. ``period`` is the hold time expected for this command (only the
    sampled-data law uses it; <= 0: unknown, the paper's law as sampled)."""
    return law_compute_at(c, s, prev, X, Y, theta, math.cos(theta), math.sin(theta), period)


@jitable(inline=True)  # see law_compute
def law_compute_at(c: LawConsts, s: LawState, prev: Command, X: float, Y: float, theta: float,
                   cth: float, sth: float, period: float) -> tuple[LawState, Command]:
    """:func:`law_compute` with ``cth = cos(theta)``, ``sth = sin(theta)`` given: the offline
    loop computes them once for the law's (21) and the plant's step from the same pose (C's
    compiler finds that, numba does not: a ``sincos`` a sample, bench/README.md)."""
    if c.plain:  # the paper's law: none of the extensions' checks can apply
        return _law(c, s, prev, X, Y, theta, cth, sth, period)
    return _extended(c, s, prev, X, Y, theta, cth, sth, period)


@jitable
def _extended(c: LawConsts, s: LawState, prev: Command, X: float, Y: float, theta: float,
              cth: float, sth: float, period: float) -> tuple[LawState, Command]:
    """:func:`law_compute` with the extensions before the law (a call of its own, so that
    the paper's law inlines only the law into the loop: ``run_law`` 76 % -> 80 % of C's speed,
    bench/README.md)."""
    if c.lat > 0.0:
        X, Y, theta = ahead(X, Y, theta, prev.v_x, prev.omega, c.lat)
        cth, sth = math.cos(theta), math.sin(theta)
    if s.mode == FAILED:
        if prev.v_x != 0.0 or prev.omega != 0.0:  # still braking: it stops where it stops
            s = _failed_at(s, X, Y, theta)
        band_xy = c.re_xy if c.holds else c.prog_d
        band_yaw = c.re_yaw if c.holds else c.prog_d / _PROGRESS_ARM
        if math.hypot(X - s.fx, Y - s.fy) <= band_xy and abs(wrap(theta - s.fth)) <= band_yaw:
            return _hold(c, s, prev, period, FAILED)
        s = law_reset(c)  # pushed out: start again from here
    if c.holds:
        dist = math.hypot(X - c.gx, Y - c.gy)
        yaw = abs(wrap(theta - c.gth))
        if s.mode == HOLDING:
            if dist <= c.re_xy and yaw <= c.re_yaw:
                s = _at_rest(c, s, prev, X, Y, theta, period)
                # The mean pose at rest outside the tolerance (the hold was entered on one
                # noisy or stale sample): a turn in place if only the heading is off, else
                # the law again, from here.
                if s.outside == _REST_TURN:
                    s = _rearm(_with(law_reset(c), TURNING, c.gx, c.gy, c.gth, False, 0))
                    return _turn(c, s, prev, X, Y, theta, cth, sth, period)
                if s.outside != _REST_FAR:
                    return _hold(c, s, prev, period, HOLDING)
                s = law_reset(c)
            else:
                s = law_reset(c)  # pushed out: start again from here
        elif (dist <= c.tol_xy and yaw <= c.tol_yaw
              and abs(prev.v_x) * _HOLD_LEAD <= c.tol_xy
              and abs(prev.omega) * _HOLD_LEAD <= c.tol_yaw):
            # Inside, and the last command would not carry the robot out of it while it
            # stops (a pose sampled mid-swing is not a stop).
            return _enter_hold(c, s, prev, period)
    if (not s.fresh and c.from_error and (s.mode == TRACKING or s.mode == APPROACHING)
            and (math.hypot(X - s.lgx, Y - s.lgy)
                 > _ASTRAY * (s.g20 + c.e2) + approach_radius(c)
                 or (s.mode == APPROACHING and _passed(c, prev, X, Y, cth, sth)))):
        # Astray: farther from the leg's goal than twice the reach fitted at its start
        # (psi2(0) >= |x2(0)|), or an approach driving away from the goal it passed: the plan
        # no longer describes the robot (noise or a slide drove it off while the scaling had
        # frozen it, or a sweep as long as the approach): start again from here, the
        # progress check's clock kept.
        s = _keep_progress(_start(c, law_reset(c), X, Y, theta), s)
    if s.fresh:
        s = _start(c, s, X, Y, theta)
    elif s.mode == ALIGNING:
        if abs(wrap(theta - s.lgth)) <= 0.5 * c.rotation_tol:
            # Facing the goal: drive to it, still facing it.
            s = _fit(c, _rearm(_with(s, APPROACHING, c.gx, c.gy, s.lgth, False, 0)), X, Y,
                     theta)
    elif s.mode == APPROACHING:
        d = math.hypot(X - c.gx, Y - c.gy)
        if turns_last(c, s.lgth):
            # The limits would hold the law's turns to a crawl, or the goal's heading is far
            # off the approach's: on to the goal itself, stopped there, then a turn in place
            # to its heading. An approach that stalls short of it within the approach radius
            # (behind a lag it may shuttle about the goal) turns there.
            if ((d <= c.tol_xy and abs(prev.v_x) * _HOLD_LEAD <= c.tol_xy)
                    or (not stepwise(c) and c.prog_t > 0.0 and s.p_e >= 0.5 * c.prog_t
                        and d <= approach_radius(c))):
                s = _rearm(_with(s, TURNING, c.gx, c.gy, c.gth, False, 0))
        elif d <= approach_radius(c):
            # There: the law to the goal, heading and all.
            s = _fit(c, _rearm(_with(s, TRACKING, c.gx, c.gy, c.gth, False, 0)), X, Y, theta)
    elif s.mode == TURNING:
        if abs(wrap(theta - c.gth)) <= c.tol_yaw and abs(prev.omega) * _HOLD_LEAD <= c.tol_yaw:
            # Turned and slow, yet not in the hold: off the goal by more than goal_tolerance
            # (the skid of the turn, noise): the steps again, from here.
            if not stepwise(c):  # the hold's turn (its mean at rest): judged at rest again
                return _enter_hold(c, s, prev, period)
            s = _keep_progress(_start(c, law_reset(c), X, Y, theta), s)
    elif c.from_error and c.deadband > 0.0 and _spent(c, s):
        # The schedule has run down to eps with z3 still outside twice its band (the robot
        # slid or was nudged on the way): start again from here once it stays so (noise
        # alone does not restart it).
        outside = s.outside + 1 if abs(prev.z3) > 2.0 * c.deadband else 0
        s = _with(s, s.mode, s.lgx, s.lgy, s.lgth, s.fresh, outside)
        if outside >= _PERSIST:
            s = _keep_progress(_start(c, law_reset(c), X, Y, theta), s)
    if c.prog_t > 0.0:
        s = _progress(c, s, X, Y, theta)
        if s.mode == FAILED:
            return _hold(c, s, prev, period, FAILED)
    if s.mode == TURNING or (s.mode == ALIGNING and turn_capped(c)):
        return _turn(c, s, prev, X, Y, theta, cth, sth, period)
    return _law(c, s, prev, X, Y, theta, cth, sth, period)


@jitable
def turn_capped(c: LawConsts) -> bool:
    """Whether ``accel_max`` holds the law's turns below ``omega_max`` (:func:`braking_limits`'
    reversal cap ``a_omega _REVERSAL``): then the aligning turn is profiled instead."""
    return c.acc_w > 0.0 and (c.omega_max <= 0.0 or c.acc_w * _REVERSAL < c.omega_max)


@jitable
def stepwise(c: LawConsts) -> bool:
    """Whether the law goes to the goal in steps: where :func:`turn_capped`, with the initial
    rotation and the hold on. A turn to face the goal (ALIGNING, if more than
    ``initial_rotation_tolerance`` off), the approach onto the goal itself (APPROACHING,
    until within ``goal_tolerance`` and slow), a turn in place to its heading (TURNING), and
    the steps again from where the turn left the robot if that is not inside the hold. Under
    such limits the law's sweeps crawl (held to ``a_omega _REVERSAL``) and, near the goal,
    are swamped by the skid of a turning skid-steer (:func:`align_radius`), while a turn in
    place moves the robot by a few millimetres at most."""
    return turn_capped(c) and c.holds and c.rotation_tol > 0.0


@jitable
def turns_last(c: LawConsts, heading: float) -> bool:
    """Whether an approach at ``heading`` drives onto the goal and ends with a turn in place
    (TURNING): in :func:`stepwise`, and with the hold and the initial rotation on where the
    goal's heading is more than ``_FAR_TURN`` off ``heading``."""
    if stepwise(c):
        return True
    return c.holds and c.rotation_tol > 0.0 and abs(wrap(c.gth - heading)) > _FAR_TURN


@jitable
def turn_command(c: LawConsts, prev: Command, err: float,
                 period: float) -> tuple[float, float]:
    """``(v_x, omega)`` of a rest-to-rest turn by ``err`` (rad) under ``accel_max``: ``omega``
    toward ``sqrt(2 a |err|)`` (the speed braking at ``a`` stops from within ``err``; ``a`` is
    ``_TURN_SHARE`` of the limit, a margin for the delays between command and wheels), within
    ``omega_max``, changed by at most ``a_omega T`` from the last; ``v_x`` ramped to zero.
    ``err`` is taken one period on, less what the last command turns meanwhile: the command
    computed now acts from then (without it the turn overshoots its end by up to 0.01 rad)."""
    err -= prev.omega * max(period, 0.0)
    target = math.sqrt(2.0 * _TURN_SHARE * c.acc_w * abs(err))
    if c.omega_max > 0.0:
        target = min(target, c.omega_max)
    target = math.copysign(target, err)
    dw = c.acc_w * max(period, 0.0)
    w = min(max(target, prev.omega - dw), prev.omega + dw)
    v, _ = ramp_down(c, prev, period)
    return v, w


@jitable
def proportional_turn(c: LawConsts, prev: Command, err: float,
                      period: float) -> tuple[float, float]:
    """``(v_x, omega)`` of a turn in place by ``err`` (rad) where ``accel_max`` does not cap
    the turns (TURNING out of :func:`stepwise`: the last turn, the hold's): ``omega``
    ``_TURN_GAIN / (period + latency)`` times ``err``, within ``omega_max`` and ``accel_max``;
    ``v_x`` ramped to zero. The gain stays bounded at the end, where that of
    :func:`turn_command`'s ``sqrt(2 a |err|)`` grows without bound: at 45 rad/s^2 it dithers
    about the end behind the driver's delay (docs/peers.md)."""
    w = _TURN_GAIN * err / (max(period, 1e-3) + c.lat)
    if c.omega_max > 0.0:
        w = min(max(w, -c.omega_max), c.omega_max)
    if c.acc_w > 0.0:
        dw = c.acc_w * max(period, 0.0)
        w = min(max(w, prev.omega - dw), prev.omega + dw)
    v, _ = ramp_down(c, prev, period)
    return v, w


@jitable
def _turn(c: LawConsts, s: LawState, prev: Command, X: float, Y: float, theta: float,
          cth: float, sth: float, period: float) -> tuple[LawState, Command]:
    """A turn in place to the leg's heading, the oscillator standing still (the next leg is
    fitted afresh when the turn ends): under capped turns (the aligning turn, and TURNING in
    steps) a rest-to-rest turn at the limits (:func:`turn_command`) rather than the law's
    sweep, which the braking caps of :func:`braking_limits` would hold to ``a_omega
    _REVERSAL``; else (TURNING: the last turn in place, the hold's) :func:`proportional_turn`."""
    th_err = wrap(theta - s.lgth)
    if s.mode == TURNING and not stepwise(c):
        v, w = proportional_turn(c, prev, -th_err, period)
    else:
        v, w = turn_command(c, prev, -th_err, period)
    x1, x2, x3, _ = to_x_at(X, Y, cth, sth, th_err, s.lgx, s.lgy)  # (21)-(22), for the record
    held = LawState(s.xi1, s.xi2, s.tau, s.th_err, s.th_prev, s.has_th, 0.0, 0.0, s.g10,
                    s.g20, s.lgx, s.lgy, s.lgth, s.mode, s.fresh, s.outside, s.p_d, s.p_y, s.p_t,
                    s.p_e, s.fx, s.fy, s.fth)
    cmd = Command(v, w, v, w, abs(v * w) / c.gamma, 1.0, x1, x2, x3, x1, x2, x3, 0.0, 0.0,
                  s.xi1, s.xi2, 0.0, s.tau, th_err, 0.0, s.mode)
    return held, cmd


@jitable
def _passed(c: LawConsts, prev: Command, X: float, Y: float, cth: float, sth: float) -> bool:
    """Driving away from a goal it has passed by more than the approach radius (the goal
    behind the way the last command drives)."""
    ahead_of = (c.gx - X) * cth + (c.gy - Y) * sth  # goal, body x (cth, sth: the heading's)
    r = approach_radius(c)
    return (prev.v_x > 0.0 and ahead_of < -r) or (prev.v_x < 0.0 and ahead_of > r)


@jitable
def _failed_at(s: LawState, X: float, Y: float, theta: float) -> LawState:
    return LawState(s.xi1, s.xi2, s.tau, s.th_err, s.th_prev, s.has_th, s.rate, s.dtau, s.g10,
                    s.g20, s.lgx, s.lgy, s.lgth, s.mode, s.fresh, s.outside, s.p_d, s.p_y,
                    s.p_t, s.p_e, X, Y, theta)


@jitable
def _rearm(s: LawState) -> LawState:
    """A new leg (aligned, arrived): the progress check starts again from the next pose."""
    return LawState(s.xi1, s.xi2, s.tau, s.th_err, s.th_prev, s.has_th, s.rate, s.dtau, s.g10,
                    s.g20, s.lgx, s.lgy, s.lgth, s.mode, s.fresh, s.outside, 0.0, 0.0, -1.0,
                    -1.0, s.fx, s.fy, s.fth)


@jitable
def _keep_progress(s: LawState, old: LawState) -> LawState:
    """``s`` with the progress check of ``old`` (a restart of the oscillator is no progress)."""
    return LawState(s.xi1, s.xi2, s.tau, s.th_err, s.th_prev, s.has_th, s.rate, s.dtau, s.g10,
                    s.g20, s.lgx, s.lgy, s.lgth, s.mode, s.fresh, s.outside, old.p_d, old.p_y,
                    old.p_t, old.p_e, old.fx, old.fy, old.fth)


@jitable
def _progress(c: LawConsts, s: LawState, X: float, Y: float, theta: float) -> LawState:
    """The progress check (Nav2's progress checker, on the error rather than the pose).

    Progress: the pose moved by ``progress_distance`` (or turned by ``progress_distance /
    _PROGRESS_ARM`` rad) since the last progress, or the distance to the goal shrank by
    ``progress_distance``, or the heading error to the leg's heading (the aligning turn's, else the
    goal's) by ``progress_distance / _PROGRESS_ARM`` rad (or by half their excess over the
    re-engage band, if less). None for ``progress_timeout``
    (counted by :func:`law_advance`): mode FAILED, at this pose. Moving counts for
    ``MOVING_ALLOWANCE`` timeouts at most without the error shrinking below its best since
    the last such shrink: then FAILED too. Inside the re-engage band (the hold's hysteresis)
    the check rests: there the final settling may take its time.
    """
    d = math.hypot(X - c.gx, Y - c.gy)
    yaw = abs(wrap(theta - s.lgth))
    near = c.holds and d <= c.re_xy and abs(wrap(theta - c.gth)) <= c.re_yaw
    p_d, p_y, p_t, p_e, mode = s.p_d, s.p_y, s.p_t, s.p_e, s.mode
    # Near the band a full progress_distance may be more than is left: half the excess over
    # the band is progress too (a geometric settle), but never less than twice the goal
    # tolerance, which odometry noise alone does not fake.
    need_d = min(c.prog_d, max(0.5 * (p_d - c.re_xy), 2.0 * c.tol_xy))
    need_y = min(c.prog_d / _PROGRESS_ARM, max(0.5 * (p_y - c.re_yaw), 2.0 * c.tol_yaw))
    # Moving is progress too (Nav2's checker is on the pose alone): a robot that overshot
    # or was thrown off is not stuck, and the law brings it back. For MOVING_ALLOWANCE
    # progress_timeouts at most without the error shrinking below its best: a robot that
    # can drive but not turn (too heavy for its torque) shuttles about the goal for ever.
    moved = (math.hypot(X - s.fx, Y - s.fy) >= c.prog_d
             or abs(wrap(theta - s.fth)) >= c.prog_d / _PROGRESS_ARM)
    fx, fy, fth = s.fx, s.fy, s.fth
    if near or p_t < 0.0 or d <= p_d - need_d or yaw <= p_y - need_y:
        p_d, p_y, p_t, p_e = d, yaw, 0.0, 0.0
        fx, fy, fth = X, Y, theta
    elif (p_e >= MOVING_ALLOWANCE * c.prog_t - 1e-9
          or (not moved and p_t >= c.prog_t - 1e-9)):
        mode = FAILED
        fx, fy, fth = X, Y, theta
    elif moved:
        p_t = 0.0  # the error's best (p_d, p_y) kept
        fx, fy, fth = X, Y, theta
    return LawState(s.xi1, s.xi2, s.tau, s.th_err, s.th_prev, s.has_th, s.rate, s.dtau, s.g10,
                    s.g20, s.lgx, s.lgy, s.lgth, mode, s.fresh, s.outside, p_d, p_y, p_t, p_e, fx,
                    fy, fth)


@jitable
def _at_rest(c: LawConsts, s: LawState, prev: Command, X: float, Y: float, theta: float,
             period: float) -> LawState:
    """The hold's check of the mean pose at rest: ``outside`` counts the samples since the
    command reached zero; after ``_REST_SETTLE`` (+ latency) ``(fx, fy, fth)`` is the mean of
    the poses since, and after ``_REST_WINDOW`` more it is judged: ``_REST_FAR`` beyond
    ``REST_MARGIN_XY`` times ``goal_tolerance[0]``, else ``_REST_TURN`` beyond ``REST_MARGIN``
    times ``goal_tolerance[1]``, else ``_REST_OK``."""
    if s.outside < 0 or period <= 0.0 or prev.v_x != 0.0 or prev.omega != 0.0:
        return s
    n = s.outside + 1
    k = n - int(math.ceil((_REST_SETTLE + c.lat) / period))
    fx, fy, fth = s.fx, s.fy, s.fth
    if k == 1:
        fx, fy, fth = X, Y, theta
    elif k > 1:
        fx += (X - fx) / k
        fy += (Y - fy) / k
        fth += wrap(theta - fth) / k
    if k >= 1 and k * period >= _REST_WINDOW - 1e-9:
        if math.hypot(fx - c.gx, fy - c.gy) > REST_MARGIN_XY * c.tol_xy:
            n = _REST_FAR
        elif abs(wrap(fth - c.gth)) > REST_MARGIN * c.tol_yaw:
            n = _REST_TURN
        else:
            n = _REST_OK
    return LawState(s.xi1, s.xi2, s.tau, s.th_err, s.th_prev, s.has_th, s.rate, s.dtau, s.g10,
                    s.g20, s.lgx, s.lgy, s.lgth, s.mode, s.fresh, n, s.p_d, s.p_y, s.p_t,
                    s.p_e, fx, fy, fth)


@jitable
def _enter_hold(c: LawConsts, s: LawState, prev: Command,
                period: float) -> tuple[LawState, Command]:
    """Into the hold: :func:`_hold` with the count at rest of :func:`_at_rest` from zero."""
    return _hold(c, _with(s, s.mode, s.lgx, s.lgy, s.lgth, s.fresh, 0), prev, period, HOLDING)


@jitable
def _hold(c: LawConsts, s: LawState, prev: Command, period: float,
          mode: int) -> tuple[LawState, Command]:
    """Zero command (ramped down within ``accel_max``) in ``mode`` (HOLDING or FAILED); the
    oscillator and the schedule stand still."""
    v, w = ramp_down(c, prev, period)
    held = LawState(s.xi1, s.xi2, s.tau, s.th_err, s.th_prev, s.has_th, 0.0, 0.0, s.g10,
                    s.g20, s.lgx, s.lgy, s.lgth, mode, s.fresh, s.outside, s.p_d, s.p_y, s.p_t,
                    s.p_e, s.fx, s.fy, s.fth)
    cmd = Command(v, w, 0.0, 0.0, 0.0, 1.0, prev.x1, prev.x2, prev.x3, prev.z1, prev.z2,
                  prev.z3, prev.psi1, prev.psi2, prev.xi1, prev.xi2, 0.0, prev.tau_s,
                  prev.theta_err, prev.z3_residual, mode)
    return held, cmd


@jitable(inline=True)  # once per step, large NamedTuples: see ssmr_common.jit
def _law(c: LawConsts, s: LawState, prev: Command, X: float, Y: float, theta: float,
         cth: float, sth: float, period: float) -> tuple[LawState, Command]:
    """(21)-(33), (44), (47)-(52) at state ``s``, toward the state's goal."""
    # theta~ is kept continuous across the +-pi cut of the measured heading.
    if s.has_th:
        th_err = s.th_err + wrap(theta - s.th_prev)
    else:
        th_err = wrap(theta - s.lgth)

    x1, x2, x3, w = to_x_at(X, Y, cth, sth, th_err, s.lgx, s.lgy)  # (21)-(22)

    tau = s.tau
    psi1, dpsi1 = schedule(tau, s.g10, c.a1, c.e1)  # (44), d psi / d tau_s
    psi2, dpsi2 = schedule(tau, s.g20, c.a2, c.e2)

    xi1 = s.xi1
    xi2 = s.xi2
    xd1 = psi1 * xi1  # (28)
    xd2 = psi2 * xi2
    z1 = x1 - xd1  # (30)
    z2 = x2 - xd2
    z3 = x3 - xd1 * x2 + xd2 * x1
    db = deadband(c, s)

    residual = 0.0
    lim = c
    if c.acc_v > 0.0 or c.acc_w > 0.0:
        lim = braking_limits(c, s, X, Y, x1, psi1, psi2)
    if c.sampled and period > 0.0:
        h, phi, v_nom, w_nom, residual = plan_sampled(
            lim, tau, s.g10, s.g20, db, xi1, xi2, x1, x2, w, z1, z2, z3, period)
        kappa = h / period
        v_x, omega = kappa * v_nom, kappa * w_nom
        sat = abs(v_nom * w_nom) / c.gamma
        u_omega = phi / h
        dtau = h / period
        rate = phi / period
    else:
        k1 = c.k1
        rho = c.rho
        # (33) with xi' Psi J Psi' xi = xi1 xi2 (psi2 psi1' - psi1 psi2') and
        # x*' J x_d* = x2 xd1 - x1 xd2.
        gain = c.k2 + rho * rho / (rho * abs(z3) + c.e3)
        z3_act = z3 if db == 0.0 else math.copysign(max(abs(z3) - db, 0.0), z3)
        u_omega = (
            gain * z3_act
            + xi1 * xi2 * (psi2 * dpsi1 - psi1 * dpsi2)
            + 2.0 * k1 * (x2 * xd1 - x1 * xd2)
        ) / (psi1 * psi2 * (xi1 * xi1 + xi2 * xi2))
        # (32): u = -k1 z* + x_d*', with x_d*' = Psi' xi + u_omega Psi J xi.
        u1 = -k1 * z1 + dpsi1 * xi1 - u_omega * psi1 * xi2
        u2 = -k1 * z2 + dpsi2 * xi2 + u_omega * psi2 * xi1
        v_nom, w_nom = to_robot(u1, u2, w)  # inverse of (23)
        kappa, sat = kappa_of(lim, v_nom, w_nom)
        v_x = kappa * v_nom  # (47)
        omega = kappa * w_nom
        dtau = kappa
        rate = kappa * u_omega  # (51)
    if c.acc_v > 0.0 or c.acc_w > 0.0:
        v_x, omega, f = accel_limit(c, prev, v_x, omega, period)
        kappa *= f
        dtau *= f
        rate *= f
    state = LawState(xi1, xi2, tau, th_err, theta, True, rate, dtau, s.g10, s.g20, s.lgx,
                     s.lgy, s.lgth, s.mode, s.fresh, s.outside, s.p_d, s.p_y, s.p_t, s.p_e, s.fx,
                     s.fy, s.fth)
    cmd = Command(v_x, omega, v_nom, w_nom, sat, kappa, x1, x2, x3, z1, z2, z3, psi1, psi2,
                  xi1, xi2, u_omega, tau, th_err, residual, s.mode)
    return state, cmd
