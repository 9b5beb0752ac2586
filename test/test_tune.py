"""ssmr_tune: the space notation, the objective and constraints, and real 4-trial runs on a
`dask scheduler` with two `dask worker` processes, whose best.yaml ssmr_experiment loads."""

import json

import pytest

from ssmr_study import experiment, tune
from ssmr_study.results import read_table
from ssmr_study.tune import (
    Constraint,
    Objective,
    TrialResult,
    TuneError,
    best_trial,
    parse_constraint,
    parse_dim,
    parse_objective,
)

from conftest import ROOT
from daskproc import module_cluster

PAPER = str(ROOT / "config" / "paper_gamma8.yaml")
STARTS = ([0.0, 1.0, 0.0], [0.5, 0.5, 1.0])
SPACE = f"""
space:
  ssmr_controller.k1: {{low: 2.0, high: 10.0, log: true}}
  ssmr_controller.psi0[1]: {{low: 1.0, high: 3.0}}
  ssmr_controller.scaling: {{choices: [paper, sqrt]}}
runs:
  starts: {json.dumps(STARTS)}
  duration: 5.0
objective: {{metric: settle_time, aggregate: max}}
constraints: [converged, "icr_outside_fraction <= 0.05"]
"""


@pytest.fixture(scope="module")
def processes(tmp_path_factory):
    yield from module_cluster(tmp_path_factory)


@pytest.fixture(scope="module")
def space(tmp_path_factory):
    f = tmp_path_factory.mktemp("space") / "space.yaml"
    f.write_text(SPACE)
    return f


def tune_args(space, out, *extra):
    return ["--params", PAPER, "--space", str(space), "--trials", "4", "--parallel", "2",
            "--out", str(out), "--no-progress", *extra]


@pytest.fixture(scope="module")
def tuned(tmp_path_factory, processes, space):
    """Four trials, two at a time, on the scheduler and worker processes."""
    out = tmp_path_factory.mktemp("tuned")
    assert tune.main(tune_args(space, out, "--scheduler", processes.address)) == 0
    return out


# -- the notation ------------------------------------------------------------------------------

def test_space_dimensions():
    d = parse_dim("ssmr_controller.k1", {"low": 1, "high": 20, "log": True})
    assert (str(d.key), d.low, d.high, d.log) == ("ssmr_controller.k1", 1.0, 20.0, True)
    d = parse_dim("ssmr_controller.epsilon[0]", {"low": 0.01, "high": 0.1, "step": 0.01})
    assert d.key.index == 0 and d.step == 0.01
    assert parse_dim("ssmr_controller.scaling", {"choices": ["paper", "sqrt"]}).choices == (
        "paper", "sqrt")
    for name, spec, words in (
        ("ssmr_controller.k1", {"low": -1, "high": 5}, ["'k1'", "low -1", "> 0"]),
        ("ssmr_controller.k1", {"low": 5, "high": 1}, ["below high"]),
        ("ssmr_controller.v_max", {"low": 0.0, "high": 1, "log": True}, ["log scale"]),
        ("ssmr_controller.k1", {"low": 1, "hi": 5}, ["unknown field", "hi"]),
        ("ssmr_controller.psi0[2]", {"low": 1, "high": 2}, ["index out of range"]),
        ("ssmr_controller.scaling", {"low": 1, "high": 2}, ["choices"]),
        ("ssmr_controller.scaling", {"choices": ["paper", "cubic"]}, ["'scaling'", "cubic"]),
    ):
        with pytest.raises(TuneError) as e:
            parse_dim(name, spec)
        for w in words:
            assert w in str(e.value), (w, str(e.value))


def test_objective_and_constraints_over_the_runs():
    rows = [{"settle_time": 2.0, "converged": True, "icr_outside_fraction": 0.0},
            {"settle_time": 3.0, "converged": True, "icr_outside_fraction": 0.02},
            {"settle_time": None, "converged": False, "icr_outside_fraction": 0.01}]
    assert Objective().value(rows, 10.0) == (10.0, 1)  # never settled counts as the duration
    assert Objective(aggregate="min").value(rows[:2], 10.0) == (2.0, 0)
    assert parse_objective("settle_time:mean") == Objective("settle_time", "mean")
    assert parse_constraint("converged").value(rows) == pytest.approx(1 / 3)
    assert parse_constraint("converged").value(rows[:2]) == 0.0
    c = parse_constraint("icr_outside_fraction <= 0.01")
    assert c == Constraint("icr_outside_fraction <= 0.01", "icr_outside_fraction", "<=", 0.01)
    assert c.value(rows) == pytest.approx(1.0)  # worst run 0.02: twice the bound
    assert c.value([rows[0]]) == pytest.approx(-1.0)
    assert parse_constraint("settle_time >= 1").value(rows) == 1.0  # a missing value violates
    with pytest.raises(TuneError):
        parse_constraint("icr_outside_fraction < 0.01")
    with pytest.raises(TuneError):
        parse_objective({"metric": "settle_time", "aggregate": "p90"})


def test_the_best_trial_is_the_best_feasible_one():
    def t(n, value, violation):
        return TrialResult(n, {}, "COMPLETE", value, {"c": violation})

    trials = [t(0, 1.0, 0.5), t(1, 3.0, -1.0), t(2, 2.0, 0.0), t(3, 2.0, -0.1)]
    assert best_trial(trials, "minimize").number == 2  # the lower number of a tie
    assert best_trial(trials, "maximize").number == 1
    assert best_trial([t(0, 1.0, 0.5), t(1, 0.5, 0.2)], "minimize").number == 1  # least violation


def test_bad_spaces_and_options_are_refused_before_anything_runs(tmp_path, capsys, space):
    cases = {
        "space:\n  ssmr_controller.k1: {low: -1, high: 5}\n": "parameter 'k1'",
        "space:\n  ssmr_controller.nosuch: {low: 1, high: 5}\n": "unknown parameter",
        "space: {}\n": "expected a mapping with space",
        "space:\n  ssmr_controller.k1: {low: 1, high: 5}\nobjective: nosuch\n": "unknown metric",
        "space:\n  ssmr_controller.k1: {low: 1, high: 5}\nconstraints: ['x << 1']\n": "x << 1",
        "space:\n  ssmr_controller.k1: {low: 1, high: 5}\nruns: {seeds: 0}\n": "no values",
        "space:\n  ssmr_controller.k1: {low: 1, high: 5}\nextra: 1\n": "unknown section",
    }
    for i, (text, words) in enumerate(cases.items()):
        f = tmp_path / f"s{i}.yaml"
        f.write_text(text)
        out = tmp_path / f"o{i}"
        assert tune.main(tune_args(f, out, "--workers", "0")) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("ssmr_tune: ") and len(err.splitlines()) == 1, err
        assert words in err, (words, err)
        assert not out.exists()
    assert tune.main(tune_args(space, tmp_path / "x", "--set", "ssmr_controller.gamma=0")) == 2
    assert "'gamma'" in capsys.readouterr().err


# -- real runs ---------------------------------------------------------------------------------

@pytest.mark.dask
def test_a_four_trial_run_writes_a_params_file_that_ssmr_experiment_loads(tuned, tmp_path):
    trials = read_table(tuned / "trials.parquet")
    assert [t["trial"] for t in trials] == [0, 1, 2, 3]
    assert all(t["state"] == "COMPLETE" and t["runs"] == 2 for t in trials), trials
    assert (tuned / "study.png").stat().st_size > 10000
    best = json.loads((tuned / "best.json").read_text())
    row = next(t for t in trials if t["trial"] == best["trial"])
    assert row["value"] == best["value"]
    # Keyed as the input, every parameter of both nodes, the tuned values to the last bit.
    text = (tuned / "best.yaml").read_text()
    assert "\n/**/ssmr_controller:\n  ros__parameters:\n" in text
    assert "\n/**/ssmr_sim:\n" in text
    ctrl, sim = experiment.load_params([str(tuned / "best.yaml")])
    ref_ctrl, ref_sim = experiment.load_params([PAPER])
    assert ctrl.k1 == best["params"]["ssmr_controller.k1"]
    assert ctrl.psi0 == (ref_ctrl.psi0[0], best["params"]["ssmr_controller.psi0[1]"])
    assert ctrl.scaling == best["params"]["ssmr_controller.scaling"]
    assert (ctrl.gamma, ctrl.k2, sim) == (ref_ctrl.gamma, ref_ctrl.k2, ref_sim)
    # ssmr_experiment --params best.yaml runs the best trial's runs again, to the bit.
    runs = [r for r in read_table(tuned / "runs.parquet") if r["trial"] == best["trial"]]
    settle = []
    for i, start in enumerate(STARTS):
        out = tmp_path / f"run{i}"
        assert experiment.main(["--params", str(tuned / "best.yaml"), "--duration", "5",
                                "--set", f"ssmr_sim.initial_pose={json.dumps(start)}",
                                "--out", str(out), "--no-plot"]) == 0
        m = json.loads((out / "metrics.json").read_text())
        r = next(r for r in runs if r["ssmr_sim.initial_pose"] == start)
        assert m == {k: r[k] for k in m}
        settle.append(5.0 if m["settle_time"] is None else m["settle_time"])
    assert max(settle) == best["value"]


@pytest.mark.dask
def test_the_same_seed_gives_the_same_study_on_any_cluster(tuned, tmp_path, space):
    """In this process, without Dask, the study is the one the worker processes gave."""
    out = tmp_path / "here"
    assert tune.main(tune_args(space, out, "--workers", "0")) == 0
    assert read_table(out / "trials.parquet") == read_table(tuned / "trials.parquet")
    assert (out / "best.yaml").read_text().split("# command:")[0] == (
        tuned / "best.yaml").read_text().split("# command:")[0]
    other = tmp_path / "seed1"
    assert tune.main(tune_args(space, other, "--workers", "0", "--seed", "1")) == 0
    assert read_table(other / "trials.parquet") != read_table(out / "trials.parquet")


@pytest.mark.dask
def test_tuning_on_an_embedded_local_cluster(tmp_path, space):
    out = tmp_path / "local"
    assert tune.main(tune_args(space, out, "--workers", "2", "--trials", "2")) == 0
    assert len(read_table(out / "trials.parquet")) == 2
    experiment.load_params([str(out / "best.yaml")])
