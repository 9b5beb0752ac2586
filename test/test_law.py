"""The control law (32)-(33) and the oscillator (29): closed-loop identities, checked numerically."""

import math
import random

import pytest

from ssmr_control.oscillator import rotate, schedule
from ssmr_control.params import ControllerParams
from ssmr_control.stabilizer import Stabilizer
from ssmr_control.transform import to_x

UNSATURATED = dict(gamma=1e9, scaling="none")


def _z(p, X, Y, th, xi, tau):
    """(28), (30) written out independently of the stabilizer."""
    x1, x2, x3, _ = to_x(X, Y, th, th - p.goal[2], p.goal[0], p.goal[1])
    psi1, _ = schedule(tau, p.psi0[0], p.alpha[0], p.epsilon[0])
    psi2, _ = schedule(tau, p.psi0[1], p.alpha[1], p.epsilon[1])
    xd1, xd2 = psi1 * xi[0], psi2 * xi[1]
    # x_d*' J x* with J = [[0, -1], [1, 0]]
    return x1 - xd1, x2 - xd2, x3 + (xd1 * -x2 + xd2 * x1)


@pytest.mark.parametrize("seed", range(25))
def test_closed_loop_z_dynamics(seed):
    rng = random.Random(seed)
    p = ControllerParams(goal=(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)),
                         **UNSATURATED)
    X, Y, th = rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-2, 2)
    tau = rng.uniform(0, 2)
    phase = rng.uniform(-math.pi, math.pi)
    xi = (math.cos(phase), math.sin(phase))
    v_y = rng.uniform(-0.3, 0.3)

    stab = Stabilizer(p)
    stab.xi1, stab.xi2, stab.tau_s = xi[0], xi[1], tau
    out = stab.compute(X, Y, th)
    v_x, omega, u_omega = out.v_x, out.omega, out.u_omega
    assert out.kappa == 1.0

    def z_at(h):
        # The plant (19) with the held inputs and the skid v_y, the oscillator (29), tau.
        Xh = X + h * (math.cos(th) * v_x - math.sin(th) * v_y)
        Yh = Y + h * (math.sin(th) * v_x + math.cos(th) * v_y)
        return _z(p, Xh, Yh, th + h * omega, rotate(xi[0], xi[1], u_omega * h), tau + h)

    h = 1e-7
    zp, zm, z0 = z_at(h), z_at(-h), z_at(0.0)
    zdot = [(a - b) / (2 * h) for a, b in zip(zp, zm)]
    z3 = z0[2]
    d = -2.0 * v_y
    gain = p.k2 + p.rho ** 2 / (p.rho * abs(z3) + p.epsilon[2])
    # (40): z*' = -k1 z*;  (37): z3' = -(k2 + rho^2/(rho|z3| + eps3)) z3 + d.
    scale = max(1.0, abs(gain * z3))
    assert zdot[0] == pytest.approx(-p.k1 * z0[0], abs=2e-5 * scale)
    assert zdot[1] == pytest.approx(-p.k1 * z0[1], abs=2e-5 * scale)
    assert zdot[2] == pytest.approx(-gain * z3 + d, abs=2e-5 * scale)


def test_oscillator_keeps_unit_norm_over_a_run():
    p = ControllerParams(**UNSATURATED)
    stab = Stabilizer(p)
    rng = random.Random(3)
    for _ in range(20000):
        stab.step(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3), 1e-3)
        assert math.hypot(stab.xi1, stab.xi2) == pytest.approx(1.0, abs=1e-12)


def test_schedule_44():
    psi, dpsi = schedule(0.0, 2.0, 2.0, 0.05)
    assert psi == pytest.approx(2.05) and dpsi == pytest.approx(-4.0)
    psi, _ = schedule(50.0, 2.0, 2.0, 0.05)
    assert psi == pytest.approx(0.05)
    h = 1e-6
    assert (schedule(1 + h, 2, 2, 0.05)[0] - schedule(1 - h, 2, 2, 0.05)[0]) / (2 * h) == \
        pytest.approx(schedule(1, 2, 2, 0.05)[1])


def test_saturation_bounds_the_product_and_limits():
    p = ControllerParams(gamma=2.0, v_max=0.5, omega_max=1.0)
    stab = Stabilizer(p)
    rng = random.Random(5)
    for _ in range(2000):
        out = stab.step(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3), 1e-3)
        assert abs(out.v_x * out.omega) <= p.gamma * (1 + 1e-12)
        assert abs(out.v_x) <= p.v_max * (1 + 1e-12)
        assert abs(out.omega) <= p.omega_max * (1 + 1e-12)
        # (47): the command is the nominal one scaled by kappa <= 1
        assert out.v_x == pytest.approx(out.kappa * out.v_x_nominal)
        assert 0 < out.kappa <= 1


def test_sqrt_scaling_reaches_gamma_exactly():
    p = ControllerParams(gamma=2.0, scaling="sqrt")
    out = Stabilizer(p).compute(0.0, 1.0, 0.0)
    if out.s > 1:
        assert abs(out.v_x * out.omega) == pytest.approx(p.gamma)


def test_heading_error_is_unwrapped_across_pi():
    p = ControllerParams(goal=(0.0, 0.0, 3.0), **UNSATURATED)
    stab = Stabilizer(p)
    a = stab.compute(1.0, 0.0, 3.1).theta_err
    b = stab.compute(1.0, 0.0, -3.1).theta_err  # same as 3.183: crossed the cut
    assert a == pytest.approx(0.1)
    assert b == pytest.approx(2 * math.pi - 3.1 - 3.0)


EXTENSIONS = [{"latency": 0.02}, {"goal_tolerance": [0.005, 0.005],
                                  "reengage_tolerance": [0.05, 0.05]},
              {"psi0_from_error": True}, {"initial_rotation_tolerance": 0.1},
              {"progress_timeout": 3.0}]


@pytest.mark.parametrize("ext", [{}] + EXTENSIONS)
def test_the_paper_laws_fast_path_is_taken_only_without_the_extensions(ext):
    """law_compute goes straight to the law (21)-(52) where no extension acts before it, and
    that path is the full one's sample for sample, to the bit."""
    from ssmr_control import law
    from ssmr_control.law_types import IDLE, law_consts

    c = law_consts(ControllerParams(**ext))
    assert c.plain == (not ext)
    rng = random.Random(3)
    s, cmd = law.law_reset(c), IDLE
    for _ in range(50):
        X, Y, th = rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3)
        fast = law.law_compute(c, s, cmd, X, Y, th, 0.01)
        full = law._extended(c, s, cmd, X, Y, th, math.cos(th), math.sin(th), 0.01)
        assert fast == full
        s, cmd = fast
        s = law.law_advance(s, 0.01)
