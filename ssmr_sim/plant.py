"""The SSMR plant of Section II: kinematics (19) with the lateral dynamics (12), no ROS.

The state is the pose ``(X, Y, theta)`` and the lateral velocity ``v_y``; the inputs
``(v_x, omega)`` are the body velocities (the kinematic level of the paper: the wheels
realise them at once). :meth:`KinematicPlant.step` advances the state over ``dt`` with the
inputs held (zero-order hold).

With Coulomb friction the lateral motion is solved exactly (:func:`coulomb_flow`) and so
is the pose: with ``omega`` constant and ``v_y`` linear in time over each piece, the
integral of (19) has a closed form (:func:`pose_increment`). The step is then exact for
any ``dt``; ``dt`` only sets where the state is sampled.

The step is :func:`kinematic_step`, a function over floats that numba can compile into the
offline loops (``@jitable``, :mod:`ssmr_common.jit`); :class:`KinematicPlant` is its shell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from ssmr_common.jit import jitable

from .friction import Segment, axle_breakpoints, coulomb_next, moreau_step, tanh_step
from .model import RobotParams

# Codes of PlantConsts.model and PlantConsts.law (numba has no strings to branch on).
MODEL_KINEMATIC = 0
MODEL_DYNAMIC = 1
LAW_EXACT = 0  # friction 'coulomb', coulomb_step 'exact'
LAW_MOREAU = 1  # friction 'coulomb', coulomb_step 'moreau'
LAW_TANH = 2  # friction 'tanh'


class PlantConsts(NamedTuple):
    """Everything a plant step needs, as plain numbers: one type for both models.

    Built once by :func:`kinematic_consts` or :func:`ssmr_sim.dynamic.dynamic_consts`; the
    fields of the other model are 0. Forces are divided by the mass where named ``f_``.
    """

    model: int  # MODEL_KINEMATIC or MODEL_DYNAMIC
    law: int  # kinematic: LAW_EXACT, LAW_MOREAU or LAW_TANH
    a: float  # COM to rear axle (m)
    b: float  # COM to front axle (m)
    f_rear: float  # (mu1 N1 + mu4 N4) / m (m/s^2)
    f_front: float  # (mu2 N2 + mu3 N3) / m (m/s^2)
    tanh_slope: float  # slope of tanh(k v) (s/m)
    mass: float = 0.0  # dynamic: m (kg)
    inertia: float = 0.0  # I (kg m^2)
    F1: float = 0.0  # rear axle friction force (N)
    F2: float = 0.0  # front axle friction force (N)
    g11: float = 0.0  # Delassus matrix G = W M^-1 W^T
    g12: float = 0.0
    g22: float = 0.0
    det: float = 0.0  # det G
    half_track: float = 0.0  # c (m)
    wheel_radius: float = 0.0  # r (m)
    torque_max: float = 0.0  # per side (N m)
    wheel_kp: float = 0.0
    wheel_ki: float = 0.0
    max_step: float = 0.0  # longest mechanics sub-step (s)


class PlantVec(NamedTuple):
    """The whole state of a plant as plain floats, what the jitted functions pass around.

    Pose and body velocities as in :class:`PlantState`; ``twist_v, twist_w`` the
    ``step_twist`` of the last step; the rest is the dynamic plant's (0 for the kinematic).
    """

    X: float = 0.0
    Y: float = 0.0
    theta: float = 0.0
    v_x: float = 0.0
    v_y: float = 0.0
    omega: float = 0.0
    twist_v: float = 0.0
    twist_w: float = 0.0
    int_left: float = 0.0
    int_right: float = 0.0
    tau_left: float = 0.0
    tau_right: float = 0.0
    work_in: float = 0.0
    work_friction: float = 0.0


#: ``new_vec(PlantVec, values)``: a PlantVec from all its values, in a third of the time of
#: ``PlantVec(*values)`` (a NamedTuple's ``__new__`` is Python code); for the Python shells.
new_vec = tuple.__new__


def kinematic_consts(robot: RobotParams, friction: str = "coulomb", tanh_slope: float = 1e6,
                     coulomb_step: str = "exact") -> PlantConsts:
    """The :class:`PlantConsts` of a :class:`KinematicPlant`."""
    if friction not in ("coulomb", "tanh"):
        raise ValueError(f"friction must be 'coulomb' or 'tanh' (got {friction!r})")
    if coulomb_step not in ("exact", "moreau"):
        raise ValueError(f"coulomb_step must be 'exact' or 'moreau' (got {coulomb_step!r})")
    law = LAW_TANH if friction == "tanh" else (LAW_EXACT if coulomb_step == "exact"
                                               else LAW_MOREAU)
    return PlantConsts(MODEL_KINEMATIC, law, float(robot.a), float(robot.b),
                       float(robot.f_rear), float(robot.f_front), float(tanh_slope))


@jitable(inline=True)  # once per piece of a plant step: see coulomb_next
def _cs(phi: float) -> tuple[float, float, float, float]:
    """``(C0, S0, C1, S1)`` with ``E0 = d (C0 + i S0)``, ``E1 = d^2 (C1 + i S1)``, ``phi = omega d``.

    ``E0 = int_0^d e^{i omega t} dt``, ``E1 = int_0^d t e^{i omega t} dt``; closed forms
    ``C0 = sin(phi)/phi``, ``S0 = (1 - cos phi)/phi``, ``C1 = (cos phi + phi sin phi - 1)/phi^2``,
    ``S1 = (sin phi - phi cos phi)/phi^2``, and their series where those cancel.
    """
    a = abs(phi)
    q = phi * phi
    if a < 0.01:  # Horner, truncated below phi^8/8! < 3e-21
        return (1.0 - q / 6.0 * (1.0 - q / 20.0 * (1.0 - q / 42.0)),
                phi * (0.5 - q / 24.0 * (1.0 - q / 30.0 * (1.0 - q / 56.0))),
                0.5 - q / 8.0 * (1.0 - q / 18.0 * (1.0 - q / 40.0)),
                phi * (1.0 / 3.0 - q / 30.0 * (1.0 - q / 28.0 * (1.0 - q / 54.0))))
    if a < 0.5:
        C0 = S0 = C1 = S1 = 0.0
        t = 1.0  # (-1)^k phi^(2k) / (2k)!
        for k in range(9):
            C0 += t / (2 * k + 1)
            C1 += t / (2 * k + 2)
            t1 = t * phi / (2 * k + 1)  # (-1)^k phi^(2k+1) / (2k+1)!
            S0 += t1 / (2 * k + 2)
            S1 += t1 / (2 * k + 3)
            t = -t1 * phi / (2 * k + 2)
        return C0, S0, C1, S1
    s = math.sin(phi)
    c = math.cos(phi)
    return s / phi, (1.0 - c) / phi, (c + phi * s - 1.0) / q, (s - phi * c) / q


@jitable
def pose_delta(theta: float, v_x: float, omega: float, d: float, v0: float,
               acc: float) -> tuple[float, float]:
    """World displacement ``(dX, dY)`` over one piece, by (19), with ``theta`` at its start.

    ``d/dt (X + iY) = e^{i theta(t)} (v_x + i v_y(t))``, ``theta(t) = theta + omega t``,
    ``v_y(t) = v0 + acc t`` for ``0 <= t <= d``: ``e^{i theta} ((v_x + i v0) E0 + i acc E1)``,
    in real arithmetic.
    """
    return pose_delta_at(math.cos(theta), math.sin(theta), v_x, omega, d, v0, acc)


@jitable
def pose_delta_at(c: float, s: float, v_x: float, omega: float, d: float, v0: float,
                  acc: float) -> tuple[float, float]:
    """:func:`pose_delta` with the starting heading's ``c = cos(theta)``, ``s = sin(theta)``
    given."""
    C0, S0, C1, S1 = _cs(omega * d)
    dd = d * d
    re = d * (v_x * C0 - v0 * S0) - acc * dd * S1
    im = d * (v_x * S0 + v0 * C0) + acc * dd * C1
    return c * re - s * im, s * re + c * im


def pose_increment(theta: float, v_x: float, omega: float, seg: Segment) -> complex:
    """:func:`pose_delta` of a :class:`Segment`, as ``dX + i dY``."""
    dx, dy = pose_delta(theta, v_x, omega, seg[0], seg[1], seg[2])
    return complex(dx, dy)


@jitable(inline=True)  # once per step, large NamedTuples: see ssmr_common.jit
def kinematic_step(pc: PlantConsts, X: float, Y: float, theta: float, v_y: float,
                   v_x: float, omega: float, dt: float) -> tuple[float, float, float, float]:
    """(19), (12) over ``dt`` with ``(v_x, omega)`` held: the new ``(X, Y, theta, v_y)``.

    Exact Coulomb: the pieces of :func:`coulomb_next`, each integrated in closed form.
    Moreau or tanh: one implicit step of ``v_y``, taken linear over the step for the pose
    integral (trapezoidal in ``v_y``).
    """
    return kinematic_step_at(pc, X, Y, theta, math.cos(theta), math.sin(theta), v_y, v_x,
                             omega, dt)


@jitable(inline=True)  # see kinematic_step
def kinematic_step_at(pc: PlantConsts, X: float, Y: float, theta: float, cth: float,
                      sth: float, v_y: float, v_x: float, omega: float,
                      dt: float) -> tuple[float, float, float, float]:
    """:func:`kinematic_step` with ``cth = cos(theta)``, ``sth = sin(theta)`` given: the
    offline loop computes them once for the law's (21) and this step from the same pose."""
    dX = 0.0
    dY = 0.0
    if pc.law == LAW_EXACT:
        drive = -v_x * omega
        p1, f1, p2, f2 = axle_breakpoints(omega, pc.a, pc.b, pc.f_rear, pc.f_front)
        # The first piece (there is always one) from the step's heading, the rest in turn.
        d, v0, acc, v, t_left, i, more = coulomb_next(v_y, dt, 0, drive, p1, f1, p2, f2)
        ex, ey = pose_delta_at(cth, sth, v_x, omega, d, v0, acc)
        dX += ex
        dY += ey
        theta += omega * d
        while more:
            d, v0, acc, v, t_left, i, more = coulomb_next(v, t_left, i, drive, p1, f1, p2, f2)
            ex, ey = pose_delta(theta, v_x, omega, d, v0, acc)
            dX += ex
            dY += ey
            theta += omega * d
        return X + dX, Y + dY, theta, v0 + acc * d
    if pc.law == LAW_MOREAU:
        v_end = moreau_step(v_y, v_x, omega, dt, pc.a, pc.b, pc.f_rear, pc.f_front)
    else:
        v_end = tanh_step(v_y, v_x, omega, dt, pc.a, pc.b, pc.f_rear, pc.f_front,
                          pc.tanh_slope)
    acc = (v_end - v_y) / dt
    ex, ey = pose_delta_at(cth, sth, v_x, omega, dt, v_y, acc)
    dX += ex
    dY += ey
    return X + dX, Y + dY, theta + omega * dt, v_y + acc * dt


@dataclass
class PlantState:
    """Pose in the world frame and body velocities (eta of (1))."""

    X: float = 0.0
    Y: float = 0.0
    theta: float = 0.0
    v_x: float = 0.0
    v_y: float = 0.0
    omega: float = 0.0

    @property
    def x_icr(self) -> float:
        """x-coordinate of the ICR in the body frame (2): ``-v_y / omega`` (nan when omega = 0)."""
        return -self.v_y / self.omega if self.omega != 0.0 else math.nan


class KinematicPlant:
    """Kinematic SSMR with lateral Coulomb friction: (19) and (12).

    ``friction`` is ``"coulomb"`` (exact, set-valued, with sticking) or ``"tanh"`` (the
    paper's ``tanh(tanh_slope *)``, one implicit Euler step per :meth:`step`);
    ``coulomb_step`` selects ``"exact"`` (event-driven) or ``"moreau"`` (implicit step).
    A thin shell over :func:`kinematic_step`; ``consts`` holds its :class:`PlantConsts`.
    """

    def __init__(
        self,
        robot: RobotParams | None = None,
        friction: str = "coulomb",
        tanh_slope: float = 1e6,
        coulomb_step: str = "exact",
        state: PlantState | None = None,
    ) -> None:
        self.robot = robot or RobotParams()
        self.consts = kinematic_consts(self.robot, friction, tanh_slope, coulomb_step)
        self.friction = friction
        self.tanh_slope = tanh_slope
        self.coulomb_step = coulomb_step
        self.state = state or PlantState()
        self.step_twist = (0.0, 0.0)  # (v_x, omega) realised over the last step

    def reset(self, X: float = 0.0, Y: float = 0.0, theta: float = 0.0) -> None:
        self.state = PlantState(X, Y, theta)
        self.step_twist = (0.0, 0.0)

    def step(self, v_x: float, omega: float, dt: float) -> PlantState:
        """Advance by ``dt`` with ``(v_x, omega)`` held; returns the new state (also kept)."""
        st = self.state
        st.X, st.Y, st.theta, st.v_y = kinematic_step(self.consts, st.X, st.Y, st.theta,
                                                      st.v_y, v_x, omega, dt)
        st.v_x = v_x
        st.omega = omega
        self.step_twist = (v_x, omega)
        return st

    def vec(self) -> PlantVec:
        """The state as a :class:`PlantVec` (for the jitable functions)."""
        st = self.state
        tw = self.step_twist
        return new_vec(PlantVec, (st.X, st.Y, st.theta, st.v_x, st.v_y, st.omega, tw[0], tw[1],
                                  0.0, 0.0, 0.0, 0.0, 0.0, 0.0))

    def load(self, ps: PlantVec) -> None:
        """Take the state from a :class:`PlantVec` (in place: ``state`` stays the same object)."""
        st = self.state
        st.X, st.Y, st.theta, st.v_x, st.v_y, st.omega = ps[:6]
        self.step_twist = (ps.twist_v, ps.twist_w)

