"""The Dixon transformation (21)-(22) for regulation (q_r constant, f = 0), and its inverse.

With ``q~ = q - q_r`` and ``w = sin(theta) X~ - cos(theta) Y~``:
``x1 = theta~``, ``x2 = cos(theta) X~ + sin(theta) Y~``, ``x3 = -theta~ x2 + 2 w``,
and (23) holds with ``u1 = omega``, ``u2 = v_x - omega w``, ``d = -2 v_y``.
"""

from __future__ import annotations

import math

from ssmr_common.jit import jitable


@jitable
def to_x(X: float, Y: float, theta: float, theta_err: float,
         goal_x: float, goal_y: float) -> tuple[float, float, float, float]:
    """(21)-(22): ``(x1, x2, x3, w)`` of the pose; ``theta_err`` is theta~ (unwrapped)."""
    return to_x_at(X, Y, math.cos(theta), math.sin(theta), theta_err, goal_x, goal_y)


@jitable
def to_x_at(X: float, Y: float, c: float, s: float, theta_err: float,
            goal_x: float, goal_y: float) -> tuple[float, float, float, float]:
    """:func:`to_x` with the heading's ``c = cos(theta)``, ``s = sin(theta)`` given (a caller
    that needs them too computes them once)."""
    ex = X - goal_x
    ey = Y - goal_y
    x2 = c * ex + s * ey
    w = s * ex - c * ey
    return theta_err, x2, -theta_err * x2 + 2.0 * w, w


@jitable
def from_x(x1: float, x2: float, x3: float, theta: float) -> tuple[float, float, float]:
    """Inverse of (21)-(22): the error ``(X~, Y~, theta~)`` given ``x`` and the heading."""
    w = 0.5 * (x3 + x1 * x2)
    c = math.cos(theta)
    s = math.sin(theta)
    return c * x2 + s * w, s * x2 - c * w, x1


@jitable
def to_robot(u1: float, u2: float, w: float) -> tuple[float, float]:
    """Robot inputs of (23): ``omega = u1``, ``v_x = u2 + u1 w``; returns ``(v_x, omega)``."""
    return u2 + u1 * w, u1
