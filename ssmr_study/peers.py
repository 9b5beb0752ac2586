"""Peers of the stabilizer: the controllers a user of a skid-steer base would pick instead.

Written here from their published laws, for the benchmark ``bench/bench_peers.py``, with
the interface of :class:`ssmr_control.stabilizer.Stabilizer` (``reset``, ``compute``,
``advance``), so that the offline closed loop runs them on the same plant, driver and
metrics. Each takes the same velocity limits ``v_max``, ``omega_max`` and the same goal
tolerances ``xy_tolerance``, ``yaw_tolerance`` (a goal checker like Nav2's
``SimpleGoalChecker``: done once both hold, then it commands zero).

* :class:`TurnDriveTurn`: rotate to face the goal (or to put it behind and reverse, which
  turns less), drive, rotate to the goal heading. A one-pass script: once done, it stays done.
* :class:`GracefulController`: Nav2's Graceful Controller (nav2_graceful_controller), the
  smooth control law of Park & Kuipers (ICRA 2011) with Nav2's initial rotation, approach
  and final rotation, for a plan that is the goal pose alone.
* :class:`PolarController`: the Lyapunov polar law of Aicardi, Casalino, Bicchi and Balestrino
  (IEEE RAM 1995), the smooth form of Astolfi's, with an in-place final rotation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ssmr_common.angles import wrap


def _clip(v: float, lim: float) -> float:
    return max(-lim, min(lim, v))


@dataclass
class Output:
    """A peer's command, with the fields of the stabilizer's that the offline loop records."""

    v_x: float = 0.0
    omega: float = 0.0
    v_x_nominal: float = 0.0
    omega_nominal: float = 0.0
    s: float = 0.0
    kappa: float = 1.0
    z1: float = 0.0
    z2: float = 0.0
    z3: float = 0.0
    psi1: float = 0.0
    psi2: float = 0.0
    xi1: float = 0.0
    xi2: float = 0.0
    u_omega: float = 0.0
    tau_s: float = 0.0


@dataclass(frozen=True)
class PeerLimits:
    """Limits and goal tolerances shared by every peer (and the stabilizer's hold)."""

    goal: tuple[float, float, float] = (0.0, 0.0, 0.0)
    v_max: float = 0.3  # m/s
    omega_max: float = 3.0  # rad/s
    xy_tolerance: float = 0.005  # m
    yaw_tolerance: float = 0.005  # rad


class _Peer:
    """Common plumbing: the Output object, the goal, the done flag."""

    def __init__(self, limits: PeerLimits) -> None:
        self.lim = limits
        self.out = Output()
        self.reset()

    def reset(self) -> None:
        self.done = False

    def advance(self, T: float) -> None:  # stateless in time
        pass

    def errors(self, X: float, Y: float, theta: float) -> tuple[float, float, float, float]:
        """(distance, bearing of the goal in the body frame, heading error, dx, dy)."""
        gx, gy, gth = self.lim.goal
        dx, dy = gx - X, gy - Y
        return math.hypot(dx, dy), wrap(math.atan2(dy, dx) - theta), wrap(gth - theta), dx

    def _emit(self, v: float, w: float) -> Output:
        out = self.out
        out.v_x, out.omega = v, w
        out.v_x_nominal, out.omega_nominal = v, w
        out.kappa = 1.0
        out.s = abs(v * w)
        return out


class TurnDriveTurn(_Peer):
    """Rotate, drive, rotate: the scripted move, with proportional profiles and limits.

    Time-optimal profiles with a braking ramp: rotations ``omega = min(omega_max,
    sqrt(2 a_rotate |error|))`` with at least ``omega_min`` (a skid-steer must overcome its
    turning friction); the drive ``v = min(v_max, sqrt(2 a_drive d))`` with at least
    ``v_min``, ``d`` the distance left along the heading, steering at ``k_heading`` toward the
    goal while farther than ``steer_radius``. It reverses when the goal lies behind
    (|bearing| > pi/2): the first turn is then the smaller one. A rotation that would
    overshoot within the command latency ``lead`` (delay plus a period) coasts instead.
    """

    def __init__(self, limits: PeerLimits, a_rotate: float = 10.0, a_drive: float = 0.5,
                 k_heading: float = 4.0, omega_min: float = 0.3, v_min: float = 0.02,
                 face_tolerance: float = 0.03, steer_radius: float = 0.05,
                 lead: float = 0.04) -> None:
        self.a_rotate, self.a_drive, self.k_heading = a_rotate, a_drive, k_heading
        self.lead = lead
        self.omega_min, self.v_min = omega_min, v_min
        self.face_tolerance, self.steer_radius = face_tolerance, steer_radius
        super().__init__(limits)

    def reset(self) -> None:
        super().reset()
        self.phase = "face"
        self.direction = 1.0
        self._omega = 0.0  # last rotation command

    def _rotate(self, err: float) -> float:
        if abs(err) <= self.lead * abs(self._omega):
            self._omega = 0.0  # it gets there on what is already under way
            return 0.0
        w = min(self.lim.omega_max, math.sqrt(2.0 * self.a_rotate * abs(err)))
        self._omega = math.copysign(max(w, self.omega_min), err)
        return self._omega

    def compute(self, X: float, Y: float, theta: float, period: float | None = None) -> Output:
        lim = self.lim
        dist, bearing, yaw_err, _ = self.errors(X, Y, theta)
        if self.phase == "face":
            if dist <= lim.xy_tolerance:
                self.phase = "turn"
            else:
                self.direction = 1.0 if abs(bearing) <= 0.5 * math.pi else -1.0
                err = bearing if self.direction > 0 else wrap(bearing + math.pi)
                if abs(err) <= self.face_tolerance:
                    self.phase = "drive"
                    self._omega = 0.0
                else:
                    return self._emit(0.0, self._rotate(err))
        if self.phase == "drive":
            err = bearing if self.direction > 0 else wrap(bearing + math.pi)
            along = dist * math.cos(err)  # distance left along the heading
            if dist <= lim.xy_tolerance or along <= 0.0:
                self.phase = "turn"
            else:
                v = max(min(math.sqrt(2.0 * self.a_drive * along), lim.v_max), self.v_min)
                w = _clip(self.k_heading * err, lim.omega_max) if dist > self.steer_radius else 0.0
                return self._emit(self.direction * v, w)
        if self.phase == "turn":
            if abs(yaw_err) <= lim.yaw_tolerance:
                self.phase = "done"
            else:
                return self._emit(0.0, self._rotate(yaw_err))
        return self._emit(0.0, 0.0)


class GracefulController(_Peer):
    """Nav2's Graceful Controller on a one-pose plan (the goal), without costmap.

    The law is nav2_graceful_controller's ``SmoothControlLaw`` (``smooth_control_law.cpp``,
    commit 0537cb2; Park & Kuipers, ICRA 2011): in egocentric polar coordinates of the target
    (``ego_polar_coords.hpp``: ``r``, ``phi`` the target's orientation and ``delta`` the
    robot's, both against the line of sight),
    ``kappa = -(k_delta (delta - atan(-k_phi phi)) + (1 + k_phi / (1 + (k_phi phi)^2)) sin delta) / r``,
    ``v = v_max / (1 + beta |kappa|^lambda)``, ``v = min(v, v_max r / slowdown_radius)``,
    clamped to ``[v_linear_min, v_max]``, ``omega = clip(kappa v, omega_max)`` and
    ``v = omega / kappa``. Around it, ``graceful_controller.cpp`` (commit 004d1fb): an initial
    rotation toward the target while it is more than ``initial_rotation_tolerance`` off; within
    ``max_lookahead`` of the goal the target's orientation is the line of sight (the final
    heading is left to the final rotation); within the goal checker's xy tolerance, a rotation
    ``omega = rotation_scaling_factor * error * omega_max``, at least
    ``v_angular_min_in_place``. Defaults from ``parameter_handler.cpp`` (commit 0aa1d13):
    k_phi 2, k_delta 1, beta 0.4, lambda 2, v_linear_min 0.1, slowdown_radius 1.5,
    initial_rotation_tolerance 0.75, max_lookahead 1.0, rotation_scaling_factor 0.5,
    v_angular_min_in_place 0.25, prefer_final_rotation true, allow_backward false (the
    initial rotation excludes it). The velocity limits are the shared ones, not Nav2's 0.5
    m/s and 1 rad/s; the goal checker latches the xy tolerance (``stateful``, Nav2's default).
    """

    def __init__(self, limits: PeerLimits, k_phi: float = 2.0, k_delta: float = 1.0,
                 beta: float = 0.4, lam: float = 2.0, v_linear_min: float = 0.1,
                 slowdown_radius: float = 1.5, initial_rotation_tolerance: float = 0.75,
                 max_lookahead: float = 1.0, rotation_scaling_factor: float = 0.5,
                 v_angular_min_in_place: float = 0.25) -> None:
        self.k_phi, self.k_delta, self.beta, self.lam = k_phi, k_delta, beta, lam
        self.v_linear_min, self.slowdown_radius = v_linear_min, slowdown_radius
        self.initial_rotation_tolerance = initial_rotation_tolerance
        self.max_lookahead = max_lookahead
        self.rotation_scaling_factor = rotation_scaling_factor
        self.v_angular_min_in_place = v_angular_min_in_place
        super().__init__(limits)

    def reset(self) -> None:
        super().reset()
        self.xy_reached = False
        self.do_initial_rotation = True

    def _rotate_to(self, angle: float) -> float:
        w = self.rotation_scaling_factor * angle * self.lim.omega_max
        return math.copysign(max(abs(w), self.v_angular_min_in_place), w)

    def curvature(self, r: float, phi: float, delta: float) -> float:
        """``SmoothControlLaw::calculateCurvature``."""
        prop = self.k_delta * (delta - math.atan(-self.k_phi * phi))
        feedback = (1.0 + self.k_phi / (1.0 + (self.k_phi * phi) ** 2)) * math.sin(delta)
        return -1.0 / r * (prop + feedback)

    def compute(self, X: float, Y: float, theta: float, period: float | None = None) -> Output:
        lim = self.lim
        dist, bearing, yaw_err, _ = self.errors(X, Y, theta)
        if self.done:
            return self._emit(0.0, 0.0)
        if dist < lim.xy_tolerance:
            self.xy_reached = True  # the stateful goal checker latches it
        if self.xy_reached:
            if abs(yaw_err) <= lim.yaw_tolerance:
                self.done = True
                return self._emit(0.0, 0.0)
            return self._emit(0.0, self._rotate_to(yaw_err))
        # The target in the robot frame: the goal, or on approach its line of sight.
        tx, ty = dist * math.cos(bearing), dist * math.sin(bearing)
        t_yaw = yaw_err if dist >= self.max_lookahead else math.atan2(ty, tx)
        if self.do_initial_rotation:
            if abs(bearing) < self.initial_rotation_tolerance:
                self.do_initial_rotation = False
            else:
                return self._emit(0.0, self._rotate_to(bearing))
        los = math.atan2(-ty, tx)
        phi = wrap(t_yaw + los)
        delta = wrap(los)
        kappa = self.curvature(dist, phi, delta)
        v = lim.v_max / (1.0 + self.beta * abs(kappa) ** self.lam)
        v = min(lim.v_max * dist / self.slowdown_radius, v)
        v = min(max(v, self.v_linear_min), lim.v_max)
        w = _clip(kappa * v, lim.omega_max)
        if kappa != 0.0:
            v = w / kappa
        return self._emit(v, w)


class PolarController(_Peer):
    """Aicardi et al.'s polar law, then an in-place final rotation.

    With ``e`` the distance to the goal, ``alpha`` the goal's bearing from the heading and
    ``theta_a`` the bearing of the line of sight against the goal heading (so that
    ``alpha - theta_a`` is the heading error): ``v = gamma cos(alpha) e``,
    ``omega = k alpha + gamma (cos(alpha) sin(alpha) / alpha) (alpha + h theta_a)`` (Aicardi,
    Casalino, Bicchi, Balestrino, "Closed loop steering of unicycle-like vehicles via
    Lyapunov techniques", IEEE Robotics & Automation Magazine 2(1), 1995; gains there:
    gamma = 1, k = 6, h = 1). The command is scaled as a whole into ``v_max``,
    ``omega_max`` (its path is kept). Within ``xy_tolerance`` it rotates in place
    (``k_rotate``, at least ``omega_min``) to the goal heading.
    """

    def __init__(self, limits: PeerLimits, gamma: float = 1.0, k: float = 6.0, h: float = 1.0,
                 k_rotate: float = 6.0, omega_min: float = 0.3) -> None:
        self.gamma, self.k, self.h = gamma, k, h
        self.k_rotate, self.omega_min = k_rotate, omega_min
        super().__init__(limits)

    def reset(self) -> None:
        super().reset()
        self.rotating = False

    def compute(self, X: float, Y: float, theta: float, period: float | None = None) -> Output:
        lim = self.lim
        e, alpha, yaw_err, _ = self.errors(X, Y, theta)
        if self.done:
            return self._emit(0.0, 0.0)
        if e <= lim.xy_tolerance:
            self.rotating = True
        if self.rotating:
            if abs(yaw_err) <= lim.yaw_tolerance:
                self.done = True
                return self._emit(0.0, 0.0)
            w = _clip(self.k_rotate * yaw_err, lim.omega_max)
            return self._emit(0.0, math.copysign(max(abs(w), self.omega_min), yaw_err))
        theta_a = wrap(alpha - yaw_err)  # line of sight against the goal heading
        sinc = math.sin(alpha) / alpha if abs(alpha) > 1e-9 else 1.0
        v = self.gamma * math.cos(alpha) * e
        w = self.k * alpha + self.gamma * math.cos(alpha) * sinc * (alpha + self.h * theta_a)
        scale = 1.0
        if abs(v) > lim.v_max:
            scale = lim.v_max / abs(v)
        if abs(w) * scale > lim.omega_max:
            scale = lim.omega_max / abs(w)
        return self._emit(scale * v, scale * w)
