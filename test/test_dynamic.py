"""The dynamic plant (5)-(7): contact solver, energy, steady turn, velocity loop, limits."""

import math
import random

import pytest

from ssmr_sim.driver import make_plant
from ssmr_sim.dynamic import DriveParams, DynamicPlant
from ssmr_sim.model import RobotParams
from ssmr_sim.params import SimParams
from ssmr_sim.plant import KinematicPlant, PlantState

R = RobotParams()
D = DriveParams()
F_REAR = R.f_rear * R.mass
F_FRONT = R.f_front * R.mass


def _run(plant, v_x, omega, duration, dt=5e-4):
    for _ in range(int(round(duration / dt))):
        plant.step(v_x, omega, dt)
    return plant.state


@pytest.mark.parametrize("seed", range(300))
def test_contact_step_satisfies_the_coulomb_inclusion(seed):
    rng = random.Random(seed)
    p = DynamicPlant()
    h = rng.choice([1e-5, 1e-4, 5e-4, 1e-2, 0.1])
    q1, q2 = rng.uniform(-1, 1), rng.uniform(-1, 1)
    if seed % 5 == 0:
        q1 = 0.0
    if seed % 5 == 1:
        q2 = 1e-9 * q2
    l1, l2 = p._contact(q1, q2, h)
    u1 = q1 - h * (p._g11 * l1 + p._g12 * l2)
    u2 = q2 - h * (p._g12 * l1 + p._g22 * l2)
    for lam, F, u in ((l1, F_REAR, u1), (l2, F_FRONT, u2)):
        assert abs(lam) <= F * (1 + 1e-9)
        if abs(u) > 1e-12:  # sliding: the full friction force opposes the slip, (4)
            assert lam == pytest.approx(math.copysign(F, u), rel=1e-9)


def test_sign_of_the_moment_matches_8_and_7():
    # Spinning in place (v_y = 0, omega > 0): rear contact slides to -y, front to +y, so
    # F_r = -F_rear + F_front = F_C (11) and M_r = a F_rear + b F_front > 0 brakes omega.
    p = DynamicPlant()
    p.state = PlantState(omega=1.0)
    w0 = p.state.omega
    h = 1e-4
    p.step_torque(0.0, 0.0, h)
    m_r = R.a * F_REAR + R.b * F_FRONT
    assert (w0 - p.state.omega) * D.inertia / h == pytest.approx(m_r, rel=1e-9)
    assert p.state.v_y == pytest.approx(-(F_FRONT - F_REAR) * h / R.mass, abs=1e-15)


def test_free_spin_stops_in_the_coulomb_time():
    # I omega' = -(a F_rear + b F_front): omega reaches 0 at I omega0 / M_r and then sticks.
    p = DynamicPlant()
    w0 = 5.0
    p.state = PlantState(omega=w0)
    t_stop = D.inertia * w0 / (R.a * F_REAR + R.b * F_FRONT)
    h = 1e-4
    t = 0.0
    while p.state.omega > 0.0:
        p.step_torque(0.0, 0.0, h)
        t += h
    assert t == pytest.approx(t_stop, abs=1.5 * h)
    for _ in range(100):
        p.step_torque(0.0, 0.0, h)
    assert p.state.omega == 0.0 or abs(p.state.omega) < 1e-15
    assert abs(p.state.v_y) < 1e-12


@pytest.mark.parametrize("seed", range(20))
def test_energy_never_grows_beyond_the_work_of_the_torques(seed):
    rng = random.Random(seed)
    p = DynamicPlant()
    p.state = PlantState(v_x=rng.uniform(-1, 1), v_y=rng.uniform(-0.3, 0.3),
                         omega=rng.uniform(-8, 8))
    e0 = p.energy
    prev_friction = 0.0
    torques = rng.random() < 0.5
    for _ in range(2000):
        h = rng.choice([1e-4, 5e-4, 2e-3])
        tl, tr = (rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1)) if torques else (0.0, 0.0)
        e_before = p.energy
        w_in = p.work_in
        p.step_torque(tl, tr, h)
        # Per step: E+ - E <= h (P_in - lambda . u+) (backward Euler on a monotone law).
        assert p.energy - e_before <= (p.work_in - w_in) + 1e-12
        assert p.work_friction >= prev_friction - 1e-15  # friction only dissipates
        prev_friction = p.work_friction
    assert p.energy - e0 <= p.work_in - p.work_friction + 1e-9
    if not torques:
        assert p.energy <= e0 + 1e-12


@pytest.mark.parametrize("v_x,omega", [(0.2, 2.0), (-0.2, 2.0), (0.3, -1.5), (-0.1, -3.0)])
def test_steady_turn_has_the_kinematic_plants_icr(v_x, omega):
    # |v_x omega| < Gamma (16): one axle sticks and the ICR is on it, as in the kinematic
    # plant: by (12) F_r = -m v_x omega, so the front axle (x_ICR = b) for v_x > 0 and the
    # rear one (x_ICR = -a) for v_x < 0, whatever the sign of omega.
    dyn = DynamicPlant()
    kin = KinematicPlant()
    sd = _run(dyn, v_x, omega, 3.0)
    sk = _run(kin, v_x, omega, 3.0)
    assert sd.v_x == pytest.approx(v_x, abs=1e-4)
    assert sd.omega == pytest.approx(omega, abs=1e-4)
    expected = R.b if v_x > 0 else -R.a
    assert sk.x_icr == pytest.approx(expected, abs=1e-9)
    assert sd.x_icr == pytest.approx(expected, abs=1e-4)
    assert sd.v_y == pytest.approx(sk.v_y, abs=1e-4)
    # Turning costs torque: c (tau_R - tau_L) / r balances M_r = sum x_i F_ri (6); the
    # other axle slides with its full force, the stuck one carries the rest of -m v_x omega.
    m_turn = D.half_track * (dyn.tau_right - dyn.tau_left) / D.wheel_radius
    sgn = math.copysign(1.0, omega)
    if v_x > 0:  # rear slides: lambda_rear = -sgn F_rear, lambda_front = -m v_x omega - lambda_rear
        m_r = sgn * (R.a + R.b) * F_REAR - R.b * R.mass * v_x * omega
    else:  # front slides: lambda_front = sgn F_front
        m_r = sgn * (R.a + R.b) * F_FRONT + R.a * R.mass * v_x * omega
    assert m_turn == pytest.approx(m_r, rel=2e-3)
    # The path is the kinematic plant's circle: radius |v| / |omega| about the same ICR.
    for plant in (dyn, kin):
        plant.reset()
    ds = _run(dyn, v_x, omega, 2.0)
    ks = _run(kin, v_x, omega, 2.0)
    t_more = 1.0
    x0d, y0d, x0k, y0k = ds.X, ds.Y, ks.X, ks.Y
    ds = _run(dyn, v_x, omega, t_more)
    ks = _run(kin, v_x, omega, t_more)
    assert math.hypot(ds.X - x0d, ds.Y - y0d) == pytest.approx(
        math.hypot(ks.X - x0k, ks.Y - y0k), rel=1e-3)


def test_velocity_loop_tracks_a_step_within_its_settling_time():
    p = DynamicPlant()
    dt = 5e-4
    vs = []
    for _ in range(int(0.6 / dt)):
        vs.append(p.step(0.2, 0.0, dt).v_x)
    assert max(vs) < 0.2 * 1.15  # overshoot < 15 %
    settle = max(i for i, v in enumerate(vs) if abs(v - 0.2) > 0.02 * 0.2) * dt
    assert settle < 0.3, settle
    # A turn from rest: the loop must first build the breakaway moment a F_r + b F_f.
    p.reset()
    ws = [p.step(0.0, 2.0, dt).omega for _ in range(int(0.8 / dt))]
    settle_w = max(i for i, w in enumerate(ws) if abs(w - 2.0) > 0.02 * 2.0) * dt
    assert settle_w < 0.4, settle_w
    assert max(ws) < 2.0 * 1.15


def test_below_the_breakaway_moment_the_robot_does_not_turn():
    p = DynamicPlant()
    breakaway = (R.a + R.b) * min(F_REAR, F_FRONT)  # both axles stuck until this moment
    tau = 0.9 * breakaway * D.wheel_radius / (2 * D.half_track)
    for _ in range(1000):
        p.step_torque(-tau, tau, 5e-4)
    assert p.state.omega == 0.0 and p.state.v_y == 0.0 and p.state.theta == 0.0
    tau = 1.1 * (R.a * F_REAR + R.b * F_FRONT) * D.wheel_radius / (2 * D.half_track)
    for _ in range(100):
        p.step_torque(-tau, tau, 5e-4)
    assert p.state.omega > 0.01


@pytest.mark.parametrize("v_x,omega", [(50.0, 500.0), (-1e3, 1e4), (1e6, -1e6), (0.0, 1e5)])
def test_extreme_commands_saturate_the_torque_and_stay_finite(v_x, omega):
    p = DynamicPlant()
    dt = 5e-4
    a_max = 2 * D.torque_max / (D.wheel_radius * R.mass)  # both sides pushing
    t = 0.0
    for _ in range(2000):
        st = p.step(v_x, omega, dt)
        t += dt
        assert abs(p.tau_left) <= D.torque_max and abs(p.tau_right) <= D.torque_max
        assert all(math.isfinite(x) for x in (st.X, st.Y, st.theta, st.v_x, st.v_y, st.omega))
        # The Coriolis terms only rotate (v_x, v_y): its norm grows at most at a_max.
        assert math.hypot(st.v_x, st.v_y) <= a_max * t + 1e-9
    with pytest.raises(ValueError):
        p.step(math.nan, 0.0, dt)


@pytest.mark.slow
def test_first_order_convergence_in_the_step():
    def run(max_step):
        p = DynamicPlant(max_step=max_step)
        for k in range(100):
            p.step(0.3 * math.sin(0.1 * k), 3.0 * math.cos(0.07 * k), 0.02)
        return p.state

    ref = run(5e-6)
    err_vy = []
    for h in (1e-3, 2.5e-4, 6.25e-5):
        st = run(h)
        assert math.hypot(st.X - ref.X, st.Y - ref.Y) < 5e-4
        # omega reverses twice: the breakaway instants are sensitive to the step.
        assert abs(st.theta - ref.theta) < 3e-3
        err_vy.append(abs(st.v_y - ref.v_y))
    # Moreau's step is first order: the error shrinks about 4x per 4x smaller step.
    assert err_vy[0] > 2 * err_vy[1] > 4 * err_vy[2]
    assert err_vy[0] < 5e-4


def test_make_plant_selects_the_model_and_the_interface_matches():
    kin = make_plant(SimParams(initial_pose=(0.0, 1.0, 0.5)))
    dyn = make_plant(SimParams(model="dynamic", initial_pose=(0.0, 1.0, 0.5), inertia=0.004))
    assert isinstance(kin, KinematicPlant) and isinstance(dyn, DynamicPlant)
    assert dyn.drive.inertia == 0.004
    for p in (kin, dyn):
        assert (p.state.X, p.state.Y, p.state.theta) == (0.0, 1.0, 0.5)
        st = p.step(0.1, 0.5, 0.05)  # dt above max_step: sub-stepped
        assert st is p.state and st.v_x > 0.0
        p.reset(1.0, 2.0, 3.0)
        assert (p.state.X, p.state.Y, p.state.theta, p.state.v_x) == (1.0, 2.0, 3.0, 0.0)
    assert dyn.tau_left == 0.0 and dyn.work_in == 0.0
