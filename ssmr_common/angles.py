"""Angle helpers."""

import math

from .jit import jitable

_TWO_PI = 2.0 * math.pi


@jitable
def wrap(angle: float) -> float:
    """Angle in [-pi, pi)."""
    y = angle + math.pi
    # Inside [0, 2 pi) the modulo gives y itself to the bit (only -0.0 becomes +0.0, and both
    # minus pi are -pi): skip it, as most angles are in range. Compiled, numba's float modulo
    # is an x87 loop (numba_fmod), 7 % of the paper loop's time (issue 20).
    if not 0.0 <= y < _TWO_PI:
        y = y % _TWO_PI
    return y - math.pi


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z) of a quaternion; the quaternion need not be unit."""
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)
