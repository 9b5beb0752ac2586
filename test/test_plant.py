"""The plant: exact Coulomb flow, Moreau step and tanh step of (12), pose integral of (19)."""

import math
import random

import pytest

from ssmr_sim.friction import _breakpoints, _force, coulomb_flow, moreau_step, tanh_step
from ssmr_sim.model import RobotParams
from ssmr_sim.plant import KinematicPlant

R = RobotParams()
ARGS = (R.a, R.b, R.f_rear, R.f_front)


def _random_input(rng):
    return rng.uniform(-1, 1), rng.uniform(-3, 3), rng.uniform(-10, 10)  # v_y, v_x, omega


@pytest.mark.parametrize("seed", range(200))
def test_moreau_step_satisfies_the_inclusion(seed):
    rng = random.Random(seed)
    v_y, v_x, omega = _random_input(rng)
    if seed % 4 == 0:
        omega = 0.0  # both breakpoints coincide
    if seed % 4 == 1:
        v_y = R.a * omega  # start stuck on the rear axle
    h = rng.choice([1e-4, 1e-3, 1e-2, 0.1])
    v = moreau_step(v_y, v_x, omega, h, *ARGS)
    # v + h F(v) ∋ v_y - h v_x omega  <=>  (c - v)/h in [F(v-), F(v+)]
    pts = _breakpoints(omega, *[R.a, R.b, R.f_rear, R.f_front])
    need = (v_y - h * v_x * omega - v) / h
    assert _force(v, pts, -1) - 1e-9 <= need <= _force(v, pts, +1) + 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12))
def test_exact_flow_matches_fine_tanh_integration(seed):
    rng = random.Random(1000 + seed)
    v_y, v_x, omega = _random_input(rng)
    h = 0.02
    segs = coulomb_flow(v_y, v_x, omega, h, *ARGS)
    assert sum(s.duration for s in segs) == pytest.approx(h)
    for s0, s1 in zip(segs, segs[1:]):  # v_y(t) is continuous across pieces
        assert s0.v0 + s0.acc * s0.duration == pytest.approx(s1.v0, abs=1e-12)
    v_exact = segs[-1].v0 + segs[-1].acc * segs[-1].duration
    # Reference: the paper's tanh approximation, steep, with tiny implicit steps.
    v = v_y
    n = 20000
    for _ in range(n):
        v = tanh_step(v, v_x, omega, h / n, *ARGS, 1e5)
    assert v_exact == pytest.approx(v, abs=2e-4)


@pytest.mark.parametrize("seed", range(10))
def test_exact_plant_matches_fine_moreau_plant(seed):
    rng = random.Random(2000 + seed)
    exact = KinematicPlant(coulomb_step="exact")
    fine = KinematicPlant(coulomb_step="moreau")
    for _ in range(5):
        v_x, omega = rng.uniform(-2, 2), rng.uniform(-6, 6)
        exact.step(v_x, omega, 0.05)
        for _ in range(5000):
            fine.step(v_x, omega, 1e-5)
    e, f = exact.state, fine.state
    assert (e.X, e.Y, e.theta, e.v_y) == pytest.approx((f.X, f.Y, f.theta, f.v_y), abs=2e-4)


def test_axle_sticks_below_the_friction_limit_and_slides_above():
    limit = R.gamma_stable  # (16): sum mu_i N_i / m
    assert limit == pytest.approx(9.81 * 0.9)
    for v_x, omega, inside in ((1.0, 0.95 * limit, True), (1.0, 1.05 * limit, False)):
        p = KinematicPlant()
        for _ in range(200):
            st = p.step(v_x, omega, 1e-3)
        assert (-R.a - 1e-9 <= st.x_icr <= R.b + 1e-9) is inside
    # Below the limit the ICR sits on the front axle (x_ICR = b) for v_x omega > 0.
    p = KinematicPlant()
    for _ in range(200):
        st = p.step(0.5, 2.0, 1e-3)
    assert st.x_icr == pytest.approx(R.b, abs=1e-12)


def test_pose_is_exact_on_a_circle():
    # v_y sticks at -b omega: the body slips sideways, the COM moves on a circle anyway.
    p = KinematicPlant()
    p.step(1.0, 1.0, 1.0)  # reach the stuck state
    st0 = (p.state.X, p.state.Y, p.state.theta)
    v_y = p.state.v_y
    p.step(1.0, 1.0, 2 * math.pi)  # one full turn with constant body velocities
    assert (p.state.X, p.state.Y) == pytest.approx(st0[:2], abs=1e-12)
    assert p.state.theta == pytest.approx(st0[2] + 2 * math.pi)
    assert p.state.v_y == v_y


def test_tanh_step_is_stable_at_any_step():
    for h in (1e-6, 1e-3, 1.0):
        v = tanh_step(0.3, 1.0, 2.0, h, *ARGS, 1e6)
        assert math.isfinite(v) and abs(v) < 1.0
