"""The sampled-data law: an exact discretisation of the paper's closed loop (no ROS).

Why: the law (33) is a continuous-time law whose ``z3`` loop has a gain of
``k2 + rho^2/eps3 ~ 2000`` near ``z3 = 0``; held for ``T`` = 20 ms it overshoots 40-fold
and chatters. Here the command held over the coming period is chosen so that, for the
unicycle part of (19) (``v_y = 0``; skid stays the disturbance ``d``), the closed loop
*at the samples* is the paper's continuous one solved over a step ``h`` of scaled time:

* ``z*(+) = exp(-k1 h) z*``, the solution of (40);
* ``z3(+) = exp(-g h) z3`` with ``g = k2 + rho^2/(rho |z3| + eps3)``, the solution of
  ``z3' = -g z3`` (37) with ``g`` frozen over the step;
* ``Psi(+) = Psi(tau_s + h)`` (44) and ``xi(+) = R(phi) xi`` (29).

Given the oscillator step ``phi``, ``z*(+)`` fixes ``x*(+)``; ``omega = (x1(+) - x1)/h``
exactly (``x1 = theta~``), and since ``zeta = x2 - i w`` obeys ``zeta' = v_x - i omega zeta``
under (19), ``v_x`` follows in closed form from ``x2(+)``. ``x3(+)``, hence ``z3(+)``, is
then a smooth function of ``phi`` alone: one scalar root, found by safeguarded Newton.

Time scaling stays that of (49)-(52): the kinematics is driftless, so moving by the plan
for ``h`` of scaled time with ``eta`` is the same as moving for ``T`` with
``kappa eta``, ``kappa = h / T``. ``h`` is the largest step in ``(0, T]`` whose command
meets the scaling (47)-(50) with the chosen ``scaling``: ``kappa s <= 1`` for 'paper'
(``s`` of the plan for that step), ``kappa^2 s <= 1`` for 'sqrt', and ``v_max``,
``omega_max``. It tends to the continuous law as ``T -> 0``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .params import ControllerParams
    from .stabilizer import Output

#: (z3 after the step, v_x, omega) of a plan; (v_x, omega, phi, z3 residual) of a solution.
Step = tuple[float, float, float]
Plan = tuple[float, float, float, float]

_PHI_MAX = 0.5 * math.pi  # largest oscillator step per sample (rad)
_TURN_MAX = 0.75 * math.pi  # largest heading change per sample (rad): v_x stays defined


def _z3_next(phi: float, h: float, xi1: float, xi2: float, psi1n: float, psi2n: float,
             decay: float, x1: float, x2: float, w: float, z1: float,
             z2: float) -> Step | None:
    """(z3 after the step, v_x, omega) of the plan with oscillator step ``phi``."""
    c = math.cos(phi)
    s = math.sin(phi)
    xd1 = psi1n * (c * xi1 - s * xi2)
    xd2 = psi2n * (s * xi1 + c * xi2)
    x1n = xd1 + decay * z1
    x2n = xd2 + decay * z2
    turn = x1n - x1  # omega h
    if abs(turn) > _TURN_MAX:
        return None
    ct = math.cos(turn)
    st = math.sin(turn)
    if abs(turn) > 1e-6:
        sinc = st / turn
        cosc = (1.0 - ct) / turn
    else:
        sinc = 1.0 - turn * turn / 6.0
        cosc = 0.5 * turn
    v_x = (x2n - ct * x2 + st * w) / (h * sinc)
    wn = st * x2 + ct * w + v_x * h * cosc
    x3n = -x1n * x2n + 2.0 * wn
    return x3n - xd1 * x2n + xd2 * x1n, v_x, turn / h


def _solve(h: float, p: ControllerParams, tau: float, xi1: float, xi2: float, x1: float,
           x2: float, w: float, z1: float, z2: float, z3: float) -> Plan | None:
    """The plan ``(v_x, omega, phi, z3 residual)`` for a step ``h`` of scaled time, or None."""
    e1, e2, e3 = p.epsilon
    psi1n = p.psi0[0] * math.exp(-p.alpha[0] * (tau + h)) + e1
    psi2n = p.psi0[1] * math.exp(-p.alpha[1] * (tau + h)) + e2
    decay = math.exp(-p.k1 * h)
    g = p.k2 + p.rho * p.rho / (p.rho * abs(z3) + e3)
    if p.z3_bandwidth > 0.0:
        g = min(g, p.z3_bandwidth)
    target = math.exp(-g * h) * z3

    def resid(phi: float) -> tuple[float, Step] | None:
        r = _z3_next(phi, h, xi1, xi2, psi1n, psi2n, decay, x1, x2, w, z1, z2)
        return None if r is None else (r[0] - target, r)

    # The root nearest to phi = 0 (the smallest oscillator step): scan outwards for a sign
    # change, then refine it by Illinois regula falsi. No root within the bound: the
    # best phi of the scan (the z3 target is then not met this period).
    f0 = resid(0.0)
    if f0 is None:
        return None
    best: tuple[float, float, tuple[float, Step]] = (abs(f0[0]), 0.0, f0)
    bracket: tuple[float, float, float, float] | None = None
    prev: dict[int, tuple[float, tuple[float, Step]]] = {1: (0.0, f0), -1: (0.0, f0)}
    n = 12
    for k in range(1, n + 1):
        for sgn in (1, -1):
            phi = sgn * _PHI_MAX * k / n
            r = resid(phi)
            if r is None:
                continue
            if abs(r[0]) < best[0]:
                best = (abs(r[0]), phi, r)
            p_phi, p_r = prev[sgn]
            if (p_r[0] > 0.0) != (r[0] > 0.0):
                bracket = (p_phi, p_r[0], phi, r[0])
                break
            prev[sgn] = (phi, r)
        if bracket:
            break
    if bracket:
        # Illinois regula falsi: one evaluation per step; an end kept twice in a row has its
        # residual halved, so the bracket cannot stall on one side.
        a, fa, b, fb = bracket
        side = 0
        for _ in range(120):
            m = b - fb * (b - a) / (fb - fa)
            if not min(a, b) < m < max(a, b):
                m = 0.5 * (a + b)
            rm = resid(m)
            if rm is None:
                break
            if abs(rm[0]) < best[0]:
                best = (abs(rm[0]), m, rm)
            if abs(rm[0]) < 1e-13 or abs(b - a) < 1e-13:
                break
            if (rm[0] > 0.0) == (fb > 0.0):
                b, fb = m, rm[0]
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa = m, rm[0]
                if side == 1:
                    fb *= 0.5
                side = 1
    err, phi, (f, (_, v_x, omega)) = best
    return v_x, omega, phi, f


def _fraction(p: ControllerParams, v: float, om: float, scaled_product: float) -> float:
    """Largest ``c`` in (0, 1] with the command ``c (v, om)`` within the limits of
    :func:`plan_sampled`'s ``fits`` (``scaled_product`` = kappa |v_x omega| of the plan)."""
    c = 1.0
    if p.scaling == "paper" and scaled_product > p.gamma:
        c = p.gamma / scaled_product
    if p.scaling == "sqrt" and abs(v * om) > p.gamma:
        c = math.sqrt(p.gamma / abs(v * om))
    if p.v_max > 0.0 and abs(c * v) > p.v_max:
        c = p.v_max / abs(v)
    if p.omega_max > 0.0 and abs(c * om) > p.omega_max:
        c = p.omega_max / abs(om)
    return c


def plan_sampled(p: ControllerParams, out: Output, tau: float, xi1: float, xi2: float,
                 x1: float, x2: float, w: float, z1: float, z2: float, z3: float,
                 T: float) -> tuple[float, float]:
    """Fill ``out`` with the sampled-data command; returns ``(h, phi)`` to advance by."""

    def fits(plan: Plan | None, h: float) -> bool:
        if plan is None:
            return False
        k = h / T
        v, om = k * plan[0], k * plan[1]
        # (47)-(50): 'paper' scales eta by kappa = 1/s, s = |v_x omega| / Gamma of the plan,
        # so kappa s <= 1, i.e. kappa |v_x omega| <= Gamma; 'sqrt' makes the command's own
        # product meet Gamma: kappa^2 |v_x omega| <= Gamma.
        if p.scaling == "paper" and k * abs(plan[0] * plan[1]) > p.gamma:
            return False
        if p.scaling == "sqrt" and abs(v * om) > p.gamma:
            return False
        if p.v_max > 0.0 and abs(v) > p.v_max:
            return False
        return not (p.omega_max > 0.0 and abs(om) > p.omega_max)

    h = T
    plan = _solve(h, p, tau, xi1, xi2, x1, x2, w, z1, z2, z3)
    if not fits(plan, h):
        # The command grows with h: bisect (in log h) for the largest step that fits.
        lo, hi = 0.0, math.log(T)
        lo = hi - 12.0
        ok: tuple[float, Plan] | None = None
        for _ in range(18):
            mid = 0.5 * (lo + hi)
            hm = math.exp(mid)
            pm = _solve(hm, p, tau, xi1, xi2, x1, x2, w, z1, z2, z3)
            if pm is not None and fits(pm, hm):
                lo, ok = mid, (hm, pm)
            else:
                hi = mid
        if ok is None:
            h = math.exp(lo)
            plan = _solve(h, p, tau, xi1, xi2, x1, x2, w, z1, z2, z3) or (0.0, 0.0, 0.0, 0.0)
        else:
            h, plan = ok
    assert plan is not None  # fits(plan) held, which None never does
    v_x, omega, phi, residual = plan
    kappa = h / T
    u_omega = phi / h
    if not fits(plan, h):
        # Even the shortest step breaks a limit (a far goal, a long period: the oscillator
        # step does not shrink with h): take the largest fraction c of it that meets them.
        c = _fraction(p, kappa * v_x, kappa * omega, kappa * abs(v_x * omega))
        kappa *= c
        h *= c
        phi *= c
    out.v_x_nominal = v_x
    out.omega_nominal = omega
    out.v_x = kappa * v_x
    out.omega = kappa * omega
    out.s = abs(v_x * omega) / p.gamma
    out.kappa = kappa
    out.u_omega = u_omega
    out.z3_residual = residual
    return h, phi
