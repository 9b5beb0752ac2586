"""ssmr_tune with runs drawn at random (runs: draw:) and a held-out score (--holdout N).

* a draw is a function of its seed: the same seed gives the same goals, starts, noise seeds
  and robot conditions (vary); the held-out draw is another;
* bad draw sections are refused before anything runs, in one line;
* ``--from-params``: trial 0 is the config's values (refused, naming it, outside the space),
  the best is no worse on the training runs, and trial 0 is scored held out too;
* a 2-trial run in this process (no Dask) writes both scores (train and held-out) to
  best.json and to the trials table; the held-out runs are rerun by ssmr_experiment to the bit.
"""

import json

import pytest

from ssmr_study import experiment, tune
from ssmr_study.results import read_table
from ssmr_study.tune import Draw, TuneError, parse_draw

from conftest import ROOT

MINI = str(ROOT / "config" / "minitracker.yaml")
SPACE = """
space:
  ssmr_controller.k1: {low: 10.0, high: 30.0, log: true}
runs:
  draw: {n: 3, seed: 4, goal_range: 2.0, start_distance: [0.1, 0.6]}
  vary: {ssmr_sim.mass: [1.0, 1.2], ssmr_sim.cmd_delay: [0.02, 0.05]}
  duration: 8.0
objective: {metric: settle_time, aggregate: max}
constraints: [converged]
"""


def test_a_draw_is_a_function_of_its_seed():
    d = parse_draw({"draw": {"n": 5, "seed": 3}, "vary": {"ssmr_sim.mass": [1.0, 1.2]}})
    a, b = d.points(), d.points()
    assert a == b and len(a) == 5
    assert {p["ssmr_sim.mass"] for p in a} <= {1.0, 1.2}
    for p in a:
        g, s = p["ssmr_controller.goal"], p["ssmr_sim.initial_pose"]
        assert 0.03 <= ((g[0] - s[0]) ** 2 + (g[1] - s[1]) ** 2) ** 0.5 <= 2.0
        assert max(abs(g[0]), abs(g[1])) <= 5.0
    other = d.other(5).points()
    assert all(x["ssmr_controller.goal"] != y["ssmr_controller.goal"] for x, y in zip(a, other))
    assert Draw(5, 4).points() != Draw(5, 3).points()


@pytest.mark.parametrize("runs", [
    {"draw": {"n": 0}}, {"draw": {"n": 2, "seed": -1}}, {"draw": {"n": 2, "bad": 1}},
    {"draw": {"n": 2, "start_distance": [2.0, 1.0]}}, {"draw": {"n": 2}, "seeds": 2},
    {"draw": {"n": 2}, "vary": {"ssmr_sim.mass": [-1.0]}},
])
def test_bad_draws_are_refused(runs):
    with pytest.raises((TuneError, ValueError)):
        parse_draw(runs)


def test_holdout_without_a_draw_is_refused(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text("space:\n  ssmr_controller.k1: {low: 1, high: 5}\nruns: {seeds: 1}\n")
    assert tune.main(["--params", MINI, "--space", str(f), "--trials", "1", "--holdout", "2",
                      "--out", str(tmp_path / "o"), "--workers", "0", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ssmr_tune: ") and "--holdout" in err and len(err.splitlines()) == 1


def test_two_trials_with_a_holdout_write_both_scores(tmp_path):
    f = tmp_path / "space.yaml"
    f.write_text(SPACE)
    out = tmp_path / "tuned"
    assert tune.main(["--params", MINI, "--space", str(f), "--trials", "2", "--parallel", "2",
                      "--holdout", "2", "--out", str(out), "--workers", "0",
                      "--no-progress"]) == 0
    best = json.loads((out / "best.json").read_text())
    assert best["train"]["runs"] == 3 and best["holdout"]["runs"] == 2
    assert best["train"]["value"] == best["value"]
    trials = read_table(out / "trials.parquet")
    row = next(t for t in trials if t["trial"] == best["trial"])
    assert row["holdout_value"] == best["holdout"]["value"]
    assert all(t["holdout_value"] is None for t in trials if t["trial"] != best["trial"])
    train = [r for r in read_table(out / "runs.parquet") if r["trial"] == best["trial"]]
    held = read_table(out / "holdout_runs.parquet")
    assert len(held) == 2
    train_goals = [r["ssmr_controller.goal"] for r in train]
    assert all(r["ssmr_controller.goal"] not in train_goals for r in held)
    # The held-out score is what best.yaml gives on those runs.
    settle = []
    for i, r in enumerate(held):
        o = tmp_path / f"run{i}"
        sets = [f"{k}={json.dumps(r[k])}" for k in ("ssmr_controller.goal",
                "ssmr_sim.initial_pose", "ssmr_sim.seed", "ssmr_sim.mass", "ssmr_sim.cmd_delay")]
        assert experiment.main(["--params", str(out / "best.yaml"), "--duration", "8",
                                *sum((["--set", s] for s in sets), []), "--out", str(o),
                                "--no-plot"]) == 0
        m = json.loads((o / "metrics.json").read_text())
        assert m["settle_time"] == r["settle_time"]
        settle.append(8.0 if m["settle_time"] is None else m["settle_time"])
    assert max(settle) == best["holdout"]["value"]


def test_from_params_starts_at_the_config_and_scores_it_held_out(tmp_path):
    f = tmp_path / "space.yaml"
    f.write_text(SPACE)
    out = tmp_path / "tuned"
    assert tune.main(["--params", MINI, "--space", str(f), "--trials", "3", "--parallel", "1",
                      "--from-params", "--holdout", "2", "--out", str(out), "--workers", "0",
                      "--no-progress"]) == 0
    trials = sorted(read_table(out / "trials.parquet"), key=lambda t: t["trial"])
    ctrl, _ = experiment.load_params([MINI])
    assert trials[0]["ssmr_controller.k1"] == ctrl.k1  # trial 0: minitracker.yaml's value
    best = json.loads((out / "best.json").read_text())
    assert best["value"] <= trials[0]["value"]  # never worse than the config on training runs
    if best["trial"] == 0:
        assert "from_params" not in best
    else:
        fp = best["from_params"]
        assert fp["params"] == {"ssmr_controller.k1": ctrl.k1}
        assert fp["train"]["value"] == trials[0]["value"] and fp["holdout"]["runs"] == 2
        assert trials[0]["holdout_value"] == fp["holdout"]["value"]


def test_from_params_outside_the_space_is_refused_naming_it(tmp_path, capsys):
    f = tmp_path / "space.yaml"
    f.write_text(SPACE.replace("{low: 10.0, high: 30.0, log: true}", "{low: 1.0, high: 5.0}"))
    assert tune.main(["--params", MINI, "--space", str(f), "--trials", "1", "--from-params",
                      "--out", str(tmp_path / "o"), "--workers", "0", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ssmr_tune: --from-params: ssmr_controller.k1 = 23.5") and \
        len(err.splitlines()) == 1, err
