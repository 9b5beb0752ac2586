"""The dynamic SSMR plant: the full model (5)-(7) with a wheel-level velocity loop, no ROS.

State ``eta = (v_x, v_y, omega)`` (1) and the pose ``(X, Y, theta)``; the inputs are the side
torques ``tau_L, tau_R`` of (7), produced by a PI velocity loop per side (:func:`wheel_pi`)
that tracks the commanded body velocities the way a motor driver does. The lateral Coulomb
forces (4) of the two axles give ``F_r`` and ``M_r`` of (6), (8) (with the printed ``F_li``
read as ``F_ri``); each step rotates ``(v_x, v_y)`` by the Coriolis terms exactly, then solves
torques and friction in one implicit (Moreau) step, exactly (stick or slide per axle).
The derivation, the sign of ``M_r``, what is and is not modelled, and the integration:
docs/robot_model.md#the-dynamic-model-equations-and-integration.

The step is :func:`dynamic_step` (PI loop, :func:`wheel_pi`, then :func:`torque_step`, whose
contact solve is :func:`contact`): functions over floats and :class:`~ssmr_sim.plant.PlantVec`
that numba can compile into the offline loops (``@jitable``, :mod:`ssmr_common.jit`);
:class:`DynamicPlant` is their shell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ssmr_common.jit import jitable

from .model import RobotParams
from .plant import MODEL_DYNAMIC, PlantConsts, PlantState, PlantVec, new_vec, pose_delta


@dataclass(frozen=True)
class DriveParams:
    """Inertia, geometry and the motor driver of the dynamic plant (defaults: MiniTracker).

    See docs/robot_model.md for the reasons behind each default.
    """

    inertia: float = 0.00375  # I (kg m^2): 1 kg homogeneous box 0.15 m x 0.15 m
    half_track: float = 0.065  # c (m): half the distance between the left and right wheels
    wheel_radius: float = 0.025  # r (m)
    torque_max: float = 0.1  # |tau_L|, |tau_R| limit, per side (N m)
    wheel_kp: float = 0.05  # PI proportional gain (N m per rad/s of wheel speed)
    wheel_ki: float = 2.0  # PI integral gain (N m per rad of wheel angle)


def dynamic_consts(robot: RobotParams, drive: DriveParams,
                   max_step: float = 1e-3) -> PlantConsts:
    """The :class:`~ssmr_sim.plant.PlantConsts` of a :class:`DynamicPlant`."""
    if max_step <= 0.0:
        raise ValueError(f"max_step must be > 0 (got {max_step!r})")
    r, d = robot, drive
    m = float(r.mass)
    inertia = float(d.inertia)
    # Delassus matrix G = W M^-1 W^T, W = [[1, -a], [1, b]], M = diag(m, I).
    g11 = 1.0 / m + r.a * r.a / inertia
    g22 = 1.0 / m + r.b * r.b / inertia
    g12 = 1.0 / m - r.a * r.b / inertia
    return PlantConsts(
        MODEL_DYNAMIC, 0, float(r.a), float(r.b), float(r.f_rear), float(r.f_front), 0.0,
        mass=m, inertia=inertia, F1=r.f_rear * m, F2=r.f_front * m, g11=g11, g12=g12, g22=g22,
        det=g11 * g22 - g12 * g12, half_track=float(d.half_track),
        wheel_radius=float(d.wheel_radius), torque_max=float(d.torque_max),
        wheel_kp=float(d.wheel_kp), wheel_ki=float(d.wheel_ki), max_step=float(max_step))


# -- the motor driver ------------------------------------------------------------------------
@jitable
def wheel_pi(target: float, measured: float, integ: float, h: float, kp: float, ki: float,
             tmax: float) -> tuple[float, float]:
    """One PI update with torque saturation and anti-windup (conditional integration).

    Returns ``(tau, integ)``, the torque and the new integral term (N m).
    """
    e = target - measured
    u = kp * e + integ
    tau = max(-tmax, min(tmax, u))
    # Integrate only when not saturated, or when the error drives out of saturation.
    if tau == u or (u > tmax and e < 0.0) or (u < -tmax and e > 0.0):
        integ += ki * e * h
        integ = max(-tmax, min(tmax, integ))
    return tau, integ


@jitable
def dynamic_step(pc: PlantConsts, ps: PlantVec, v_x: float, omega: float,
                 dt: float) -> PlantVec:
    """Advance by ``dt`` with the command ``(v_x, omega)`` held at the driver's input.

    Wheel speed targets ``(v_x -+ c omega) / r`` per side; the PI torques are recomputed
    every sub-step (at most ``max_step``), as a driver's fast loop would. The step twist is
    the mean over the sub-steps of their mean velocities.
    """
    if not (math.isfinite(v_x) and math.isfinite(omega)):
        raise ValueError("command must be finite")
    if dt <= 0.0:
        return ps
    n = max(1, math.ceil(dt / pc.max_step - 1e-9))
    h = dt / n
    c = pc.half_track
    r = pc.wheel_radius
    kp, ki, tmax = pc.wheel_kp, pc.wheel_ki, pc.torque_max
    tgt_l = (v_x - c * omega) / r
    tgt_r = (v_x + c * omega) / r
    int_l = ps.int_left
    int_r = ps.int_right
    sum_v = 0.0
    sum_w = 0.0
    for _ in range(n):
        meas_l = (ps.v_x - c * ps.omega) / r
        meas_r = (ps.v_x + c * ps.omega) / r
        tau_l, int_l = wheel_pi(tgt_l, meas_l, int_l, h, kp, ki, tmax)
        tau_r, int_r = wheel_pi(tgt_r, meas_r, int_r, h, kp, ki, tmax)
        ps = torque_step(pc, ps, tau_l, tau_r, h)
        sum_v += ps.twist_v
        sum_w += ps.twist_w
    return PlantVec(ps.X, ps.Y, ps.theta, ps.v_x, ps.v_y, ps.omega, sum_v / n, sum_w / n,
                    int_l, int_r, ps.tau_left, ps.tau_right, ps.work_in, ps.work_friction)


# -- the mechanics (7) -----------------------------------------------------------------------
@jitable
def torque_step(pc: PlantConsts, ps: PlantVec, tau_left: float, tau_right: float,
                h: float) -> PlantVec:
    """One step of (7) with the side torques held (clipped to ``torque_max``).

    Coriolis rotation, then the implicit (Moreau) step of torque and Coulomb friction,
    solved exactly (see the module docstring). Updates the pose by (19) with ``omega``
    and ``v_x`` at their step means and ``v_y`` linear over the step; the work counters; the
    step twist (the means). The PI integrals are passed through.
    """
    tmax = pc.torque_max
    tau_l = max(-tmax, min(tmax, tau_left))
    tau_r = max(-tmax, min(tmax, tau_right))
    m = pc.mass
    inertia = pc.inertia
    a = pc.a
    b = pc.b
    r = pc.wheel_radius
    c = pc.half_track
    vx0, vy0, w0 = ps.v_x, ps.v_y, ps.omega
    # Coriolis part of (7): d/dt (v_x + i v_y) = -i omega (v_x + i v_y), exact rotation.
    co = math.cos(w0 * h)
    si = math.sin(w0 * h)
    vx1 = co * vx0 + si * vy0
    vy1 = -si * vx0 + co * vy0
    # Torques, B of (6): force (tau_L + tau_R)/r on v_x, moment c (tau_R - tau_L)/r.
    fx = (tau_l + tau_r) / r
    mz = c * (tau_r - tau_l) / r
    vx_new = vx1 + h * fx / m
    wp = w0 + h * mz / inertia
    q1 = vy1 - a * wp  # free contact velocities (no friction this step)
    q2 = vy1 + b * wp
    lam1, lam2 = contact(q1, q2, h, pc.F1, pc.F2, pc.g11, pc.g12, pc.g22, pc.det)
    vy_new = vy1 - h * (lam1 + lam2) / m  # F_r of (6)
    w_new = wp - h * (-a * lam1 + b * lam2) / inertia  # M_r of (6)
    u1 = vy_new - a * w_new
    u2 = vy_new + b * w_new
    work_friction = ps.work_friction + h * (lam1 * u1 + lam2 * u2)
    work_in = ps.work_in + h * (fx * vx_new + mz * w_new)
    # Pose, (19).
    vx_mean = 0.5 * (vx0 + vx_new)
    w_mean = 0.5 * (w0 + w_new)
    dX, dY = pose_delta(ps.theta, vx_mean, w_mean, h, vy0, (vy_new - vy0) / h)
    return PlantVec(ps.X + dX, ps.Y + dY, ps.theta + w_mean * h, vx_new, vy_new, w_new,
                    vx_mean, w_mean, ps.int_left, ps.int_right, tau_l, tau_r, work_in,
                    work_friction)


@jitable
def contact(q1: float, q2: float, h: float, F1: float, F2: float, g11: float, g12: float,
            g22: float, det: float) -> tuple[float, float]:
    """Solve ``u = q - h G lambda``, ``lambda_j in F_j Sgn(u_j)`` exactly (9 cases).

    Unique because G is positive definite; the case with the smallest violation of its
    own conditions is returned (zero up to rounding for the true one).
    """
    scale = abs(q1) + abs(q2) + h * (g11 + abs(g12) + g22) * (F1 + F2) + 1e-300
    best_bad = math.inf
    best1 = 0.0
    best2 = 0.0
    for s1 in (0, 1, -1):
        for s2 in (0, 1, -1):
            if s1 and s2:
                l1 = s1 * F1
                l2 = s2 * F2
            elif s1:  # rear slides, front sticks: u2 = 0
                l1 = s1 * F1
                l2 = (q2 / h - g12 * l1) / g22
            elif s2:  # front slides, rear sticks: u1 = 0
                l2 = s2 * F2
                l1 = (q1 / h - g12 * l2) / g11
            else:  # both stick: G lambda = q / h
                l1 = (g22 * q1 - g12 * q2) / (h * det)
                l2 = (g11 * q2 - g12 * q1) / (h * det)
            u1 = q1 - h * (g11 * l1 + g12 * l2)
            u2 = q2 - h * (g12 * l1 + g22 * l2)
            # Sliding along s needs s u >= 0; sticking needs |lambda| <= F (the excess as a
            # velocity, h G_jj). The worst of the two axles, relative to scale.
            bad = max(0.0, -s1 * u1 / scale if s1 else (abs(l1) - F1) * h * g11 / scale)
            bad = max(bad, -s2 * u2 / scale if s2 else (abs(l2) - F2) * h * g22 / scale)
            if bad <= 0.0:
                return l1, l2
            if bad < best_bad:
                best_bad, best1, best2 = bad, l1, l2
    return best1, best2


class DynamicPlant:
    """SSMR with the dynamics (5)-(7), Coulomb lateral friction (4) and a PI velocity loop.

    Same interface as :class:`ssmr_sim.plant.KinematicPlant`: ``state``, ``reset``,
    ``step(v_x_cmd, omega_cmd, dt)``. Extra: :meth:`step_torque` (the open-loop step of (7)),
    ``tau_left``/``tau_right`` (last torques), :attr:`energy`, and the work counters
    ``work_in`` (torque input) and ``work_friction`` (dissipated by the lateral friction).
    A thin shell over :func:`dynamic_step` and :func:`torque_step`; ``consts`` holds its
    :class:`~ssmr_sim.plant.PlantConsts`.
    """

    def __init__(
        self,
        robot: RobotParams | None = None,
        drive: DriveParams | None = None,
        max_step: float = 1e-3,
        state: PlantState | None = None,
    ) -> None:
        self.robot = robot or RobotParams()
        self.drive = drive or DriveParams()
        self.consts = pc = dynamic_consts(self.robot, self.drive, max_step)
        self.max_step = max_step
        self.state = state or PlantState()
        self._m = pc.mass
        self._I = pc.inertia
        self._g11, self._g12, self._g22, self._det = pc.g11, pc.g12, pc.g22, pc.det
        self._reset_loop()

    def _reset_loop(self) -> None:
        self.tau_left = 0.0
        self.tau_right = 0.0
        self._int_left = 0.0  # integral term of each PI (N m)
        self._int_right = 0.0
        self.work_in = 0.0
        self.work_friction = 0.0
        self.step_twist = (0.0, 0.0)

    def reset(self, X: float = 0.0, Y: float = 0.0, theta: float = 0.0) -> None:
        """At rest at ``(X, Y, theta)``; the velocity loop restarts."""
        self.state = PlantState(X, Y, theta)
        self._reset_loop()

    @property
    def energy(self) -> float:
        """Kinetic energy ``1/2 eta^T M eta`` (J), M = diag(m, m, I) (5)."""
        st = self.state
        return 0.5 * self._m * (st.v_x * st.v_x + st.v_y * st.v_y) + 0.5 * self._I * st.omega ** 2

    def wheel_speeds(self) -> tuple[float, float]:
        """(left, right) wheel angular speeds (rad/s), no longitudinal slip: (v_x -+ c omega)/r."""
        st = self.state
        c = self.drive.half_track
        r = self.drive.wheel_radius
        return (st.v_x - c * st.omega) / r, (st.v_x + c * st.omega) / r

    def vec(self) -> PlantVec:
        """The state as a :class:`~ssmr_sim.plant.PlantVec` (for the jitable functions)."""
        st = self.state
        tw = self.step_twist
        return new_vec(PlantVec, (st.X, st.Y, st.theta, st.v_x, st.v_y, st.omega, tw[0], tw[1],
                                  self._int_left, self._int_right, self.tau_left,
                                  self.tau_right, self.work_in, self.work_friction))

    def load(self, ps: PlantVec) -> None:
        """Take the state from a :class:`~ssmr_sim.plant.PlantVec` (``state`` stays the same
        object, updated in place)."""
        st = self.state
        (st.X, st.Y, st.theta, st.v_x, st.v_y, st.omega, tw_v, tw_w, self._int_left,
         self._int_right, self.tau_left, self.tau_right, self.work_in, self.work_friction) = ps
        self.step_twist = (tw_v, tw_w)

    def step(self, v_x: float, omega: float, dt: float) -> PlantState:
        """Advance by ``dt`` with the command ``(v_x, omega)`` held (:func:`dynamic_step`)."""
        if not (math.isfinite(v_x) and math.isfinite(omega)):
            raise ValueError(f"command must be finite (got v_x={v_x!r}, omega={omega!r})")
        if dt > 0.0:
            self.load(dynamic_step(self.consts, self.vec(), v_x, omega, dt))
        return self.state

    def step_torque(self, tau_left: float, tau_right: float, h: float) -> PlantState:
        """One step of (7) with the side torques held (:func:`torque_step`)."""
        self.load(torque_step(self.consts, self.vec(), tau_left, tau_right, h))
        return self.state

    def _contact(self, q1: float, q2: float, h: float) -> tuple[float, float]:
        """:func:`contact` with this plant's friction and Delassus matrix."""
        pc = self.consts
        return contact(q1, q2, h, pc.F1, pc.F2, pc.g11, pc.g12, pc.g22, pc.det)
