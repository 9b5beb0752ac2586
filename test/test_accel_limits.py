"""accel_max: the command the law sends never changes faster than a T (no ROS).

* ``accel_max`` negative or NaN is refused, naming it;
* with the MiniTracker's settings and the simulator's acceleration limits equal to
  ``accel_max``, every sample's command is within ``a T`` of the last (so the simulator's
  limiter, which ramps at the plant rate, never cuts it), the hold ramps down too, and runs
  from starts that the unlimited-aware law failed on end within 1 cm and 0.01 rad;
* the compiled loop and the object loop agree bit for bit with the limits on;
* where the limits hold the law's turns below ``omega_max``, the aligning turn is a
  rest-to-rest turn at them (``turn_command``), near a bang-bang turn's time, and the law
  goes in steps (``stepwise``): onto the goal, then a turn in place to its heading;
* back from a 0.2 m push within 5 s under 1/6 and Nav2's 2.5/3.2, told the robot's limits
  and 20 % looser ones;
* off by default (the paper's configs: test_paper_cases.py, test_closed_loop.py).
"""

import math

import numpy as np
import pytest

from ssmr_common.params import ParameterError
from ssmr_control import law
from ssmr_control.law import (
    accel_limit,
    law_compute,
    law_reset,
    stepwise,
    turn_capped,
    turn_command,
)
from ssmr_control.law_types import ALIGNING, APPROACHING, HOLDING, IDLE, TURNING, law_consts
from ssmr_control.params import ControllerParams
from ssmr_study import closed_loop
from ssmr_study.experiment import load_params, simulate

from conftest import ROOT

MINI = str(ROOT / "config" / "minitracker.yaml")


@pytest.mark.parametrize("bad", [[-1.0, 0.0], [0.0, -0.1], [math.nan, 1.0], [1.0, math.inf]])
def test_bad_accel_max_is_refused_with_its_name(bad):
    with pytest.raises(ParameterError, match="accel_max"):
        ControllerParams.from_dict({"accel_max": bad})


def test_off_by_default():
    c = law_consts(ControllerParams())
    assert (c.acc_v, c.acc_w) == (0.0, 0.0)


def _limited(start, a_v, a_w, looser=1.0):
    o = {"ssmr_sim.initial_pose": list(start), "ssmr_sim.linear_max_acceleration": a_v,
         "ssmr_sim.angular_max_acceleration": a_w,
         "ssmr_controller.accel_max": [looser * a_v, looser * a_w]}
    return load_params([MINI], o)


STARTS = [(0.0, 1.0, 0.0), (-0.8, 0.4, 2.6), (0.3, -0.2, 1.5), (0.1, 0.05, -2.5)]


@pytest.mark.parametrize("start", STARTS)
@pytest.mark.parametrize("limits", [(1.0, 6.0), (2.5, 3.2)])
def test_commands_within_a_T_and_the_run_ends_at_the_goal(start, limits):
    ctrl, sim = _limited(start, *limits)
    res = simulate(ctrl, sim, 25.0)
    T = 1.0 / sim.odom_rate
    dv = np.abs(np.diff(np.concatenate([[0.0], res.column("cmd_v_x")])))
    dw = np.abs(np.diff(np.concatenate([[0.0], res.column("cmd_omega")])))
    assert dv.max() <= limits[0] * T * (1 + 1e-9)
    assert dw.max() <= limits[1] * T * (1 + 1e-9)
    m = res.metrics
    assert m["final_position_error"] <= 0.01 and m["final_heading_error"] <= 0.01, m
    assert m["rest_mean_abs_vx"] <= 0.005 and m["rest_mean_abs_omega"] <= 0.01


def test_compiled_and_object_loops_agree_with_limits():
    ctrl, sim = _limited((-0.8, 0.4, 2.6), 1.0, 6.0)
    a = closed_loop.run_law(ctrl, sim, 300)
    b = closed_loop.run_objects(ctrl, sim, 300)
    assert np.array_equal(a, b)


def test_infeasible_step_brakes_at_the_limit_and_freezes_the_plan():
    c = law_consts(ControllerParams(accel_max=(1.0, 6.0)))
    prev = IDLE._replace(v_x=0.3, omega=0.0)
    v, w, f = accel_limit(c, prev, -0.3, 0.0, 0.02)  # a reversal: no share of it fits
    assert v == pytest.approx(0.28) and w == 0.0 and f == 0.0
    v, w, f = accel_limit(c, prev, 3.0, -3.0, 0.02)  # a turn at speed: brake and steer at the limits
    assert v == pytest.approx(0.28) and w == pytest.approx(-0.12)
    assert f == pytest.approx(0.3 / 3.5)  # the least worst share: 0.3 - 3 f = 3 f / 6
    v, w, f = accel_limit(c, prev, 0.31, 0.05, 0.02)  # within a T: unchanged
    assert (v, w, f) == (0.31, 0.05, 1.0)
    v, w, f = accel_limit(c, IDLE, 0.3, 3.0, 0.02)  # from rest: the plan slowed to fit
    assert f == pytest.approx(0.12 / 3.0) and w == pytest.approx(0.12)
    assert v == pytest.approx(0.3 * 0.04)


def test_first_sample_with_unknown_period_holds_the_last_command():
    c = law_consts(ControllerParams(accel_max=(1.0, 6.0)))
    _, cmd = law_compute(c, law_reset(c), IDLE, 0.0, 1.0, 0.0, -1.0)
    assert (cmd.v_x, cmd.omega) == (0.0, 0.0)


def _consts(**over):
    base = {"accel_max": [2.5, 3.2], "omega_max": 3.0}
    return law_consts(ControllerParams(**{**base, **over}))


def test_the_aligning_turn_is_profiled_only_where_the_reversal_cap_binds():
    # minitracker.yaml's own accel_max (8, 45) caps no turn below omega_max: the law turns.
    ctrl, _ = load_params([MINI])
    assert not turn_capped(law_consts(ctrl))
    assert turn_capped(_consts())
    assert not turn_capped(_consts(accel_max=[2.5, 0.0]))


@pytest.mark.parametrize("err", [0.2, 1.5, -3.0])
def test_turn_command_is_a_rest_to_rest_turn_within_the_limits(err):
    c, T = _consts(), 0.02
    prev, left, omegas = IDLE, err, []
    for _ in range(2000):
        v, w = turn_command(c, prev, left, T)
        assert abs(w - prev.omega) <= c.acc_w * T * (1 + 1e-12) and abs(w) <= c.omega_max
        assert v == 0.0 and w * err >= 0.0  # never turns back
        left -= w * T  # a rotation that follows its command
        omegas.append(w)
        prev = prev._replace(v_x=v, omega=w)
        if abs(left) < 1e-3 and abs(w) < c.acc_w * T:
            break
    assert abs(left) < 1e-3 and abs(omegas[-1]) < c.acc_w * T  # there, and at rest
    # Within the time of a bang-bang turn at the turn's share of the limit (it speeds up at
    # the whole limit), not the |err| / (a_omega _REVERSAL) of the law held to the reversal
    # cap.
    a = law._TURN_SHARE * c.acc_w
    bang = 2.0 * math.sqrt(abs(err) / a) + c.omega_max / c.acc_w
    assert len(omegas) * T <= 1.2 * bang
    if abs(err) > 1.0:
        assert len(omegas) * T < 0.6 * abs(err) / (c.acc_w * law._REVERSAL)


def test_the_law_goes_in_steps_only_where_turns_are_capped_and_it_holds():
    ctrl, _ = load_params([MINI])
    assert not stepwise(law_consts(ctrl))  # minitracker.yaml's own accel_max: the law's sweeps
    steps = {"initial_rotation_tolerance": 0.12, "goal_tolerance": [0.005, 0.005],
             "reengage_tolerance": [0.048, 0.05]}
    assert stepwise(_consts(**steps))
    assert not stepwise(_consts(**{**steps, "goal_tolerance": [0.0, 0.0],
                                   "reengage_tolerance": [0.0, 0.0]}))  # no hold
    assert not stepwise(_consts(**{**steps, "initial_rotation_tolerance": 0.0}))
    assert not stepwise(_consts(**{**steps, "accel_max": [2.5, 0.0]}))


def test_under_nav2s_limits_the_law_goes_in_steps_at_them():
    # From (0, 1, 0) the goal at the origin lies 90 degrees off: a quarter turn first, the
    # drive onto the goal, then a quarter turn in place to its heading.
    ctrl, sim = _limited((0.0, 1.0, 0.0), 2.5, 3.2)
    res = simulate(ctrl, sim, 25.0)
    t, mode = res.column("t"), res.column("mode")
    X, Y = res.column("X"), res.column("Y")
    first = [int(np.argmax(mode == m)) for m in (ALIGNING, APPROACHING, TURNING, HOLDING)]
    assert mode[0] == ALIGNING and first == sorted(first) and all(mode[first] == (2, 3, 5, 1))
    aligning = t[mode == ALIGNING]
    # Speeding up at 3.2 rad/s^2 and braking at half of it, a quarter turn is within the
    # 0.06 rad where the approach takes over after 1.44 s (1.46 measured); held to
    # 3.2 x 0.15 = 0.48 rad/s, the law's turn took 3.26 s.
    assert aligning[-1] - aligning[0] <= 1.6
    # The last turn starts on the goal (goal_tolerance 5 mm, on the pose the law was given)
    # and ends within 1.72 s, the time of a quarter turn at the same profile, plus the
    # 1 cm / 0.01 rad settling; a turn in place leaves the robot where it is.
    turning = np.nonzero(mode == TURNING)[0]
    assert np.hypot(X[turning[0]], Y[turning[0]]) <= 0.0075
    assert t[turning[-1]] - t[turning[0]] <= 2.0
    assert np.ptp(X[turning]) <= 0.002 and np.ptp(Y[turning]) <= 0.002
    m = res.metrics
    assert m["final_position_error"] <= 0.01 and m["final_heading_error"] <= 0.01, m
    assert m["settle_time"] <= 7.0, m  # 1.44 s turn, 1 m at v_max 0.3 m/s, 1.7 s turn: 6.6 s


@pytest.mark.parametrize("limits", [(1.0, 6.0), (2.5, 3.2)])
@pytest.mark.parametrize("told", [1.0, 1.2])
def test_back_from_a_push_within_5_s(limits, told):
    """A 0.2 m sideways push of the robot at rest on its goal, under 1 m/s^2 and 6 rad/s^2
    and under Nav2's 2.5 m/s^2 and 3.2 rad/s^2: back within 1 cm and 0.01 rad within 5 s,
    and there to the end (in steps: a quarter turn, 0.2 m, a quarter turn: 3.2-4.0 s; before
    them the last turn was the law's, held to 0.48 rad/s under 2.5/3.2: 6.2-7.4 s in
    bench_robustness.py's push runs)."""
    ctrl, sim = _limited((0.0, 0.0, 0.0), *limits, told)
    assert ctrl.goal == (0.0, 0.0, 0.0)
    push_at = 2.0
    res = simulate(ctrl, sim, push_at + 8.0, pushes=((push_at, 0.0, 0.2),))
    t = res.column("t")
    err = np.hypot(res.column("X"), res.column("Y"))
    head = np.abs(np.remainder(res.column("theta") + math.pi, 2 * math.pi) - math.pi)
    assert err[t > push_at + 0.1].max() > 0.15  # pushed
    out = np.nonzero((err > 0.01) | (head > 0.01))[0]
    assert t[out[-1] + 1] - push_at <= 5.0
