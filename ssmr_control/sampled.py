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

from ssmr_common.jit import jitable

from .law_types import LawConsts
from .oscillator import rotate, schedule

_PHI_MAX = 0.5 * math.pi  # largest oscillator step per sample (rad)
_TURN_MAX = 0.75 * math.pi  # largest heading change per sample (rad): v_x stays defined


@jitable
def _z3_next(phi: float, h: float, xi1: float, xi2: float, psi1n: float, psi2n: float,
             decay: float, x1: float, x2: float, w: float, z1: float,
             z2: float) -> tuple[bool, float, float, float]:
    """``(ok, z3 after the step, v_x, omega)`` of the plan with oscillator step ``phi``
    (not ok: the heading would turn more than ``_TURN_MAX`` in one period)."""
    r1, r2 = rotate(xi1, xi2, phi)  # (29)
    xd1 = psi1n * r1
    xd2 = psi2n * r2
    x1n = xd1 + decay * z1
    x2n = xd2 + decay * z2
    turn = x1n - x1  # omega h
    if abs(turn) > _TURN_MAX:
        return False, 0.0, 0.0, 0.0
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
    return True, x3n - xd1 * x2n + xd2 * x1n, v_x, turn / h


@jitable
def _solve(h: float, c: LawConsts, tau: float, g10: float, g20: float, db: float,
           xi1: float, xi2: float, x1: float, x2: float, w: float, z1: float, z2: float,
           z3: float) -> tuple[bool, float, float, float, float]:
    """The plan ``(ok, v_x, omega, phi, z3 residual)`` for a step ``h`` of scaled time.

    ``g10, g20``: ``psi_i(0) - eps_i`` of the current start (44); ``db``: the z3 dead band.
    """
    psi1n = schedule(tau + h, g10, c.a1, c.e1)[0]  # (44)
    psi2n = schedule(tau + h, g20, c.a2, c.e2)[0]
    decay = math.exp(-c.k1 * h)
    g = c.k2 + c.rho * c.rho / (c.rho * abs(z3) + c.e3)
    if c.z3_bandwidth > 0.0:
        g = min(g, c.z3_bandwidth)
    if db == 0.0:
        target = math.exp(-g * h) * z3
    else:  # only the part outside the dead band decays
        target = z3 - (1.0 - math.exp(-g * h)) * math.copysign(max(abs(z3) - db, 0.0), z3)

    # The root nearest to phi = 0 (the smallest oscillator step): scan outwards for a sign
    # change, then refine it by Illinois regula falsi. No root within the bound: the
    # best phi of the scan (the z3 target is then not met this period).
    ok, z3n, v0, w0 = _z3_next(0.0, h, xi1, xi2, psi1n, psi2n, decay, x1, x2, w, z1, z2)
    if not ok:
        return False, 0.0, 0.0, 0.0, 0.0
    f0 = z3n - target
    best_err, best_phi, best_f, best_v, best_w = abs(f0), 0.0, f0, v0, w0
    found = False
    a = fa = b = fb = 0.0
    prev_phi_p, prev_f_p, prev_phi_m, prev_f_m = 0.0, f0, 0.0, f0  # last point each way
    n = 12
    for k in range(1, n + 1):
        for sgn in (1, -1):
            phi = sgn * _PHI_MAX * k / n
            ok, z3n, vk, wk = _z3_next(phi, h, xi1, xi2, psi1n, psi2n, decay, x1, x2, w, z1, z2)
            if not ok:
                continue
            f = z3n - target
            if abs(f) < best_err:
                best_err, best_phi, best_f, best_v, best_w = abs(f), phi, f, vk, wk
            p_phi, p_f = (prev_phi_p, prev_f_p) if sgn > 0 else (prev_phi_m, prev_f_m)
            if (p_f > 0.0) != (f > 0.0):
                a, fa, b, fb = p_phi, p_f, phi, f
                found = True
                break
            if sgn > 0:
                prev_phi_p, prev_f_p = phi, f
            else:
                prev_phi_m, prev_f_m = phi, f
        if found:
            break
    if found:
        # Illinois regula falsi: one evaluation per step; an end kept twice in a row has its
        # residual halved, so the bracket cannot stall on one side.
        side = 0
        for _ in range(120):
            m = b - fb * (b - a) / (fb - fa)
            if not min(a, b) < m < max(a, b):
                m = 0.5 * (a + b)
            ok, z3n, vm, wm = _z3_next(m, h, xi1, xi2, psi1n, psi2n, decay, x1, x2, w, z1, z2)
            if not ok:
                break
            fm = z3n - target
            if abs(fm) < best_err:
                best_err, best_phi, best_f, best_v, best_w = abs(fm), m, fm, vm, wm
            if abs(fm) < 1e-13 or abs(b - a) < 1e-13:
                break
            if (fm > 0.0) == (fb > 0.0):
                b, fb = m, fm
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa = m, fm
                if side == 1:
                    fb *= 0.5
                side = 1
    return True, best_v, best_w, best_phi, best_f


@jitable
def _fits(c: LawConsts, ok: bool, v_nom: float, w_nom: float, h: float, T: float) -> bool:
    """The plan's command, scaled to ``kappa = h / T``, meets (47)-(50) and the limits."""
    if not ok:
        return False
    k = h / T
    v, om = k * v_nom, k * w_nom
    # (47)-(50): 'paper' scales eta by kappa = 1/s, s = |v_x omega| / Gamma of the plan,
    # so kappa s <= 1, i.e. kappa |v_x omega| <= Gamma; 'sqrt' makes the command's own
    # product meet Gamma: kappa^2 |v_x omega| <= Gamma.
    if c.scaling == 0 and k * abs(v_nom * w_nom) > c.gamma:
        return False
    if c.scaling == 1 and abs(v * om) > c.gamma:
        return False
    if c.v_max > 0.0 and abs(v) > c.v_max:
        return False
    return not (c.omega_max > 0.0 and abs(om) > c.omega_max)


@jitable
def _fraction(c: LawConsts, v: float, om: float, scaled_product: float) -> float:
    """Largest ``f`` in (0, 1] with the command ``f (v, om)`` within the limits of
    :func:`_fits` (``scaled_product`` = kappa |v_x omega| of the plan)."""
    f = 1.0
    if c.scaling == 0 and scaled_product > c.gamma:
        f = c.gamma / scaled_product
    if c.scaling == 1 and abs(v * om) > c.gamma:
        f = math.sqrt(c.gamma / abs(v * om))
    if c.v_max > 0.0 and abs(f * v) > c.v_max:
        f = c.v_max / abs(v)
    if c.omega_max > 0.0 and abs(f * om) > c.omega_max:
        f = c.omega_max / abs(om)
    return f


@jitable
def plan_sampled(c: LawConsts, tau: float, g10: float, g20: float, db: float, xi1: float,
                 xi2: float, x1: float, x2: float, w: float, z1: float, z2: float, z3: float,
                 T: float) -> tuple[float, float, float, float, float]:
    """The sampled-data command: ``(h, phi, v_x, omega, z3 residual)``, the step of scaled
    time and of the oscillator to advance by and the nominal command (the robot gets
    ``h / T`` times it)."""
    h = T
    ok, v, om, phi, res = _solve(h, c, tau, g10, g20, db, xi1, xi2, x1, x2, w, z1, z2, z3)
    if not _fits(c, ok, v, om, h, T):
        # The command grows with h: bisect (in log h) for the largest step that fits.
        hi = math.log(T)
        lo = hi - 12.0
        found = False
        for _ in range(18):
            mid = 0.5 * (lo + hi)
            hm = math.exp(mid)
            okm, vm, omm, phim, resm = _solve(hm, c, tau, g10, g20, db, xi1, xi2, x1, x2, w,
                                              z1, z2, z3)
            if _fits(c, okm, vm, omm, hm, T):
                lo = mid
                found = True
                h, v, om, phi, res = hm, vm, omm, phim, resm
            else:
                hi = mid
        if not found:
            h = math.exp(lo)
            ok, v, om, phi, res = _solve(h, c, tau, g10, g20, db, xi1, xi2, x1, x2, w, z1,
                                         z2, z3)
            if not ok:
                v, om, phi, res = 0.0, 0.0, 0.0, 0.0
            if not _fits(c, ok, v, om, h, T):
                # Even the shortest step breaks a limit (a far goal, a long period: the
                # oscillator step does not shrink with h): the largest fraction of it that
                # meets them (found by the property tests: |v_x omega| > Gamma for a goal
                # 2 km away).
                k = h / T
                f = _fraction(c, k * v, k * om, k * abs(v * om))
                h *= f
                phi *= f
    return h, phi, v, om, res
