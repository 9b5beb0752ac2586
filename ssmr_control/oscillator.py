"""The tunable oscillator (28)-(29) and the gain schedule (44)."""

from __future__ import annotations

import math

from ssmr_common.jit import jitable


@jitable
def schedule(tau: float, psi0: float, alpha: float, eps: float) -> tuple[float, float]:
    """(44): ``psi(tau) = psi0 exp(-alpha tau) + eps`` and its derivative d psi / d tau."""
    e = psi0 * math.exp(-alpha * tau)
    return e + eps, -alpha * e


@jitable
def rotate(xi1: float, xi2: float, phase: float) -> tuple[float, float]:
    """Exact solution of (29) over a period with ``u_omega`` held: ``xi <- R(phase) xi``.

    ``xi' = u_omega J xi`` with ``J = [[0, -1], [1, 0]]`` is a rotation at rate u_omega, so
    ``phase = u_omega * dt`` and ``|xi|`` is preserved (no Euler drift).
    """
    c = math.cos(phase)
    s = math.sin(phase)
    return c * xi1 - s * xi2, s * xi1 + c * xi2
