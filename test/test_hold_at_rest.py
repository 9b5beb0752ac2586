"""The hold judged again on the mean pose at rest, and the last turn in place (no ROS).

The hold is entered on one sample inside ``goal_tolerance``; with noisy or late odometry that
sample may be the lucky one of a robot that rests outside it. Once the command is zero the
law averages the poses, and a mean heading more than ``REST_MARGIN`` tolerances off turns in
place again; a mean position more than ``REST_MARGIN_XY`` off runs the law again:

* in the core: a mean heading 12 mrad off turns (toward the goal's heading) and holds
  again; a mean 2 mrad off holds at exactly zero however far single samples stray; a mean
  position 12 mm off leaves the hold for the law;
* in the offline loop (config/minitracker.yaml): two runs of bench_robustness.py that used
  to end outside 1 cm / 0.01 rad on the ground truth (odometry noise x3, and a 50 + 20 ms lag)
  end inside it, at rest.

With the hold judged at rest, a goal whose heading is far (more than pi/2) off the approach's
is reached as turn-drive-turn does: onto the goal, then a turn in place (TURNING), the
millimetres the turn leaves taken by the hold rather than by a sweep of the law:

* ``law.turns_last`` picks those approaches (and only with the hold and the initial rotation
  on: never in the paper's configs);
* from 15 cm off with the goal's heading 2.8 rad away the path is that of the straight line
  (it was 0.26 m, a sweep round the goal), and it ends within the tolerances at rest.
"""

import math

import numpy as np
import pytest

from ssmr_control.law import (
    REST_MARGIN,
    REST_MARGIN_XY,
    law_advance,
    law_compute,
    law_reset,
    turns_last,
)
from ssmr_control.law_types import HOLDING, IDLE, MODE_NAMES, TURNING, law_consts
from ssmr_study.experiment import COLUMNS, load_params, simulate

from conftest import ROOT

MINI = str(ROOT / "config" / "minitracker.yaml")
GOAL = (1.0, 2.0, 0.5)
T = 0.02  # s: minitracker.yaml's 50 Hz odometry


def _consts():
    ctrl, _ = load_params([MINI], {"ssmr_controller.goal": list(GOAL)})
    return law_consts(ctrl)


def _run(c, poses):
    """Mode and command at each of ``poses``, from a reset."""
    s, cmd, out = law_reset(c), IDLE, []
    for p in poses:
        s, cmd = law_compute(c, s, cmd, *p, T)
        out.append((s.mode, cmd.v_x, cmd.omega))
        s = law_advance(s, T)
    return out


def _resting(dx, dy, dth, sigma_xy, sigma_th, n, seed=0):
    """``n`` noisy samples of a robot at rest at the goal + ``(dx, dy, dth)``, after one
    sample inside ``goal_tolerance`` (the one that enters the hold)."""
    rng = np.random.default_rng(seed)
    first = (GOAL[0] + 0.001, GOAL[1], GOAL[2] + 0.003)
    rest = [(GOAL[0] + dx + sigma_xy * rng.standard_normal(),
             GOAL[1] + dy + sigma_xy * rng.standard_normal(),
             GOAL[2] + dth + sigma_th * rng.standard_normal()) for _ in range(n)]
    return [first, *rest]


def test_the_margins_are_between_the_tolerance_and_the_reengage_band():
    c = _consts()
    assert c.tol_yaw < REST_MARGIN * c.tol_yaw < c.re_yaw
    assert c.tol_xy < REST_MARGIN_XY * c.tol_xy < c.re_xy


def test_a_mean_heading_off_at_rest_turns_in_place_toward_the_goal_heading():
    c = _consts()
    out = _run(c, _resting(0.0, 0.0, 0.012, 0.001, 0.006, 50))
    modes = [m for m, _, _ in out]
    assert modes[0] == HOLDING
    turn = modes.index(TURNING)  # the mean at rest is judged after a settle and a window
    assert all(m == HOLDING for m in modes[:turn])
    assert all((v, w) == (0.0, 0.0) for _, v, w in out[:turn])
    assert 10 <= turn <= 40
    _, v, w = out[turn]
    assert v == 0.0 and w < 0.0  # heading 12 mrad too far ccw: a clockwise turn


def test_a_mean_heading_inside_holds_at_exactly_zero_however_single_samples_stray():
    c = _consts()
    poses = _resting(0.0, 0.0, 0.002, 0.003, 0.006, 250)  # 5 s, noise x3
    outside = sum(abs(p[2] - GOAL[2]) > c.tol_yaw for p in poses)
    assert outside > 50  # many single samples are outside goal_tolerance
    out = _run(c, poses)
    assert all(m == HOLDING and (v, w) == (0.0, 0.0) for m, v, w in out)


def test_a_mean_position_off_at_rest_leaves_the_hold_for_the_law():
    c = _consts()
    out = _run(c, _resting(0.012, 0.0, 0.0, 0.001, 0.002, 50))
    modes = [m for m, _, _ in out]
    left = next(i for i, m in enumerate(modes) if m != HOLDING)
    assert modes[left] != TURNING
    assert any((v, w) != (0.0, 0.0) for _, v, w in out[left:])


# bench_robustness.py's scenarios 21 and 20 (seed 19): goal, start.
GOAL_21 = [-3.0516357505945746, -4.004080058799424, -1.764997557272195]
START_21 = [-2.609259854642763, -5.148020487056895, -0.15597651094990095]
GOAL_20 = [3.033312868281559, -1.1730489818089698, 1.9489767452114979]
START_20 = [1.7371161636032972, 0.13767368072526098, -1.342375241127177]


def _noise_x3():
    _, sim = load_params([MINI])
    return {f"ssmr_sim.odom_noise_{n}": 3.0 * getattr(sim, f"odom_noise_{n}")
            for n in ("position", "heading", "linear", "angular")}


@pytest.mark.parametrize(("goal", "start", "over"), [
    # noise x3, noise seed 1: the hold was entered 12.8 mrad off
    (GOAL_21, START_21, {**_noise_x3(), "ssmr_sim.seed": 1}),
    # 50 ms command + 20 ms odometry delay, seed 3: the robot coasted to 15 mm off
    (GOAL_20, START_20, {"ssmr_sim.cmd_delay": 0.05, "ssmr_sim.odom_delay": 0.02,
                         "ssmr_sim.seed": 3}),
], ids=["noise x3", "lag 50+20 ms"])
def test_runs_that_held_outside_the_tolerance_end_inside_it(goal, start, over):
    ctrl, sim = load_params([MINI], {**over, "ssmr_sim.initial_pose": start,
                                     "ssmr_controller.goal": goal})
    res = simulate(ctrl, sim, 25.0)
    t = res.column("t")
    err_xy = np.hypot(res.column("X") - goal[0], res.column("Y") - goal[1])
    err_th = np.abs(np.remainder(res.column("theta") - goal[2] + math.pi, 2 * math.pi)
                    - math.pi)
    last = t >= t[-1] - 5.0
    assert err_xy[-1] <= 0.01 and err_th[-1] <= 0.01  # on the ground truth
    assert np.all(res.column("cmd_v_x")[last] == 0.0)
    assert np.all(res.column("cmd_omega")[last] == 0.0)
    mode = res.data[:, COLUMNS.index("mode")]
    assert mode[-1] == HOLDING, MODE_NAMES[int(mode[-1])]
    held = np.nonzero(mode == HOLDING)[0]
    assert np.any(mode[held[0]:] != HOLDING)  # the first hold was left again


def test_the_parameter_description_names_the_margins():
    from ssmr_control.params import CONTROLLER_SPEC

    text = next(p for p in CONTROLLER_SPEC if p.name == "goal_tolerance").description
    assert f"{REST_MARGIN:g}x the yaw" in text and f"{REST_MARGIN_XY:g}x the xy" in text


def test_turns_last_only_for_a_goal_heading_far_off_and_only_with_the_hold():
    c = _consts()
    assert turns_last(c, GOAL[2] + 2.0) and turns_last(c, GOAL[2] - 2.0)
    assert not turns_last(c, GOAL[2] + 1.0) and not turns_last(c, GOAL[2])
    for paper in ("paper_gamma8.yaml", "paper_gamma40.yaml"):
        ctrl, _ = load_params([str(ROOT / "config" / paper)])
        assert not turns_last(law_consts(ctrl), ctrl.goal[2] + 3.0)


# bench_robustness.py's scenario 0 (seed 19): 15 cm off, the goal's heading 2.79 rad away.
GOAL_0 = [-0.796212042707392, 4.258693448167037, -1.420816769549856]
START_0 = [-0.7411502368697128, 4.120998760390218, 1.370898406505023]


def test_a_goal_heading_far_off_is_a_drive_and_a_last_turn_in_place():
    ctrl, sim = load_params([MINI], {"ssmr_sim.initial_pose": START_0,
                                     "ssmr_controller.goal": GOAL_0})
    res = simulate(ctrl, sim, 10.0)
    m = res.metrics
    start_distance = math.hypot(GOAL_0[0] - START_0[0], GOAL_0[1] - START_0[1])
    assert m["path_length"] <= start_distance + 0.01
    assert m["final_position_error"] <= 0.01 and m["final_heading_error"] <= 0.01
    mode = res.data[:, COLUMNS.index("mode")]
    assert TURNING in mode and mode[-1] == HOLDING
    assert res.column("cmd_v_x")[-1] == 0.0 and res.column("cmd_omega")[-1] == 0.0
