"""latency: the law acts on the pose its command will meet (a Smith predictor; no ROS).

* ``latency`` negative, NaN or above 1 s is refused, naming it; off by default, and the paper's
  configs leave it off (test_closed_loop.py);
* :func:`ahead` is the exact solution of (1) with ``v_y = 0`` at a constant command;
* behind 50 ms of command delay and 20 ms of odometry delay (bench_robustness.py's ``lag``
  condition), runs that circle the goal for the whole run with the latency unset end within
  1 cm and 0.01 rad, at rest, with ``latency: 0.07``;
* the compiled loop and the object loop agree bit for bit with it on (test_closed_loop.py).
"""

import math

import pytest

from ssmr_common.params import ParameterError
from ssmr_control.law import ahead
from ssmr_control.law_types import law_consts
from ssmr_control.params import ControllerParams
from ssmr_study.experiment import load_params, simulate

from conftest import ROOT

MINI = str(ROOT / "config" / "minitracker.yaml")
LAG = {"ssmr_sim.cmd_delay": 0.05, "ssmr_sim.odom_delay": 0.02}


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


# (scenario, noise seed) of bench_robustness.py --seed 19 whose runs with the lag and the
# latency unset never come to rest at the goal: (goal, start).
CIRCLING = [
    ([2.1196811215872193, -3.163652658124124, 2.3532767413307623],
     [1.6109211579162288, -3.2868301865022826, -1.9825969609321692], 3),
    ([3.3177715956770655, 0.8851664999261475, 1.5008925733836236],
     [4.405497236996165, 0.5055574330165085, -1.210113254713759], 0),
    ([-2.4146967398764243, 1.2582993539013385, -1.2797806482854848],
     [-1.8157226203812646, 0.8731218484119398, -2.108413275532821], 0),
]


@pytest.mark.parametrize("goal, start, seed", CIRCLING)
def test_behind_lag_the_latency_brings_it_to_rest_at_the_goal(goal, start, seed):
    o = {**LAG, "ssmr_sim.initial_pose": start, "ssmr_sim.seed": seed,
         "ssmr_controller.goal": goal}
    unset = simulate(*load_params([MINI], o), 25.0).metrics
    told = simulate(*load_params([MINI], {**o, "ssmr_controller.latency": 0.07}), 25.0).metrics
    assert unset["final_position_error"] > 0.05 or unset["final_heading_error"] > 0.05, unset
    assert unset["rest_mean_abs_vx"] > 0.05, unset
    assert told["final_position_error"] <= 0.01 and told["final_heading_error"] <= 0.01, told
    assert told["rest_mean_abs_vx"] <= 0.005 and told["rest_mean_abs_omega"] <= 0.01, told
