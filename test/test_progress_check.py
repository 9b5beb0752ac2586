"""The progress check: no progress for progress_timeout -> mode 'failed', zero command (no ROS).

* in the core: a pose that never changes fails after progress_timeout (moving, or the error
  shrinking, is progress), commands zero, and
  a push out of the re-engage band starts it again;
* in the offline loop (config/minitracker.yaml): with ``mass: 1.6`` the robot cannot move
  and every run reports ``failed``; in nominal runs it never fires;
* ``progress_timeout`` shorter than two odometry periods is refused, naming it.
"""

import math

import numpy as np
import pytest

from ssmr_common.params import ParameterError
from ssmr_control.law import law_advance, law_compute, law_reset
from ssmr_control.law_types import FAILED, IDLE, MODE_NAMES, law_consts
from ssmr_control.params import ControllerParams, check_progress_timeout
from ssmr_study.experiment import COLUMNS, load_params, simulate

from conftest import ROOT

MINI = str(ROOT / "config" / "minitracker.yaml")


def test_failed_is_a_mode_name():
    assert MODE_NAMES[FAILED] == "failed"


def test_a_robot_that_does_not_move_fails_after_the_timeout_and_a_push_restarts_it():
    ctrl, _ = load_params([MINI])
    c = law_consts(ctrl.replace(progress_timeout=1.0))
    s, cmd, T = law_reset(c), IDLE, 0.02
    pose = (0.3, 0.4, 1.0)
    modes = []
    for _ in range(100):  # 2 s at the same pose
        s, cmd = law_compute(c, s, cmd, *pose, T)
        modes.append(s.mode)
        s = law_advance(s, T)
    first = modes.index(FAILED)
    assert 1.0 / T - 1 <= first <= 1.0 / T + 1
    assert all(m == FAILED for m in modes[first:])
    assert (cmd.v_x, cmd.omega) == (0.0, 0.0)
    s, cmd = law_compute(c, s, cmd, 0.3, 0.43, 1.0, T)  # within the band: still failed
    assert s.mode == FAILED
    s, cmd = law_compute(c, s, cmd, 0.3, 0.5, 1.0, T)  # pushed 0.1 m: it starts again
    assert s.mode != FAILED and (cmd.v_x, cmd.omega) != (0.0, 0.0)


# bench_robustness.py's stuck row, scenario 14 (seed 19), noise seeds 0 and 2: the 1.6 kg
# robot 5 cm from the goal and facing away from its heading drives, but cannot turn.
GOAL_14 = [-0.020833474906525318, 0.1731921046190532, -0.10918413917722614]
START_14 = [-0.07109606095394075, 0.1795250012218532, 3.080757369076702]


@pytest.mark.parametrize("seed", [0, 2])
def test_a_robot_that_drives_but_cannot_turn_fails_once_moving_stops_counting(seed):
    """It shuttles about the goal, moving by more than progress_distance again and again
    with the heading error unchanged: moving counts as progress for MOVING_ALLOWANCE
    timeouts at most (before that rule the check never fired here in 25 s)."""
    from ssmr_control.law import MOVING_ALLOWANCE

    ctrl, sim = load_params([MINI], {"ssmr_sim.initial_pose": START_14, "ssmr_sim.seed": seed,
                                     "ssmr_sim.mass": 1.6, "ssmr_controller.goal": GOAL_14})
    res = simulate(ctrl, sim, 25.0)
    m = res.metrics
    assert m["failed"]
    assert m["failed_at"] >= MOVING_ALLOWANCE * ctrl.progress_timeout
    assert m["path_length"] > 10 * ctrl.progress_distance  # it moved: the pose alone is not stuck
    assert m["final_heading_error"] > 3.0  # and never turned
    mode = res.data[:, COLUMNS.index("mode")]
    assert mode[-1] == FAILED
    assert res.column("cmd_v_x")[-1] == 0.0 and res.column("cmd_omega")[-1] == 0.0


STARTS = [(0.0, 1.0, 0.0), (-0.8, 0.4, 2.6), (0.3, -0.2, 1.5), (1.2, -0.9, -2.0)]


# From (-0.8, 0.4, 2.6) the 1.6 kg robot does move (it turns, then creeps): no failure there.
@pytest.mark.parametrize("start", [s for s in STARTS if s != (-0.8, 0.4, 2.6)])
def test_too_heavy_to_move_fails_and_stops(start):
    ctrl, sim = load_params([MINI], {"ssmr_sim.initial_pose": list(start),
                                     "ssmr_sim.mass": 1.6})
    res = simulate(ctrl, sim, 10.0)
    assert res.metrics["failed"]
    assert res.metrics["failed_at"] >= ctrl.progress_timeout  # it may turn a little first
    mode = res.data[:, COLUMNS.index("mode")]
    assert mode[-1] == FAILED
    assert res.column("cmd_v_x")[-1] == 0.0 and res.column("cmd_omega")[-1] == 0.0


@pytest.mark.parametrize("start", STARTS)
def test_never_fires_in_nominal_runs(start):
    ctrl, sim = load_params([MINI], {"ssmr_sim.initial_pose": list(start)})
    res = simulate(ctrl, sim, 20.0)
    assert not res.metrics["failed"] and res.metrics["failed_at"] is None
    assert res.metrics["final_position_error"] <= 0.01


def test_timeout_shorter_than_two_odometry_periods_is_refused():
    ctrl, sim = load_params([MINI], {"ssmr_controller.progress_timeout": 0.03})
    with pytest.raises(ParameterError, match="progress_timeout"):
        simulate(ctrl, sim, 1.0)  # 50 Hz odometry: at least 0.04 s
    check_progress_timeout(0.04, 0.02)
    check_progress_timeout(0.0, 0.02)  # off
    with pytest.raises(ParameterError, match="progress_timeout"):
        ControllerParams.from_dict({"progress_timeout": -1.0})
    with pytest.raises(ParameterError, match="progress_distance"):
        ControllerParams.from_dict({"progress_distance": math.nan})


def test_off_by_default():
    c = law_consts(ControllerParams())
    assert c.prog_t == 0.0
    assert np.isfinite(c.prog_d)


def test_the_diagnostics_reason_names_both_ways_to_fail():
    """The text the node puts in /diagnostics names the settings of both failures: no
    shrink within progress_timeout, and moving without a new best for MOVING_ALLOWANCE
    timeouts (the case of a robot that drives but cannot turn)."""
    from ssmr_control.law import MOVING_ALLOWANCE
    from ssmr_control.stabilizer import PROGRESS_FAILED

    p = ControllerParams(progress_timeout=2.5, progress_distance=0.03)
    text = PROGRESS_FAILED.format(p)
    assert "progress_distance = 0.03 m" in text and "progress_timeout = 2.5 s" in text
    assert f"within {MOVING_ALLOWANCE:g} progress_timeouts" in text
