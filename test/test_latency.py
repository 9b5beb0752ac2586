"""latency: the law acts on the pose its command will meet (a Smith predictor; no ROS).

* ``latency`` negative, NaN or above 1 s is refused, naming it; off by default, and the paper's
  configs leave it off (test_closed_loop.py);
* :func:`ahead` is the exact solution of (1) with ``v_y = 0`` at a constant command;
* the law given the measured pose and ``latency`` is the law without it given that pose
  carried ahead (the whole sample: command, state, internals); what it buys behind a lag is
  measured by bench_robustness.py (docs/control_law.md), not asserted here; config/lag_70ms.yaml
  (k1 12, latency 0.04) sets only those two, and on one run behind 70 ms that limit-cycled
  without it, ends at the goal on about the path of turn-drive-turn;
* the compiled loop and the object loop agree bit for bit with it on (test_closed_loop.py).
"""

import math

import pytest

from ssmr_common.params import ParameterError
from ssmr_control.law import ahead, law_advance, law_compute, law_reset
from ssmr_control.law_types import IDLE, law_consts
from ssmr_control.params import ControllerParams
from ssmr_study.experiment import load_params, simulate

from conftest import ROOT

MINI = str(ROOT / "config" / "minitracker.yaml")


@pytest.mark.parametrize("bad", [-0.01, math.nan, math.inf, 1.5])
def test_bad_latency_is_refused_with_its_name(bad):
    with pytest.raises(ParameterError, match="latency"):
        ControllerParams.from_dict({"latency": bad})


def test_off_by_default():
    assert law_consts(ControllerParams()).lat == 0.0
    ctrl, _ = load_params([MINI])
    assert ctrl.latency == 0.0


@pytest.mark.parametrize("v, w", [(0.3, 0.0), (0.3, 2.0), (-0.2, -4.0), (0.0, 3.0), (0.5, 1e-12)])
def test_ahead_is_the_exact_arc(v, w):
    X, Y, th = 1.0, -2.0, 2.5
    n = 20000
    dt = 0.07 / n
    x, y, t = X, Y, th
    for _ in range(n):  # midpoint rule, fine steps
        tm = t + 0.5 * w * dt
        x += v * dt * math.cos(tm)
        y += v * dt * math.sin(tm)
        t += w * dt
    got = ahead(X, Y, th, v, w, 0.07)
    assert got == pytest.approx((x, y, t), abs=1e-9)


@pytest.mark.parametrize("discretization", ["continuous", "sampled"])
def test_the_law_acts_on_the_pose_carried_ahead_by_the_last_command(discretization):
    # latency L given the measured pose is the law without it given the predicted pose: the
    # whole sample (command, state, internals), from a state with a command in flight.
    ctrl, _ = load_params([MINI], {"ssmr_controller.discretization": discretization})
    told = law_consts(ctrl.replace(latency=0.07))
    plain = law_consts(ctrl)
    s = law_reset(told)
    s, prev = law_compute(told, s, IDLE, 0.6, -0.3, 2.0, 0.02)
    s = law_advance(s, 0.02)
    assert prev.omega != 0.0  # turning toward the goal: the prediction is not the pose
    X, Y, th = 0.59, -0.31, 1.97
    a = law_compute(told, s, prev, X, Y, th, 0.02)
    b = law_compute(plain, s, prev, *ahead(X, Y, th, prev.v_x, prev.omega, 0.07), 0.02)
    assert a == b


def test_off_it_changes_nothing():
    ctrl, _ = load_params([MINI])
    c = law_consts(ctrl)
    s, prev = law_compute(c, law_reset(c), IDLE, 0.6, -0.3, 2.0, 0.02)
    s = law_advance(s, 0.02)
    assert law_compute(c, s, prev, 0.59, -0.31, 1.97, 0.02) == law_compute(
        law_consts(ctrl.replace(latency=0.0)), s, prev, 0.59, -0.31, 1.97, 0.02)


LAG70 = str(ROOT / "config" / "lag_70ms.yaml")
# bench_robustness.py's scenario 0 (seed 19), noise seed 2: 15 cm to go and a half turn.
GOAL = [-0.796212042707392, 4.258693448167037, -1.420816769549856]
START = [-0.7411502368697128, 4.120998760390218, 1.370898406505023]


def _behind_70ms(files):
    ctrl, sim = load_params(files, {"ssmr_sim.cmd_delay": 0.05, "ssmr_sim.odom_delay": 0.02,
                                    "ssmr_sim.seed": 2, "ssmr_sim.initial_pose": START,
                                    "ssmr_controller.goal": GOAL})
    return ctrl, simulate(ctrl, sim, 25.0)


def test_the_lag_overlay_sets_only_k1_and_latency():
    base, _ = load_params([MINI])
    over, _ = load_params([MINI, LAG70])
    assert (over.k1, over.latency) == (12.0, 0.04)
    # k1 d < pi/2 (the z* loop behind a delay d of 70 ms and half a 50 Hz period); not so
    # without the overlay.
    assert over.k1 * 0.08 < math.pi / 2 < base.k1 * 0.08
    changed = {f for f in ControllerParams.__dataclass_fields__
               if getattr(base, f) != getattr(over, f)}
    assert changed == {"k1", "latency"}


def test_behind_70ms_the_overlay_ends_the_limit_cycle():
    # minitracker.yaml alone: the sweeps grow into a cycle at the speed limits behind this lag
    # (2 m of path for a 15 cm move); with the overlay the robot drives about what
    # turn-drive-turn does (0.16 m) and rests at the goal.
    d0 = math.hypot(GOAL[0] - START[0], GOAL[1] - START[1])
    _, alone = _behind_70ms([MINI])
    _, over = _behind_70ms([MINI, LAG70])
    assert alone.metrics["path_length"] > 5.0 * d0
    m = over.metrics
    assert m["path_length"] <= 1.5 * d0 + 0.05, m["path_length"]
    assert m["final_position_error"] <= 0.01 and m["final_heading_error"] <= 0.01, m
