"""The compiled closed loop and the stabilizer's extensions (no ROS).

* ``closed_loop.run_law`` (the law's and the simulator's functions in one loop, compiled by
  numba when present) gives the rows of the object loop ``closed_loop.run`` bit for bit,
  for the paper's law, the sampled law with every extension, every driver condition and a
  push;
* the paper's configs switch every extension off;
* with ``config/minitracker.yaml`` the stabilizer turns, approaches, takes the goal's heading,
  then holds: within 1 cm and 0.01 rad, commanding exactly zero; pushed 0.2 m sideways it
  restarts and is back within 5 s.
"""

import math

import numpy as np
import pytest

from ssmr_common import jit
from ssmr_control.law import law_advance, law_compute, law_reset
from ssmr_control.law_types import (
    ALIGNING,
    APPROACHING,
    HOLDING,
    IDLE,
    TRACKING,
    TURNING,
    law_consts,
)
from ssmr_control.stabilizer import Stabilizer
from ssmr_study import closed_loop
from ssmr_study.experiment import load_params

from conftest import ROOT

CFG = ROOT / "config"
MINI = str(CFG / "minitracker.yaml")


def _both(ctrl, sim, n, rate=None, pushes=()):
    a = closed_loop.run_law(ctrl, sim, n, rate, pushes)
    b = closed_loop.run_objects(ctrl, sim, n, rate, pushes)
    return a, b


CASES = {
    "paper gamma 8, 2 kHz": (["paper_gamma8.yaml"], {}, 1.0, 2000.0, ()),
    "paper gamma 40, 2 kHz": (["paper_gamma40.yaml"], {}, 0.5, 2000.0, ()),
    "paper gamma 8, 50 Hz sampled": (["paper_gamma8.yaml"],
                                     {"ssmr_controller.discretization": "sampled"}, 3.0, 50.0,
                                     ()),
    "minitracker S1": (["minitracker.yaml"], {}, 8.0, None, ()),
    "minitracker, push": (["minitracker.yaml"], {"ssmr_sim.initial_pose": [0.0, 0.0, 0.0]},
                          4.0, None, ((1.0, 0.0, 0.2),)),
    "encoders, odometry delay, acceleration limits": (
        ["minitracker.yaml"], {"ssmr_sim.odometry_source": "encoders",
                               "ssmr_sim.odom_delay": 0.03,
                               "ssmr_sim.linear_max_acceleration": 1.0,
                               "ssmr_sim.angular_max_acceleration": 20.0}, 4.0, None, ()),
    "minitracker, lag, latency": (
        ["minitracker.yaml"], {"ssmr_sim.cmd_delay": 0.05, "ssmr_sim.odom_delay": 0.02,
                               "ssmr_controller.latency": 0.07}, 6.0, None, ()),
    "kinematic Moreau, 100 Hz, continuous law with a dead band": (
        ["paper_gamma8.yaml"], {"ssmr_sim.coulomb_step": "moreau",
                                "ssmr_controller.z3_deadband": 0.01}, 1.0, 100.0, ()),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_compiled_loop_equals_the_object_loop_bit_for_bit(name):
    files, overrides, duration, rate, pushes = CASES[name]
    ctrl, sim = load_params([str(CFG / f) for f in files], overrides)
    n = int(round(duration * (rate or sim.odom_rate)))
    a, b = _both(ctrl, sim, n, rate, pushes)
    assert a.shape == b.shape == (n + 1, len(closed_loop.COLUMNS))
    # As integers: -0.0 and 0.0 differ, NaN equals itself.
    assert np.array_equal(a.view(np.int64), b.view(np.int64))


def test_the_fast_loop_is_compiled_when_numba_is_there():
    if not jit.enabled():
        pytest.skip(f"the compiled path is off: {jit.describe()}")
    ctrl, sim = load_params([MINI])
    closed_loop.run_law(ctrl, sim, 10)
    assert jit.is_compiled(closed_loop._compiled["run_law"])


@pytest.mark.parametrize("name", ["paper_gamma8.yaml", "paper_gamma40.yaml"])
def test_the_paper_configs_switch_every_extension_off(name):
    ctrl, _ = load_params([str(CFG / name)])
    assert not ctrl.psi0_from_error and not ctrl.holds
    assert ctrl.z3_deadband == 0.0 and ctrl.initial_rotation_tolerance == 0.0
    assert ctrl.accel_max == (0.0, 0.0) and ctrl.latency == 0.0
    c = law_consts(ctrl)
    s = law_reset(c)
    assert not s.fresh and (s.xi1, s.xi2) == ctrl.xi0 and (s.g10, s.g20) == ctrl.psi0


def test_the_fitted_oscillator_starts_on_the_pose():
    ctrl, _ = load_params([MINI], {"ssmr_controller.initial_rotation_tolerance": 0.0})
    c = law_consts(ctrl)
    _, cmd = law_compute(c, law_reset(c), IDLE, 0.4, -0.2, 0.3, 0.02)
    assert abs(cmd.z1) < 1e-12 and abs(cmd.z2) < 1e-12  # z*(0) = 0: no start transient
    assert math.hypot(cmd.xi1, cmd.xi2) == pytest.approx(1.0, abs=1e-12)


def _modes(ctrl, sim, duration, pushes=()):
    stab = Stabilizer(ctrl)
    from ssmr_sim.driver import RobotDriver, make_plant

    drv = RobotDriver(make_plant(sim), sim)
    modes = []
    compute = stab.compute

    def spy(*args):
        out = compute(*args)
        modes.append(out.mode)
        return out

    stab.compute = spy
    rows = np.array(closed_loop.run(stab, drv, int(round(duration * sim.odom_rate)), pushes))
    return rows, np.array(modes)


def _errors(rows, goal):
    c = closed_loop.COLUMNS
    pos = np.hypot(rows[:, c.index("X")] - goal[0], rows[:, c.index("Y")] - goal[1])
    yaw = np.abs(np.remainder(rows[:, c.index("theta")] - goal[2] + np.pi, 2 * np.pi) - np.pi)
    return pos, yaw


def _scenario(goal, start, **overrides):
    """A 25 s minitracker run from ``start`` to ``goal``: (rows, modes, path length)."""
    ctrl, sim = load_params([MINI], {**overrides, "ssmr_controller.goal": goal,
                                     "ssmr_sim.initial_pose": start})
    rows, modes = _modes(ctrl, sim, 25.0)
    c = closed_loop.COLUMNS
    path = np.hypot(np.diff(rows[:, c.index("X")]), np.diff(rows[:, c.index("Y")])).sum()
    pos, yaw = _errors(rows, ctrl.goal)
    assert pos[-1] <= 0.01 and yaw[-1] <= 0.01 and modes[-1] == HOLDING  # ends at the goal
    return rows, modes, path


def test_minitracker_turns_approaches_turns_and_holds_at_rest():
    ctrl, sim = load_params([MINI])
    rows, modes = _modes(ctrl, sim, 12.0)
    # The legs in order: the first occurrence of each mode. The goal's heading is a quarter
    # turn off the approach's, the bound of law.turns_last: the last leg is the law's
    # (TRACKING) or a turn in place (TURNING), as the noise of the first pose has it.
    last = TURNING if np.any(modes == TURNING) else TRACKING
    first = [int(np.argmax(modes == m)) for m in (ALIGNING, APPROACHING, last, HOLDING)]
    assert all(np.any(modes == m) for m in (ALIGNING, APPROACHING, last, HOLDING))
    assert first == sorted(first)
    held = modes == HOLDING
    assert held[-1]
    c = closed_loop.COLUMNS
    assert np.all(rows[held, c.index("cmd_v_x")] == 0.0)
    assert np.all(rows[held, c.index("cmd_omega")] == 0.0)
    pos, yaw = _errors(rows, ctrl.goal)
    assert pos[-1] <= 0.01 and yaw[-1] <= 0.01


def test_facing_the_goal_with_its_heading_far_off_it_drives_there_then_turns():
    # bench_robustness.py's scenario 2: the goal straight behind (no initial turn), its
    # heading 1.7 rad from the robot's; in one sweep the law drove 2.13 m for a 1.25 m move.
    goal = [-0.9030739758453166, 1.1324522582790744, 1.3421704739884612]
    start = [0.23915823555377314, 0.6207017003695883, -0.36506508328324516]
    _, modes, path = _scenario(goal, start)
    assert modes[0] == APPROACHING and not np.any(modes == ALIGNING)
    first = [int(np.argmax(modes == m)) for m in (APPROACHING, TRACKING, HOLDING)]
    assert first == sorted(first)
    d0 = math.hypot(goal[0] - start[0], goal[1] - start[1])
    assert path <= 1.1 * d0, (path, d0)


def test_a_leg_gone_astray_restarts():
    # bench_robustness.py's nominal scenario 17, noise seed 0, before the last turn in place:
    # the last leg (from 4.5 cm, the heading 1.6 rad off) drifted to 0.57 m from the goal and
    # drove 6.4 m in 25 s. A leg whose robot is farther from its goal than twice the reach
    # fitted at its start starts again from there (the law alone, no plant).
    ctrl, _ = load_params([MINI])
    c = law_consts(ctrl)
    s, cmd, T = law_reset(c), IDLE, 0.02
    for _ in range(5):  # 8 mm from the goal, 0.3 rad off its heading: the law's last leg
        s, cmd = law_compute(c, s, cmd, 0.008, 0.0, 0.3, T)
        s = law_advance(s, T)
    assert s.mode == TRACKING
    s, cmd = law_compute(c, s, cmd, 0.5, 0.3, 0.3, T)  # thrown 0.58 m off
    assert s.mode == ALIGNING  # started again: a turn to face the goal


def test_an_approach_that_passed_the_goal_restarts_and_ends_at_it():
    # bench_robustness.py's noise x3 scenario 25, noise seed 0: the turn in place overshot,
    # the approach began 0.13 rad off the goal's bearing and swept back and forth past the
    # goal for the whole run (7.3 m of path, 1.1 m off at the end); driving away from a goal
    # it passed, it now starts again from there.
    goal = [-3.9085960072799764, -3.0180469579558364, -1.9575455715426415]
    start = [-2.9053030057773093, -2.9652968375062243, 1.1363323300008776]
    noise = {"ssmr_sim.odom_noise_position": 0.003, "ssmr_sim.odom_noise_heading": 0.006,
             "ssmr_sim.odom_noise_linear": 0.015, "ssmr_sim.odom_noise_angular": 0.06}
    _, modes, path = _scenario(goal, start, **noise, **{"ssmr_sim.seed": 0})
    approach = np.nonzero(modes == APPROACHING)[0]
    assert np.any(modes[approach[0]:] == ALIGNING)  # the approach restarted
    assert path < 2.0, path


def test_pushed_out_of_the_hold_it_comes_back_within_5_s():
    ctrl, sim = load_params([MINI], {"ssmr_sim.initial_pose": [0.3, 0.0, 0.0]})
    rows, modes = _modes(ctrl, sim, 16.0, pushes=((8.0, 0.0, 0.2),))
    t = rows[:, 0]
    assert modes[t < 8.0][-1] == HOLDING  # at rest before the push
    after = t >= 8.0
    assert np.any(modes[after] != HOLDING)  # it re-engaged
    pos, yaw = _errors(rows, ctrl.goal)
    assert pos[np.searchsorted(t, 8.0 + 1e-9)] > 0.15  # the push moved it
    back = (pos <= 0.01) & (yaw <= 0.01)
    out = np.nonzero(~back & after)[0]
    assert out.size and t[out[-1]] <= 13.0  # within the tolerances 5 s after the push
    assert modes[-1] == HOLDING
