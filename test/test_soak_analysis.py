"""The judging part of bench/soak_realtime.py, on made-up data (no ROS, no run)."""

import math
import sys

import numpy as np
import pytest

from ssmr_control.params import ControllerParams

from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
import soak_realtime as soak  # noqa: E402


def test_tolerances_are_the_paper_bounds_without_a_hold_parameter():
    pos, head, src = soak.goal_tolerances({})
    assert pos == pytest.approx(ControllerParams().position_bound())
    assert head == ControllerParams().epsilon[0]
    assert "position_bound" in src and "epsilon[0]" in src


def test_with_the_goal_hold_a_goal_is_reached_within_1_cm_and_10_mrad():
    pos, head, src = soak.goal_tolerances({"goal_tolerance": [0.005, 0.005],
                                          "reengage_tolerance": [0.03, 0.05]})
    assert (pos, head) == (0.01, 0.01) and "goal_tolerance [0.005, 0.005]" in src


def test_goals_are_judged_on_their_own_window():
    t = np.arange(0.0, 40.0, 0.02)
    # Goal 0 at (1, 0, 0) from t = 0, goal 1 at (0, 0, 1) from t = 20; the robot reaches
    # the first at t = 5 and stays; it never turns to the second's heading.
    x = np.where(t < 5.0, t / 5.0, 1.0)
    x = np.where(t >= 20.0, np.maximum(1.0 - (t - 20.0) / 5.0, 0.0), x)
    truth = np.column_stack([t, x, np.zeros_like(t), np.zeros_like(t)])
    rows = soak.judge_goals([(0.0, 1.0, 0.0, 0.0), (20.0, 0.0, 0.0, 1.0)], truth, 0.05, 0.05,
                            20.0)
    assert rows[0]["reached"] and rows[0]["settle_s"] == pytest.approx(4.76, abs=0.03)
    assert not rows[1]["reached"] and rows[1]["settle_s"] is None
    assert rows[1]["final_heading_error"] == pytest.approx(1.0)
    assert rows[1]["final_position_error"] == pytest.approx(0.0)
    # Out of tolerance once after settling: the settle time moves to the last entry.
    truth[600, 2] = 0.2  # t = 12 s
    rows = soak.judge_goals([(0.0, 1.0, 0.0, 0.0)], truth[:1000], 0.05, 0.05, 20.0)
    assert rows[0]["reached"] and rows[0]["settle_s"] == pytest.approx(12.02)


def test_rss_slope_takes_the_expected_growth_off():
    hours = np.arange(0, 61) / 120.0  # 30 min, a sample every 30 s
    growing = [(h * 3600.0, 70.0 + 4.0 * h) for h in hours]  # 4 MB/h
    m = soak.rss_slopes({"a": growing, "b": growing}, 60.0, 900.0, 2.0, {"b": 3.5})
    assert m["a"]["second_half_slope_mb_per_h"] == pytest.approx(4.0)
    assert not m["a"]["flat"] and m["b"]["flat"]
    assert math.isclose(m["a"]["end_mb"], 72.0)
