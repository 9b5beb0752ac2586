"""Lateral wheel friction of the SSMR and the lateral dynamics (12), no ROS.

Notation: the lateral velocity of the contact point of wheel i is ``v_y + omega * x_i``
with ``x_i = -a`` for the rear wheels 1, 4 and ``x_i = +b`` for the front wheels 2, 3, so
(8) reads ``F_r = F_rear sgn(v_y - a omega) + F_front sgn(v_y + b omega)`` with
``F_rear = mu1 N1 + mu4 N4`` and ``F_front = mu2 N2 + mu3 N3`` (4). Written in accelerations
(forces divided by the mass), (12) is::

    dv_y/dt = A - F_r(v_y) / m,        A = -v_x * omega        (drive of the lateral motion)

Coulomb friction makes the right-hand side set-valued at the two breakpoints
``v_y = a omega`` (rear axle is the ICR) and ``v_y = -b omega`` (front axle is the ICR), where
an axle may stick. Three integrators:

* :func:`coulomb_flow` - the exact solution over a period with ``v_x, omega`` held: the
  right-hand side is piecewise constant, so ``v_y(t)`` is piecewise linear; it slides,
  reaches a breakpoint, then sticks or crosses. Returns the linear pieces, each found by
  :func:`coulomb_next`.
* :func:`moreau_step` - one implicit (Moreau / backward Euler) step of the inclusion,
  solved in closed form by locating ``c`` on the monotone graph ``v + h F(v)``.
* :func:`tanh_step` - one implicit Euler step of the paper's approximation
  ``sgn(v) ~ tanh(k v)``, solved by safeguarded Newton; stable at any step.

The functions marked ``@jitable`` are written over floats only, so that numba can compile
them into the offline loops (:mod:`ssmr_common.jit`); from Python they are plain functions.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ssmr_common.jit import jitable


class Segment(NamedTuple):
    """A piece of lateral motion: ``v_y(t) = v0 + acc * t`` for ``0 <= t <= duration``."""

    duration: float
    v0: float
    acc: float


@jitable
def axle_breakpoints(omega: float, a: float, b: float, f_rear: float,
                     f_front: float) -> tuple[float, float, float, float]:
    """``(p1, f1, p2, f2)``: the breakpoints ``a omega`` (rear), ``-b omega`` (front) and their
    forces over m, ``p1 <= p2`` (the rear first when they are equal)."""
    p1, f1, p2, f2 = a * omega, f_rear, -b * omega, f_front
    if p1 > p2:
        p1, f1, p2, f2 = p2, f2, p1, f1
    return p1, f1, p2, f2


@jitable
def axle_force(v: float, p1: float, f1: float, p2: float, f2: float, side: int) -> float:
    """``f1 sgn(v - p1) + f2 sgn(v - p2)``; at ``v == p_j`` the sign is taken as ``side``."""
    total = 0.0
    if v > p1:
        total += f1
    elif v < p1:
        total -= f1
    else:
        total += side * f1
    if v > p2:
        total += f2
    elif v < p2:
        total -= f2
    else:
        total += side * f2
    return total


def _breakpoints(omega: float, a: float, b: float, f_rear: float,
                 f_front: float) -> list[tuple[float, float]]:
    """[(position, force/m)] of the two set-valued terms, sorted by position."""
    p1, f1, p2, f2 = axle_breakpoints(omega, a, b, f_rear, f_front)
    return [(p1, f1), (p2, f2)]


def _force(v: float, pts: list[tuple[float, float]], side: int = 0) -> float:
    """Sum of f_j sgn(v - p_j); at v == p_j the sign is taken as ``side`` (-1, 0, +1)."""
    (p1, f1), (p2, f2) = pts
    return axle_force(v, p1, f1, p2, f2, side)


@jitable(inline=True)  # once or twice per plant step: a call costs more than its branches
def coulomb_next(v: float, t_left: float, i: int, drive: float, p1: float, f1: float,
                 p2: float, f2: float
                 ) -> tuple[float, float, float, float, float, int, bool]:
    """The next linear piece of the exact lateral motion (12), (4), and what remains after it.

    From ``v`` with ``t_left`` to go and ``i`` pieces done, ``drive = -v_x omega`` and the
    breakpoints of :func:`axle_breakpoints`: ``(duration, v0, acc, v, t_left, i, more)``,
    the piece ``v0 + acc t`` and the state for the next call; ``more`` is False for the last
    piece. The motion slides to a breakpoint, then sticks there or crosses it: a few pieces,
    at most 7.
    """
    if i >= 6 or t_left <= 0.0:
        return t_left, v, 0.0, v, t_left, i + 1, False
    # Net friction just below / above v (they differ only at a breakpoint).
    if abs(v - p1) <= 1e-12 * max(1.0, abs(p1)):
        v = p1
        base = f2 if p1 > p2 else (-f2 if p1 < p2 else 0.0)
        lo, hi = base - f1 - (f2 if p1 == p2 else 0.0), base + f1 + (f2 if p1 == p2 else 0.0)
        at = True
    elif abs(v - p2) <= 1e-12 * max(1.0, abs(p2)):
        v = p2
        base = f1  # p1 < p2 here (equal breakpoints were caught above)
        lo, hi = base - f2, base + f2
        at = True
    else:
        lo = hi = 0.0
        at = False
    if at:
        if lo <= drive <= hi:
            return t_left, v, 0.0, v, 0.0, i + 1, False  # the axle sticks: ICR on it
        acc = drive - hi if drive > hi else drive - lo
    else:
        force = (f1 if v > p1 else -f1) + (f2 if v > p2 else -f2)
        acc = drive - force
    if acc == 0.0:
        return t_left, v, 0.0, v, 0.0, i + 1, False
    # The next breakpoint in the direction of motion.
    found = True
    target = 0.0
    if acc > 0.0:
        if p1 > v:
            target = p1
        elif p2 > v:
            target = p2
        else:
            found = False
    else:
        if p2 < v:
            target = p2
        elif p1 < v:
            target = p1
        else:
            found = False
    if found:
        t_hit = (target - v) / acc
        if t_hit < t_left:
            return t_hit, v, acc, target, t_left - t_hit, i + 1, True
    return t_left, v, acc, v, 0.0, i + 1, False


def coulomb_flow(
    v_y: float, v_x: float, omega: float, h: float,
    a: float, b: float, f_rear: float, f_front: float,
) -> list[Segment]:
    """Exact lateral motion over ``h`` with ``v_x, omega`` held (12), (4), as linear pieces.

    ``f_rear``, ``f_front`` are the friction forces of each axle divided by the mass (m/s^2).
    The end velocity is ``seg.v0 + seg.acc * seg.duration`` of the last segment. The pieces
    are those of :func:`coulomb_next`, which the plant integrates directly.
    """
    drive = -v_x * omega
    p1, f1, p2, f2 = axle_breakpoints(omega, a, b, f_rear, f_front)
    segments: list[Segment] = []
    v, t_left, i, more = v_y, h, 0, True
    while more:
        d, v0, acc, v, t_left, i, more = coulomb_next(v, t_left, i, drive, p1, f1, p2, f2)
        segments.append(Segment(d, v0, acc))
    return segments


@jitable
def moreau_step(
    v_y: float, v_x: float, omega: float, h: float,
    a: float, b: float, f_rear: float, f_front: float,
) -> float:
    """One implicit step: the unique ``v`` with ``v + h F(v) ∋ v_y + h A`` (12), (4).

    ``G(v) = v + h F(v)`` is strictly increasing and set-valued only at the breakpoints,
    so ``c = v_y + h A`` either falls inside the jump of ``G`` at a breakpoint (the axle
    sticks, ``v`` is that breakpoint) or on one of the three linear branches.
    """
    c = v_y - h * v_x * omega
    p1, f1, p2, f2 = axle_breakpoints(omega, a, b, f_rear, f_front)
    for p in (p1, p2):
        lo = p + h * axle_force(p, p1, f1, p2, f2, -1)
        hi = p + h * axle_force(p, p1, f1, p2, f2, +1)
        if lo <= c <= hi:
            return p
    # c lies on a branch where F is constant: pick the branch whose solution is consistent.
    for v_probe in (p1 - 1.0, 0.5 * (p1 + p2), p2 + 1.0):
        v = c - h * axle_force(v_probe, p1, f1, p2, f2, 0)
        if _same_region(v, v_probe, p1, p2):
            return v
    raise AssertionError("monotone inclusion without solution")  # unreachable


@jitable
def _same_region(v: float, probe: float, p1: float, p2: float) -> bool:
    return ((v > p1) == (probe > p1) and (v < p1) == (probe < p1)
            and (v > p2) == (probe > p2) and (v < p2) == (probe < p2))


@jitable
def tanh_force(v_y: float, omega: float, a: float, b: float,
               f_rear: float, f_front: float, slope: float) -> float:
    """The paper's smooth approximation of (8): sgn replaced by ``tanh(slope *)``, over m."""
    return f_rear * math.tanh(slope * (v_y - a * omega)) + f_front * math.tanh(
        slope * (v_y + b * omega)
    )


@jitable
def tanh_step(
    v_y: float, v_x: float, omega: float, h: float,
    a: float, b: float, f_rear: float, f_front: float, slope: float,
) -> float:
    """One implicit Euler step of (12) with tanh friction: solve ``v + h F(v) = c``.

    ``G(v) = v + h F(v)`` is smooth and strictly increasing; the root lies within
    ``c +- h (f_rear + f_front)``. Newton steps that leave the bracket are replaced by
    bisection, so it converges for any slope (the paper uses 1e6) and any ``h``.
    """
    c = v_y - h * v_x * omega
    span = h * (f_rear + f_front)
    lo, hi = c - span, c + span
    v = min(max(v_y, lo), hi)
    pr, pf = a * omega, -b * omega
    for _ in range(100):
        tr = math.tanh(slope * (v - pr))
        tf = math.tanh(slope * (v - pf))
        g = v + h * (f_rear * tr + f_front * tf) - c
        if g > 0.0:
            hi = v
        else:
            lo = v
        dg = 1.0 + h * slope * (f_rear * (1.0 - tr * tr) + f_front * (1.0 - tf * tf))
        v_new = v - g / dg
        if not lo < v_new < hi:
            v_new = 0.5 * (lo + hi)
        if abs(v_new - v) <= 1e-15 * max(1.0, abs(v)) or hi - lo <= 1e-15 * max(1.0, abs(v)):
            return v_new
        v = v_new
    return v
