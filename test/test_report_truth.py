"""``ssmr_bag report`` on a bag with ``ground_truth``: judged on the truth, the odometry's
figures beside them, and each figure's topic named. Bags written here (test_bag's helpers)
from an offline run: the truth exact, the odometry with 1 mm of noise, as a real driver's."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from test_bag import PARAMS, RATE, _msgs, load_params, run_cli, write_ours

from ssmr_study.experiment import simulate
from ssmr_study.metrics import compute_metrics


@pytest.fixture(scope="module")
def sim():
    ctrl, s = load_params([PARAMS])
    return simulate(ctrl, s, 2.0, RATE)


def _with_truth(res, noise: float, seed: int = 1):
    """The run's messages with /odom noisy (``noise`` m on X, Y) and /ground_truth exact."""
    rng = np.random.default_rng(seed)
    out = []
    for topic, typ, t, msg in _msgs(res):
        if topic == "/odom":
            truth = copy.deepcopy(msg)
            p = msg.pose.pose.position
            p.x += rng.normal(0.0, noise)
            p.y += rng.normal(0.0, noise)
            out.append(("/ground_truth", typ, t + 500, truth))
        out.append((topic, typ, t, msg))
    return out


def _run_of(msgs, topic) -> np.ndarray:
    rows = [(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.pose.pose.position.x,
             m.pose.pose.position.y) for tp, _, _, m in msgs if tp == topic]
    return np.array(rows)


def test_report_is_judged_on_the_ground_truth_with_the_odometry_beside(tmp_path, sim, capsys):
    msgs = _with_truth(sim, noise=1e-3)
    bag = write_ours(tmp_path / "run", msgs)
    code, out, err = run_cli(capsys, "report", bag, "--params", PARAMS, "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert rep["ground_truth"] == "/ground_truth" and rep["metrics_from"] == "/ground_truth"
    ctrl, s = load_params([PARAMS])

    def expect(topic):
        xy = _run_of(msgs, topic)
        return float(np.sum(np.hypot(np.diff(xy[:, 1]), np.diff(xy[:, 2]))))

    m, odo = rep["metrics"], rep["odometry_metrics"]
    assert m["path_length"] == pytest.approx(expect("/ground_truth"), rel=1e-9)
    assert odo["path_length"] == pytest.approx(expect("/odom"), rel=1e-9)
    assert odo["path_length"] > m["path_length"]  # noise adds length, the truth has none
    # the truth's figures are those of the run itself (compute_metrics on its rows)
    want = compute_metrics(sim.run_data(), tuple(ctrl.goal), epsilon=ctrl.epsilon, k2=ctrl.k2,
                           gamma=ctrl.gamma, a=s.a, b=s.b, control_rate=m["control_rate"])
    for k in ("final_position_error", "position_settle_time", "heading_settle_time",
              "settle_time", "max_distance"):
        assert m[k] == (None if want[k] is None else
                        pytest.approx(want[k], rel=1e-6, abs=1e-9)), k
    assert m["final_position_error"] != odo["final_position_error"]
    ft = rep["figure_topics"]
    assert ft["path_length"] == ft["settle_time"] == ft["max_abs_vy"] == "/ground_truth"
    assert ft["max_abs_vx_omega"] == ft["rest_mean_abs_vx"] == "/cmd_vel"
    assert ft["final_scaled_time"] == "/controller_state" and ft["gamma"] == "parameters"

    code, out, _ = run_cli(capsys, "report", bag, "--params", PARAMS)
    assert code == 0
    assert "judged on the ground truth (/ground_truth)" in out
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("path_length"))
    assert line.split()[-1] == "/ground_truth" and len(line.split()) == 4  # value, odometry


def test_report_without_truth_says_the_odometry(tmp_path, sim, capsys):
    bag = write_ours(tmp_path / "run", _msgs(sim))
    code, out, err = run_cli(capsys, "report", bag, "--params", PARAMS, "--json")
    rep = json.loads(out)
    assert rep["ground_truth"] is None and rep["metrics_from"] == "/odom"
    assert "odometry_metrics" not in rep
    assert rep["figure_topics"]["path_length"] == "/odom"
