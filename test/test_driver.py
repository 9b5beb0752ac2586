"""The driver's conditions: delays, limits, encoder odometry, noise; identity when all off."""

import math
import statistics

import pytest

from ssmr_common.params import ParameterError
from ssmr_sim.driver import RobotDriver, limit, make_plant
from ssmr_sim.dynamic import DynamicPlant
from ssmr_sim.params import SimParams
from ssmr_sim.plant import KinematicPlant
from ssmr_study.experiment import load_params, simulate

from conftest import ROOT


def _driver(**kw):
    rate = kw.pop("odom_rate", 50.0)
    sim = SimParams(odom_rate=rate, **kw)
    return RobotDriver(make_plant(sim), sim), sim


def test_all_off_is_the_plain_zero_order_hold_bit_for_bit():
    drv, sim = _driver(odom_rate=100.0, initial_pose=(0.0, 1.0, 0.3))
    ref = make_plant(sim)
    assert drv.substeps == 20 and drv.dt == 0.01 / 20
    T = drv.odom_period
    for k in range(200):
        t = k * T
        v, w = 0.5 * math.sin(0.05 * k), 3.0 * math.cos(0.03 * k)
        m = drv.odometry(t)
        st = ref.state
        assert m == (t if k == 0 else m.stamp, st.X, st.Y, st.theta, st.v_x, st.v_y, st.omega)
        assert m.stamp == pytest.approx(t, abs=1e-12)
        drv.command(t, v, w)
        drv.advance((k + 1) * T)
        for _ in range(drv.substeps):
            ref.step(v, w, drv.dt)
    assert drv.time == pytest.approx(200 * T)


def test_command_delay_shifts_the_command_by_whole_steps():
    drv, _ = _driver(odom_rate=100.0, step_rate=1000.0, cmd_delay=0.02)
    drv.command(0.0, 0.4, 0.0)
    v = []
    for k in range(50):
        drv.advance((k + 1) * 1e-3)
        v.append(drv.state.v_x)
    first = next(i for i, x in enumerate(v) if x != 0.0)
    assert first == 20  # the step starting at t = 20 ms is the first with the command
    assert drv.applied == (0.4, 0.0)


def test_odometry_delay_reports_the_past_with_its_stamp():
    drv, _ = _driver(odom_rate=50.0, odom_delay=0.03, initial_pose=(1.0, 2.0, 0.0))
    drv.command(0.0, 0.5, 0.0)
    drv.advance(0.02)
    first = drv.odometry(0.02)  # measured before time 0: the start pose
    assert (first.stamp, first.X, first.v_x) == (0.0, 1.0, 0.0)
    for k in range(1, 10):
        drv.advance((k + 1) * 0.02)
    m = drv.odometry(0.2)
    assert m.stamp == pytest.approx(0.17)
    assert m.X == pytest.approx(1.0 + 0.5 * 0.17, abs=1e-12)
    with pytest.raises(ValueError, match="ahead of the plant"):
        drv.odometry(0.3)
    with pytest.raises(ValueError, match="older than the kept history"):
        drv.odometry(0.1)


def test_noise_is_gaussian_with_the_given_std_and_reproducible():
    kw = dict(odom_noise_position=0.01, odom_noise_heading=0.02, odom_noise_linear=0.03,
              odom_noise_angular=0.04, seed=7)
    a, _ = _driver(**kw)
    b, _ = _driver(**kw)
    c, _ = _driver(**{**kw, "seed": 8})
    ma = [a.odometry(0.0) for _ in range(4000)]
    mb = [b.odometry(0.0) for _ in range(4000)]
    mc = [c.odometry(0.0) for _ in range(4000)]
    assert ma == mb and ma != mc
    for i, std in ((1, 0.01), (2, 0.01), (3, 0.02), (4, 0.03), (5, 0.03), (6, 0.04)):
        xs = [m[i] for m in ma]
        assert abs(statistics.fmean(xs)) < 4 * std / math.sqrt(len(xs))
        assert statistics.stdev(xs) == pytest.approx(std, rel=0.05)
    a.reset()
    assert a.odometry(0.0) == ma[0]  # reset re-seeds


@pytest.mark.parametrize("seed", [0, 1, 7, 12345, 2**31 - 1])
def test_the_offline_loops_noise_is_the_drivers_to_the_bit(seed):
    """draw_noise (numpy's Mersenne Twister and a jitable Box-Muller) gives the draws of
    ``random.Random(seed).gauss``, which RobotDriver makes one message at a time."""
    import random

    import numpy as np

    from ssmr_common import jit
    from ssmr_sim.driver import NOISE_DRAWS, draw_noise, mt_key

    g = random.Random(seed).gauss
    want = [g(0.0, 1.0) for _ in range(NOISE_DRAWS * 1001)]
    assert draw_noise(seed, 1001, lists=True) == want
    jit.enabled()  # compiled where numba is active
    got = draw_noise(seed, 1001)
    assert got.dtype == np.float64 and got.tolist() == want
    assert draw_noise(seed, 0).tolist() == [] and draw_noise(seed, 0, lists=True) == []
    assert mt_key(2**40 + 3) == [3, 2**8] and mt_key(-5) == [5] and mt_key(0) == [0]


def test_encoders_dead_reckon_the_unicycle_and_miss_the_slip():
    # Kinematic plant, constant command with |v_x omega| < Gamma: the ICR sits on the front
    # axle (v_y = -b omega), so the true path has a smaller radius than the encoders think.
    v, w = 0.3, 2.0
    enc, _ = _driver(odometry_source="encoders", odom_rate=100.0)
    gt, _ = _driver(odom_rate=100.0)
    for d in (enc, gt):
        d.command(0.0, v, w)
        d.advance(1.0)
    me, mg = enc.odometry(), gt.odometry()
    t = enc.time
    # Encoders: the exact unicycle arc of (v, omega), twist without v_y.
    assert me.X == pytest.approx(v / w * math.sin(w * t), abs=1e-9)
    assert me.Y == pytest.approx(v / w * (1 - math.cos(w * t)), abs=1e-9)
    assert me.theta == pytest.approx(w * t, abs=1e-12)
    assert (me.v_x, me.v_y, me.omega) == (v, 0.0, w)
    assert mg.v_y == pytest.approx(-0.039 * w, abs=1e-9)
    assert math.hypot(me.X - mg.X, me.Y - mg.Y) > 0.03  # what the lateral slip moved
    assert me.theta == pytest.approx(mg.theta, abs=1e-12)  # heading is seen by the wheels


def test_encoders_of_the_dynamic_plant_see_the_realised_velocities():
    drv, _ = _driver(model="dynamic", odometry_source="encoders", odom_rate=100.0)
    drv.command(0.0, 0.2, 0.0)
    drv.advance(0.02)
    m = drv.odometry()
    assert 0.0 < m.v_x < 0.2  # the velocity loop has not reached the command yet
    assert m.v_x == pytest.approx(drv.plant.step_twist[0])
    assert m.X == pytest.approx(drv.state.X, rel=1e-3)  # straight: no slip, same path


def test_acceleration_and_velocity_limits_like_diff_drive_controller():
    assert limit(1.0, 0.0, 0.1, 0.0, 0.0) == 1.0  # 0 = no limit
    assert limit(1.0, 0.0, 0.1, 0.0, 2.0) == pytest.approx(0.2)
    assert limit(-1.0, 0.5, 0.1, 0.0, 2.0) == pytest.approx(0.3)
    assert limit(1.0, 0.9, 0.1, 0.5, 2.0) == 0.5  # rate limit, then clip
    drv, _ = _driver(odom_rate=100.0, step_rate=1000.0, linear_max_velocity=0.3,
                     linear_max_acceleration=1.0, angular_max_velocity=2.0,
                     angular_max_acceleration=10.0)
    drv.command(0.0, 1.0, -5.0)
    vs, ws = [], []
    for k in range(500):
        drv.advance((k + 1) * 1e-3)
        vs.append(drv.applied[0])
        ws.append(drv.applied[1])
    assert vs[99] == pytest.approx(0.1)  # 1 m/s^2 for 0.1 s
    assert max(vs) == pytest.approx(0.3) and vs[-1] == pytest.approx(0.3)
    assert ws[99] == pytest.approx(-1.0) and min(ws) == pytest.approx(-2.0)
    assert max(abs(b - a) for a, b in zip(vs, vs[1:])) <= 1.0 * 1e-3 + 1e-12


def test_conditions_come_from_the_sim_parameters():
    sim = SimParams(odom_rate=50.0, step_rate=2000.0, cmd_delay=0.02, seed=3)
    c = RobotDriver(KinematicPlant(), sim).cond
    assert (c.odom_rate, c.cmd_delay, c.seed) == (50.0, 0.02, 3)
    assert RobotDriver(KinematicPlant(), sim, odom_rate=20.0).cond.odom_rate == 20.0
    drv = RobotDriver(DynamicPlant(), sim)
    assert drv.substeps == 40
    with pytest.raises(ParameterError, match="odometry_source"):
        SimParams(odometry_source="gps")
    with pytest.raises(ParameterError, match="cmd_delay"):
        SimParams(cmd_delay=-0.1)
    with pytest.raises(ValueError):
        RobotDriver(KinematicPlant(), odom_rate=-1.0)


def test_simulate_runs_at_the_odometry_rate_and_through_the_driver():
    ctrl, sim = load_params([str(ROOT / "config" / "paper_gamma8.yaml")],
                            {"ssmr_sim.odom_rate": 100.0, "ssmr_sim.cmd_delay": 0.01})
    r = simulate(ctrl, sim, 1.0)
    assert r.metrics["control_rate"] == 100.0 and len(r.data) == 101
    # The first command reaches the robot one period late: it has not moved at t = 10 ms.
    assert r.column("v_x")[1] == 0.0 and r.column("cmd_v_x")[0] != 0.0
    assert r.column("v_x")[2] == r.column("cmd_v_x")[0]


def test_many_pending_commands_grow_the_queue_and_keep_their_order():
    # Three commands per period waiting 0.5 s: three times what an offline run queues.
    drv, _ = _driver(odom_rate=1000.0, step_rate=1000.0, cmd_delay=0.5)
    T = drv.odom_period
    applied = []
    for k in range(1000):
        for j in range(3):
            drv.command((k + j / 3) * T, 3 * k + j + 1, 0.0)
        drv.advance((k + 1) * T)
        applied.append(drv.applied[0])
    # The step starting at k T applies the last command that arrived by then: the first
    # one sent at (k - 500) T, while the queue keeps the 1500 behind it.
    assert applied[:500] == [0.0] * 500
    assert applied[500:] == [3 * (k - 500) + 1 for k in range(500, 1000)]
    assert len(drv._queue) // 3 >= 1500  # it grew from room for about 500


def test_the_driver_drives_our_plants_only():
    with pytest.raises(TypeError, match="KinematicPlant or a DynamicPlant"):
        RobotDriver(object(), SimParams())
