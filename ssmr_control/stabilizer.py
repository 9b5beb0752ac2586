"""The practical oscillator stabilizer of Kozlowski and Pazderski, sampled (no ROS).

One object holds the controller state: the oscillator ``xi`` (29), the scaled time
``tau_s`` (49) that drives the gain schedule (44), and the unwrapped heading error. Use::

    stab = Stabilizer(params)
    out = stab.compute(X, Y, theta)   # command for the current pose (law + saturation)
    ...hold out.v_x, out.omega for T seconds...
    stab.advance(T)                   # exact update of xi and tau_s over the period
    # or both at once: out = stab.step(X, Y, theta, T)

:meth:`compute` evaluates, with the derivatives taken in scaled time (the pitfall
of the notes: they are d/d tau_s, not d/dt):

* the transformation (21)-(22) and ``z`` of (30);
* ``u_omega`` of (33), then ``u`` of (32) (``x_d*'`` needs ``u_omega``);
* ``(v_x, omega)`` from ``u`` (inverse of (23));
* the scaling (47)-(50) in its corrected reading ``kappa = min(1, 1/s)`` with
  ``s = |v_x omega| / Gamma`` (48), also bounded by ``v_max`` and ``omega_max``; the
  command is ``kappa * eta``.

:meth:`advance` then integrates (29) and (49) exactly under the zero-order hold:
``tau_s += kappa T`` and ``xi`` rotates by ``kappa u_omega T`` (51).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ssmr_common.angles import wrap

from .params import ControllerParams
from .sampled import plan_sampled


@dataclass(slots=True)
class Output:
    """One sample's command and internals (for diagnostics and recording)."""

    v_x: float = 0.0  # saturated command kappa * v_x (m/s)
    omega: float = 0.0  # saturated command kappa * omega (rad/s)
    v_x_nominal: float = 0.0  # eta before scaling (in scaled time)
    omega_nominal: float = 0.0
    s: float = 0.0  # (48)
    kappa: float = 1.0  # (50), corrected
    x1: float = 0.0
    x2: float = 0.0
    x3: float = 0.0
    z1: float = 0.0
    z2: float = 0.0
    z3: float = 0.0
    psi1: float = 0.0
    psi2: float = 0.0
    xi1: float = 0.0
    xi2: float = 0.0
    u_omega: float = 0.0  # (33), per unit of scaled time (rad)
    tau_s: float = 0.0  # (49) (s)
    theta_err: float = 0.0  # unwrapped theta~ (rad)
    z3_residual: float = 0.0  # sampled law: z3(+) minus its target (0: met exactly)
    mode: int = 0  # TRACKING, HOLDING or ALIGNING

    @property
    def saturated(self) -> bool:
        return self.kappa < 1.0


TRACKING = 0  #: the law (21)-(33) drives the robot to the goal
HOLDING = 1  #: inside goal_tolerance: zero command until pushed out of reengage_tolerance
ALIGNING = 2  #: the law turns the robot in place to face the goal (initial rotation)
APPROACHING = 3  #: the law drives the robot to the goal's position, facing it
MODE_NAMES = ("tracking", "holding", "aligning", "approaching")
_SPENT = math.log(100.0)  # alpha tau past which the schedule (44) is within 1 % of eps
_PERSIST = 5  # samples z3 must stay outside twice its dead band to restart a spent oscillator
_HOLD_LEAD = 0.1  # s: how far ahead a command is judged when entering the hold


class Stabilizer:
    """Sampled practical stabilizer: (21)-(23), (28)-(29), (32)-(33), (44), (47)-(52).

    Extensions, each off by default (the paper's law then runs unchanged, bit for bit):

    * ``psi0_from_error``: at each (re)start ``xi0`` and ``psi_i(0)`` are fitted to the
      error: ``Psi(0) xi(0) = x*(0)`` (``z*(0) = 0``: the robot does not first drive
      ``psi20`` just to meet the oscillator), with room for the sweep that ``x3`` needs,
      ``psi1 psi2 pi >= |x3|`` (the area rule of the notes: half a cycle sweeps
      ``psi1 psi2 pi``). ``psi0`` is then ``[swing, reach]``: the heading swing (rad) of a
      sweep and the largest ``psi2`` (m) a sweep may take. Large errors are better left to
      the initial rotation.
    * ``initial_rotation_tolerance``: when the goal's bearing is farther off than this (and the
      goal farther than the re-engage radius), the law first runs with a goal at the current
      position, facing the goal (or facing away from it, whichever turns less): a pure
      rotation. The chained form moves a heading change far from the goal along an arc around
      it; turned first, the rest is a drive and a final turn.
    * ``z3_deadband``: the z3 loop (33) acts on ``z3`` outside ``[-d, d]`` only.
    * ``goal_tolerance`` / ``reengage_tolerance``: a goal checker with hysteresis. Inside the
      first, the command is zero (holding); pushed outside the second, the law restarts.
    """

    def __init__(self, params: ControllerParams) -> None:
        self.params = params
        self.out = Output()
        self.reset()

    # -- state ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Restart the oscillator and the gain schedule (a new goal, a stop, a time jump)."""
        p = self.params
        self.xi1, self.xi2 = p.xi0
        self.tau_s = 0.0
        self._theta_err: float | None = None
        self._theta_prev = 0.0
        self._phase = 0.0  # phase of xi to advance per second of real time (kappa u_omega)
        self._dtau = 1.0  # kappa: scaled time per second of real time
        self._g0 = p.psi0  # psi_i(0) - eps_i of this start (44)
        self._goal = p.goal  # the goal the law runs to (the initial rotation has its own)
        self._outside = 0  # samples in a row with z3 outside twice the dead band
        self.mode = TRACKING
        # Fitted at the first sample after the restart (it needs the pose).
        self._fresh = p.psi0_from_error or p.initial_rotation_tolerance > 0.0

    def set_params(self, params: ControllerParams) -> None:
        """Change gains or limits on the fly; a new goal also restarts (see :meth:`reset`)."""
        new_goal = params.goal != self.params.goal or params.xi0 != self.params.xi0
        self.params = params
        if new_goal:
            self.reset()

    # -- one sample ----------------------------------------------------------------------
    def compute(self, X: float, Y: float, theta: float, period: float | None = None) -> Output:
        """The command for the pose ``(X, Y, theta)`` (odom frame) at the current state.

        ``period`` is the hold time expected for this command; only the sampled-data law
        (``discretization='sampled'``) uses it. The returned object is reused by the next
        call: copy what you keep.
        """
        p = self.params
        if p.holds:
            gx, gy, gth = p.goal
            dist = math.hypot(X - gx, Y - gy)
            yaw = abs(wrap(theta - gth))
            if self.mode == HOLDING:
                if dist <= p.reengage_tolerance[0] and yaw <= p.reengage_tolerance[1]:
                    return self._hold()
                self.reset()  # pushed out: start again from here
            elif (dist <= p.goal_tolerance[0] and yaw <= p.goal_tolerance[1]
                  and abs(self.out.v_x) * _HOLD_LEAD <= p.goal_tolerance[0]
                  and abs(self.out.omega) * _HOLD_LEAD <= p.goal_tolerance[1]):
                # Inside, and the last command would not carry the robot out of it while it
                # stops (a pose sampled mid-swing is not a stop).
                self.mode = HOLDING
                return self._hold()
        if self._fresh:
            self._start(X, Y, theta)
        elif self.mode == ALIGNING:
            if abs(wrap(theta - self._goal[2])) <= 0.5 * p.initial_rotation_tolerance:
                # Facing the goal: drive to it, still facing it.
                self.mode = APPROACHING
                self._goal = (p.goal[0], p.goal[1], self._goal[2])
                self._fit(X, Y, theta)
        elif self.mode == APPROACHING:
            gx, gy, _ = p.goal
            if math.hypot(X - gx, Y - gy) <= self._approach_radius():
                self.mode = TRACKING  # there: the law to the goal, heading and all
                self._goal = p.goal
                self._fit(X, Y, theta)
        elif p.psi0_from_error and p.z3_deadband > 0.0 and self.tau_s * min(p.alpha) > _SPENT:
            # The schedule has run down to eps with z3 still outside its band (the robot slid
            # or was nudged on the way): sweeping that at amplitude eps would take hundreds of
            # cycles, so start the oscillator again, sized for what is left, once z3 stays
            # out (noise alone does not restart it).
            self._outside = self._outside + 1 if abs(self.out.z3) > 2.0 * p.z3_deadband else 0
            if self._outside >= _PERSIST:
                self._fit(X, Y, theta)
        return self._law(X, Y, theta, period)

    def _approach_radius(self) -> float:
        p = self.params
        return max(p.reengage_tolerance[0], 2.0 * p.epsilon[1])

    def _hold(self) -> Output:
        out = self.out
        out.v_x = out.omega = out.v_x_nominal = out.omega_nominal = out.s = 0.0
        out.kappa = 1.0
        out.u_omega = 0.0
        out.mode = HOLDING
        self._dtau = self._phase = 0.0
        return out

    def _start(self, X: float, Y: float, theta: float) -> None:
        """First sample after a restart: the initial rotation if due, the oscillator fit."""
        p = self.params
        self._fresh = False
        self.mode = TRACKING
        self._goal = p.goal
        tol = p.initial_rotation_tolerance
        if tol > 0.0:
            gx, gy, _ = p.goal
            if math.hypot(gx - X, gy - Y) > self._approach_radius():
                bearing = wrap(math.atan2(gy - Y, gx - X) - theta)
                turn = bearing if abs(bearing) <= 0.5 * math.pi else wrap(bearing + math.pi)
                if abs(turn) > tol:
                    self.mode = ALIGNING
                    self._goal = (X, Y, theta + turn)
        if p.psi0_from_error:
            self._fit(X, Y, theta)

    def _fit(self, X: float, Y: float, theta: float) -> None:
        """``xi0`` and ``psi_i(0)`` from the error to ``self._goal`` (``psi0_from_error``)."""
        p = self.params
        gx, gy, gth = self._goal
        self.tau_s = 0.0
        self._theta_err = None
        self._outside = 0
        if not p.psi0_from_error:
            return
        x1 = wrap(theta - gth)
        c, s_ = math.cos(theta), math.sin(theta)
        ex, ey = X - gx, Y - gy
        x2 = c * ex + s_ * ey
        x3 = -x1 * x2 + 2.0 * (s_ * ex - c * ey)
        swing, reach = p.psi0
        e1, e2, _ = p.epsilon
        # The heading swing of a sweep when x3 needs one, else just what x1 needs; psi2 so
        # that half a cycle sweeps x3 (psi1 psi2 pi = |x3|), within reach, or x2 needs.
        psi1 = max(abs(x1), swing) if abs(x3) > p.z3_deadband else abs(x1)
        psi1 = max(psi1, e1)
        psi2 = max(abs(x2), min(abs(x3) / (math.pi * psi1), reach), e2)
        n = math.hypot(x1 / psi1, x2 / psi2)
        if n > 1.0:  # x* outside that ellipse: grow it to pass through x*
            psi1 *= n
            psi2 *= n
            n = 1.0
        if n > 1e-9:  # the point of the ellipse in x*'s direction: z*(0) = 0 when n = 1
            self.xi1, self.xi2 = x1 / (psi1 * n), x2 / (psi2 * n)
        else:
            self.xi1, self.xi2 = p.xi0
        self._g0 = (psi1 - e1, psi2 - e2)

    def _law(self, X: float, Y: float, theta: float, period: float | None) -> Output:
        """(21)-(33), (44), (47)-(52) at the current state, toward ``self._goal``."""
        p = self.params
        gx, gy, gth = self._goal
        # theta~ is kept continuous across the +-pi cut of the measured heading.
        if self._theta_err is None:
            th_err = wrap(theta - gth)
        else:
            th_err = self._theta_err + wrap(theta - self._theta_prev)
        self._theta_err = th_err
        self._theta_prev = theta

        c = math.cos(theta)
        s_ = math.sin(theta)
        ex = X - gx
        ey = Y - gy
        x1 = th_err
        x2 = c * ex + s_ * ey
        w = s_ * ex - c * ey
        x3 = -x1 * x2 + 2.0 * w  # (21)-(22)

        tau = self.tau_s
        e1, e2, e3 = p.epsilon
        a1, a2 = p.alpha
        g10, g20 = self._g0
        g1 = g10 * math.exp(-a1 * tau)
        g2 = g20 * math.exp(-a2 * tau)
        psi1 = g1 + e1  # (44)
        psi2 = g2 + e2
        dpsi1 = -a1 * g1  # d psi / d tau_s
        dpsi2 = -a2 * g2

        xi1 = self.xi1
        xi2 = self.xi2
        xd1 = psi1 * xi1  # (28)
        xd2 = psi2 * xi2
        z1 = x1 - xd1  # (30)
        z2 = x2 - xd2
        z3 = x3 - xd1 * x2 + xd2 * x1

        out = self.out
        if p.discretization == "sampled" and period is not None and period > 0.0:
            h, phi = plan_sampled(p, out, tau, self._g0, xi1, xi2, x1, x2, w, z1, z2, z3,
                                  period)
            self._dtau = h / period
            self._phase = phi / period
        else:
            k1 = p.k1
            rho = p.rho
            # (33) with xi' Psi J Psi' xi = xi1 xi2 (psi2 psi1' - psi1 psi2') and
            # x*' J x_d* = x2 xd1 - x1 xd2.
            gain = p.k2 + rho * rho / (rho * abs(z3) + e3)
            db = p.z3_deadband
            z3_act = z3 if db == 0.0 else math.copysign(max(abs(z3) - db, 0.0), z3)
            u_omega = (
                gain * z3_act
                + xi1 * xi2 * (psi2 * dpsi1 - psi1 * dpsi2)
                + 2.0 * k1 * (x2 * xd1 - x1 * xd2)
            ) / (psi1 * psi2 * (xi1 * xi1 + xi2 * xi2))
            # (32): u = -k1 z* + x_d*', with x_d*' = Psi' xi + u_omega Psi J xi.
            u1 = -k1 * z1 + dpsi1 * xi1 - u_omega * psi1 * xi2
            u2 = -k1 * z2 + dpsi2 * xi2 + u_omega * psi2 * xi1
            v_x = u2 + u1 * w  # inverse of (23)
            omega = u1
            kappa, s = self._kappa(v_x, omega)
            out.v_x_nominal = v_x
            out.omega_nominal = omega
            out.v_x = kappa * v_x  # (47)
            out.omega = kappa * omega
            out.s = s
            out.kappa = kappa
            out.u_omega = u_omega
            self._dtau = kappa
            self._phase = kappa * u_omega  # (51)
        out.x1 = x1
        out.x2 = x2
        out.x3 = x3
        out.z1 = z1
        out.z2 = z2
        out.z3 = z3
        out.psi1 = psi1
        out.psi2 = psi2
        out.xi1 = xi1
        out.xi2 = xi2
        out.tau_s = tau
        out.theta_err = th_err
        out.mode = self.mode
        return out

    def _kappa(self, v_x: float, omega: float) -> tuple[float, float]:
        """(48), (50) corrected: ``kappa = min(1, 1/s)`` (or ``1/sqrt(s)``), with v/omega limits."""
        p = self.params
        s = abs(v_x * omega) / p.gamma
        kappa = 1.0
        if s > 1.0:
            if p.scaling == "paper":
                kappa = 1.0 / s
            elif p.scaling == "sqrt":
                kappa = 1.0 / math.sqrt(s)
        if p.v_max > 0.0 and abs(v_x) * kappa > p.v_max:
            kappa = p.v_max / abs(v_x)
        if p.omega_max > 0.0 and abs(omega) * kappa > p.omega_max:
            kappa = p.omega_max / abs(omega)
        return kappa, s

    def advance(self, T: float) -> None:
        """Integrate (29) and (49) exactly over ``T`` seconds of held command."""
        if T <= 0.0:
            return
        self.tau_s += self._dtau * T
        phase = self._phase * T
        c = math.cos(phase)
        s = math.sin(phase)
        xi1 = self.xi1
        xi2 = self.xi2
        self.xi1 = c * xi1 - s * xi2
        self.xi2 = s * xi1 + c * xi2

    def step(self, X: float, Y: float, theta: float, T: float) -> Output:
        """:meth:`compute` then :meth:`advance` over ``T``."""
        out = self.compute(X, Y, theta, T)
        self.advance(T)
        return out
