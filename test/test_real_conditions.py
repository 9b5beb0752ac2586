"""The sampled-data law under a real driver's conditions (config/minitracker.yaml's robot).

The controller here is the law with the paper's settings and none of the extensions (what
minitracker.yaml set before them: ``PAPER_SETTINGS``), so that what the z3 cap does is seen
alone; the extensions and the shipped settings are measured by ``bench/bench_peers.py``
and tested in test_closed_loop.py.

Conditions: the dynamic plant (5)-(7) behind the PI wheel velocity loop, 50 Hz odometry
(the controller runs on each message), a 20 ms command delay, small Gaussian odometry noise
(1 mm on X, Y; 2 mrad on theta), and the MiniTracker's limits v_max = 0.3 m/s,
omega_max = 3 rad/s. Start (0, 1, 0), goal at the origin, 20 s. The ultimate bounds
(45)-(46), |theta~| <= eps1 = 0.05 rad and ControllerParams.position_bound() = 0.0716 m,
are judged on the ground truth over the last 5 s, unrelaxed.

What is relaxed, and why: the paper's 10 s. At v_max = 0.3 m/s (a real MiniTracker, where
the paper's run commands 13 m/s) the robot needs about 11.5 s to settle; we allow 15 s.

Measured (``.venv/bin/python test/test_real_conditions.py --seeds 16``; 20 s runs):

* the sampled-data law with ``z3_bandwidth: 10`` (the config): all 16 seeds settle, heading
  after 9.8-9.9 s, position after 11.3-11.6 s; peaks over the last 5 s 0.13-0.34 eps1 and
  0.55-0.92 x the position bound. At 100 Hz odometry (seeds 0-3): the same, peaks
  0.10-0.20 eps1 and 0.61-0.79 x.
* the same law without the cap (``z3_bandwidth: 0``, the exact discretisation of (37)):
  the heading never settles (peaks 4.6-5.3 eps1, seeds 0-3), saturated in > 90 % of the
  samples. The cap stops the noise (through z3 ~ 1e-3 / (psi1 psi2 = 0.0025)) and the delay
  from driving the oscillator phase, and the short, alternating omega commands that a
  skid-steering robot cannot realise (it must first overcome 0.34 N m of turning
  friction) go away.
* the paper's law (``continuous``) at 50 Hz: never settles (peaks 7-8 eps1, 4.7-5.4 x the
  position bound, always saturated).
"""

import numpy as np
import pytest

from ssmr_study.experiment import load_params, simulate
from ssmr_study.metrics import heading_error

from conftest import ROOT

CONFIG = str(ROOT / "config" / "minitracker.yaml")
DURATION = 20.0
WINDOW = 5.0  # s: the ultimate bounds are judged over the end of the run
SETTLE = 15.0  # s: the relaxed horizon (see the module docstring)


#: The controller minitracker.yaml had before the extensions (issue 10): the paper's gains.
PAPER_SETTINGS = {
    "ssmr_controller.k1": 5.0, "ssmr_controller.epsilon": [0.05, 0.05, 0.05],
    "ssmr_controller.psi0": [1.5707963267948966, 2.0], "ssmr_controller.alpha": [2.0, 2.0],
    "ssmr_controller.scaling": "paper", "ssmr_controller.z3_bandwidth": 10.0,
    "ssmr_controller.psi0_from_error": False, "ssmr_controller.z3_deadband": 0.0,
    "ssmr_controller.initial_rotation_tolerance": 0.0,
    "ssmr_controller.goal_tolerance": [0.0, 0.0],
    "ssmr_controller.reengage_tolerance": [0.0, 0.0],
}


def _run(overrides):
    ctrl, sim = load_params([CONFIG], {**PAPER_SETTINGS, **overrides})
    r = simulate(ctrl, sim, DURATION)
    t = r.column("t")
    last = t > DURATION - WINDOW
    pos = np.hypot(r.column("X") - ctrl.goal[0], r.column("Y") - ctrl.goal[1])
    head = heading_error(r.column("theta"), ctrl.goal[2])
    bound = ctrl.position_bound()
    eps1 = ctrl.epsilon[0]
    return {
        "m": r.metrics, "bound": bound, "eps1": eps1,
        "pos_max": float(pos[last].max()), "pos_in": float(np.mean(pos[last] <= bound)),
        "head_max": float(head[last].max()), "head_in": float(np.mean(head[last] <= eps1)),
        "sat": float(np.mean(r.column("kappa")[last] < 1.0)),
    }


@pytest.fixture(scope="module")
def sampled():
    return {seed: _run({"ssmr_sim.seed": seed}) for seed in range(4)}


def test_the_config_is_the_real_conditions():
    ctrl, sim = load_params([CONFIG])
    assert ctrl.discretization == "sampled" and ctrl.gamma <= 8.0
    assert ctrl.v_max > 0 and ctrl.omega_max > 0
    assert sim.model == "dynamic" and sim.odom_rate == 50.0 and sim.cmd_delay == 0.02
    assert sim.odom_noise_position > 0 and sim.odom_noise_heading > 0


@pytest.mark.parametrize("seed", range(4))
def test_sampled_law_converges_into_both_bounds(sampled, seed):
    s = sampled[seed]
    m = s["m"]
    assert m["heading_settle_time"] is not None and m["heading_settle_time"] < SETTLE, s
    assert m["position_settle_time"] is not None and m["position_settle_time"] < SETTLE, s
    assert s["head_max"] <= s["eps1"], s
    assert s["pos_max"] <= s["bound"], s


def test_sampled_law_at_100hz():
    s = _run({"ssmr_sim.odom_rate": 100.0})
    assert s["m"]["heading_settle_time"] < SETTLE and s["m"]["position_settle_time"] < SETTLE, s
    assert s["head_max"] <= s["eps1"] and s["pos_max"] <= s["bound"], s


def test_without_the_bandwidth_cap_noise_drives_the_oscillator():
    s = _run({"ssmr_controller.z3_bandwidth": 0.0})
    assert s["m"]["heading_settle_time"] is None, s
    assert s["head_max"] > 2 * s["eps1"] and s["sat"] > 0.8, s


def test_the_papers_law_at_50hz_does_not_converge():
    s = _run({"ssmr_controller.discretization": "continuous"})
    assert s["m"]["heading_settle_time"] is None and s["m"]["position_settle_time"] is None, s
    assert s["head_in"] < 0.5 and s["head_max"] > 2 * s["eps1"], s
    assert s["sat"] > 0.95, s


def _main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description="statistics of the real-conditions runs")
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--set", action="append", default=[], metavar="NODE.NAME=JSON")
    args = ap.parse_args()
    import json

    over = {k: json.loads(v) for k, _, v in (x.partition("=") for x in args.set)}
    print("seed  head_settle pos_settle  head_max/eps1 in   pos_max/bound in   saturated")
    for seed in range(args.seeds):
        s = _run({**over, "ssmr_sim.seed": seed})
        m = s["m"]
        print(f"{seed:4d}  {m['heading_settle_time']!s:>11.6} {m['position_settle_time']!s:>10.6}"
              f"  {s['head_max'] / s['eps1']:13.2f} {s['head_in']:4.0%}"
              f" {s['pos_max'] / s['bound']:13.2f} {s['pos_in']:4.0%} {s['sat']:9.0%}")


if __name__ == "__main__":
    _main()
